"""Scenario files: the paper's parameters as data, the two printed ambiguities resolved, and clear errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from smgym import scenario
from smgym.constraints import HalfSpace, JointRange, Sphere
from smgym.scenario import ScenarioError


def fk6(q) -> np.ndarray:
    """eq. (54), written out independently of smgym.robots: end point of a planar 6R arm with L = 1."""
    th = np.cumsum(q)
    return np.array([np.cos(th).sum(), np.sin(th).sum()])


def test_the_missing_joint_of_xiii_is_a_repeated_pi_over_3():
    """(xiii) prints q(0) = [0 pi/3 pi/3 0.73 1.54] for six joints. Insert a sixth value x at every position,
    for both signs of e_p, and solve p6(q0) = p_ref(0) -/+ e_p(0) for x by a dense 1-D search: only the
    reading e_p = p_ref - p with x = pi/3 beside the other pi/3 values fits (to the rounding of q0)."""
    five = [0.0, np.pi / 3, np.pi / 3, 0.73, 1.54]
    ep = np.array([0.1, -0.3])
    xs = np.linspace(-np.pi, np.pi, 20001)
    fits = {}
    for sign in (+1, -1):  # +1: e_p = p_ref - p  ->  p = p_ref - e_p
        target = np.zeros(2) - sign * ep
        for pos in range(6):
            err = [np.linalg.norm(fk6(five[:pos] + [x] + five[pos:]) - target) for x in xs]
            i = int(np.argmin(err))
            fits[(sign, pos)] = (err[i], xs[i])
    good = {k: v for k, v in fits.items() if v[0] < 0.01}
    assert set(good) == {(1, 1), (1, 2), (1, 3)}  # positions 2-4: the same vector, pi/3 repeated
    for _err, x in good.values():
        assert x == pytest.approx(np.pi / 3, abs=2e-3)
    assert min(v[0] for k, v in fits.items() if k not in good) > 0.1
    sc = scenario.load("paper-6r")
    np.testing.assert_allclose(sc.q0, [0, np.pi / 3, np.pi / 3, np.pi / 3, 0.73, 1.54])


@pytest.mark.parametrize("name, tol", [("paper-6r", 0.005), ("paper-puma560", 0.001)])
def test_initial_error_sign_is_p_ref_minus_p(name, tol):
    """Sec. 6.1 defines e_p = p_ref - p. With q0 of the file, p_ref(0) - p(q0) reproduces e_p(0) of (xiii) and
    (xviii) to the rounding of q0, while the other sign is off by more than 0.1 m."""
    sc = scenario.load(name)
    implied = sc.initial_error()
    assert np.abs(implied - sc.ep0).max() < tol
    assert np.abs(-implied - sc.ep0).max() > 0.1


def test_puma_initial_position_matches_the_paper_to_a_fifth_of_a_millimetre():
    sc = scenario.load("paper-puma560")
    p = sc.task.position(sc.robot.forward(sc.q0))
    p_ref0 = np.array([0.6277, -0.1501, 0.0926])  # eq. (64) at lambda = 0
    np.testing.assert_allclose(p, p_ref0 - np.array([0.05, 0.1, 0.0]), atol=2e-4)


def test_6r_parameters_are_the_papers():
    sc = scenario.load("paper-6r")
    p = sc.supervisor
    assert (p.Ts, p.alpha, p.u_plus, p.alpha_ar, p.law) == (0.0005, 100.0, 1.0, 100.0, "transpose")  # (iii)-(viii)
    assert (sc.controller.Kp_max, sc.controller.lambda_dot_max) == (20.0, 4.0)  # (vii)
    np.testing.assert_allclose(sc.constraints.K, 0.1)  # (iv)
    kin = sc.robot.forward(np.zeros(6))
    np.testing.assert_allclose(kin.points[:, 0], np.arange(1, 7))  # (ix): L = 1
    sphere = next(g for g in sc.constraints.groups if isinstance(g, Sphere))
    np.testing.assert_allclose(sphere.radius, [2.5] * 6 + [2.0])  # (x), (xi)
    joints = next(g for g in sc.constraints.groups if isinstance(g, JointRange))
    np.testing.assert_allclose(joints.half_range, [1.12, 1.37])  # (xii)
    assert sc.reference.lambda_end == pytest.approx(2 * np.pi)


def test_puma_parameters_are_the_papers():
    sc = scenario.load("paper-puma560")
    names = sc.constraints.names
    K = dict(zip(names, sc.constraints.K))
    assert all(K[n] == 0.1 for n in names if not n.startswith("sigma_q"))
    assert all(K[n] == 0.02 for n in names if n.startswith("sigma_q"))  # (xiv)
    planes = next(g for g in sc.constraints.groups if isinstance(g, HalfSpace))
    # (xvi): y <= 0.05, y >= -0.32, x <= 0.645 for p1..p6
    np.testing.assert_allclose(planes.offset, [0.05] * 6 + [0.32] * 6 + [0.645] * 6)
    joints = next(g for g in sc.constraints.groups if isinstance(g, JointRange))
    np.testing.assert_allclose(joints.mid, [0, np.pi / 2, -np.pi / 2, np.pi / 6, 0])  # (xvii)
    np.testing.assert_allclose(2 * joints.half_range, [5.55, 4.643, 4.957, 4.887, 3.491])
    kin = sc.robot.forward(sc.q0)
    # (xv): the end effector is 150 mm from the wrist centre (p4)
    assert np.linalg.norm(kin.points[5] - kin.points[3]) == pytest.approx(0.150)
    assert sc.reference.lambda_end == pytest.approx(4 * np.pi)


# ---------------------------------------------------------------------------------------------- errors
MINIMAL = """
name = "tiny"
[robot]
model = "planar"
n = 3
L = 1.0
[task]
point = "p3"
axes = ["x", "y"]
[reference]
path = "figure_eight"
center = [0.0, 0.0]
radius = 1.5
lambda_end = "2*pi"
[controller]
Kp_max = 10.0
lambda_dot_max = 1.0
[supervisor]
K = 0.1
alpha = 100.0
u_plus = 1.0
[simulation]
Ts = 0.001
t_max = 5.0
q0 = [0.3, 0.5, "pi/4"]
[[constraints]]
kind = "joint_range"
joints = ["q2"]
max = 2.0
"""


def write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(text)
    return f


def test_a_minimal_file_loads_and_reads_pi_expressions(tmp_path):
    sc = scenario.load(write(tmp_path, MINIMAL))
    assert sc.q0[2] == pytest.approx(math.pi / 4)
    assert sc.constraints.names == ("joint_range[q2]",)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("n = 3", "n = 3\ncolour = 'red'"), r"\[robot\] has unknown keys \['colour'\]"),
        (("u_plus = 1.0", "u_plus = -1.0"), r"supervisor\.u_plus: must be > 0, got -1"),
        (('q0 = [0.3, 0.5, "pi/4"]', "q0 = [0.3, 0.5]"), "simulation.q0: expected 3 numbers"),
        (('q0 = [0.3, 0.5, "pi/4"]', 'q0 = [0.3, 0.5, "pi/x"]'), "cannot read 'pi/x' as a number"),
        (('kind = "joint_range"', 'kind = "cone"'), "unknown value 'cone'"),
        (('joints = ["q2"]', 'joints = ["q9"]'), r"unknown joint 'q9'.*\['q1', 'q2', 'q3'\]"),
        (('point = "p3"', 'point = "tip"'), "unknown point 'tip'"),
        (("Kp_max = 10.0\n", ""), "controller.Kp_max: missing"),
        (("alpha = 100.0", "alpha = 3000.0"), r"supervisor\.alpha: simulation\.Ts \* alpha = .* >= 1"),
        (("[robot]", "[robot\n"), "not valid TOML"),
    ],
)
def test_malformed_files_are_named(tmp_path, edit, message):
    text = MINIMAL.replace(*edit, 1)
    assert text != MINIMAL
    with pytest.raises(ScenarioError, match=message):
        scenario.load(write(tmp_path, text))


def test_inconsistent_initial_error_is_refused(tmp_path):
    text = MINIMAL.replace("t_max = 5.0", "t_max = 5.0\nep0 = [0.5, 0.5]")
    with pytest.raises(ScenarioError, match="disagrees with q0"):
        scenario.load(write(tmp_path, text))


def test_unknown_scenario_lists_the_available_ones():
    with pytest.raises(ScenarioError, match=r"unknown scenario 'paper-7r'.*paper-6r.*paper-puma560"):
        scenario.load("paper-7r")


def test_overrides_by_dotted_key_and_alias():
    sc = scenario.load("paper-6r", ["supervisor.u_plus=2.5", "alpha_ar=50", "law='pinv'"])
    assert (sc.supervisor.u_plus, sc.supervisor.alpha_ar, sc.supervisor.law) == (2.5, 50.0, "pinv")
    with pytest.raises(ScenarioError, match="unknown key; valid keys are"):
        scenario.load("paper-6r", ["supervisor.u_max=2"])
    with pytest.raises(ScenarioError, match="expects KEY=VALUE"):
        scenario.load("paper-6r", ["u_plus"])


def test_points_along_links_and_moving_constraints_from_a_file(tmp_path):
    """Sec. 4.5: extra characteristic points anywhere along a link; Sec. 4.6: a moving keep-out circle."""
    text = MINIMAL.replace("L = 1.0", "L = 1.0\npoints = [{ name = \"mid2\", link = 2, fraction = 0.5 }]")
    text += """
