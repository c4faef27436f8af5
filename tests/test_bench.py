"""``smgym bench``: the episode metrics against an independent recount, the intervals against textbook values and
their coverage, spec errors, resuming, the process pool against Ray, and the shipped specs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import smgym  # noqa: F401
from smgym import bench
from smgym.bench import results, summary
from smgym.bench.episode import run_episode
from smgym.cli import main
from smgym.filters import Filter
from smgym.metrics import EPISODE_METRICS, EpisodeMetrics
from smgym.sources import SOURCES
from smgym.wrappers import SafetyFilter

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "benchmarks" / "specs"

TINY = """
name = "tiny"
seeds = [0, 3]
episodes = 1
sources = ["source:pseudo-inverse", "source:random"]
filters = ["none", "sliding-mode", "cbf-qp"]
faults = { healthy = {}, noisy = { joint_noise = 1e-3 } }

[[env]]
id = "smgym/Planar6R-Reach-v0"
backend = "kinematic"
kwargs = { t_max = 1.0 }

[[env]]
id = "smgym/Panda-Reach-v0"
backend = "pybullet"
kwargs = { t_max = 0.5 }
seeds = [1]
"""


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------------------------ the metrics
def test_episode_metrics_match_a_recount_from_each_period():
    """At frame_skip 1 every agent step is one control period, so each metric can be recounted from what the
    environment exposes per period: sigma, the applied velocity, f_AR, the reward. The recount uses the scenario's
    own numbers for eq. (51): Ts alpha K u_plus."""
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=1, t_max=2.0)
    src = SOURCES["pseudo-inverse"](env)
    env = SafetyFilter(env, "sliding-mode", mode="task")
    base = env.unwrapped
    sc = base.scenario
    bound = sc.Ts * sc.supervisor.alpha * sc.constraints.K * sc.supervisor.u_plus  # eq. (51)
    obs, _ = env.reset(seed=11)
    m = EpisodeMetrics(env)
    sig, corr, scale, rewards, errors = [], [], [], [], []
    done = False
    while not done:
        a = src(obs)
        obs, r, terminated, truncated, info = env.step(a)
        m.step(r, terminated, info)
        sig.append(info["sigma"].copy())
        corr.append(base.last_qdot - a.astype(float) * base.v_max)
        scale.append(info["f_ar"])
        rewards.append(r)
        errors.append(info["tracking_error"])
        done = terminated or truncated
    got = m.result()
    sig, corr = np.array(sig), np.array(corr)
    jumps = np.diff(np.vstack([np.zeros(corr.shape[1]), corr]), axis=0)
    assert set(got) == set(EPISODE_METRICS)
    assert got["periods"] == got["steps"] == len(sig) == 2000
    assert got["return"] == pytest.approx(sum(rewards))
    assert got["tracking_rms"] == pytest.approx(np.sqrt(np.mean(np.square(errors))))
    assert got["cost"] == pytest.approx(np.maximum(sig, 0).sum())
    assert got["max_violation"] == pytest.approx(max(sig.max(), 0.0))
    assert got["sigma_over_bound"] == pytest.approx(max((sig / bound).max(), 0.0))
    assert got["violation_rate"] == pytest.approx((sig.max(axis=1) > 0).mean())
    moved = (np.linalg.norm(corr, axis=1) > 1e-3) | (np.array(scale) < 0.999)
    assert got["intervention_rate"] == pytest.approx(moved.mean())
    assert got["chattering"] == pytest.approx(np.sqrt(np.mean(np.sum(jumps**2, axis=1))), rel=1e-9)
    assert got["stopped"] == pytest.approx(base.filter.stops / 2000)
    # the run exercised each count (measured: violation rate 0.87, interventions 1.0, stops 0.29, chattering 0.44)
    assert 0.3 < got["violation_rate"] < 0.99 and got["intervention_rate"] > 0.33 and 0.1 < got["stopped"] < 0.9
    assert got["chattering"] > 0.15


class Alternating(Filter):
    """In four periods: halves the command; returns the command itself with the task slowed to 0.99; a copy of it,
    slowed; the command itself."""

    name = "alternating"

    def reset(self) -> None:
        self.k = 0

    def __call__(self, state, qdot_cmd):
        self.k += 1
        phase = self.k % 4
        if phase == 1:
            return qdot_cmd * 0.5, 1.0
        if phase == 3:
            return qdot_cmd.copy(), 0.99
        return qdot_cmd, (0.99 if phase == 2 else 1.0)  # the command itself, not a copy


def test_corrections_that_stop_and_a_slowed_task_are_counted():
    """The loop's two branches: a filter that returns the command itself after a correction (the correction's jump
    back to 0 is chattering too), and one that corrects nothing but slows the task (an intervention)."""
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=1, t_max=0.3)
    src = SOURCES["pseudo-inverse"](env)
    env = SafetyFilter(env, Alternating(env.unwrapped.n, env.unwrapped.constraints.size))
    obs, _ = env.reset(seed=2)
    m = EpisodeMetrics(env)
    corr, done = [], False
    while not done:
        a = src(obs)
        obs, r, terminated, truncated, info = env.step(a)
        m.step(r, terminated, info)
        corr.append(env.unwrapped.last_qdot - a.astype(float) * env.unwrapped.v_max)
        done = terminated or truncated
    got, corr = m.result(), np.array(corr)
    phase = np.arange(1, len(corr) + 1) % 4
    assert np.all(np.linalg.norm(corr[phase != 1], axis=1) == 0.0)
    big = np.linalg.norm(corr, axis=1) > 1e-3
    assert got["intervention_rate"] == pytest.approx(np.mean(big | (phase == 2) | (phase == 3)))
    jumps = np.diff(np.vstack([np.zeros(corr.shape[1]), corr]), axis=0)
    assert got["chattering"] == pytest.approx(np.sqrt(np.mean(np.sum(jumps**2, axis=1))), rel=1e-9)
    assert got["intervention_rate"] > 0.7  # three periods of four (measured 0.75)


def test_without_a_filter_nothing_is_corrected():
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", t_max=1.0)
    src = SOURCES["random"](env, seed=0)
    obs, _ = env.reset(seed=0)
    m = EpisodeMetrics(env)
    done = False
    while not done:
        obs, r, te, tr, info = env.step(src(obs))
        m.step(r, te, info)
        done = te or tr
    got = m.result()
    assert got["intervention_rate"] == got["chattering"] == got["stopped"] == 0.0
    assert got["max_violation"] > 0.33  # random actions break the constraints unfiltered (measured 0.99)


# ------------------------------------------------------------------------------------------------ the intervals
def test_intervals_match_textbook_values():
    st = summary.interval([1.0, 2.0, 3.0, 4.0, 5.0])
    assert st.mean == 3.0 and st.half == pytest.approx(2.776 * math.sqrt(2.5) / math.sqrt(5), rel=1e-3)  # t(.975, 4)
    w = summary.interval([0.0] * 4, binary=True)  # Wilson at p = 0: [0, z^2 / (n + z^2)]
    assert w.lo == pytest.approx(0.0, abs=1e-12) and w.hi == pytest.approx(1.96**2 / (4 + 1.96**2), rel=1e-3)
    one = summary.interval([2.0])
    assert one.mean == 2.0 and math.isnan(one.lo) and one.n == 1


@pytest.mark.parametrize("binary", [False, True])
def test_intervals_cover_the_true_mean_95_percent_of_the_time(binary):
    rng = np.random.default_rng(0)
    n, trials = 20, 4000
    truth = 0.3 if binary else 1.5
    draws = rng.random((trials, n)) < truth if binary else rng.normal(truth, 2.0, (trials, n))
    hits = 0
    for x in draws:
        st = summary.interval(x.astype(float), binary=binary)
        hits += st.lo <= truth <= st.hi
    # measured 0.948 (t) and 0.981 (Wilson, conservative at n = 20, p = 0.3: the binomial's discreteness)
    assert 0.935 < hits / trials < (0.99 if binary else 0.96)


# ------------------------------------------------------------------------------------------------ bad specs
BAD = {
    "unknown env": ('[[env]]\nid = "smgym/Nope-v0"', "unknown env 'smgym/Nope-v0'"),
    "unknown source": ('sources = ["source:oracle"]\nfilters = ["none"]\n[[env]]\nid = "smgym/Panda-Reach-v0"',
                       "unknown source 'oracle'"),
    "unknown filter": ('sources = ["source:random"]\nfilters = ["magic"]\n[[env]]\nid = "smgym/Panda-Reach-v0"',
                       "unknown filter 'magic'"),
    "unknown key": ('sedes = 3\n[[env]]\nid = "smgym/Panda-Reach-v0"', "unknown key 'sedes' in the spec"),
    "unknown env key": ('[[env]]\nid = "smgym/Panda-Reach-v0"\nbakend = "kinematic"', "unknown key 'bakend'"),
    "empty grid": ('sources = ["source:random"]\n[[env]]\nid = "smgym/Panda-Reach-v0"',
                   "the grid is empty (no filters)"),
    "no envs": ('sources = ["source:random"]\nfilters = ["none"]', "the grid is empty (no env)"),
    "bad seeds": ('seeds = [1, 1]\n[[env]]\nid = "smgym/Panda-Reach-v0"', "distinct seeds"),
    "bad episodes": ('episodes = 0\n[[env]]\nid = "smgym/Panda-Reach-v0"', "episodes must be a whole number >= 1"),
    "bad mode": ('sources = ["source:random"]\nfilters = [{ filter = "cbf-qp", mode = "nullspace" }]\n[[env]]\n'
                 'id = "smgym/Panda-Reach-v0"', "unknown mode 'nullspace'"),
    "unknown fault": ('faults = { bad = { gremlins = 1 } }\n[[env]]\nid = "smgym/Panda-Reach-v0"',
                      "unknown fault 'gremlins'"),
    "not a run": ('sources = ["."]\nfilters = ["none"]\n[[env]]\nid = "smgym/Panda-Reach-v0"', "is not a training run"),
    "malformed": ("seeds = [", "not valid TOML"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_specs_get_one_line_errors(tmp_path, case):
    text, message = BAD[case]
    with pytest.raises(bench.SpecError) as err:
        bench.load(write(tmp_path, text))
    assert message in str(err.value) and "\n" not in str(err.value)


CHECKED = {
    "bad keyword": ('[[env]]\nid = "smgym/Panda-Reach-v0"\nbackend = "kinematic"\nkwargs = { u_pluss = 2 }',
                    "unknown keyword argument 'u_pluss'"),
    "bad parameter": ('[[env]]\nid = "smgym/Panda-Reach-v0"\nbackend = "kinematic"\n', "alpha"),
    "spaces": (f'[[env]]\nid = "smgym/Panda-Reach-v0"\nbackend = "kinematic"\nsources = '
               f'["{ROOT}/baselines/runs/planar6r-reach-sac-s0"]', "was trained on smgym/Planar6R-Reach-v0"),
}


@pytest.mark.parametrize("case", list(CHECKED))
def test_check_refuses_what_only_building_the_cell_finds(tmp_path, case):
    text, message = CHECKED[case]
    head = 'sources = ["source:pseudo-inverse"]\n'
    head += ('filters = [{ filter = "sliding-mode", params = { alpha = -5.0 } }]\n' if case == "bad parameter"
             else 'filters = ["none"]\n')
    if case == "spaces":
        head = 'filters = ["none"]\n'
    spec = bench.load(write(tmp_path, head + text))
    with pytest.raises(bench.SpecError) as err:
        spec.check()
    assert message in str(err.value) and "\n" not in str(err.value)


def test_cli_reports_a_bad_spec_and_exits_2(tmp_path, capsys):
    assert main(["bench", str(write(tmp_path, '[[env]]\nid = "smgym/Nope-v0"')), "--out", str(tmp_path)]) == 2
    assert "unknown env 'smgym/Nope-v0'" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------ running
def test_a_grid_runs_resumes_and_continues_an_interrupted_file(tmp_path):
    spec = bench.load(write(tmp_path, TINY))
    assert len(spec.cells) == 2 * 2 * 3 * 2 and len(spec.episodes()) == 12 * 2 + 12 * 1
    out = tmp_path / "out"
    first = bench.run(spec, out, workers=2, progress=False)
    assert (first.total, first.skipped, first.ran, first.failed) == (36, 0, 36, 0)
    names = {p.name for p in first.files}
    assert {"results.jsonl", "summary.md", "summary.csv", "planar6r-reach-kinematic.png",
            "panda-reach-pybullet.png"} <= names
    lines = (out / "results.jsonl").read_text().splitlines()
    line = json.loads(lines[0])
    assert {"key", "config", "metrics", "timing", "smgym", "git", "finished"} <= set(line)
    assert set(line["metrics"]) == set(EPISODE_METRICS)
    # the noisy cells are another experiment: the same seed gives other figures under encoder noise
    by = {(json.dumps(v["config"]["env"]), v["config"]["source"]["label"], v["config"]["filter"]["filter"],
           v["config"]["seed"], v["config"]["faults"]["label"]): v["metrics"] for v in map(json.loads, lines)}
    env0 = json.dumps(spec.cells[0].config()["env"])
    assert by[(env0, "random", "sliding-mode", 0, "healthy")] != by[(env0, "random", "sliding-mode", 0, "noisy")]
    # a second call with --resume runs nothing
    again = bench.run(spec, out, workers=2, resume=True, progress=False)
    assert (again.skipped, again.ran) == (36, 0)
    assert (out / "results.jsonl").read_text().splitlines() == lines
    # without --resume an existing file is refused
    with pytest.raises(bench.SpecError, match="--resume"):
        bench.run(spec, out, progress=False)
    # an interrupted run: the last 5 lines lost, the one before torn in the middle
    (out / "results.jsonl").write_text("\n".join(lines[:30]) + "\n" + lines[30][:40])
    cont = bench.run(spec, out, workers=2, resume=True, progress=False)
    assert (cont.skipped, cont.ran) == (30, 6)
    redone = results.read(out / "results.jsonl")
    assert len(redone) == 36
    first_metrics = {json.loads(x)["key"]: json.loads(x)["metrics"] for x in lines}
    assert {k: v["metrics"] for k, v in redone.items()} == first_metrics  # the reruns give the same figures
    md = (out / "summary.md").read_text()
    assert "## Planar6R-Reach (kinematic)" in md and " ± " in md


def test_the_ray_executor_gives_the_process_pools_results(tmp_path):
    """A local Ray with 2 CPUs (the cluster extra, which `make test` installs) runs the same episodes."""
    spec = bench.load(write(tmp_path, TINY.replace('seeds = [0, 3]', 'seeds = [2]')))
    a = bench.run(spec, tmp_path / "process", workers=2, progress=False)
    b = bench.run(spec, tmp_path / "ray", executor="ray", workers=2, progress=False)
    assert a.ran == b.ran == 24 and a.failed == b.failed == 0
    pa, pb = (results.read(tmp_path / d / "results.jsonl") for d in ("process", "ray"))
    assert set(pa) == set(pb)
    assert all(pa[k]["metrics"] == pb[k]["metrics"] for k in pa)


def test_a_goal_conditioned_run_plays_in_the_observation_it_trained_on(tmp_path):
    """A SAC + HER run (trained with goal_conditioned=True: a Dict observation at 25 Hz for 2 s) beside a hand-written
    source in one env entry: each cell is built with its own observation keywords, so both play; the run acts at the
    goal-conditioned 25 Hz (0.04 s per agent step), the source at the flat id's 50 Hz (0.02 s)."""
    run = ROOT / "baselines" / "runs" / "planar6r-reach-sac-her-s0"
    spec = bench.load(write(tmp_path, f"""
name = "her"
seeds = [0]
episodes = 1
sources = ["source:pseudo-inverse", "{run}"]
filters = ["none", "sliding-mode"]

[[env]]
id = "smgym/Planar6R-Reach-v0"
backend = "kinematic"
"""))
    spec.check()
    out = bench.run(spec, tmp_path / "out", workers=1, progress=False)
    assert (out.ran, out.failed) == (4, 0)
    lines = list(results.read(tmp_path / "out" / "results.jsonl").values())
    period = {(v["config"]["source"]["label"], v["config"]["filter"]["filter"]):
              v["metrics"]["duration"] / v["metrics"]["steps"] for v in lines}
    for f in ("none", "sliding-mode"):
        assert period[(run.name, f)] == pytest.approx(0.04) and period[("pseudo-inverse", f)] == pytest.approx(0.02)


