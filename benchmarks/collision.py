"""Collision geometry (issue 11): what the distance rows cost, and whether the filters keep the arm off the shelf.

Three tables, written to benchmarks/results/collision.md:
1. Cost of the distance rows of ``smgym/Iiwa-Shelf-v0`` (``ConstraintSet.evaluate``, µs per call, median of
   ``--calls``) at configurations of a random-action run: the env's link capsules in closed form (compiled) and
   through python-fcl, and the URDF meshes' convex hulls through python-fcl (``link_shapes = "collisions"``); with
   the broad phase, and with every pair queried (the influence distance raised so that no pair is skipped), with
   the pairs queried per call.
2. Control steps/s of both collision environments (Iiwa-Shelf, and Panda-MovingObstacle, whose ball crosses the
   workspace on a seeded path) and of Panda-Reach with its self-collision rows (``scenario="panda-reach-self"``),
   with the sliding-mode filter, random actions, both backends.
3. The filters hold, on the three: the random, push and greedy sources in joint mode for ``--periods``
   control periods per row, unfiltered and under the sliding-mode and CBF-QP filters, on both backends: the largest
   distance-row sigma (m; > 0 is closer than d_safe), its ratio to the filter's bound (51), and on PyBullet the
   agent steps after which PyBullet reports a contact between the arm's links and an obstacle (the base link on
   the table left out), and those after which two links of a watched self-collision pair touch (PyBullet's
   ``getClosestPoints`` between the two links' own collision meshes, distance < 0). Where there are self-collision
   rows, a fourth source, ``fold``, drives the joints at full speed straight towards the configuration nearest the
   start (of 20,000 seeded draws within the joint ranges) where a watched pair of links overlaps while every other
   row holds: the random, push and greedy sources never bring two links together.

    .venv/bin/python benchmarks/collision.py [--periods 10000] [--calls 300]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import smgym  # noqa: F401  (registers the ids)
from smgym import scenario
from smgym.envs import ENV_IDS
from smgym.filters import Recording
from smgym.sources import SOURCES
from smgym.sources.base import Source
from smgym.wrappers.safety_filter import SafetyFilter, filter_for

OUT = Path(__file__).parent / "results" / "collision.md"
ENV, ENV_SCENARIO = "smgym/Iiwa-Shelf-v0", "iiwa-shelf"
# (label, id, gym.make keywords): the two collision envs, and Panda-Reach with its self-collision rows
ENVS = (("smgym/Iiwa-Shelf-v0", "smgym/Iiwa-Shelf-v0", {}),
        ("smgym/Panda-MovingObstacle-v0", "smgym/Panda-MovingObstacle-v0", {}),
        ("Panda-Reach, scenario=panda-reach-self", "smgym/Panda-Reach-v0", {"scenario": "panda-reach-self"}))


def distance_rows(sc):
    return next(g for g in sc.constraints.groups if g.kind == "distance")


def cost_table(calls: int) -> list[str]:
    env = gym.make(ENV, backend="kinematic")
    env.reset(seed=0)
    states = []
    for _ in range(calls):
        env.step(env.action_space.sample())
        states.append(env.unwrapped.kinematics)
    env.close()
    meshes = scenario.load(ENV_SCENARIO, {"robot.link_shapes": "collisions"})
    n_rows = len(distance_rows(env.unwrapped.scenario))
    lines = [f"Distance rows of {ENV} ({n_rows} pairs), µs per `ConstraintSet.evaluate` (every row, joint ranges "
             f"included), median of {calls} configurations of a random-action run:", "",
             "| link shapes | narrow phase | broad phase | µs per call | pairs queried per call (median) |",
             "|---|---|---|---|---|"]
    cases = (("capsules (the env's)", env.unwrapped.scenario, True, False),
             ("capsules (the env's)", env.unwrapped.scenario, True, True),
             ("capsules (the env's)", env.unwrapped.scenario, False, False),
             ("URDF meshes' convex hulls", meshes, False, False),
             ("URDF meshes' convex hulls", meshes, False, True))
    for shapes, sc, closed, every in cases:
        rows = distance_rows(sc)
        saved = rows.influence.copy()
        rows.closed_form = closed
        if every:  # the influence distance raised so that no pair is skipped
            rows.influence[:] = 1e3
        rows.bind(sc.robot)
        us, near = [], []
        for kin in states:
            t0 = time.perf_counter_ns()
            sc.constraints.evaluate(kin)
            us.append((time.perf_counter_ns() - t0) / 1e3)
            near.append(int((rows.broad_phase(kin, 0.0) < rows.influence).sum()))
        rows.influence[:] = saved
        rows.closed_form = True
        rows.bind(sc.robot)
        narrow = "closed form, compiled" if closed else "python-fcl, a query per pair"
        label = "off (every pair queried)" if every else "on"
        lines.append(f"| {shapes} | {narrow} | {label} | {np.median(us):.0f} | {np.median(near):.0f} |")
    return lines


def speed_table(seconds: float = 3.0) -> list[str]:
    lines = ["", f"Control steps/s with the sliding-mode filter, random actions, {seconds:.0f} s per row:", "",
             "| env | link-obstacle rows | self-collision rows | backend | control steps/s |", "|---|---|---|---|---|"]
    for (label, env_id, kw), backend in ((e, b) for e in ENVS for b in ("kinematic", "pybullet")):
        env = gym.make(env_id, backend=backend, filter="sliding-mode", **kw)
        names = env.unwrapped.scenario.constraints.names
        selfs = sum(n.startswith("self/") for n in names)
        rows = f"{sum('/' in n for n in names) - selfs} | {selfs}"
        env.reset(seed=0)
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            *_, terminated, truncated, info = env.step(env.action_space.sample())
            steps += env.unwrapped.frame_skip
            if terminated or truncated:
                env.reset()
        lines.append(f"| {label} | {rows} | {backend} | {steps / (time.perf_counter() - t0):,.0f} |")
        env.close()
    return lines


class Fold(Source):
    """Full speed towards a self-collision: q_dot = clip((q* - q) / h, -v_max, v_max), h the agent step, q* the
    configuration nearest the start (of 20,000 seeded draws within the joint limits) at which a self-collision row
    is beyond d_safe by 5 mm (its links overlap) while every other row holds."""

    name = "fold"

    def __init__(self, env):
        super().__init__(env)
        base = env.unwrapped
        sc = base.scenario
        names = sc.constraints.names
        selfs = np.array([n.startswith("self/") for n in names])
        lim, rng, best = sc.robot.limits, np.random.default_rng(0), None
        for _ in range(20000):
            q = rng.uniform(lim.lower, lim.upper)
            s = sc.constraints.evaluate(sc.robot.forward(q)).sigma
            if s[selfs].max() > 0.005 + 0.005 and s[~selfs].max() <= 0.0:
                gap = float(np.linalg.norm(q - sc.q0))
                if best is None or gap < best[0]:
                    best = (gap, q)
        self.target = best[1]
        self.horizon = base.dt * base.frame_skip

    def joint_velocity(self, o) -> np.ndarray:
        return np.clip((self.target - o.q) / self.horizon, -self.v_max, self.v_max)


def self_pairs(client: int, arm: int, names) -> list[tuple[int, int]]:
    """PyBullet link indices (-1 the base) of the self-collision rows' pairs ("self/a-b", a and b URDF link names,
    or "name#k" for a link's k-th shape)."""
    import pybullet as p

    index = {p.getJointInfo(arm, j, physicsClientId=client)[12].decode(): j
             for j in range(p.getNumJoints(arm, physicsClientId=client))}
    index[p.getBodyInfo(arm, physicsClientId=client)[0].decode()] = -1

    def link(shape: str) -> int:
        return index[shape.split("#", 1)[0]]

    pairs = []
    for n in names:
        if n.startswith("self/"):
            a, b = n[len("self/"):].split("-")
            pairs.append((link(a), link(b)))
    return sorted(set(pairs))


