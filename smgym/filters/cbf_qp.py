"""A control-barrier-function (velocity-damper) QP as a filter: the strongest modern rival of the supervisor.

Every control period it solves

    min_qdot ||qdot - qdot_cmd||^2   s.t.   grad_i^T qdot + d sigma_i/dt <= -sigma_i / K_i   (every constraint i)
                                            -v_max <= qdot <= v_max

with the scenario's K (the same approach parameters as the sliding-mode supervisor, eq. 39) and joint speed
limits. The task (the task velocity J qdot_cmd the command asks for) enters in one of three forms:

    "equality"  J qdot = J qdot_cmd as equality rows (the QP may only use the null space, like the supervisor);
    "penalty"   task_weight ||J (qdot - qdot_cmd)||^2 added to the cost (H = I + w J^T J);
    "none"      no task: a joint-space filter (for RL policies).

A row whose constraint is already violated (sigma > 0) is kept: it then asks d sigma/dt <= -sigma/K < 0, i.e.
it drives the arm back inside. When the QP is infeasible the filter falls back: "stop" returns qdot = 0 (and
time-scale 0); "soft-task" (meaningful for the "equality" form) retries with the penalty form and stops only if
that is infeasible too (for "penalty" and "none" the retry would be the same QP, so it stops at once). With
``actuation="limited"`` a stop cannot be had at once either (the joints brake at their limits), so instead of a
stop the filter takes the velocity within reach that violates the rows least: the rows made soft (daqp's soft
constraints, slack s_i >= 0 at the cost s_i^2 / 1e-9, the box kept hard), min ||qdot - qdot_cmd||^2 + 1e9 ||s||^2.

Solver. The default is daqp (a dual active-set solver) through one reused ``daqp.Model`` per QP form, updated
in place every period (``Model.update(f, A, bupper, blower)``; H only in the penalty form). Measured with
``benchmarks/qp_solvers.py`` on the iiwa scenario (7 variables, 27 constraint rows, 3 task rows), a filter call
that reaches the solver takes (median) 12.8 / 14.1 / 16.2 us with daqp against 18.6 / 21.3 / 21.3 us with
quadprog for the none / equality / penalty forms, i.e. daqp is 1.3-1.5x faster in every form, so it is the
default; quadprog (optional, ``pip install quadprog``) is there for comparison.

Actuation. With ``actuation="limited"`` the QP knows what the sliding-mode filter knows: the simple bounds become
the velocities the joints can reach this period, max(-v_max, q_dot_prev - a_max dt) <= q_dot <= min(v_max,
q_dot_prev + a_max dt) (``smgym.control.actuation.RateLimiter``), and each row's K is the braking-aware
``braking_K`` at the current velocity (sent or measured, whichever runs on further), so a row is approached no
faster than it can be braked; a stop brakes at the limits; the time-scale is ``task_progress`` of the output, so
the reference waits for the arm, as with the sliding-mode filter.

Shortcut: the unconstrained minimiser of every form is qdot_cmd itself, so when qdot_cmd already satisfies every
row (one 27x7 product) it is the exact solution and is returned as is, without calling the solver.
"""

from __future__ import annotations

import math

import numpy as np

from ..constraints import HalfSpace, JointRange, Sphere
from ..control.actuation import ACTUATION, BRAKE_SHARE, RateLimiter, braking_K
from .base import ArmState, Filter, task_progress

TASKS = ("equality", "penalty", "none")
SOLVERS = ("daqp", "quadprog")
FALLBACKS = ("stop", "soft-task")
ACTIVE_TOL = 1e-9  # a row counts as active when its slack at the solution is below this
_DAQP_SOFT = 8  # daqp's constraint sense bit: a soft row

_DAQP_STATUS = {1: "optimal", 2: "soft-optimal", -1: "infeasible", -2: "cycling", -3: "unbounded",
                -4: "iteration-limit", -5: "nonconvex", -6: "overdetermined-initial-set"}


