"""How fast N arms run as arrays (``gym.make_vec``, ``smgym.envs.vector_env``): robot control periods per second, the
batched filters against each other, and PPO's env steps per second on the vector env.

Four tables, the scenario's frame_skip, uniform random actions in [-1, 1] (seeded):

1. Robot control periods per second of the vector env with the sliding-mode filter on the kinematic backend,
   Iiwa-Track and Panda-Reach, N in {1, 16, 256, 1024}, in three worlds alternated row by row: ideal joints
   (Assumption 1), the real arm's joints (``actuation="limited"``: the velocity interface, and the filter that knows
   it) and the same with faults (``FAULTS``: action delay, encoder noise, command dropout), with the ratios to ideal.
2. The filter alone at N = 1024: one call of the batched sliding-mode filter (one compiled call for all robots)
   against the CBF-QP rival behind the same batched interface (one daqp solve per robot), per robot, on states
   taken from a run of random actions (constraints active in part of the robots).
3. PPO (SB3, MlpPolicy, n_steps 128, torch on one thread) on the vector env through ``SB3VecEnv`` with N = 16 and
   64, against one scalar env (DummyVecEnv): env steps per second of ``learn``, updates included.
4. On PyBullet, Panda-Reach with the sliding-mode filter, N = 16: the vector env with its arms in one PyBullet client
   (``PyBulletBatch``) in one process, and in one process per core (``gym.make_vec``'s default on PyBullet), against
   Gymnasium's ``AsyncVectorEnv`` of N scalar envs (a process each), alternated.

Results go to the terminal and to benchmarks/results/vector_speed.md (and .json).

    python benchmarks/vector_speed.py [--seconds 2] [--sizes 1 16 256 1024 4096] [--ppo-steps 20000]
    python benchmarks/vector_speed.py --ids smgym/Panda-MovingObstacle-v0 smgym/Iiwa-Shelf-v0 --sizes 1 16 64 \
        --tables periods --no-write                                # rows python-fcl answers, robot by robot
    python benchmarks/vector_speed.py --profile 1024 --seconds 3   # where a period of 1024 Iiwa-Track arms goes
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import smgym  # noqa: F401  (registers the ids)
from smgym.filters import make_batch_filter

OUT = Path(__file__).resolve().parent / "results" / "vector_speed.md"
IDS = ("smgym/Iiwa-Track-v0", "smgym/Panda-Reach-v0")
GOAL_LIMITED, GOAL_FAULTS, GOAL_FILTER, GOAL_PPO, GOAL_BULLET = 0.8, 0.7, 50, 3000, 3.0
#: the worlds of table 1: gym.make_vec keywords
WORLDS = {"ideal": {}, "limited": {"actuation": "limited"},
          "faults": {"actuation": "limited", "action_delay": 2, "joint_noise": 1e-3, "velocity_noise": 1e-2,
                     "command_dropout": 0.05}}
FAULTS = WORLDS["faults"]


def vector_periods(env_id: str, N: int, seconds: float, **kwargs) -> float:
    """Robot control periods per second of the vector env with N robots (``kwargs``: gym.make_vec keywords). In
    several processes (``workers``) the periods are counted from the steps (frame_skip per robot and step)."""
    env = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", filter="sliding-mode",
                       **kwargs).unwrapped
    rng = np.random.default_rng(0)
    n = env.single_action_space.shape[0]
    actions = rng.uniform(-1, 1, (16, N, n))  # drawn before: the generator's cost is not the env's
    env.reset(seed=0)
    env.step(actions[0])  # warm-up (compiles)
    periods, k, start = 0, 0, time.perf_counter()
    while time.perf_counter() - start < seconds or periods == 0:
        env.step(actions[k % 16])
        k += 1
        periods += int(env.periods.sum()) if hasattr(env, "periods") else N * env.frame_skip
    wall = time.perf_counter() - start
    env.close()
    return periods / wall


def async_periods(env_id: str, N: int, seconds: float) -> float:
    """Robot control periods per second of Gymnasium's AsyncVectorEnv of N scalar PyBullet envs (a process each)."""
    def one():
        return gym.make(env_id, backend="pybullet", filter="sliding-mode")

    env = gym.vector.AsyncVectorEnv([one for _ in range(N)])
    rng = np.random.default_rng(0)
    n = env.single_action_space.shape[0]
    actions = rng.uniform(-1, 1, (16, N, n))
    frame_skip = gym.make(env_id, backend="kinematic").unwrapped.frame_skip
    env.reset(seed=0)
    env.step(actions[0])
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or steps == 0:
        env.step(actions[steps % 16])
        steps += 1
    wall = time.perf_counter() - start
    env.close()
    return steps * N * frame_skip / wall  # (an upper bound: episodes ending early run fewer periods)