def touching_self(client: int, arm: int, pairs) -> bool:
    """Whether PyBullet finds two links of a watched pair overlapping (their collision meshes' distance < 0)."""
    import pybullet as p

    return any(c[8] < 0.0 for a, b in pairs
               for c in p.getClosestPoints(arm, arm, 0.0, linkIndexA=a, linkIndexB=b, physicsClientId=client))


def hold(env_id: str, kw: dict, backend: str, source: str, filt: str, periods: int) -> dict:
    """One row of table 3: ``top`` (the largest distance sigma, m), ``ratio`` (its largest ratio to the filter's bound;
    None unfiltered), and on PyBullet ``obstacle_contacts`` and ``self_contacts`` (agent steps with a contact)."""
    env = gym.make(env_id, backend=backend, **kw)
    base = env.unwrapped
    f = Recording(filter_for(base.scenario, filt, "joint", actuation=base.actuation), base.v_max)
    env = SafetyFilter(env, f)
    policy = Fold(env) if source == "fold" else SOURCES[source](env)
    names = base.scenario.constraints.names
    dist = np.array(["/" in n for n in names])
    bound = None if filt == "none" else f.chattering_bound  # the filter's own bound (51)
    obs, _ = env.reset(seed=0)
    top, ratio, touching, selfs, done = -np.inf, -np.inf, 0, 0, 0
    bullet = backend == "pybullet"
    if bullet:
        client, arm, bodies = base.backend.client, base.backend.arms[0].body, base.backend.obstacles[0]
        watched = self_pairs(client, arm, names)
    while done < periods:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        done += base.frame_skip
        peak = info["sigma_max"][dist]
        top = max(top, float(peak.max()))
        if bound is not None:
            ratio = max(ratio, float((peak / bound[dist]).max()))
        if bullet:  # PyBullet's own contacts, after this agent step's last physics step
            touching += bodies is not None and any(link >= 0 for _, link, _ in bodies.contacts(arm))
            selfs += touching_self(client, arm, watched)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return {"top": top, "ratio": None if bound is None else ratio,
            "obstacle_contacts": touching if bullet else None, "self_contacts": selfs if bullet else None}


def hold_row(label: str, env_id: str, kw: dict, backend: str, source: str, filt: str, periods: int) -> str:
    r = hold(env_id, kw, backend, source, filt, periods)
    shown = "—" if r["ratio"] is None else f"{r['ratio']:.2f}"
    contacts = "— | —" if r["self_contacts"] is None else f"{r['obstacle_contacts']} | {r['self_contacts']}"
    return f"| {label} | {backend} | {source} | {filt} | {r['top']:.4f} | {shown} | {contacts} |"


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
            "after which PyBullet reports an arm link touching an obstacle, and two links of a watched self-collision "
            "pair touching):", "",
            "| env | backend | source | filter | max distance σ (m) | max σ / bound | PyBullet obstacle contacts | "
            "PyBullet self contacts |", "|---|---|---|---|---|---|---|---|"]
    print("\n".join(head), flush=True)
    lines += head
    for label, env_id, kw in ENVS:
        for backend in ("kinematic", "pybullet"):
            names = scenario.load(kw.get("scenario", ENV_IDS[env_id])).constraints.names
            selfs = any(n.startswith("self/") for n in names)
            for source in ("random", "push", "greedy") + (("fold",) if selfs else ()):
                for filt in ("none", "sliding-mode", "cbf-qp"):
                    line = hold_row(label, env_id, kw, backend, source, filt, args.periods)
                    print(line, flush=True)
                    lines.append(line)
    OUT.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