def rate_bound(scenario) -> np.ndarray:
    """An upper bound (N,) on |d sigma_i / dt| over every configuration and every |qdot_j| <= v_max_j.

    The Jacobian column k of a point on link l is z_k x (p - o_k) (k <= l), whose norm is at most |p - o_k| <=
    |p - o_l| + sum_{i=k+1..l} |o_i - o_{i-1}|: every term is the length of a rigid offset, the same at every
    configuration (read once at q0). A plane's normal is a unit vector (|d sigma/dp| = 1), a sphere's or
    circle's sigma = +-(1 - |d|/R) has |d sigma/dp| <= 1/R; a joint range has |d sigma/dq_j| = 1/half_range.
    A moving anchor adds at most (|v| + |A| |omega|) |d sigma/dp|. Constraint kinds not listed get inf.
    """
    robot, cset = scenario.robot, scenario.constraints
    v = np.asarray(robot.limits.velocity, dtype=float)
    kin = robot.forward(np.asarray(scenario.q0, dtype=float))
    origins = kin.frames[:, :3, 3]  # frames 0..n; frame k sits on joint k
    step = np.linalg.norm(np.diff(origins, axis=0), axis=1)  # |o_k - o_{k-1}|, k = 1..n (constant)
    out = np.full(cset.size, np.inf)
    start = 0
    for g in cset.groups:
        rows = slice(start, start + len(g))
        start += len(g)
        if isinstance(g, JointRange):
            cols = np.array([robot.joint_index(j) for j in g.joints], dtype=int)
            out[rows] = v[cols] / g.half_range
            continue
        if isinstance(g, HalfSpace):
            scale = np.ones(len(g))
        elif isinstance(g, Sphere):
            scale = 1.0 / g.radius
        else:
            continue
        speeds = np.empty(len(g))
        for r, name in enumerate(g.points):
            i = robot.point_index(name)
            link = robot.points[i].link
            if link == 0:
                speeds[r] = 0.0
                continue
            tip = float(np.linalg.norm(kin.points[i] - origins[link]))
            # reach[k-1] = |p - o_l| + sum_{i=k+1..l} |o_i - o_{i-1}| for joints k = 1..l
            tail = np.concatenate([np.cumsum(step[1:link][::-1])[::-1], [0.0]])
            speeds[r] = float(np.dot(tip + tail, v[:link]))
        motion = g.motion
        anchor = np.linalg.norm(motion.velocity, axis=1) + np.linalg.norm(motion.amplitude, axis=1) * np.abs(
            motion.omega)
        out[rows] = scale * (speeds + anchor)
    return out


