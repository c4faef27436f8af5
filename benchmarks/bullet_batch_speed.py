"""Robot control periods per second on PyBullet: N arms in one client (``PyBulletBatch``) against N scalar backends.

For each N, up to four variants, alternated round by round in one run (``--rounds`` rounds of ``--seconds`` each,
the order reversed every other round; the table gives the median round):

a. one ``PyBulletBatch`` of N robots: ``read`` + ``apply`` per control period (one ``stepSimulation`` for all);
b. N batches of one arm in this process, each its own client: ``read`` + ``apply`` one after the other;
c. for reference, ``gym.vector.AsyncVectorEnv`` of N ``ArmEnv(scenario, backend="pybullet", frame_skip=1)`` (one
   process and client each) stepping random actions: robot periods/s = N x steps/s. This includes each env's
   filter-free loop, kinematics, constraints and observation, and the pipes: an upper bound of what the env costs.
d. for N above ``--chunk``, ceil(N / chunk) ``PyBulletBatch``es of at most ``chunk`` robots, one after the other
   (one client and one ``stepSimulation`` each): Bullet's island bookkeeping costs O(B^2) per step in one client
   (smgym.envs.bullet_batch), which this avoids.

Commands: per robot a random velocity within +-half the joints' speed limits, its sign flipped every 50 periods,
the arms reset to q0 every 100 periods (they keep moving near q0 without running into their joint limits, which
make PyBullet's steps several times slower); (a), (b) and (d) get the same commands, so their arms move alike.
Nothing is written: the table goes to the terminal.

    python benchmarks/bullet_batch_speed.py [--scenario panda-reach] [--sizes 1 4 16 64] [--async-max 16] \
        [--chunk 16] [--seconds 1] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from smgym import scenario as scenario_mod
from smgym.envs.bullet_batch import PyBulletBatch

HOLD = 50  # periods per command


def _commands(sc, N: int, periods: int, seed: int = 0) -> np.ndarray:
    """(periods, N, n) rad/s: a random velocity per robot within +-v_max / 2, its sign flipped every HOLD periods."""
    rng = np.random.default_rng(seed)
    v = 0.5 * sc.robot.limits.velocity * rng.uniform(-1.0, 1.0, (N, sc.robot.n))
    sign = np.where((np.arange(periods) // HOLD) % 2 == 0, 1.0, -1.0)
    return sign[:, None, None] * v[None]


class Backends:
    """Backends driven one after the other each period: ``parts`` holds (backend, its robots' rows of the command: an
    index or a slice, its q0)."""

    label = ""
    parts: list

    def run(self, cmds: np.ndarray) -> int:
        for be, _, q0 in self.parts:
            be.reset(q0)
        pieces = [(be.read, be.apply, rows) for be, rows, _ in self.parts]
        for cmd in cmds:
            for read, apply, rows in pieces:
                read()
                apply(cmd[rows])
        return cmds.shape[0] * cmds.shape[1]

    def close(self) -> None:
        for be, _, _ in self.parts:
            be.close()


class Batch(Backends):
    label = "a. PyBulletBatch"

    def __init__(self, sc, N: int, chunk: int | None = None):
        chunk = chunk or N
        sizes = {lo: min(chunk, N - lo) for lo in range(0, N, chunk)}
        self.parts = [(PyBulletBatch(sc, sc.Ts, size), slice(lo, lo + size), np.tile(sc.q0, (size, 1)))
                      for lo, size in sizes.items()]


class Chunks(Batch):
    label = "d. PyBulletBatches of <= chunk"


class Scalars(Backends):
    label = "b. N one-arm clients"

    def __init__(self, sc, N: int):
        self.parts = [(PyBulletBatch(sc, sc.Ts, 1), slice(b, b + 1), sc.q0[None]) for b in range(N)]


class Async:
    label = "c. AsyncVectorEnv of ArmEnv"

    def __init__(self, sc, N: int):
        import gymnasium as gym

        from smgym.envs.arm_env import ArmEnv

        name = sc.name

        def one():
            return ArmEnv(name, backend="pybullet", frame_skip=1)

        self.N = N
        self.env = gym.vector.AsyncVectorEnv([one for _ in range(N)])
        self.env.reset(seed=0)
        self.rng = np.random.default_rng(0)

    def run(self, cmds: np.ndarray) -> int:
        steps = cmds.shape[0]
        actions = self.rng.uniform(-1.0, 1.0, (steps,) + self.env.action_space.shape).astype(np.float32)
        for a in actions:
            self.env.step(a)
        return steps * self.N

    def close(self) -> None:
        self.env.close()


def measure(sc, N: int, seconds: float, rounds: int, with_async: bool, chunk: int) -> dict[str, float]:
    """Median robot periods per second of each variant, alternated round by round."""
    # the processes first: forked before this process opens any PyBullet client of its own
    variants = ([Async(sc, N)] if with_async else []) + [Batch(sc, N), Scalars(sc, N)]
    if N > chunk:
        variants.append(Chunks(sc, N, chunk))
    try:
        chunk = _commands(sc, N, 2 * HOLD)
        sizes = {}
        for v in variants:  # warm-up, and how many chunks fill ``seconds``
            start = time.perf_counter()
            v.run(chunk)
            sizes[v.label] = max(1, int(seconds / max(time.perf_counter() - start, 1e-6)))
        rates: dict[str, list[float]] = {v.label: [] for v in variants}
        for r in range(rounds):
            for v in variants if r % 2 == 0 else variants[::-1]:  # each variant first and last in turn
                done, start = 0, time.perf_counter()
                for _ in range(sizes[v.label]):
                    done += v.run(chunk)
                rates[v.label].append(done / (time.perf_counter() - start))
        return {label: float(np.median(r)) for label, r in rates.items()}
    finally:
        for v in variants:
            v.close()


def machine() -> str:
    cores = os.cpu_count()
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else cores
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    import pybullet

    return (f"{platform.processor() or platform.machine()}, {cores} cores ({usable} usable), load average {load} "
            f"at the start; Python {platform.python_version()}, pybullet API {pybullet.getAPIVersion()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="panda-reach")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 4, 16, 64])
    ap.add_argument("--seconds", type=float, default=1.0, help="wall time per variant and round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--async-max", type=int, default=16, help="largest N for the AsyncVectorEnv (N processes)")
    ap.add_argument("--chunk", type=int, default=16, help="robots per PyBulletBatch in variant d")
    args = ap.parse_args()
    sc = scenario_mod.load(args.scenario)
    print(f"Machine: {machine()}")
    print(f"Scenario {sc.name}, control period {sc.Ts * 1e3:g} ms; {args.rounds} rounds of {args.seconds:g} s per "
          "variant, alternated; medians\n", flush=True)
    print(f"| N | a. PyBulletBatch | b. N one-arm clients | c. AsyncVectorEnv of ArmEnv | d. batches of <= "
          f"{args.chunk} | a / b | a / c | a: µs per robot-period |")
    print("|---|---|---|---|---|---|---|---|", flush=True)
    for N in args.sizes:
        r = measure(sc, N, args.seconds, args.rounds, N <= args.async_max, args.chunk)
        a, b = r[Batch.label], r[Scalars.label]
        c, d = r.get(Async.label), r.get(Chunks.label)
        cc, ac = (f"{c:,.0f}", f"{a / c:.1f}") if c else ("-", "-")
        dd = f"{d:,.0f}" if d else "-"
        print(f"| {N} | {a:,.0f} | {b:,.0f} | {cc} | {dd} | {a / b:.2f} | {ac} | {1e6 / a:.1f} |", flush=True)
    print("\nrobot control periods per second (one period = one robot advanced by one control period)")


if __name__ == "__main__":
    main()