[[constraints]]
kind = "outside_circle"
points = ["mid2"]
names = ["ball"]
center = [2.0, 2.0]
radius = 0.2
motion = { velocity = [-0.1, 0.0, 0.0] }
"""
    sc = scenario.load(write(tmp_path, text))
    kin = sc.robot.forward(sc.q0)
    p1, p2 = kin.points[sc.robot.point_index("p1")], kin.points[sc.robot.point_index("p2")]
    np.testing.assert_allclose(kin.points[sc.robot.point_index("mid2")], (p1 + p2) / 2, atol=1e-12)
    i = sc.constraints.index("ball")
    ev0, ev1 = sc.constraints.evaluate(kin, 0.0), sc.constraints.evaluate(kin, 1e-6)
    assert ev0.dsdt[i] != 0.0
    assert ev0.dsdt[i] == pytest.approx((ev1.sigma[i] - ev0.sigma[i]) / 1e-6, rel=1e-4)



# every numeric key is range-checked where it is read, and the error names the key and its section (issue 9.3)
BAD_VALUES = [
    ("simulation.t_max", -1), ("simulation.t_max", 0), ("simulation.t_max", 0.0001), ("simulation.Ts", -1),
    ("simulation.Ts", 0), ("simulation.ep0_tolerance", 0), ("supervisor.K", 0), ("supervisor.alpha", -5),
    ("supervisor.u_plus", 0), ("supervisor.alpha_ar", 0), ("supervisor.transversality_tol", 0),
    ("supervisor.block_time", -0.1), ("supervisor.block_sigma", -1), ("supervisor.block_violation", 0),
    ("supervisor.initial_tol", -1), ("controller.Kp_max", -1), ("controller.lambda_dot_max", 0),
    ("resolution.rcond", 0), ("resolution.damping", -0.1), ("robot.n", 0), ("robot.n", 2.5), ("robot.L", 0),
    ("robot.velocity", -3), ("robot.effort", 0), ("env.frame_skip", 0), ("env.frame_skip", 1.5),
    ("env.q0_noise", -0.1), ("env.success_tolerance", 0), ("goal.margin", -1), ("goal.max_tries", 0),
    ("reference.radius", 0), ("reference.lambda_end", -1), ("constraints.0.K", 0), ("constraints.0.max", -1),
    ("plot.frames", 0),
]


@pytest.mark.parametrize("key, value", BAD_VALUES, ids=[f"{k}={v}" for k, v in BAD_VALUES])
def test_every_numeric_key_is_range_checked_under_its_own_name(tmp_path, key, value):
    extra = "resolution = { rcond = 1e-6 }\nenv = { frame_skip = 1 }\nplot = { frames = 3 }\n"
    text = MINIMAL.replace('name = "tiny"\n', 'name = "tiny"\n' + extra)
    text = text.replace("[controller]", "[goal]\nmargin = 0.05\n[controller]")
    sc_file = write(tmp_path, text)
    scenario.load(sc_file)  # the file itself is fine
    section, leaf = key.split(".", 1)
    shown = f"constraints[0].{leaf.split('.')[1]}" if section == "constraints" else key
    with pytest.raises(ScenarioError) as err:
        scenario.load(sc_file, {key: value})
    message = str(err.value)
    assert f"{shown}: must be" in message, message
    assert message.count(str(sc_file)) == 1, message  # one file path, not one per wrapping level


def test_t_max_in_an_environment_is_refused_at_make():
    import gymnasium as gym

    import smgym  # noqa: F401

    with pytest.raises(ScenarioError, match=r"simulation\.t_max: must be > 0, got -1"):
        gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", t_max=-1)


def test_errors_name_the_key_once(tmp_path):
    """Ts lives in [simulation]; an error inside a table is prefixed once; a motion's omega is reported under
    motion.omega (issue 9.5)."""
    with pytest.raises(ScenarioError) as err:
        scenario.load("paper-6r", ["Ts=-1"])
    assert "simulation.Ts: must be > 0" in str(err.value) and "[supervisor]" not in str(err.value)
    with pytest.raises(ScenarioError) as err:
        scenario.load("paper-6r", ["Kp_max=-1"])
    text = str(err.value)
    assert text.count("paper-6r.toml") == 1 and "controller.Kp_max: must be > 0, got -1" in text, text
    moving = MINIMAL + """
