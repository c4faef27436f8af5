"""``Source``: a hand-written joint-velocity command with the stable-baselines3 policy interface.

A source maps an ``ArmEnv`` observation to a normalised action, q_dot_cmd / v_max clipped to [-1, 1], through
``predict(observation, state=None, episode_start=None, deterministic=True) -> (action, None)``: SB3's signature
and return, so a source stands in for a trained policy in evaluation scripts, ``evaluate_policy`` or Monitor
loops. It is deterministic and stateless: ``state`` and ``episode_start`` are ignored, ``deterministic`` too.

Everything a source needs comes from the observation (see ``smgym.envs.arm_env``): q from the "q" slice (joints
without limits arrive wrapped to [-pi, pi], which forward kinematics does not mind), the target and its velocity,
and sigma. The environment itself gives only constants (the scenario's kinematics, constraints and resolver,
v_max, the observation layout), so a source built from one env works on copies of it and on vectorised envs of
the same id. Arithmetic is float64; only the returned action is float32.

The tracking part is eq. (53) with eq. (6): q_dot = J^+ p_dot_d + B b, p_dot_d = target_vel + Kp (target - p(q)),
where the observed target_vel is the reference's full-rate velocity dv/dlambda lambda_dot_max (zero for reach
scenarios). A filter that slows the task scales the whole command by f_AR, as Sec. 6.1 does.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..control.controller import task_velocity
from ..resolution import Resolution

#: Kp (1/s) for scenarios without a [controller] (reach): as benchmarks/env_speed.py
REACH_KP = 5.0

OBSERVATION_PARTS = ("q", "qdot", "position", "target", "target_vel", "sigma")


def arm_env(env: Any):
    """The smgym ``ArmEnv`` under ``env`` (``env.unwrapped``), or TypeError."""
    base = getattr(env, "unwrapped", env)
    layout = getattr(base, "observation_layout", None)
    if layout is None or getattr(base, "scenario", None) is None or not all(k in layout for k in OBSERVATION_PARTS):
        raise TypeError(f"a source needs an smgym ArmEnv (with observation_layout and scenario), got {env!r}")
    return base


class Observation:
    """One decoded observation, float64: q, qdot (n,), position, target, target_vel (m,), sigma (N,)."""

    __slots__ = OBSERVATION_PARTS

    def __init__(self, obs: np.ndarray, layout: dict[str, slice]):
        for name in OBSERVATION_PARTS:
            setattr(self, name, obs[layout[name]])


class Tracking:
    """The tracking part at one observation: kinematics ``kin``, task position ``p`` (m,), Jacobian ``J``
    (m, n), the resolver's ``resolution`` (J^+ and B) and ``pdot_d`` (m,) m/s of eq. (53)."""

    __slots__ = ("kin", "p", "J", "resolution", "pdot_d")

    def __init__(self, kin, p: np.ndarray, J: np.ndarray, resolution: Resolution, pdot_d: np.ndarray):
        self.kin, self.p, self.J, self.resolution, self.pdot_d = kin, p, J, resolution, pdot_d

    @property
    def qdot(self) -> np.ndarray:
        """J^+ p_dot_d (n,) rad/s: eq. (6) with b = 0."""
        return self.resolution.pinv @ self.pdot_d


