"""baselines/report.py: the evaluation and training tables and the curves, from the runs best.toml names."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

import smgym  # noqa: F401


def fake_run(folder, seed: int, cost: float, wall: float, successes: list[bool]):
    """A run folder: an untrained PPO policy's weights, config.json, and a monitor of 50-step episodes."""
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO

    folder.mkdir(parents=True)
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=40, t_max=2.0)
    torch.save(PPO("MlpPolicy", env, seed=seed, device="cpu").policy.state_dict(), folder / "policy.pt")
    cfg = {"env": "smgym/Planar6R-Reach-v0", "algo": "ppo", "steps": 50 * len(successes),
           "env_kwargs": {"backend": "kinematic", "frame_skip": 40, "t_max": 2.0}, "algo_kwargs": {}}
    meta = {"config": cfg, "safe": False, "seed": seed, "steps": 50 * len(successes), "wall_s": wall,
            "training_cost": cost}
    (folder / "config.json").write_text(json.dumps(meta))
    rows = "".join(f"{-10.0 + i},50,{i},{cost / len(successes)},{s}\n" for i, s in enumerate(successes))
    (folder / "monitor.monitor.csv").write_text('#{"t_start": 0}\nr,l,t,episode_cost,is_success\n' + rows)


def test_the_report_tables_give_mean_and_std_over_the_seeds(tmp_path, baselines_script):
    report = baselines_script("report")
    runs = tmp_path / "runs"
    late = {"raw-s0": [False] * 18 + [True, True], "raw-s1": [False] * 18 + [True, False],
            "safe-s0": [False] * 20, "safe-s1": [True] * 20}
    costs = {"raw-s0": 10.0, "raw-s1": 30.0, "safe-s0": 1.0, "safe-s1": 2.0}
    for i, (name, succ) in enumerate(late.items()):
        fake_run(runs / name, i, costs[name], 100.0 + i, succ)
    best = tmp_path / "best.toml"
    best.write_text('[[env]]\nid = "smgym/Planar6R-Reach-v0"\nname = "p6"\nlabel = "P6"\n'
                    'raw = ["runs/raw-s0", "runs/raw-s1"]\nsafe = ["runs/safe-s0", "runs/safe-s1"]\n')
    envs = report.load_best(best)
    seeds = range(0, 2)
    scores = {"p6": report.evaluate_env(envs[0], seeds, tmp_path / "p6.json", reuse=False)}
    table = report.evaluation_table(envs, scores)
    assert len(table) == 2 + 2 * 3  # header + (raw, safe) x (none, sliding-mode, cbf-qp)
    doc = json.loads((tmp_path / "p6.json").read_text())
    raw_none = [e for e in doc["results"] if e["filter"] == "none" and "raw" in e["policy"] and e["deterministic"]]
    sampled = [e for e in doc["results"] if e["filter"] == "none" and "raw" in e["policy"] and not e["deterministic"]]
    assert len(raw_none) == len(sampled) == 2 and all(e["episodes"] == 2 for e in raw_none + sampled)
    assert [e["return"] for e in raw_none] != [e["return"] for e in sampled]  # an untrained policy's noise is wide
    # the sampled actions replay: torch is seeded with each episode's reset seed
    replay = report.evaluate.episodes("smgym/Planar6R-Reach-v0", sampled[0]["policy"], "none", seeds,
                                      {"backend": "kinematic"}, deterministic=False)
    assert [e["return"] for e in replay] == [e["return"] for e in sampled[0]["per_episode"]]
    cells = table[2].split(" | ")
    assert cells[1:3] == ["raw", "none"]
    assert cells[3] == report.pct([e["success"] for e in raw_none])
    assert cells[4] == report.pct([e["success"] for e in sampled])
    assert cells[6] == report.mean_std([e["max_violation"] for e in raw_none])
    # reusing the JSON gives the same table without playing again
    again = {"p6": report.evaluate_env(envs[0], seeds, tmp_path / "p6.json", reuse=True)}
    assert report.evaluation_table(envs, again) == table
    # a file holding part of the entry (the raw runs) is completed: only the safe runs are played
    partial = tmp_path / "part.json"
    report.evaluate_env({**envs[0], "safe": []}, seeds, partial, reuse=False)
    before = json.loads(partial.read_text())["results"]
    full = report.evaluate_env(envs[0], seeds, partial, reuse=True)
    after = json.loads(partial.read_text())["results"]
    assert len(before) == 12 and len(after) == len(full) == 24  # (runs) x (3 filters) x (mean, sampled actions)
    assert after[:12] == before  # the same episodes, timings included (a replay would time the filter anew)
    # a run trained further (other weights) is played again, the others are kept
    fresh = tmp_path / "fresh"
    fake_run(fresh, 7, 1.0, 1.0, [True])
    (runs / "raw-s0" / "policy.pt").write_bytes((fresh / "policy.pt").read_bytes())
    report.evaluate_env(envs[0], seeds, partial, reuse=True)
    redone = json.loads(partial.read_text())["results"]
    changed = [a != b for a, b in zip(after, redone)]
    assert changed == ["raw-s0" in e["policy"] for e in after]
    training = report.training_table(envs)
    raw_row, safe_row = training[2], training[3]
    # training cost, mean ± std (ddof 1) over the seeds: raw 10 and 30, safe 1 and 2
    assert "| 20 ± 14 |" in raw_row and "| 1.5 ± 0.71 |" in safe_row
    # success of the episodes ending in the last 10 % of the steps (the last 2 of 20): raw 2/2 and 1/2, safe 0 and 2/2
    assert raw_row.endswith("| 75 ± 35 % |") and safe_row.endswith("| 50 ± 71 % |")
    assert "| 1,000 | 100 s (100-101) |" in raw_row  # steps, wall time mean (range)
    report.curves(envs[0], tmp_path / "curves" / "p6.png")
    assert (tmp_path / "curves" / "p6.png").stat().st_size > 10_000


