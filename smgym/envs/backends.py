"""Backends: what moves the arm for one control period. ``kinematic`` (Assumption 1) or ``pybullet``.

Both take the joint velocity to apply (n,) rad/s and advance one control period ``dt`` (s). ``read`` returns
fresh arrays of the joint positions (n,) rad and velocities (n,) rad/s.
"""

from __future__ import annotations

import numpy as np

from ..control.simulator import KinematicBackend

BACKENDS = ("pybullet", "kinematic")
__all__ = ["BACKENDS", "KinematicBackend", "PyBulletBackend", "connect", "connect_arm", "effort_check"]


def connect(gui: bool) -> int:
    """A new PyBullet client: DIRECT, or the GUI. Without a display the GUI would end the whole process (PyBullet
    calls exit), so that case is refused here with an error."""
    import os
    import sys

    import pybullet as p

    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if gui and sys.platform.startswith("linux") and not display:
        raise RuntimeError("render_mode='human' opens the PyBullet GUI, which needs a display (DISPLAY is not set); "
                           "use render_mode='rgb_array' on a headless machine")
    client = p.connect(p.GUI if gui else p.DIRECT)
    if client < 0:
        raise RuntimeError("cannot connect to PyBullet" + (" (GUI: is another GUI open?)" if gui else ""))
    return client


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


class PyBulletBackend:
    """The arm in PyBullet (DIRECT, or GUI), each joint a velocity motor within the URDF's force limit.

    One physics step per control period (the physics step is the control period ``dt``), gravity -9.81 m/s^2
    along world z. The scenario's URDF is its file, or one generated from the model's parameters. The scenario's
    obstacles are fixed bodies (``obstacles``, ``smgym.envs.obstacle_bodies``; keep-out zones drawn only), the
    moving ones placed at their poses before each step (``t``, s since the reset).
    """

    name = "pybullet"

    def __init__(self, scenario, dt: float, *, gui: bool = False):
        import pybullet as p

        self._p = p
        self.dt = float(dt)
        self.n = scenario.robot.n
        self.client, self.arm = connect_arm(scenario, gui)
        cid = self.client
        p.setTimeStep(self.dt, physicsClientId=cid)
        p.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1, physicsClientId=cid)
        p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=cid)
        self._step_sim = p.stepSimulation
        self._kw = {"physicsClientId": cid}
        self.obstacles = None
        self.t = 0.0  # s, the time of the next physics step (the moving obstacles' clock)
        if scenario.obstacles:
            from .obstacle_bodies import ObstacleBodies

            self.obstacles = ObstacleBodies(cid, scenario.obstacles)

    def reset(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        self.arm.reset(q, qdot)
        self.t = 0.0
        if self.obstacles is not None:
            self.obstacles.place(0.0)

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.arm.read()

    def apply(self, qdot: np.ndarray) -> None:
        self.arm.command(qdot)
        if self.obstacles is not None:
            self.obstacles.place(self.t)
        self.t += self.dt
        try:
            self._step_sim(**self._kw)
        except self._p.error:
            raise RuntimeError(f"PyBullet client {self.client} is not connected (it died or was disconnected); "
                               "create a new environment") from None

    def close(self) -> None:
        if self.client is not None and self._p.isConnected(self.client):
            self._p.disconnect(self.client)
        self.client = None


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
