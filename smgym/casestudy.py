"""Run a scenario in the kinematic framework (Sec. 6): one control step per sample, recorded as a Trace.

robots -> constraints -> resolution -> controller (eq. 53) -> supervisor -> simulator (Assumption 1).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .control import KinematicSimulator
from .scenario import Scenario


@dataclass
class Trace:
    """Per-sample records of one run (k samples). Shapes in brackets.

    t [k] s, q [k, n] rad, lam [k], p and p_ref [k, m] m, sigma and phi [k, N], active [k, N] bool,
    f_ar [k], b_norm [k] = ||b_SM||, u_lower [k], sv_min [k], blocked [k] bool, unsupervised [k, N] bool,
    drive [k, N] = nabla sigma^T q_dot_cmd (how fast the full-rate task pushes each constraint, 1/s),
    fallback [k] bool: the qp law fell back to eq. (35), sup_ns [k]: wall time of each supervisor call.
    """

    scenario: Scenario
    filter: str
    law: str
    t: np.ndarray
    q: np.ndarray
    lam: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    sigma: np.ndarray
    phi: np.ndarray
    active: np.ndarray
    f_ar: np.ndarray
    b_norm: np.ndarray
    u_lower: np.ndarray
    sv_min: np.ndarray
    blocked: np.ndarray
    unsupervised: np.ndarray
    drive: np.ndarray
    fallback: np.ndarray
    sup_ns: np.ndarray
    completed: bool
    wall_s: float

    @property
    def steps(self) -> int:
        return self.t.shape[0]


class ControlLoop:
    """One sample of Fig. 3 / Fig. 4: robots -> constraints -> resolution -> controller (eq. 53) -> supervisor.

    ``step(q, t, lam)`` returns the joint velocity to apply; the intermediate results of the sample stay on
    the object (kin, ev, res, p, p_ref, qdot_cmd) and the supervisor call's wall time in ``sup_ns``.
    """

    def __init__(self, scenario: Scenario, filter: str = "sliding-mode", law: str | None = None):
        sc = scenario
        if sc.reference is None:
            raise ValueError(f"scenario {sc.name} has no [reference] path (a reach task): the case study loop tracks "
                             "a reference; run reach tasks as environments")
        self.robot, self.task, self.constraints = sc.robot, sc.task, sc.constraints
        self.reference, self.controller, self.resolve = sc.reference, sc.controller, sc.resolver
        self.supervisor = sc.make_filter(filter, law)
        self.sup_ns = 0

    def step(self, q: np.ndarray, t: float, lam: float) -> np.ndarray:
        kin = self.robot.forward(q)
        p = self.task.position(kin)
        ev = self.constraints.evaluate(kin, t)
        res = self.resolve(self.task.jacobian(kin))
        p_ref, dp = self.reference(lam)
        qdot_cmd = res.pinv @ self.controller.command(p, p_ref, dp)  # b_c = 0, (ii)
        t0 = time.perf_counter_ns()
        qdot = self.supervisor.step(ev.sigma, ev.grad, ev.dsdt, res.B, qdot_cmd)
        self.sup_ns = time.perf_counter_ns() - t0
        self.kin, self.ev, self.res, self.p, self.p_ref, self.qdot_cmd = kin, ev, res, p, p_ref, qdot_cmd
        return qdot


def run(scenario: Scenario, filter: str = "sliding-mode", law: str | None = None) -> Trace:
    """Simulate ``scenario`` until the path is finished (lambda >= lambda_end) or t_max; return the trace."""
    sc = scenario
    loop = ControlLoop(sc, filter, law)
    sup = loop.supervisor
    law_name = law or sc.supervisor.law
    Ts = sc.Ts
    cap = int(math.ceil(sc.t_max / Ts)) + 1
    n, m, N = sc.robot.n, sc.task.m, sc.constraints.size
    rec = {
        "t": np.empty(cap), "q": np.empty((cap, n)), "lam": np.empty(cap), "p": np.empty((cap, m)),
        "p_ref": np.empty((cap, m)), "sigma": np.empty((cap, N)), "phi": np.empty((cap, N)),
        "active": np.zeros((cap, N), bool), "f_ar": np.empty(cap), "b_norm": np.empty(cap),
        "u_lower": np.empty(cap), "sv_min": np.empty(cap), "blocked": np.zeros(cap, bool),
        "unsupervised": np.zeros((cap, N), bool), "drive": np.empty((cap, N)), "fallback": np.zeros(cap, bool),
        "sup_ns": np.empty(cap, dtype=np.int64),
    }
    sim = KinematicSimulator(sc.q0, Ts)
    lam = 0.0
    completed = False
    start = time.perf_counter()
    k = 0
    while k < cap:
        q, t = sim.q, sim.t
        qdot = loop.step(q, t, lam)
        info, ev = sup.info, loop.ev
        rec["sup_ns"][k] = loop.sup_ns
        rec["t"][k], rec["lam"][k], rec["q"][k], rec["p"][k], rec["p_ref"][k] = t, lam, q, loop.p, loop.p_ref
        rec["sigma"][k], rec["phi"][k], rec["active"][k] = ev.sigma, info.phi, info.active
        rec["f_ar"][k], rec["b_norm"][k] = info.f_ar, math.sqrt(float(sup.b_sm @ sup.b_sm))
        rec["u_lower"][k], rec["sv_min"][k], rec["blocked"][k] = info.u_lower, info.sv_min, info.blocked is not None
        rec["unsupervised"][k, info.unsupervised] = True
        rec["drive"][k] = ev.grad @ loop.qdot_cmd
        rec["fallback"][k] = info.fallback
        k += 1
        if lam >= sc.reference.lambda_end:
            completed = True
            break
        sim.step(qdot)  # Assumption 1, Euler
        lam = min(sc.controller.advance(lam, sup.time_scale, Ts), sc.reference.lambda_end)
    wall = time.perf_counter() - start
    data = {key: v[:k] for key, v in rec.items()}
    return Trace(sc, filter, law_name if filter != "none" else "none", completed=completed, wall_s=wall, **data)
