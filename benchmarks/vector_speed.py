"""How fast N arms run as arrays (``gym.make_vec``, ``smgym.envs.vector_env``): robot control periods per second, the
batched filters against each other, and PPO's env steps per second on the vector env.

Three tables, kinematic backend, the scenario's frame_skip, uniform random actions in [-1, 1] (seeded):

1. Robot control periods per second of the vector env with the sliding-mode filter, Iiwa-Track and Panda-Reach, N in
   {1, 16, 256, 1024, 4096}; beside it the scalar env (``gym.make``, the same filter) and the ratio.
2. The filter alone at N = 1024: one call of the batched sliding-mode filter (one compiled call for all robots)
   against the CBF-QP rival behind the same batched interface (one daqp solve per robot), per robot, on states
   taken from a run of random actions (constraints active in part of the robots).
3. PPO (SB3, MlpPolicy, n_steps 128, torch on one thread) on the vector env through ``SB3VecEnv`` with N = 16 and
   64, against one scalar env (DummyVecEnv): env steps per second of ``learn``, updates included.

Results go to the terminal and to benchmarks/results/vector_speed.md (and .json).

    python benchmarks/vector_speed.py [--seconds 2] [--sizes 1 16 256 1024 4096] [--ppo-steps 20000]
    python benchmarks/vector_speed.py --ids smgym/Panda-MovingObstacle-v0 smgym/Iiwa-Shelf-v0 --sizes 1 16 64 \
        --tables periods --no-write                                # rows python-fcl answers, robot by robot
    python benchmarks/vector_speed.py --profile 1024 --seconds 3   # where a period of 1024 Iiwa-Track arms goes
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import smgym  # noqa: F401  (registers the ids)
from smgym.filters.batch import make_batch_filter

OUT = Path(__file__).resolve().parent / "results" / "vector_speed.md"
IDS = ("smgym/Iiwa-Track-v0", "smgym/Panda-Reach-v0")
GOAL_PERIODS, GOAL_FILTER, GOAL_PPO = 1_000_000, 50, 3000


def vector_periods(env_id: str, N: int, seconds: float) -> float:
    """Robot control periods per second of the vector env with N robots."""
    env = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", filter="sliding-mode").unwrapped
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    env.step(rng.uniform(-1, 1, (N, env.n)))  # warm-up (compiles)
    periods, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or periods == 0:
        env.step(rng.uniform(-1, 1, (N, env.n)))
        periods += int(env.periods.sum())
    wall = time.perf_counter() - start
    env.close()
    return periods / wall


def scalar_periods(env_id: str, seconds: float) -> float:
    """Control periods per second of the scalar env (kinematic, the same filter)."""
    env = gym.make(env_id, backend="kinematic", filter="sliding-mode").unwrapped
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    env.step(rng.uniform(-1, 1, env.n))
    periods, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        before = env.elapsed_steps
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.n))
        periods += env.elapsed_steps - before
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - start
    env.close()
    return periods / wall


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
        filt = make_batch_filter(name, vec.scenario, N)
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
    _emit(lines, "## Robot control periods per second (vector env, sliding-mode filter)", "",
          "| id | N | robot periods/s | µs per robot-period | vs the scalar env | goal |", "|---|---|---|---|---|---|")
    for env_id in args.ids:
        base = scalar_periods(env_id, args.seconds)
        _emit(lines, f"| {env_id} | scalar env | {base:,.0f} | {1e6 / base:.1f} | 1.0 | |")
        for N in args.sizes:
            rate = vector_periods(env_id, N, args.seconds)
            goal = f"≥ {GOAL_PERIODS:,}: {'met' if rate >= GOAL_PERIODS else 'NOT met'}" if N == 1024 else ""
            _emit(lines, f"| {env_id} | {N} | {rate:,.0f} | {1e6 / rate:.2f} | {rate / base:.1f} | {goal} |")
            results["periods"].append({"id": env_id, "N": N, "periods_per_s": rate, "scalar": base})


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
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 16, 256, 1024, 4096])
    ap.add_argument("--filter-n", type=int, default=1024)
    ap.add_argument("--ppo-steps", type=int, default=20000)
    ap.add_argument("--ppo-sizes", type=int, nargs="*", default=[16, 64])
    ap.add_argument("--tables", nargs="*", default=["periods", "filters", "ppo"], choices=["periods", "filters", "ppo"])
    ap.add_argument("--profile", type=int, metavar="N", help="only profile a period of N robots of the first id")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    if args.profile:
        return profile(args.ids[0], args.profile, args.seconds)
    results: dict = {"periods": [], "filters": [], "ppo": []}
    lines: list[str] = []
    for table in args.tables:
        {"periods": periods_table, "filters": filters_table, "ppo": ppo_table}[table](args, lines, results)
    if not args.no_write:
        head = (f"# Vector env speed (`python benchmarks/vector_speed.py`)\n\nMachine: {platform.machine()}, 2 cores, "
                f"Python {platform.python_version()}; {args.seconds:.0f} s per row, kinematic backend, random "
                "actions, the scenario's frame_skip (20).\n\n")
        OUT.write_text(head + "\n".join(lines) + "\n")
        OUT.with_suffix(".json").write_text(json.dumps(results, indent=1))
        print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