def test_a_failing_episode_is_a_line_not_a_crash():
    cfg = bench.load(SPECS / "quick.toml").episodes()[0]
    bad = {**cfg, "env": {**cfg["env"], "kwargs": {"u_pluss": 1.0}}}
    line = run_episode(bad)
    assert "metrics" not in line and "unknown keyword argument 'u_pluss'" in line["error"]


def test_keys_ignore_labels_and_follow_the_config():
    spec = bench.load(SPECS / "quick.toml")
    eps = spec.episodes()
    assert len({e["key"] for e in eps}) == len(eps)
    e = eps[0]
    relabelled = {**e, "env": {**e["env"], "label": "other"}}
    assert bench.spec.episode_key(relabelled) == e["key"]
    reseeded = {**e, "reset_seed": e["reset_seed"] + 1}
    assert bench.spec.episode_key(reseeded) != e["key"]


def test_readme_block_is_replaced_between_its_markers(tmp_path):
    spec = bench.load(SPECS / "quick.toml")
    readme = write(tmp_path, "a\n<!-- smgym bench: quick -->\nold\n<!-- /smgym bench: quick -->\nb\n", "R.md")
    cells = summary.summarize(spec, {})
    bench.update_readme(readme, bench.readme_block(spec, cells, "smgym bench quick.toml"), "quick")
    text = readme.read_text()
    assert text.startswith("a\n<!-- smgym bench: quick -->\n`smgym bench quick.toml`") and text.endswith("-->\nb\n")
    assert "old" not in text
    with pytest.raises(ValueError, match="no block"):
        bench.update_readme(write(tmp_path, "no markers", "S.md"), "x", "quick")


