"""``PotentialField``: Khatib-style repulsion from the scenario's constraints on top of the tracking command."""

from __future__ import annotations

import math

import numpy as np

from .base import Observation, Source

#: smallest "distance" d = -sigma used in the repulsion (the field is capped there)
D_MIN = 1e-3


class PotentialField(Source):
    """q_dot = J^+ p_dot_d + sum_i r_i, the classic artificial potential field (Khatib 1986) in joint space.

    Each constraint i with sigma_i > -influence (sigma <= 0 is the allowed side) is treated as an obstacle at
    "distance" d_i = -sigma_i (clamped to d_i >= 1e-3) and pushes with the gradient of the FIRST potential
    U_i = gain/2 (1/d_i - 1/influence)^2:

        r_i = -gain (1/d_i - 1/influence) (1/d_i^2) grad sigma_i       (grad d_i = -grad sigma_i)

    r_i is added in full joint space, not projected into the null space (the classic behaviour): near a
    constraint the repulsion competes with the tracking, so the task error grows and the constraint can still
    be crossed if the tracking wins. Constraints already violated (sigma_i >= 0) get the capped push of
    d = 1e-3.

    Units: sigma is the observed constraint value, whose unit depends on the kind: m for half spaces
    (signed distance to the plane), relative distance (+-(|d|/R - 1), dimensionless) for spheres and
    circles, normalised (|q - mid| / half_range - 1) for joint ranges. ``influence`` is in sigma's units and
    the same for every constraint, so 0.1 means 10 cm from a plane but 10 % of a radius or of a half range.
    grad sigma is in sigma units per rad, so ``gain`` is in (sigma units)^2 rad^2/s for r_i to be rad/s. Pick it
    by the push wanted at a given distance: gain = 1, influence = 0.1, d = 0.05 gives |r_i| = 4000 |grad sigma|
    (rad/s); the action is clipped to v_max anyway, so the default is a hard wall close to the constraint.

    The gradients come from evaluating the scenario's constraints at the observed q (at t = 0: the shipped
    scenarios have no moving constraints); the distances from the observed sigma.

    Args:
        env: an smgym ``ArmEnv`` (possibly wrapped).
        Kp: position gain (1/s); default as ``PseudoInverse``.
        gain: repulsion gain (>= 0), see Units.
        influence: distance of influence rho_0 > 0 in sigma units.
    """

    name = "potential-field"

    def __init__(self, env, Kp: float | None = None, gain: float = 1.0, influence: float = 0.1):
        super().__init__(env, Kp)
        gain, influence = float(gain), float(influence)
        if not (math.isfinite(gain) and gain >= 0.0):
            raise ValueError(f"gain must be finite and >= 0, got {gain}")
        if not (math.isfinite(influence) and influence > D_MIN):
            raise ValueError(f"influence must be finite and > {D_MIN} (sigma units), got {influence}")
        self.gain, self.influence = gain, influence

    def repulsion(self, o: Observation, kin=None) -> np.ndarray:
        """sum_i r_i (n,) rad/s at a decoded observation (zeros when every sigma_i <= -influence)."""
        near = o.sigma > -self.influence
        if not near.any():
            return np.zeros(self.n)
        if kin is None:
            kin = self.robot.forward(o.q)
        grad = self.constraints.evaluate(kin, 0.0).grad[near]
        d = np.maximum(-o.sigma[near], D_MIN)
        w = self.gain * (1.0 / d - 1.0 / self.influence) / (d * d)
        return -(w @ grad)

    def repulsion_of(self, observation) -> np.ndarray:
        """``repulsion`` of one raw observation (obs_dim,)."""
        return self.repulsion(self.decode(observation))

    def joint_velocity(self, o: Observation) -> np.ndarray:
        tr = self.tracking(o)
        return tr.qdot + self.repulsion(o, tr.kin)
