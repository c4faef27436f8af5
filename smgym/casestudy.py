"""Run a scenario in the kinematic framework (Sec. 6): one control step per sample, recorded as a Trace.

robots -> constraints -> resolution -> controller (eq. 53) -> supervisor -> Euler (Assumption 1): the environments'
own loop (``smgym.control.loop``, one robot, one period at a time, on the kinematic backend), driven by the paper's
controller.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .control.loop import Loop
from .control.simulator import KinematicBackend
from .control.tasks import TrackTask
from .filters import Filter, PassThrough, SlidingModeFilter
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


def _filter(sc: Scenario, name: str, law: str | None) -> Filter:
    """The case study's filter: the scenario's own supervisor (no guard unless the file sets one; the bound of (37)
    reported if the file asks), with ``law`` if given; or none."""
    if name == "none":
        return PassThrough(sc.robot.n, sc.constraints.size)
    if name != "sliding-mode":
        raise ValueError(f"unknown filter {name!r}; valid filters are ['sliding-mode', 'none']")
    p = sc.supervisor
    return SlidingModeFilter(sc, law=law or p.law, block_violation=p.block_violation, report_bound=p.report_bound)


def run(scenario: Scenario, filter: str = "sliding-mode", law: str | None = None) -> Trace:
    """Simulate ``scenario`` until the path is finished (lambda >= lambda_end) or t_max; return the trace.

    The loop is the environment's (``smgym.control.loop.Loop`` on the kinematic backend, one control period at a
    time, Assumption 1), driven by eq. (53) with b_c = 0: q_dot_cmd = J^+ (dv/dlambda lambda_dot_max + Kp_max e_p)
    (ii). The trace
    records each sample's state and what the supervisor did with it; at the end of the path the last state is
    given to the supervisor once more, without stepping, so that the trace ends at lambda = lambda_end.
    """
    sc = scenario
    if sc.reference is None:
        raise ValueError(f"scenario {sc.name} has no [reference] path (a reach task): the case study loop tracks "
                         "a reference; run reach tasks as environments")
    filt = _filter(sc, filter, law)
    sup = filt.supervisor.batch if isinstance(filt, SlidingModeFilter) else None  # (a BatchSupervisor of one robot)
    law_name = law or sc.supervisor.law
    Ts = sc.Ts
    cap = int(math.ceil(sc.t_max / Ts)) + 1
    n, m, N = sc.robot.n, sc.task.m, sc.constraints.size
    rec = {
        "t": np.empty(cap), "q": np.empty((cap, n)), "lam": np.empty(cap), "p": np.empty((cap, m)),
        "p_ref": np.empty((cap, m)), "sigma": np.empty((cap, N)), "phi": np.empty((cap, N)),
        "active": np.zeros((cap, N), bool), "f_ar": np.ones(cap), "b_norm": np.zeros(cap),
        "u_lower": np.zeros(cap), "sv_min": np.full(cap, math.inf), "blocked": np.zeros(cap, bool),
        "unsupervised": np.zeros((cap, N), bool), "drive": np.empty((cap, N)), "fallback": np.zeros(cap, bool),
        "sup_ns": np.zeros(cap, dtype=np.int64),
    }
    lim = sc.robot.limits
    backend = KinematicBackend(sc.robot.n, Ts, lim.lower, lim.upper)
    backend.reset(sc.q0[None])
    task = TrackTask(sc)
    loop = Loop(sc.robot, sc.constraints, sc.task, task, backend, filt.as_batch(), lim.velocity, Ts)
    filt.reset()
    loop.filter.check_start(loop.reset())
    point, controller, resolver = sc.task, sc.controller, sc.resolver
    completed = False
    start = time.perf_counter()
    k = 0
    while k < cap:
        kin, ev = loop.kin, loop.ev
        sigma, J = ev.sigma[0], loop.J[0]
        p = point.position(kin)[0]
        p_ref, dv = task.reference()
        p_ref, dv = p_ref[0], dv[0]
        qdot_cmd = resolver.pinv(J) @ controller.command(p, p_ref, dv)  # b_c = 0, (ii)
        rec["t"][k], rec["lam"][k], rec["q"][k], rec["p"][k], rec["p_ref"][k] = k * Ts, task.lam[0], loop.q[0], p, p_ref
        rec["sigma"][k], rec["drive"][k] = sigma, ev.grad[0] @ qdot_cmd
        done = task.lam[0] >= sc.reference.lambda_end
        if done:  # the last state, through the supervisor once more (not stepped)
            t0 = time.perf_counter_ns()
            loop.filter(loop.state(), qdot_cmd[None])
            rec["sup_ns"][k] = time.perf_counter_ns() - t0
        else:
            rec["sup_ns"][k] = loop.run(qdot_cmd[None], 1, cap).filter_ns
        if sup is None:  # no filter: phi of eq. (39) with the command, for comparison
            rec["phi"][k] = sigma + sc.constraints.K * (rec["drive"][k] + ev.dsdt[0])
        else:  # the sample's figures, straight from the supervisor's arrays (robot 0 of its batch of one)
            rec["phi"][k], rec["active"][k], rec["f_ar"][k] = sup.phi[0], sup.active[0], sup.f_used[0]
            b = sup.b_sm[0]
            rec["b_norm"][k] = math.sqrt(float(b @ b))
            rec["u_lower"][k], rec["sv_min"][k], rec["blocked"][k] = sup.u_lower[0], sup.sv_min[0], sup.stop[0] > 0
            rec["unsupervised"][k] = sup.unsupervised[0]
            rec["fallback"][k] = sup.fallback[0]
        k += 1
        if done:
            completed = True
            break
    wall = time.perf_counter() - start
    data = {key: v[:k] for key, v in rec.items()}
    return Trace(sc, filter, law_name if filter != "none" else "none", completed=completed, wall_s=wall, **data)