def filter_us(env_id: str, N: int, seconds: float) -> dict:
    """µs per robot of one call of each batched filter on N robots' states."""
    vec = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point").unwrapped
    rng = np.random.default_rng(1)
    vec.reset(seed=1)
    for _ in range(25):
        vec.step(rng.uniform(-1, 1, (N, vec.n)))
    state = vec.state()
    cmd = rng.uniform(-1, 1, (N, vec.n)) * vec.v_max
    out = {"active": float(np.mean(state.sigma.max(axis=1) > -0.05))}
    for name in ("sliding-mode", "cbf-qp"):
        # (states from a run of random actions: some robots outside; the sliding-mode filter is told to drive them in)
        filt = make_batch_filter(name, vec.scenario, N, **({"initial": "reach"} if name == "sliding-mode" else {}))
        filt(state, cmd)
        calls, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds or calls < 3:
            filt(state, cmd)
            calls += 1
        out[name] = (time.perf_counter() - start) / calls / N * 1e6
    vec.close()
    return out


def ppo_rate(env_id: str, N: int, steps: int) -> float:
    """Env steps per second of PPO.learn on N robots (N = 0: one scalar env in a DummyVecEnv)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from smgym.envs.sb3 import SB3VecEnv

    torch.set_num_threads(1)
    if N == 0:
        env = make_vec_env(env_id, n_envs=1, env_kwargs={"backend": "kinematic", "filter": "sliding-mode"})
    else:
        env = SB3VecEnv(env_id, N, filter="sliding-mode")
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=256 if N else 64, seed=0, device="cpu", verbose=0)
    model.learn(2048)  # warm-up
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def profile(env_id: str, N: int, seconds: float) -> None:
    """Where a period of N robots goes: cProfile's own time of each function, in µs per robot and period."""
    import cProfile
    import pstats

    env = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", filter="sliding-mode").unwrapped
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    env.step(rng.uniform(-1, 1, (N, env.n)))
    prof, periods, start = cProfile.Profile(), 0, time.perf_counter()
    prof.enable()
    while time.perf_counter() - start < seconds:
        env.step(rng.uniform(-1, 1, (N, env.n)))
        periods += int(env.periods.max())
    prof.disable()
    own: dict[str, float] = {}
    for (_, _, name), (_, _, tt, _, _) in pstats.Stats(prof).stats.items():
        own[name] = own.get(name, 0.0) + tt
    print(f"{env_id}, N = {N}: own time per robot and period (cProfile)")
    for name, tt in sorted(own.items(), key=lambda x: -x[1])[:12]:
        print(f"  {name:45s} {1e6 * tt / periods / N:.3f} µs")
    print(f"  {'total':45s} {1e6 * sum(own.values()) / periods / N:.3f} µs")


def _emit(lines: list[str], *new: str) -> None:
    print("\n".join(new), flush=True)
    lines.extend(new)


def periods_table(args, lines: list[str], results: dict) -> None:
    _emit(lines, "## Robot control periods per second (vector env, sliding-mode filter, kinematic backend)", "",
          "ideal: Assumption 1; limited: `actuation=\"limited\"` (the velocity interface, the filter that knows it); "
          f"faults: limited with {', '.join(f'{k}={v}' for k, v in FAULTS.items() if k != 'actuation')}. "
          f"The three worlds alternate, {args.rounds} rounds per row (the median of each), in one run.", "",
          "| id | N | ideal | limited | faults | limited / ideal | faults / ideal | goals (N >= 256) |",
          "|---|---|---|---|---|---|---|---|")
    for env_id in args.ids:
        for N in args.sizes:
            runs = [{w: vector_periods(env_id, N, args.seconds, **kw) for w, kw in WORLDS.items()}
                    for _ in range(args.rounds)]  # the worlds alternated, round after round: the median of each
            r = {w: float(np.median([x[w] for x in runs])) for w in WORLDS}
            lim, fau = r["limited"] / r["ideal"], r["faults"] / r["ideal"]
            goal = (f"limited ≥ {GOAL_LIMITED}x: {'met' if lim >= GOAL_LIMITED else 'NOT met'}; faults ≥ "
                    f"{GOAL_FAULTS}x: {'met' if fau >= GOAL_FAULTS else 'NOT met'}") if N >= 256 else ""
            _emit(lines, f"| {env_id} | {N} | {r['ideal']:,.0f} | {r['limited']:,.0f} | {r['faults']:,.0f} | "
                  f"{lim:.2f} | {fau:.2f} | {goal} |")
            results["periods"].append({"id": env_id, "N": N, **r})