class Source:
    """Base of the action sources: decoding, batching, normalisation and validation.

    Args:
        env: an smgym ``ArmEnv``, possibly wrapped (``env.unwrapped`` is used); TypeError otherwise.
        Kp: position gain (1/s) of eq. (53); default the scenario's controller Kp_max, or 5 for reach scenarios.

    Subclasses implement ``joint_velocity(obs: Observation) -> (n,)`` rad/s.

    Attributes:
        action_space, observation_space: the env's spaces (for compatibility checks).
        n, m, N: joints, task coordinates, constraints. v_max (n,) rad/s. Kp (1/s).
    """

    name = "source"

    def __init__(self, env: Any, Kp: float | None = None):
        base = arm_env(env)
        sc = base.scenario
        self.scenario = sc
        self.robot, self.task, self.constraints, self.resolver = sc.robot, sc.task, sc.constraints, sc.resolver
        self.layout: dict[str, slice] = dict(base.observation_layout)
        self.action_space = base.action_space
        self.observation_space = base.observation_space
        self.obs_dim = int(self.observation_space.shape[0])
        self.n, self.m, self.N = self.robot.n, self.task.m, self.constraints.size
        self.v_max = np.asarray(base.v_max, dtype=float).copy()
        if Kp is None:
            Kp = sc.controller.Kp_max if sc.controller is not None else REACH_KP
        Kp = float(Kp)
        if not (math.isfinite(Kp) and Kp >= 0.0):
            raise ValueError(f"Kp must be a finite gain >= 0 (1/s), got {Kp}")
        self.Kp = Kp
        lim = self.robot.limits
        #: joints the observation wraps to [-pi, pi] (no finite position limits)
        self.wrapped = ~(np.isfinite(lim.lower) & np.isfinite(lim.upper))

    # ------------------------------------------------------------------ SB3 interface
    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Action(s) for ``observation`` (obs_dim,) -> (n,) or (B, obs_dim) -> (B, n), float32 in [-1, 1], and
        ``state`` None (a source has no recurrent state). ``state``, ``episode_start`` and ``deterministic`` are
        accepted for SB3 compatibility and ignored."""
        obs = np.asarray(observation, dtype=float)
        if obs.ndim == 1 and obs.shape[0] == self.obs_dim:
            return self.action(obs), None
        if obs.ndim == 2 and obs.shape[1] == self.obs_dim:
            out = np.empty((obs.shape[0], self.n), dtype=np.float32)
            for i, row in enumerate(obs):
                out[i] = self.action(row)
            return out, None
        raise ValueError(f"{type(self).__name__}: observation must have shape ({self.obs_dim},) or "
                         f"(batch, {self.obs_dim}), got {np.shape(observation)}")

    def action(self, obs: np.ndarray) -> np.ndarray:
        """Normalised action (n,) float32 for one observation (obs_dim,): q_dot / v_max clipped to [-1, 1]."""
        qdot = self.joint_velocity(self.decode(obs))
        return np.clip(qdot / self.v_max, -1.0, 1.0).astype(np.float32)

    def __call__(self, observation) -> np.ndarray:
        """``predict(observation)[0]``."""
        return self.predict(observation)[0]

    # ------------------------------------------------------------------ building blocks
    def decode(self, obs) -> Observation:
        """One observation (obs_dim,) as float64 parts; ValueError for a wrong shape or non-finite entries."""
        obs = np.asarray(obs, dtype=float)
        if obs.shape != (self.obs_dim,):
            raise ValueError(f"{type(self).__name__}: one observation must have shape ({self.obs_dim},), "
                             f"got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"{type(self).__name__}: observation has non-finite entries at "
                             f"{np.flatnonzero(~np.isfinite(obs)).tolist()}")
        return Observation(obs, self.layout)

    def tracking(self, o: Observation) -> Tracking:
        """eq. (53) at the observed q: p(q), J(q), the resolution and p_dot_d = ff + Kp (target - p)."""
        kin = self.robot.forward(o.q)
        p = self.task.position(kin)
        J = self.task.jacobian(kin)
        pdot_d = task_velocity(p, o.target, self.reference_velocity(o), self.Kp)  # eq. (53)
        return Tracking(kin, p, J, self.resolver(J), pdot_d)

    def reference_velocity(self, o: Observation) -> np.ndarray:
        """The feed-forward (m,) m/s: the observed full-rate reference velocity (zero for reach)."""
        return o.target_vel

    def joint_velocity(self, o: Observation) -> np.ndarray:
        """Commanded joint velocity (n,) rad/s for a decoded observation (before normalisation and clipping)."""
        raise NotImplementedError

    def joint_velocity_of(self, observation) -> np.ndarray:
        """``joint_velocity`` of one raw observation (obs_dim,), rad/s, unclipped."""
        return self.joint_velocity(self.decode(observation))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.scenario.name}, Kp={self.Kp})"