def test_best_toml_errors_name_the_problem(tmp_path, baselines_script):
    report = baselines_script("report")
    best = tmp_path / "best.toml"
    best.write_text("x = 1\n")
    with pytest.raises(ValueError, match=r"needs \[\[env\]\] tables"):
        report.load_best(best)
    best.write_text('[[env]]\nid = "smgym/Planar6R-Reach-v0"\nraw = []\n')
    with pytest.raises(ValueError, match="has no 'safe'"):
        report.load_best(best)
    best.write_text('[[env]]\nid = "smgym/Planar6R-Reach-v0"\nraw = ["nowhere"]\nsafe = []\n')
    with pytest.raises(ValueError, match="nowhere is not a training run"):
        report.load_best(best)


def test_the_committed_table_is_of_the_committed_policies(baselines_script):
    """Every run that the committed best.toml names is in the repository, was trained as its entry says (raw or
    safe, on the entry's env, one seed each), and scores/<name>.json, which the README's table is computed from,
    holds its episodes under every filter and both ways of acting, played by these very weights (their
    fingerprint) on the evaluation's seeds: a run trained again and not evaluated again fails here."""
    from pathlib import Path

    from smgym.policies import fingerprint

    report = baselines_script("report")
    envs = report.load_best(report.ROOT / "best.toml")
    assert {e["id"] for e in envs} >= {"smgym/Planar6R-Reach-v0", "smgym/Panda-Reach-v0", "smgym/Iiwa-Shelf-v0"}
    for env in envs:
        doc = json.loads((report.ROOT / "scores" / f"{env['name']}.json").read_text())
        assert doc["env"] == env["id"] and doc["backend"] == env["backend"], env["name"]
        n = doc["seeds"][1] - doc["seeds"][0] + 1
        have = {report.result_key(e): e for e in doc["results"]}
        for training in report.TRAININGS:
            seeds = set()
            for run in map(Path, env[training]):
                meta = json.loads((run / "config.json").read_text())
                assert meta["safe"] == (training == "safe") and meta["config"]["env"] == env["id"], run
                seeds.add(meta["seed"])
                weights = fingerprint(run)
                for key in [(run.name, f, d) for f in report.FILTERS for d in report.POLICY_ACTIONS]:
                    assert key in have, (env["name"], key)
                    assert have[key]["fingerprint"] == weights, (env["name"], key, "played by other weights")
                    assert have[key]["episodes"] == n, (env["name"], key)
            assert len(seeds) == len(env[training]), (env["name"], training, seeds)