def bullet_table(args, lines: list[str], results: dict) -> None:
    env_id, N = "smgym/Panda-Reach-v0", args.bullet_n
    cores = os.cpu_count()
    _emit(lines, "", f"## On PyBullet: {env_id}, N = {N}, sliding-mode filter (robot control periods per second)", "",
          f"| round | one client, one process (`workers=1`) | a client per core (`gym.make_vec(..., "
          f"backend=\"pybullet\")`, {cores} workers) | `AsyncVectorEnv` of N scalar envs | per core / Async | goal |",
          "|---|---|---|---|---|---|")
    for rnd in range(args.rounds):
        one = vector_periods(env_id, N, args.seconds, backend="pybullet", workers=1)
        split = vector_periods(env_id, N, args.seconds, backend="pybullet")
        many = async_periods(env_id, N, args.seconds)
        goal = f"≥ {GOAL_BULLET}x: {'met' if split / many >= GOAL_BULLET else 'NOT met'}"
        _emit(lines, f"| {rnd + 1} | {one:,.0f} | {split:,.0f} | {many:,.0f} | {split / many:.1f} | {goal} |")
        results["bullet"].append({"id": env_id, "N": N, "one_process": one, "per_core": split, "async": many})


def filters_table(args, lines: list[str], results: dict) -> None:
    _emit(lines, "", f"## The filter alone, N = {args.filter_n} (µs per robot and call)", "",
          "| id | robots near a constraint | sliding-mode (batched, compiled) | CBF-QP (daqp per robot) | "
          "CBF-QP / sliding-mode | goal |", "|---|---|---|---|---|---|")
    for env_id in args.ids:
        r = filter_us(env_id, args.filter_n, args.seconds)
        ratio = r["cbf-qp"] / r["sliding-mode"]
        goal = f"≥ {GOAL_FILTER}x: {'met' if ratio >= GOAL_FILTER else 'NOT met'}"
        _emit(lines, f"| {env_id} | {100 * r['active']:.0f} % | {r['sliding-mode']:.3f} | {r['cbf-qp']:.2f} | "
              f"{ratio:.0f}x | {goal} |")
        results["filters"].append({"id": env_id, "N": args.filter_n, **r})


def ppo_table(args, lines: list[str], results: dict) -> None:
    _emit(lines, "", f"## PPO on the vector env (Panda-Reach, sliding-mode filter, {args.ppo_steps:,} steps)", "",
          "| envs | env steps/s | vs one env | goal |", "|---|---|---|---|")
    one = ppo_rate("smgym/Panda-Reach-v0", 0, args.ppo_steps // 4)
    _emit(lines, f"| 1 (scalar env, DummyVecEnv) | {one:,.0f} | 1.0 | |")
    results["ppo"].append({"N": 1, "steps_per_s": one})
    for N in args.ppo_sizes:
        rate = ppo_rate("smgym/Panda-Reach-v0", N, args.ppo_steps)
        goal = f"≥ {GOAL_PPO:,}: {'met' if rate >= GOAL_PPO else 'NOT met'}"
        _emit(lines, f"| {N} (vector env) | {rate:,.0f} | {rate / one:.1f} | {goal} |")
        results["ppo"].append({"N": N, "steps_per_s": rate})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=2.0, help="wall time per row")
    ap.add_argument("--ids", nargs="*", default=list(IDS), help="the ids of the periods and filter tables")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 16, 256, 1024])
    ap.add_argument("--filter-n", type=int, default=1024)
    ap.add_argument("--ppo-steps", type=int, default=20000)
    ap.add_argument("--ppo-sizes", type=int, nargs="*", default=[16, 64])
    ap.add_argument("--bullet-n", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds of the periods and PyBullet tables")
    ap.add_argument("--tables", nargs="*", default=["periods", "filters", "ppo", "bullet"],
                    choices=["periods", "filters", "ppo", "bullet"])
    ap.add_argument("--profile", type=int, metavar="N", help="only profile a period of N robots of the first id")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    if args.profile:
        return profile(args.ids[0], args.profile, args.seconds)
    results: dict = {"periods": [], "filters": [], "ppo": [], "bullet": []}
    lines: list[str] = []
    for table in args.tables:
        {"periods": periods_table, "filters": filters_table, "ppo": ppo_table, "bullet": bullet_table}[table](
            args, lines, results)
    if not args.no_write:
        import datetime

        from smgym.bench.results import provenance

        made = provenance()
        head = (f"# Vector env speed (`python benchmarks/vector_speed.py {' '.join(sys.argv[1:])}`)\n\n"
                f"Revision {made['git']}, {datetime.date.today().isoformat()}; machine: {platform.machine()}, "
                f"{os.cpu_count()} cores, Python {platform.python_version()}; {args.seconds:.0f} s per row, random "
                "actions, the scenario's frame_skip (20).\n\n")
        OUT.write_text(head + "\n".join(lines) + "\n")
        OUT.with_suffix(".json").write_text(json.dumps(results, indent=1))
        print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
