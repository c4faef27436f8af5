"""Constraints sigma(q, t) <= 0 (eq. 11), their gradients and their explicit time derivatives, all at once.

A constraint kind is one small class holding k constraints of that kind as arrays. ``ConstraintSet`` merges
the constraints of each kind into one instance and compiles all kinds into one ``Plan``: every built-in kind
is an affine map of the points and joint positions followed by a few elementwise operations, so one step is
one product for every row's affine part, the kinds' elementwise operations, and one product for every row's
gradient: no Python loop over constraints, and about a dozen numpy calls in all.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import ClassVar

import numpy as np

from .._checks import positive
from ..robots.chain import KinState, SerialChain


class Evaluation:
    """All constraints at one instant.

    Attributes:
        sigma: values sigma_i, shape (N,) (<= 0 when fulfilled).
        grad: gradients nabla sigma_i with respect to q, one per row, shape (N, n).
        dsdt: explicit time derivatives d sigma_i / d t (moving constraints, Sec. 4.6), shape (N,) 1/s.
    """

    __slots__ = ("sigma", "grad", "dsdt")

    def __init__(self, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray):
        self.sigma = sigma
        self.grad = grad
        self.dsdt = dsdt


#: a kind's per-step work, called with the time t (s) after the affine part; None when it has none
Step = Callable[[float], None]


class Plan:
    """The arrays of one ``ConstraintSet`` evaluation, which compiled kinds fill once and then work in.

    With x = [p (3P: the characteristic points' coordinates, point i at columns 3i..3i+2), q (n), 1]:

        y = L x               (N + A,): the N constraint rows, then A auxiliary rows for the kinds' use
        (each kind's step)    turns its rows of y into sigma and rewrites its non-constant rows of W
        grad = W [J; U]       (N, n): J (3P, n) the point Jacobians, U (E, n) constant rows kinds append

    so a half-space (sigma = n^T p - c, grad = n^T J) is all in L and W and has no step.

    Attributes (all zero until the kinds fill them):
        L: (N + A, 3P + n + 1), y: (N + A,), sigma: y[:N], W: (N, 3P + E) and W_flat its flat view,
        JU: (3P + E, n) holding U in rows 3P.., dsdt: (N,) d sigma/dt (only moving kinds write it).
        one: the column of L multiplying 1; point_cols(i) and q_col(j) give the others.
    """

    def __init__(self, robot: SerialChain, N: int, A: int, E: int):
        P, n = len(robot.points), robot.n
        self.P, self.n = P, n
        self.x = np.zeros(3 * P + n + 1)
        self.x[-1] = 1.0
        self.points = self.x[: 3 * P].reshape(P, 3)
        self.q = self.x[3 * P : 3 * P + n]
        self.one = 3 * P + n
        self.L = np.zeros((N + A, 3 * P + n + 1))
        self.y = np.zeros(N + A)
        self.sigma = self.y[:N]
        self.W = np.zeros((N, 3 * P + E))
        self.W_flat = self.W.reshape(-1)
        self.JU = np.zeros((3 * P + E, n))
        self.J = self.JU[: 3 * P].reshape(P, 3, n)
        self.dsdt = np.zeros(N)
        # set by the kinds while they compile
        self.uses_points = False  # copy the points into x and the Jacobians into JU
        self.uses_q = False  # copy q into x
        self.moving = False  # some rows have d sigma/dt != 0

    def point_cols(self, i: np.ndarray) -> np.ndarray:
        """Columns of x (and of W) holding the coordinates of points ``i`` (k,): shape (k, 3)."""
        return 3 * np.asarray(i)[:, None] + np.arange(3)

    def q_col(self, j: np.ndarray) -> np.ndarray:
        """Columns of x holding joints ``j``."""
        return 3 * self.P + np.asarray(j)


class Constraint:
    """Base of the constraint kinds: k constraints of one kind, with names and approach parameters K.

    A kind implements either ``compile`` (fast: it becomes part of its set's ``Plan``) or ``evaluate``.
    """

    kind: ClassVar[str] = "constraint"
    #: per-row array attributes, concatenated by ``concat``
    _rows: ClassVar[tuple[str, ...]] = ()

    def __init__(self, names: Sequence[str], K: float | Sequence[float] | None):
        self.names = tuple(names)
        k = len(self.names)
        if K is None:
            self.K = np.full(k, np.nan)  # filled by the set's default
        else:
            arr = np.broadcast_to(np.asarray(K, dtype=float), (k,)).copy()
            for name, v in zip(self.names, arr):
                positive(f"K of constraint {name!r}", v)
            self.K = arr

    def __len__(self) -> int:
        return len(self.names)

    def bind(self, robot: SerialChain) -> None:
        """Resolve point and joint names against ``robot`` (called once by ``ConstraintSet``)."""
        self._robot = robot
        self._solo: ConstraintSet | None = None

    def layout(self) -> tuple[int, int]:
        """(A, E) for ``compile``: how many auxiliary rows of y and rows of U this kind needs (after ``bind``)."""
        return 0, 0

    def compile(self, plan: Plan, span: slice, aux: slice, extra: slice) -> Step | None:
        """Fill this kind's rows ``span`` of ``plan``'s L, W and sigma (once per set, after ``bind``).

        ``aux`` are its auxiliary rows of L and y, ``extra`` its rows of JU (the U part; the same columns of W),
        as many as ``layout`` asked for. Returns the per-step work, or None when the affine part is all.
        """
        raise NotImplementedError

    def evaluate(self, kin: KinState, t: float, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray) -> None:
        """Write sigma (k,), gradients (k, n) and d sigma/dt (k,) into the given views (after ``bind``).

        ``dsdt`` arrives zeroed: a kind whose constraints do not move leaves it alone. A kind that compiles is
        evaluated here through a set of its own; one that does not must override this.
        """
        if type(self).compile is Constraint.compile:
            raise NotImplementedError(f"{type(self).__name__} implements neither compile nor evaluate")
        if self._solo is None:
            self._solo = ConstraintSet(self._robot, [self])
        ev = self._solo.evaluate(kin, t)
        sigma[:], grad[:], dsdt[:] = ev.sigma, ev.grad, ev.dsdt

    @classmethod
    def concat(cls, items: Sequence[Constraint]) -> Constraint:
        """One instance holding the constraints of ``items`` (all of this kind), in order."""
        out = copy.copy(items[0])
        out.names = tuple(n for i in items for n in i.names)
        out.K = np.concatenate([i.K for i in items])
        for f in cls._rows:
            setattr(out, f, np.concatenate([getattr(i, f) for i in items]))
        return out


def rows(name: str, value, count: int, width: int | None = None) -> np.ndarray:
    """Broadcast a shared or per-row parameter to ``count`` rows (shape (count,) or (count, width))."""
    a = np.asarray(value, dtype=float)
    shape = (count,) if width is None else (count, width)
    try:
        out = np.broadcast_to(a, shape).copy()
    except ValueError:
        raise ValueError(f"{name} must broadcast to shape {shape}, got shape {a.shape}") from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out


def default_names(label: str, targets: Sequence[str | int], names: Sequence[str] | None) -> tuple[str, ...]:
    if names is None:
        return tuple(f"{label}[{t}]" for t in targets)
    names = tuple(names)
    if len(names) != len(targets):
        raise ValueError(f"{label}: {len(targets)} targets but {len(names)} names {list(names)}")
    return names


class ConstraintSet:
    """All of a scenario's constraints, in a fixed order, evaluated together.

    Args:
        robot: the chain whose points and joints the constraints name.
        constraints: constraint instances of any kinds.
        default_K: approach parameter (s) for constraints that do not set their own (eq. 39).
    """

    def __init__(self, robot: SerialChain, constraints: Sequence[Constraint], default_K: float = 0.1):
        default_K = positive("default K", default_K)
        order: list[type] = []
        by_kind: dict[type, list[Constraint]] = {}
        for c in constraints:
            if type(c) not in by_kind:
                order.append(type(c))
                by_kind[type(c)] = []
            by_kind[type(c)].append(c)
        self.robot = robot
        self.groups: list[Constraint] = []
        self.slices: list[slice] = []  # rows of each group (kind) in the set
        start = 0
        for kind in order:
            group = kind.concat(by_kind[kind])
            group.bind(robot)
            self.groups.append(group)
            self.slices.append(slice(start, start + len(group)))
            start += len(group)
        self.names: tuple[str, ...] = tuple(n for g in self.groups for n in g.names)
        if len(set(self.names)) != len(self.names):
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"constraint names must be distinct; repeated: {dup}")
        K = np.concatenate([g.K for g in self.groups]) if self.groups else np.zeros(0)
        self.K = np.where(np.isnan(K), default_K, K)
        self.size = len(self.names)
        self._compile()

    def _compile(self) -> None:
        """Build the plan: every compiling kind fills its rows; the others are evaluated after it, by slices."""
        compiled = [type(g).compile is not Constraint.compile for g in self.groups]
        sizes = [g.layout() if c else (0, 0) for g, c in zip(self.groups, compiled)]
        plan = Plan(self.robot, self.size, sum(a for a, _ in sizes), sum(e for _, e in sizes))
        self._steps: list[Step] = []
        self._others: list[tuple[Constraint, slice]] = []
        a0 = e0 = 0
        for g, s, c, (a, e) in zip(self.groups, self.slices, compiled, sizes):
            if not c:
                self._others.append((g, s))
                continue
            aux = slice(self.size + a0, self.size + a0 + a)  # rows of L and y
            extra = slice(3 * plan.P + e0, 3 * plan.P + e0 + e)  # rows of JU, columns of W
            a0, e0 = a0 + a, e0 + e
            step = g.compile(plan, s, aux, extra)
            if step is not None:
                self._steps.append(step)
        self._plan = plan
        # grad = W [J; U]: with no U rows [J; U] is the Jacobians themselves, with no point rows it is U alone
        self._copy_J = plan.uses_points and plan.JU.shape[0] > 3 * plan.P
        self._W_U = plan.W[:, 3 * plan.P :], plan.JU[3 * plan.P :]

    def __getstate__(self) -> dict:
        # the plan is views and closures over its own arrays: rebuild it rather than copy or pickle it
        state = self.__dict__.copy()
        for key in ("_plan", "_steps", "_others", "_copy_J", "_W_U"):
            del state[key]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._compile()

    def evaluate(self, kin: KinState, t: float = 0.0) -> Evaluation:
        """sigma (N,), gradients (N, n) and d sigma/dt (N,) at ``kin`` and time ``t`` (s).

        The returned arrays are fresh (an Evaluation kept from an earlier step stays valid); the work goes through
        the set's scratch arrays, so one set must not be evaluated from two threads at once.
        """
        plan = self._plan
        if plan.uses_points:
            np.copyto(plan.points, kin.points)
        if plan.uses_q:
            np.copyto(plan.q, kin.q)
        np.dot(plan.L, plan.x, out=plan.y)  # every row's affine part
        for step in self._steps:
            step(t)
        if self._copy_J:
            np.copyto(plan.J, kin.jacobians)
            grad = np.dot(plan.W, plan.JU)
        elif plan.uses_points:
            grad = np.dot(plan.W, kin.jacobians.reshape(3 * plan.P, plan.n))
        else:
            grad = np.dot(*self._W_U)
        sigma = plan.sigma.copy()
        dsdt = plan.dsdt.copy() if plan.moving else np.zeros(self.size)
        for g, s in self._others:
            g.evaluate(kin, t, sigma[s], grad[s], dsdt[s])
        return Evaluation(sigma, grad, dsdt)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"unknown constraint {name!r}; constraints are {list(self.names)}") from None

    def __len__(self) -> int:
        return self.size

    def __repr__(self) -> str:
        kinds = ", ".join(f"{g.kind}x{len(g)}" for g in self.groups)
        return f"ConstraintSet({kinds})"
