"""``PyBulletBatch`` (smgym.envs.bullet_batch): B arms in one PyBullet client against B batches of one arm, each in
a client of its own (what the scalar env runs), fed the same commands; a paused robot keeps its state; bad arguments
are refused by name."""

from __future__ import annotations

import copy
import functools

import numpy as np
import pybullet as p
import pytest

from smgym import scenario
from smgym.envs.bullet_batch import PyBulletBatch

B = 3
PERIODS = 400  # control periods of 1 ms
HOLD = 50  # periods each random command is held
RESET_AT, RESET_ROBOT = 200, 1  # robot 1 starts again here
PAUSE, PAUSED_ROBOT = range(100, 140), 2  # robot 2 is not running in these periods


@functools.cache
def _scenario(name: str):
    return scenario.load(name)


def _own_motions(sc, seed: int) -> list[list]:
    """Per robot, deep copies of the scenario's moving obstacles' motions, robot b's reseeded with seed + b."""
    moving = [o.motion for o in sc.obstacles if o.moving]
    motions = [[copy.deepcopy(mo) for mo in moving] for _ in range(B)]
    for b, own in enumerate(motions):
        for mo in own:
            if hasattr(mo, "reseed"):
                mo.reseed(np.random.default_rng(seed + b))
    return motions


def _scalar(sc, own: list):
    """One arm in a client of its own, its moving obstacles following ``own`` (the robot's motion objects, shared
    with the batch)."""
    return PyBulletBatch(sc, sc.Ts, 1, motions=[own])


def _agreement(name: str, seed: int = 0, q1_sign: float = 1.0) -> dict:
    """Run the batch and B scalar backends side by side; the largest differences and the contacts seen."""
    sc = _scenario(name)
    motions = _own_motions(sc, seed)
    batch = PyBulletBatch(sc, sc.Ts, B, motions=motions)
    singles = [_scalar(sc, own) for own in motions]
    try:
        rng = np.random.default_rng(seed)
        n, vmax = sc.robot.n, sc.robot.limits.velocity
        q0 = np.tile(sc.q0, (B, 1))
        q0[:, 0] *= q1_sign
        q0 += rng.uniform(-0.05, 0.05, q0.shape)
        batch.reset(q0)
        for b, s in enumerate(singles):
            s.reset(q0[b][None])
        out = {"dq": np.zeros(B), "dqdot": np.zeros(B), "dt": 0.0, "own_contacts": np.zeros(B, dtype=int),
               "cross_contacts": 0}
        balls = [[] if obs is None else [body for o, body in zip(obs.obstacles, obs.bodies) if o.collide]
                 for obs in batch.obstacles]
        cmd = np.zeros((B, n))
        for k in range(PERIODS):
            if k % HOLD == 0:
                cmd = rng.uniform(-vmax, vmax, (B, n))
            if k == RESET_AT:
                q_new = sc.q0 + rng.uniform(-0.1, 0.1, n)
                batch.reset(np.tile(q_new, (B, 1)), mask=np.arange(B) == RESET_ROBOT)
                singles[RESET_ROBOT].reset(q_new[None])
            running = np.ones(B, dtype=bool)
            if k in PAUSE:
                running[PAUSED_ROBOT] = False
            batch.apply(cmd, running=running)
            for b in np.flatnonzero(running):
                singles[b].apply(cmd[b][None])
            q, qd = batch.read()
            ref = [[x[0] for x in s.read()] for s in singles]
            out["dq"] = np.maximum(out["dq"], np.abs(q - np.array([r[0] for r in ref])).max(axis=1))
            out["dqdot"] = np.maximum(out["dqdot"], np.abs(qd - np.array([r[1] for r in ref])).max(axis=1))
            out["dt"] = max(out["dt"], float(np.abs(batch.t - [s.t[0] for s in singles]).max()))
            for b in range(B):
                out["own_contacts"][b] += sum(d < 0.0 for _, _, d in batch.contacts(b))
                for c in range(B):
                    if c != b:
                        out["cross_contacts"] += sum(len(p.getContactPoints(bodyA=batch.arms[b].body, bodyB=ball,
                                                                            physicsClientId=batch.client))
                                                     for ball in balls[c])
        # the robot's own frame: PyBullet's link frames and points, as its own client has them
        out["frames"] = max(max(float(np.abs(batch.link_frames(b) - s.link_frames(0)).max()),
                                float(np.abs(batch.world_points(b) - s.world_points(0)).max()))
                            for b, s in enumerate(singles))
        return out
    finally:
        batch.close()
        for s in singles:
            s.close()


