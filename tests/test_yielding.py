"""``non_transversal="yield"`` (issue 10, item 3): the task gives way along a row the null space cannot move instead of
stopping the arm (``smgym.supervisor.yielding``); the paper's blocking (Sec. 4.4) stays the default.

Measured figures (``benchmarks/yielding.py --episodes 20``, pseudo-inverse source in task mode, kinematic backend,
the same 20 goals for every filter; benchmarks/results/yielding.md):

    env              filter                 goals reached   stopped   max sigma / bound   broken
    Panda-Reach      sliding-mode (block)   14 / 20         70.7 %    1.23                0
    Panda-Reach      sliding-mode (yield)   20 / 20          6.2 %    1.19                0
    Panda-Reach      cbf-qp (soft task)     20 / 20          0.0 %   -0.14                0
    Planar6R-Reach   sliding-mode (block)    9 / 20         49.7 %    1.76                0
    Planar6R-Reach   sliding-mode (yield)   10 / 20         11.8 %    1.60                0
    Planar6R-Reach   cbf-qp (soft task)     11 / 20          0.0 %    0.01                0

On Planar6R-Reach the goals missed by yield are the ones the QP misses too: the source's minimum-norm motion ends
against pairs of joint limits (q5 and q6, q4 and q5, ...), a local minimum no filter of the command leaves.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import smgym  # noqa: F401  (registers the ids)
from smgym import scenario, stress
from smgym.constraints import ConstraintSet, HalfSpace
from smgym.envs import ENV_IDS
from smgym.filters import SlidingModeFilter
from smgym.resolution import Resolver
from smgym.robots import planar
from smgym.supervisor import SlidingModeSupervisor, SupervisorParams

GOALS = 20  # episodes of one goal each, seeds 1000..1019 (those of baselines/evaluate.py)
TS, ALPHA = 5e-4, 100.0


# ---------------------------------------------------------------------------------------------- settings
def test_the_default_is_the_papers_blocking():
    assert SupervisorParams(Ts=TS, alpha=ALPHA, u_plus=1.0).non_transversal == "block"


@pytest.mark.parametrize("bad", [{"non_transversal": "give-way"}, {"yield_tol": 1.0}, {"yield_tol": -0.1}])
def test_bad_settings_are_refused_by_name(bad):
    key, value = next(iter(bad.items()))
    with pytest.raises(ValueError, match=key) as e:
        SupervisorParams(Ts=TS, alpha=ALPHA, u_plus=1.0, **bad)
    assert repr(value) in str(e.value) or str(value) in str(e.value)


def test_the_scenario_file_and_the_filter_take_the_option():
    sc = scenario.load("planar6r-reach", ["non_transversal='yield'", "yield_tol=0.3"])
    assert (sc.supervisor.non_transversal, sc.supervisor.yield_tol) == ("yield", 0.3)
    with pytest.raises(ValueError, match="non_transversal"):
        scenario.load("planar6r-reach", ["non_transversal='sometimes'"])
    f = SlidingModeFilter(scenario.load("planar6r-reach"), non_transversal="yield")
    assert f.supervisor.params.non_transversal == "yield"


# ---------------------------------------------------------------------------------------------- the 3R example
def three_r_run(angle: float, **kw):
    """Fig. 6 / eqs. (45)-(49): constraint 1 on p1 (gradient [-sqrt(2)/2, 0, 0], outside the null space, eq. 47)
    and the tip driven at 0.2 m/s along ``angle``, outside [pi/3, 4 pi/3] so it drives the constraint out (eq. 49).
    Returns sigma per sample, the infos, the supervisor and the task velocities commanded and applied."""
    robot = planar(3, 1.0)
    q = np.array([2 * np.pi / 3, 7 * np.pi / 6, 0.0])
    kin = robot.forward(q)
    n = np.array([math.cos(np.radians(75)), math.sin(np.radians(75)), 0.0])
    cset = ConstraintSet(robot, [HalfSpace(["p1"], n, float(n @ kin.points[0]), names=["c1"])], default_K=0.01)
    sup = SlidingModeSupervisor(cset.K, 3, SupervisorParams(Ts=TS, alpha=ALPHA, u_plus=1.0, alpha_ar=100.0,
                                                            transversality_tol=0.01, **kw))
    resolve = Resolver(3)
    pdot = 0.2 * np.array([math.cos(angle), math.sin(angle)])
    sig, infos, task = [], [], []
    for _ in range(400):
        kin = robot.forward(q)
        ev = cset.evaluate(kin)
        J = kin.jacobians[2, :2, :]
        res = resolve(J)
        qdot = sup.step(ev.sigma, ev.grad, ev.dsdt, res.B, res.pinv @ pdot)
        sig.append(ev.sigma[0])
        infos.append(sup.info)
        task.append(J @ qdot)
        q = q + TS * qdot
    return np.array(sig), infos, sup, pdot, np.array(task)


def test_three_r_yields_where_the_paper_blocks():
    """The same command the paper must stop (Sec. 4.4, tests/test_supervisor.py) keeps moving with yield: the row
    is supervised with B = I, sigma stays within (51), nothing is blocked, and the task velocity gives way (its
    component into the constraint is taken out) instead of dropping to 0."""
    sig, infos, sup = three_r_run(0.0)[:3]
    assert any(i.blocked == "non-transversal" for i in infos) and infos[-1].time_scale == 0.0  # the paper's

    sig, infos, sup, pdot, task = three_r_run(0.0, non_transversal="yield")
    assert not any(i.blocked for i in infos) and not any(i.unsupervised.size for i in infos)
    assert any(i.yielding.size for i in infos) and all(i.active[0] for i in infos if i.yielding.size)
    assert sig.max() <= sup.chattering_bound[0]
    assert sup.b_y is not None and np.linalg.norm(sup.b_y) > 0.1  # the correction outside the null space
    tail = task[-100:]
    assert np.linalg.norm(tail, axis=1).min() > 0.02  # still moving (the paper's stop gives 0)
    assert np.abs(tail - pdot).max() > 0.02  # but not as commanded: it gave way


def test_three_r_inside_the_interval_of_eq_49_does_not_yield():
    sig, infos, _, pdot, task = three_r_run(np.pi / 2, non_transversal="yield")
    assert not any(i.yielding.size or i.blocked for i in infos)
    np.testing.assert_allclose(task[-1], pdot, atol=1e-9)


def test_rows_the_null_space_moves_only_together_yield_together():
    """eq. (44) for two rows (Sec. 4.2), scale-free: antiparallel projections yield, orthogonal ones stay in B (joint
    space, B = I: each row passes eq. (44) on its own)."""
    p = SupervisorParams(Ts=TS, alpha=ALPHA, u_plus=1.0, non_transversal="yield", initial="reach")
    for grad, yields in ((np.array([[1.0, 0.0, 0.0], [-3.0, 0.1, 0.0]]), True),
                         (np.array([[1.0, 0.0, 0.0], [0.0, 3.0, 0.0]]), False)):
        sup = SlidingModeSupervisor([0.1, 0.1], 3, p)
        sup.step(np.array([0.01, 0.01]), grad, np.zeros(2), None, np.zeros(3))
        assert sup.info.active.all()
        assert sup.info.yielding.tolist() == ([0, 1] if yields else [])


# ---------------------------------------------------------------------------------------------- reach goals
def reach(env_id: str, **params):
    rec, ok = stress.run_episodes(env_id, "pseudo-inverse", "sliding-mode", mode="task", episodes=GOALS, **params)
    return sum(ok), stress.promise(rec)


def test_panda_reach_yields_instead_of_stopping():
    """Issue 10, item 6: >= 90 % of the goals with <= 10 % of the periods stopped (measured 20 / 20, 6.2 %); the
    paper's blocking stops the arm instead (measured 14 / 20 with 70.7 % of the periods stopped)."""
    reached, r = reach("smgym/Panda-Reach-v0", non_transversal="yield")
    assert reached >= 0.9 * GOALS and r["stopped"] <= 0.10 and r["broken"] == 0, (reached, r)
    reached, r = reach("smgym/Panda-Reach-v0")
    assert reached <= 0.8 * GOALS and r["stopped"] >= 0.3, (reached, r)