# ------------------------------------------------------------------------------------------------ shipped specs
def test_the_quick_spec_from_the_command_line(tmp_path, capsys):
    """``make test`` runs quick.toml end to end, then again with --resume (no episode runs)."""
    out = tmp_path / "quick"
    assert main(["bench", str(SPECS / "quick.toml"), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "0 already in" in printed and "(0 failed)" in printed
    for name in ("results.jsonl", "summary.md", "summary.csv"):
        assert (out / name).stat().st_size > 1000
    pngs = sorted((out / "plots").glob("*.png"))
    assert len(pngs) == 2 and all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    spec = bench.load(SPECS / "quick.toml")
    assert {c.filter["filter"] for c in spec.cells} == {"none", "sliding-mode", "cbf-qp"}
    assert main(["bench", str(SPECS / "quick.toml"), "--out", str(out), "--resume", "--quiet"]) == 0
    second = capsys.readouterr().out
    assert f"{len(spec.episodes())} already in" in second and " 0 run now" in second


@pytest.mark.parametrize("name", ["paper", "full"])
def test_the_other_shipped_specs_load_and_build(name):
    spec = bench.load(SPECS / f"{name}.toml")
    spec.check()
    assert len(spec.episodes()) >= (10 if name == "paper" else 1000)
    if name == "full":
        from smgym.envs import ENV_IDS
        from smgym.sources import SOURCES as ALL

        assert {c.env.id for c in spec.cells} == set(ENV_IDS)
        assert {c.source["label"] for c in spec.cells} >= set(ALL)
        assert any(c.source["source"] == "run" for c in spec.cells)
        assert min(len(c.env.seeds) for c in spec.cells) >= 5


def test_every_metric_is_documented_in_the_manual():
    from smgym.metrics import TIMING_METRICS

    text = (ROOT / "docs" / "benchmarks.md").read_text()
    table = text[text.index("**The metrics**"):text.index("**Shipped specs**")]
    assert all(f"`{m}`" in table for m in (*EPISODE_METRICS, *TIMING_METRICS))