class _Form:
    """One QP form (its arrays, preallocated once) and its solver state. With ``soft_rows`` (daqp only) the
    constraint rows are soft: the least-violation form, always feasible while the box is not empty.

    daqp layout: the first n entries of bupper/blower are the simple bounds +-v_max, then N constraint rows,
    then m equality rows (sense 5). quadprog gets the same data as C^T x >= b with the equality rows first.
    """

    def __init__(self, n: int, N: int, m_eq: int, vmax: np.ndarray, penalty: bool, solver: str,
                 soft_rows: bool = False):
        self.n, self.N, self.m_eq, self.penalty, self.solver = n, N, m_eq, penalty, solver
        self.H = np.eye(n)
        self.f = np.zeros(n)
        self.A = np.zeros((N + m_eq, n))
        self.bu = np.zeros(n + N + m_eq)
        self.bl = np.zeros(n + N + m_eq)
        self.bu[:n], self.bl[:n] = vmax, -vmax
        self.bl[n:n + N] = -np.inf
        self.sense = np.zeros(n + N + m_eq, dtype=np.int32)
        self.sense[n + N:] = 5
        self.settings = {"primal_tol": 1e-10}
        if soft_rows:  # daqp's soft rows: each may give by a slack s_i >= 0 at the cost s_i^2 / rho_soft, which
            self.sense[n:n + N] = _DAQP_SOFT  # outweighs the distance to the command by far
            self.settings["rho_soft"] = 1e-9
        self.rhs = self.bu[n:n + N]  # view: -sigma/K - d sigma/dt
        self.G = self.A[:N]  # view: the constraint gradients
        self.Aeq = self.A[N:]
        self.model = None
        self.warm = False  # the model's last solve succeeded: keep its active set as the warm start
        if solver == "quadprog":
            self.Ct = np.zeros((m_eq + N + 2 * n, n))
            self.Ct[m_eq + N:m_eq + N + n] = np.eye(n)
            self.Ct[m_eq + N + n:] = -np.eye(n)
            self.b = np.zeros(m_eq + N + 2 * n)
            self.b[m_eq + N:] = -np.concatenate([vmax, vmax])
            self.a = np.zeros(n)

    def set_box(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """The simple bounds lo <= q_dot <= hi (n,) rad/s (default +-v_max)."""
        n = self.n
        self.bu[:n], self.bl[:n] = hi, lo
        if self.solver == "quadprog":
            k = self.m_eq + self.N
            self.b[k:k + n] = lo
            np.negative(hi, out=self.b[k + n:])

    def solve(self, qdot_cmd: np.ndarray, J: np.ndarray, w: float):
        """Solve with the rows already in G, rhs and Aeq (and bu/bl of the equality rows). (x or None, status).
        The penalty form's H = I + w J^T J is rebuilt from this period's J."""
        n, N, m_eq = self.n, self.N, self.m_eq
        if self.penalty:
            H = self.H
            np.dot(J.T, J, out=H)
            H *= w
            H.flat[:: n + 1] += 1.0
        np.dot(self.H, qdot_cmd, out=self.f)
        if self.solver == "daqp":
            self.f *= -1.0
            model = self.model
            if model is None:
                import daqp

                model = self.model = daqp.Model()
                model.settings = self.settings
                model.setup(self.H, self.f, self.A, self.bu, self.bl, self.sense)
            elif self.warm:
                model.update(H=self.H if self.penalty else None, f=self.f, A=self.A, bupper=self.bu, blower=self.bl)
            else:  # after a failure: start again from the cold active set
                model.update(H=self.H if self.penalty else None, f=self.f, A=self.A, bupper=self.bu, blower=self.bl,
                             sense=self.sense)
            x, _, flag, _ = model.solve()
            self.warm = flag > 0
            return (x if flag > 0 else None), _DAQP_STATUS.get(flag, f"daqp-{flag}")
        import quadprog

        Ct, b = self.Ct, self.b
        if m_eq:
            Ct[:m_eq] = self.Aeq
            b[:m_eq] = self.bu[n + N:]
        np.negative(self.G, out=Ct[m_eq:m_eq + N])
        np.negative(self.rhs, out=b[m_eq:m_eq + N])
        try:
            x = quadprog.solve_qp(self.H, self.f, Ct.T, b, m_eq)[0]
        except ValueError as e:
            return None, "infeasible" if "inconsistent" in str(e) else f"quadprog: {e}"
        return x, "optimal"


class CBFQPFilter(Filter):
    """The CBF / velocity-damper QP filter for a scenario's constraints (see the module docstring).

    Args:
        scenario: the scenario (robot speed limits, constraints with their K, task dimension, Ts).
        task: "equality", "penalty" or "none".
        task_weight: w of the penalty form (> 0; also used by the "soft-task" fallback).
        solver: "daqp" (default, measured fastest) or "quadprog" (needs ``pip install quadprog``).
        actuation: "ideal" (default) or "limited" (see the module docstring); an environment passes its own.
        brake_share: with "limited", the share of the joints' braking the braking-aware K counts on.
        fallback: "soft-task" (default) or "stop" when the QP is infeasible. With the equality form, "stop" can
            deadlock a tracking task: the stop freezes the reference (time-scale 0), so the next period poses the
            same infeasible QP (Puma560-Track stops at its first period for good).

    Attributes:
        interventions: calls whose output differed from the command.
        infeasible: calls whose QP (first form) was infeasible, i.e. that fell back.
        stops: calls where no form was feasible: they returned qdot = 0 (ideal) or the least-violation velocity
            within reach (limited).
        chattering_bound: Ts * rate_bound(scenario) (N,). The QP enforces sigma_dot <= -sigma/K at the start of
            each period, which keeps sigma <= 0 in continuous time. In discrete time the velocity is held for
            Ts, so from sigma_k <= 0 the next sample can overshoot by at most Ts * max|sigma_dot|; max|sigma_dot|
            is bounded per row, over every configuration and every |qdot| <= v_max, by ``rate_bound`` (the sum
            over joints of rigid lever arms times v_max_j times |d sigma/dp|; tighter than, and implied by,
            |grad_i| |v_max|). From 0 < sigma_k <= bound the row asks a first-order decrease sigma_k Ts/K, which
            outweighs the second-order term when Ts is small, so the bound is kept. It is conservative (the true
            overshoot is second order in Ts). It promises nothing for rows the filter may stop on infeasibly
            (stop keeps static constraints where they are).
    """

    name = "cbf-qp"

    def __init__(self, scenario, *, task: str = "equality", task_weight: float = 1e3, solver: str = "daqp",
                 fallback: str = "soft-task", actuation: str = "ideal", brake_share: float = BRAKE_SHARE):
        sc = scenario
        super().__init__(sc.robot.n, sc.constraints.size)
        if task not in TASKS:
            raise ValueError(f"unknown task form {task!r}; valid task forms are {list(TASKS)}")
        if solver not in SOLVERS:
            raise ValueError(f"unknown solver {solver!r}; valid solvers are {list(SOLVERS)}")
        if fallback not in FALLBACKS:
            raise ValueError(f"unknown fallback {fallback!r}; valid fallbacks are {list(FALLBACKS)}")
        if actuation not in ACTUATION:
            raise ValueError(f"unknown actuation {actuation!r}; valid ones are {list(ACTUATION)}")
        if not (isinstance(brake_share, (int, float)) and 0.0 < brake_share <= 1.0):
            raise ValueError(f"brake_share must be in (0, 1], got {brake_share!r}")
        try:
            w = float(task_weight)
        except (TypeError, ValueError):
            raise ValueError(f"task_weight must be a positive number, got {task_weight!r}") from None
        if not (w > 0.0 and math.isfinite(w)):
            raise ValueError(f"task_weight must be a positive finite number, got {task_weight!r}")
        if solver == "quadprog":
            try:
                import quadprog  # noqa: F401
            except ImportError:
                raise ImportError("solver='quadprog' needs the quadprog package: pip install quadprog") from None
        else:
            import daqp  # noqa: F401  (a declared dependency; fail here, not in the control loop)
        vmax = np.asarray(sc.robot.limits.velocity, dtype=float)
        if vmax.shape != (self.n,) or not np.all(np.isfinite(vmax)) or np.any(vmax <= 0):
            raise ValueError(f"the scenario's joint speed limits must be finite and positive, got {vmax.tolist()}")
        self.task, self.task_weight, self.solver, self.fallback = task, w, solver, fallback
        self.names = sc.constraints.names
        self.m = sc.task.m
        self.vmax = vmax
        self.Ts = float(sc.Ts)
        self.actuation, self.brake_share = actuation, float(brake_share)
        self._K = np.asarray(sc.constraints.K, dtype=float)
        self._neg_inv_K = -1.0 / self._K
        self.limiter = RateLimiter(vmax, sc.robot.limits.acceleration, sc.Ts) if actuation == "limited" else None
        self.chattering_bound = self.Ts * rate_bound(sc)
        N = self.N
        self._forms = {}
        self._primary = self._form(task)
        self._soft = self._form("penalty") if (fallback == "soft-task" and task == "equality") else None
        self._least = None
        if actuation == "limited" and solver == "daqp":
            self._least = self._forms["least-violation"] = _Form(self.n, N, 0, vmax, False, solver, soft_rows=True)
        self._rhs = np.empty(N)
        self._slack = np.empty(N)
        self.reset()

    def _form(self, task: str) -> _Form:
        if task not in self._forms:
            m_eq = self.m if task == "equality" else 0
            self._forms[task] = _Form(self.n, self.N, m_eq, self.vmax, task == "penalty", self.solver)
        return self._forms[task]

    def reset(self) -> None:
        self.interventions = 0
        self.infeasible = 0
        self.stops = 0
        self.calls = 0
        self.status = "none"
        self._last = None  # (form, x) of the last solve, for the active set in diagnostics
        if self.limiter is not None:
            self.limiter.reset()

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, float]:
        self.calls += 1
        rhs = self._rhs
        grad = state.grad
        lim = self.limiter
        if lim is None:
            np.multiply(state.sigma, self._neg_inv_K, out=rhs)
            np.subtract(rhs, state.dsdt, out=rhs)
            if (np.dot(grad, qdot_cmd) <= rhs).all() and (np.abs(qdot_cmd) <= self.vmax).all():
                self.status = "unconstrained"  # the unconstrained minimiser is feasible: it is the solution
                self._last = None
                return qdot_cmd, 1.0
        else:  # the braking-aware K at the current rate; the box of the velocities the joints can reach
            lim.measured(state.qdot)
            sdot = np.maximum(grad @ lim.last, grad @ lim.actual)  # sent or measured: the arm may lag behind
            sdot += state.dsdt
            K = braking_K(self._K, sdot, lim.stopping_distance(grad, lim.last, self.brake_share, lim.actual), out=rhs)
            np.divide(state.sigma, K, out=rhs)
            rhs *= -1.0
            lo, hi = lim.box()
            np.subtract(rhs, state.dsdt, out=rhs)
            # without task rows (H = I) the minimiser over the box alone is the command clipped into it, per joint:
            # when that keeps every row it is the solution (the command itself, when it is inside the box)
            near = np.minimum(np.maximum(qdot_cmd, lo), hi) if self.task == "none" else qdot_cmd
            if (np.dot(grad, near) <= rhs).all() and ((near >= lo) & (near <= hi)).all():
                clipped = bool((near != qdot_cmd).any())
                self.status = "clipped" if clipped else "unconstrained"
                self.interventions += clipped
                self._last = None
                lim.commit(near)  # within reach already
                return near, task_progress(state.J, near, qdot_cmd, 1.0)
            for form in self._forms.values():  # the solver is needed: the box of this period
                form.set_box(lo, hi)
        J = state.J
        form = self._primary
        x, status = self._load_and_solve(form, grad, J, qdot_cmd)
        if x is None:
            self.infeasible += 1
            if self._soft is not None:
                form = self._soft
                x, soft_status = self._load_and_solve(form, grad, J, qdot_cmd)
                status = f"{status}; soft-task {soft_status}"
        self.status = status
        if x is None:
            self.stops += 1
            self.interventions += 1
            self._last = None
            if lim is None:
                return np.zeros(self.n), 0.0
            # limited: no velocity within reach keeps every row (a stop would only slow to 0 at the joints'
            # braking, and may run another row over): the velocity within reach that violates the rows least
            if self._least is not None:
                x, least_status = self._load_and_solve(self._least, grad, J, qdot_cmd)
                self.status = f"{status}; least-violation {least_status}"
                if x is not None:
                    return self._commit(x, J, qdot_cmd, 0.0)
            worst = int(np.argmax(grad @ lim.last - rhs))  # quadprog has no soft rows: brake the worst row
            return self._commit(-1e9 * grad[worst], J, qdot_cmd, 0.0)
        self._last = (form, x)
        scale = 1.0
        if lim is not None:
            x, scale = self._commit(x, J, qdot_cmd, 1.0)
        if not np.array_equal(x, qdot_cmd):
            self.interventions += 1
        return x, scale

    def _commit(self, qdot: np.ndarray, J: np.ndarray, qdot_cmd: np.ndarray, scale: float) -> tuple[np.ndarray, float]:
        """With limits: ``qdot`` within reach (a new array; also the solver's round-off clipped), committed, and its
        ``task_progress`` as the task time-scale."""
        qdot = self.limiter.reachable(qdot)
        self.limiter.commit(qdot)
        return qdot, task_progress(J, qdot, qdot_cmd, scale)

    def _load_and_solve(self, form: _Form, grad, J, qdot_cmd):
        np.copyto(form.G, grad)
        np.copyto(form.rhs, self._rhs)
        if form.m_eq:
            np.copyto(form.Aeq, J)
            target = form.bu[self.n + self.N:]
            np.dot(J, qdot_cmd, out=target)
            form.bl[self.n + self.N:] = target
        return form.solve(qdot_cmd, J, self.task_weight)

    def active(self) -> list[str]:
        """Names of the constraints whose row is active (slack <= 1e-9) at the last solution."""
        if self._last is None:
            return []
        form, x = self._last
        slack = np.subtract(form.rhs, np.dot(form.G, x), out=self._slack)
        return [self.names[i] for i in np.flatnonzero(slack <= ACTIVE_TOL)]

    def diagnostics(self) -> dict:
        return {
            "name": self.name,
            "task": self.task,
            "active": self.active(),
            "infeasible": self.infeasible,
            "stops": self.stops,
            "solver": self.solver,
            "status": self.status,
            "interventions": self.interventions,
        }