# Measured (seed 1, 400 periods; per robot the largest |q difference| rad and |qdot difference| rad/s): panda-reach
# and iiwa-track 0.0 and 0.0 for every robot (no contacts); panda-moving-obstacle, with the arms turned towards
# their balls (q1 mirrored), robot 2 touches its ball (253 penetrating contact points) and differs by 3.4e-15 rad
# and 1.1e-12 rad/s (its contact geometry is computed 2.7 m from the origin: round-off of the offset), robots 0 and
# 1 (no contact) by 0.0 and 0.0. Bounds: 3x those; exactly 0 without contacts.
@pytest.mark.parametrize("name, q1_sign, dq_max, dqdot_max", [
    ("panda-reach", 1.0, 0.0, 0.0),
    ("iiwa-track", 1.0, 0.0, 0.0),
    ("panda-moving-obstacle", -1.0, 1e-14, 3.5e-12),
])
def test_batch_agrees_with_separate_clients(name, q1_sign, dq_max, dqdot_max):
    out = _agreement(name, seed=1, q1_sign=q1_sign)
    print(f"{name}: {out}")
    touched = out["own_contacts"] > 0
    assert np.all(out["dq"][~touched] == 0.0) and np.all(out["dqdot"][~touched] == 0.0), out
    assert np.all(out["dq"] <= dq_max) and np.all(out["dqdot"] <= dqdot_max), out
    if name == "panda-moving-obstacle":
        assert touched.any(), out  # the contacts are exercised
    assert out["dt"] == 0.0
    # measured 8.9e-16 and 9.4e-16 (the offset added and taken away again), 3.3e-15 where robot 2's q differs
    assert out["frames"] <= 1e-14
    assert out["cross_contacts"] == 0  # no arm ever touches another robot's ball


def test_robot_not_running_keeps_its_state():
    sc = _scenario("iiwa-track")
    batch = PyBulletBatch(sc, sc.Ts, 2)
    try:
        vmax = sc.robot.limits.velocity
        batch.reset(np.tile(sc.q0, (2, 1)), np.tile(0.5 * vmax, (2, 1)))
        cmd = np.tile(0.8 * vmax, (2, 1))
        for _ in range(20):
            batch.apply(cmd)
        q, qd = batch.read()
        t = batch.t.copy()
        paused = np.array([True, False])
        for _ in range(10):
            batch.apply(-cmd, running=paused)
        q2, qd2 = batch.read()
        assert np.array_equal(q2[1], q[1]) and np.array_equal(qd2[1], qd[1])  # exactly
        assert batch.t[1] == t[1] and batch.t[0] == pytest.approx(t[0] + 10 * sc.Ts)
        assert not np.allclose(q2[0], q[0])
    finally:
        batch.close()


def test_bad_arguments_are_refused_by_name():
    sc = _scenario("iiwa-track")
    batch = PyBulletBatch(sc, sc.Ts, 2)
    try:
        n = sc.robot.n
        with pytest.raises(ValueError, match=r"qdot must have shape \(2, 7\).*got shape \(7,\)"):
            batch.apply(np.zeros(n))
        bad = np.zeros((2, n))
        bad[1, 3] = np.nan
        with pytest.raises(ValueError, match=r"qdot of shape \(2, 7\) must be finite.*\(1, 3\)"):
            batch.apply(bad)
        with pytest.raises(ValueError, match=r"q of shape \(2, 7\) must be finite"):
            batch.reset(bad)
        with pytest.raises(ValueError, match=r"q must have shape \(2, 7\)"):
            batch.reset(np.zeros((3, n)))
        with pytest.raises(ValueError, match=r"running must be a bool array of shape \(2,\)"):
            batch.apply(np.zeros((2, n)), running=np.ones(3, dtype=bool))
        with pytest.raises(ValueError, match=r"mask must be a bool array of shape \(2,\)"):
            batch.reset(np.zeros((2, n)), mask=np.array([1, 0]))
        with pytest.raises(ValueError, match="motions must hold 2 lists"):
            PyBulletBatch(sc, sc.Ts, 2, motions=[[]])
        with pytest.raises(ValueError, match="robots must be a positive integer"):
            PyBulletBatch(sc, sc.Ts, 0)
        p.disconnect(batch.client)  # the client dies
        with pytest.raises(RuntimeError, match="not connected"):
            batch.apply(np.zeros((2, n)))
        with pytest.raises(RuntimeError, match="not connected"):
            batch.read()
    finally:
        batch.close()
    with pytest.raises(RuntimeError, match="closed"):
        batch.read()