def test_planar6r_reach_yields_instead_of_stopping():
    """Measured 10 / 20 goals with 11.8 % of the periods stopped (the guard on the disc rows, whose chattering
    exceeds (51)), against 9 / 20 with 49.7 % under blocking; the QP reaches 11 / 20 (its misses are the same
    joint-limit local minima, see the module docstring), so the issue's 90 % is out of reach here."""
    reached, r = reach("smgym/Planar6R-Reach-v0", non_transversal="yield")
    assert reached >= 0.4 * GOALS and r["stopped"] <= 0.2 and r["broken"] == 0, (reached, r)
    reached_block, rb = reach("smgym/Planar6R-Reach-v0")
    assert reached >= reached_block and rb["stopped"] >= 3 * r["stopped"], (reached_block, rb)


# ---------------------------------------------------------------------------------------------- promise
class _Counting(SlidingModeFilter):
    """The sliding-mode filter, counting the periods in which some row yielded."""

    yielded = 0

    def __call__(self, state, qdot_cmd):
        out = super().__call__(state, qdot_cmd)
        self.yielded += bool(self.supervisor.info.yielding.size)
        return out


@pytest.mark.parametrize("source", ["random", "push", "greedy"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_adversaries_in_task_mode_with_yield_keep_the_promise(env_id, source):
    """As tests/test_adversarial.py, task mode with yield: a row beyond its bound is stopped for or not driven further
    out (measured over 5,000 periods: broken 0 everywhere, max sigma / bound <= 1.39, push and greedy yield in 60-90 %
    of the periods on the reach environments). Stopped,
    the arm moves by both corrections, |q_dot| <= |B b_SM| + |b_Y| <= 2 u_plus (measured 1.39 on Iiwa-Track)."""
    sc = gym.make(env_id, backend="kinematic").unwrapped.scenario
    f = _Counting(sc, mode="task", non_transversal="yield")
    r = stress.promise(stress.run(env_id, source, f, mode="task", periods=3000))
    assert r["broken"] == 0 and r["max_ratio"] < 2.0, r
    assert r["stopped_speed"] <= 2 * f.supervisor.u_plus * (1 + 1e-9), r
    if source != "random" and "Reach" in env_id:
        assert f.yielded > 0.3 * r["periods"]  # the option is exercised, not bypassed
