"""Backends: what moves B arms for one control period. ``kinematic`` (Assumption 1) or ``pybullet``.

Both take the joint velocities to apply (B, n) rad/s and the robots running (B,) bool, and advance one control period
``dt`` (s); ``read`` returns the joint positions (B, n) rad and velocities (B, n) rad/s (arrays the next period does
not change); ``reset(q, qdot, mask)`` puts the robots ``mask`` at q (B, n).
"""

from __future__ import annotations

import numpy as np

from ..control.simulator import KinematicBackend
from .bullet_client import connect

BACKENDS = ("pybullet", "kinematic")
__all__ = ["BACKENDS", "CHUNK", "Clients", "KinematicBackend", "connect", "connect_arm", "effort_check", "make_backend"]


def connect_arm(scenario, gui: bool = False):
    """A new PyBullet client holding ``scenario``'s arm: (client id, BulletArm). The client is closed again if
    loading the arm fails."""
    import pybullet as p

    from .bullet_arm import BulletArm

    client = connect(gui)
    try:
        return client, BulletArm(client, scenario.urdf_path(), scenario.robot, fixed_joints=scenario.fixed_joints)
    except BaseException:
        if p.isConnected(client):
            p.disconnect(client)
        raise


class Clients:
    """B arms on PyBullet as several ``PyBulletBatch`` clients of at most ``CHUNK`` robots each: one client's step
    grows faster than linearly in its robots beyond that (``smgym.envs.bullet_batch``). The same interface as one
    batch: ``reset``, ``read``, ``apply`` with arrays (B, n), ``t`` (B,), ``close``."""

    name = "pybullet"

    def __init__(self, batches: list):
        self.batches = batches
        self.num_robots = sum(b.num_robots for b in batches)
        edges = np.cumsum([0] + [b.num_robots for b in batches])
        self._parts = [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
        self.client = batches[0].client

    @property
    def t(self) -> np.ndarray:
        return np.concatenate([b.t for b in self.batches])

    def reset(self, q: np.ndarray, qdot: np.ndarray | None = None, mask: np.ndarray | None = None) -> None:
        for batch, s in zip(self.batches, self._parts):
            batch.reset(q[s], None if qdot is None else qdot[s], None if mask is None else mask[s])

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        parts = [b.read() for b in self.batches]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def apply(self, qdot: np.ndarray, running: np.ndarray | None = None) -> None:
        for batch, s in zip(self.batches, self._parts):
            batch.apply(qdot[s], None if running is None else running[s])

    def close(self) -> None:
        for b in self.batches:
            b.close()


CHUNK = 16  # robots per PyBullet client (a client's step cost per robot grows beyond ~16-32)


def make_backend(name: str, scenario, dt: float, robots: int = 1, *, motions: list | None = None,
                 gui: bool = False):
    """What moves B arms of ``scenario`` for one control period dt (s): "kinematic" (``KinematicBackend``, Assumption
    1, the joints' position limits as hard stops) or "pybullet" (``PyBulletBatch``: up to ``CHUNK`` arms in one
    client, more in several, ``Clients``; ``motions`` per robot its moving obstacles' motion objects; ``gui`` the
    PyBullet GUI, one robot)."""
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; valid backends are {list(BACKENDS)}")
    if name == "kinematic":
        lim = scenario.robot.limits
        return KinematicBackend(scenario.robot.n, dt, lim.lower, lim.upper, robots)
    from .bullet_batch import PyBulletBatch

    if gui and robots != 1:
        raise ValueError(f"the PyBullet GUI shows one robot, got robots={robots}")
    if robots <= CHUNK:
        return PyBulletBatch(scenario, dt, robots, motions=motions, gui=gui)
    batches = []
    try:
        for start in range(0, robots, CHUNK):
            size = min(CHUNK, robots - start)
            batches.append(PyBulletBatch(scenario, dt, size,
                                         motions=None if motions is None else motions[start:start + size]))
    except BaseException:
        for b in batches:
            b.close()
        raise
    return Clients(batches)


def effort_check(scenario, samples: int = 400, seed: int = 0) -> tuple[np.ndarray, float]:
    """Are ``scenario``'s acceleration limits within its motors' effort? At ``samples`` configurations drawn
    uniformly in the joint limits (+-pi where there are none), each at full speed (every joint at +-v_max, random
    signs), PyBullet's dynamics give the torque every joint may need with all of them accelerating at their limits
    together (``BulletArm.torque_needed``, gravity on). Returns the worst ratio of that torque to the effort per
    joint (n,) (<= 1: consistent) and the largest uniform acceleration (rad/s^2) every joint could have instead."""
    import pybullet as p

    client, arm = connect_arm(scenario)
    try:
        p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
        lim = scenario.robot.limits
        n = scenario.robot.n
        lo = np.where(np.isfinite(lim.lower), lim.lower, -np.pi)
        hi = np.where(np.isfinite(lim.upper), lim.upper, np.pi)
        rng = np.random.default_rng(seed)
        ratio, uniform, ones = np.zeros(n), np.inf, np.ones(n)
        for _ in range(samples):
            q, v = rng.uniform(lo, hi), lim.velocity * rng.choice((-1.0, 1.0), n)
            bias = arm.torque_needed(q, v, 0.0 * ones)
            per_unit = arm.torque_needed(q, v, ones) - bias  # |M| 1
            ratio = np.maximum(ratio, arm.torque_needed(q, v, lim.acceleration) / lim.effort)
            uniform = min(uniform, float(((lim.effort - bias) / per_unit).min()))
        return ratio, uniform
    finally:
        p.disconnect(client)