[[constraints]]
kind = "outside_circle"
points = ["p2"]
center = [2.0, 2.0]
radius = 0.2
motion = { velocity = [-0.1, 0.0, 0.0], omega = "fast" }
"""
    with pytest.raises(ScenarioError) as err:
        scenario.load(write(tmp_path, moving))
    text = str(err.value)
    assert "constraints[1].motion.omega: cannot read 'fast'" in text and "velocity" not in text, text
    assert text.count(str(tmp_path)) == 1, text


def test_a_q0_override_drops_the_ep0_check_and_says_so():
    """The paper's e_p(0) belongs to its own q0: overriding q0 drops the check, with a note (issue 9.8)."""
    q0 = "q0=[0.0, 1.0, 1.0, 1.0, 0.7, 1.5]"
    sc = scenario.load("paper-6r", [q0])
    assert sc.ep0 is None and sc.q0.tolist() == [0.0, 1.0, 1.0, 1.0, 0.7, 1.5]
    assert len(sc.notes) == 1 and "ep0" in sc.notes[0]
    assert scenario.load("paper-6r").notes == []
    with pytest.raises(ScenarioError, match="disagrees with q0"):  # both given: the check stays
        scenario.load("paper-6r", [q0, "simulation.ep0=[0.1, -0.3]"])
