"""Collision geometry (issue 11): what the distance rows cost, and whether the filters keep the arm off the shelf.

Three tables, written to benchmarks/results/collision.md:
1. Cost of the distance rows of ``smgym/Iiwa-Shelf-v0`` (``ConstraintSet.evaluate``, µs per call, median of
   ``--calls``) at configurations of a random-action run: with the broad phase, and with every pair queried (the
   influence distance raised so that no pair is skipped), with the pairs queried per call.
2. Control steps/s of both collision environments (Iiwa-Shelf, and Panda-MovingObstacle, whose ball crosses the
   workspace on a seeded path) with the sliding-mode filter, random actions, both backends.
3. The filters hold, on both environments: the random, push and greedy sources in joint mode for ``--periods``
   control periods per row, unfiltered and under the sliding-mode and CBF-QP filters, on both backends: the largest
   distance-row sigma (m; > 0 is closer than d_safe), its ratio to the filter's bound (51), and on PyBullet the
   agent steps after which PyBullet reports a contact between the arm's links and an obstacle (the base link on
   the table left out).

    .venv/bin/python benchmarks/collision.py [--periods 10000] [--calls 300]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import smgym  # noqa: F401  (registers the ids)
from smgym.filters import Recording
from smgym.sources import SOURCES
from smgym.wrappers.safety_filter import SafetyFilter, filter_for

OUT = Path(__file__).parent / "results" / "collision.md"
ENV = "smgym/Iiwa-Shelf-v0"
ENVS = ("smgym/Iiwa-Shelf-v0", "smgym/Panda-MovingObstacle-v0")


def distance_rows(sc):
    return next(g for g in sc.constraints.groups if g.kind == "distance")


def cost_table(calls: int) -> list[str]:
    env = gym.make(ENV, backend="kinematic")
    sc = env.unwrapped.scenario
    env.reset(seed=0)
    states = []
    for _ in range(calls):
        env.step(env.action_space.sample())
        states.append(env.unwrapped.kinematics)
    env.close()
    rows = distance_rows(sc)
    lines = [f"Distance rows of {ENV} ({len(rows)} pairs), µs per `ConstraintSet.evaluate` (every row, joint ranges "
             f"included), median of {calls} configurations of a random-action run:", "",
             "| broad phase | µs per call | pairs queried per call (median) |", "|---|---|---|"]
    for label, influence in (("on", None), ("off (every pair queried)", 1e3)):
        saved = rows.influence.copy()
        if influence is not None:
            rows.influence[:] = influence
            rows.bind(sc.robot)
        us, near = [], []
        for kin in states:
            t0 = time.perf_counter_ns()
            sc.constraints.evaluate(kin)
            us.append((time.perf_counter_ns() - t0) / 1e3)
            near.append(int((rows.broad_phase(kin, 0.0) < rows.influence).sum()))
        rows.influence[:] = saved
        rows.bind(sc.robot)
        lines.append(f"| {label} | {np.median(us):.0f} | {np.median(near):.0f} |")
    return lines


def speed_table(seconds: float = 3.0) -> list[str]:
    lines = ["", f"Control steps/s with the sliding-mode filter, random actions, {seconds:.0f} s per row:", "",
             "| env | distance rows | backend | control steps/s |", "|---|---|---|---|"]
    for env_id, backend in ((e, b) for e in ENVS for b in ("kinematic", "pybullet")):
        env = gym.make(env_id, backend=backend, filter="sliding-mode")
        rows = len(distance_rows(env.unwrapped.scenario))
        env.reset(seed=0)
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            *_, terminated, truncated, info = env.step(env.action_space.sample())
            steps += env.unwrapped.frame_skip
            if terminated or truncated:
                env.reset()
        lines.append(f"| {env_id} | {rows} | {backend} | {steps / (time.perf_counter() - t0):,.0f} |")
        env.close()
    return lines


def hold_row(env_id: str, backend: str, source: str, filt: str, periods: int) -> str:
    env = gym.make(env_id, backend=backend)
    base = env.unwrapped
    f = Recording(filter_for(base.scenario, filt, "joint", actuation=base.actuation), base.v_max)
    env = SafetyFilter(env, f)
    policy = SOURCES[source](env)
    names = base.scenario.constraints.names
    dist = np.array(["/" in n for n in names])
    bound = None if filt == "none" else f.chattering_bound  # the filter's own bound (51)
    obs, _ = env.reset(seed=0)
    top, ratio, touching, done = -np.inf, -np.inf, 0, 0
    bullet = base.backend.obstacles if backend == "pybullet" else None
    while done < periods:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        done += base.frame_skip
        peak = info["sigma_max"][dist]
        top = max(top, float(peak.max()))
        if bound is not None:
            ratio = max(ratio, float((peak / bound[dist]).max()))
        if bullet is not None:  # PyBullet's own contacts, after this agent step's last physics step
            touching += any(link >= 0 for _, link, _ in bullet.contacts(base.backend.arm.body))
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    shown = "—" if bound is None else f"{ratio:.2f}"
    contacts = f"{touching}" if bullet is not None else "—"
    return f"| {env_id} | {backend} | {source} | {filt} | {top:.4f} | {shown} | {contacts} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=10000)
    ap.add_argument("--calls", type=int, default=300)
    args = ap.parse_args()
    lines = [f"`benchmarks/collision.py --periods {args.periods} --calls {args.calls}`", ""]
    lines += cost_table(args.calls)
    print("\n".join(lines), flush=True)
    more = speed_table()
    print("\n".join(more), flush=True)
    lines += more
    head = ["", f"The filters hold ({args.periods} control periods per row, joint mode, seed 0; contacts: agent steps "
            "after which PyBullet reports an arm link touching an obstacle):", "",
            "| env | backend | source | filter | max distance σ (m) | max σ / bound | PyBullet contacts |",
            "|---|---|---|---|---|---|---|"]
    print("\n".join(head), flush=True)
    lines += head
    for env_id in ENVS:
        for backend in ("kinematic", "pybullet"):
            for source in ("random", "push", "greedy"):
                for filt in ("none", "sliding-mode", "cbf-qp"):
                    line = hold_row(env_id, backend, source, filt, args.periods)
                    print(line, flush=True)
                    lines.append(line)
    OUT.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
