"""Constraints sigma(q, t) <= 0 (eq. 11), their gradients and their explicit time derivatives, all at once.

A constraint kind is one small class holding k constraints of that kind as arrays. ``ConstraintSet`` merges
the constraints of each kind into one instance and evaluates the kinds one after the other, each in one compiled
loop over its rows (``smgym.constraints.kernels``, ``smgym.constraints.distance_kernels``). The same call
evaluates one arm or B arms at once (a KinState with a leading robot axis): no Python loop over constraints or
robots.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from .._checks import positive
from ..robots.chain import KinState, SerialChain


class Evaluation:
    """All constraints at one instant (of one arm, or with a leading axis of B arms).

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


def batch_views(kin: KinState, t, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray):
    """A kind's arguments with a leading robot axis: (points (B, P, 3), jacobians (B, P, 3, n), q (B, n), t (B,),
    sigma (B, k), grad (B, k, n), dsdt (B, k)), views of a single arm's arrays as a batch of one."""
    if kin.q.ndim == 2:
        return kin.points, kin.jacobians, kin.q, np.asarray(t, dtype=float), sigma, grad, dsdt
    return (kin.points[None], kin.jacobians[None], kin.q[None], np.asarray([t], dtype=float), sigma[None],
            grad[None], dsdt[None])


class Constraint:
    """Base of the constraint kinds: k constraints of one kind, with names and approach parameters K.

    A kind implements ``evaluate``. One that sets ``batched = True`` takes a KinState with a leading robot axis as
    well (``batch_views``); the others are evaluated robot by robot in a batch.
    """

    kind: ClassVar[str] = "constraint"
    batched: ClassVar[bool] = False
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

    def evaluate(self, kin: KinState, t, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray) -> None:
        """Write sigma (k,), gradients (k, n) and d sigma/dt (k,) into the given views (after ``bind``). A kind that
        is not ``batched`` gets grad and dsdt zeroed (one whose constraints do not move may leave dsdt alone); a
        ``batched`` one writes every entry.

        A ``batched`` kind also takes kin with a leading robot axis B, t (B,) s and views sigma (B, k), grad (B, k, n)
        and dsdt (B, k).
        """
        raise NotImplementedError(f"{type(self).__name__} does not implement evaluate")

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

    def evaluate(self, kin: KinState, t=0.0) -> Evaluation:
        """sigma (N,), gradients (N, n) and d sigma/dt (N,) at ``kin`` and time ``t`` (s), in fresh arrays.

        With a batched ``kin`` (``SerialChain.forward_batch``: a leading axis of B robots) and ``t`` a time or B
        times: sigma (B, N), grad (B, N, n), dsdt (B, N). Kinds that are not ``batched`` are evaluated robot by robot.
        """
        N, n = self.size, self.robot.n
        if kin.q.ndim == 1:
            sigma, grad, dsdt = np.empty(N), np.empty((N, n)), np.empty(N)
            for g, s in zip(self.groups, self.slices):
                if not g.batched:  # (a kind of one's own gets its gradient and d sigma/dt zeroed)
                    grad[s], dsdt[s] = 0.0, 0.0
                g.evaluate(kin, t, sigma[s], grad[s], dsdt[s])
            return Evaluation(sigma, grad, dsdt)
        B = kin.q.shape[0]
        if not (isinstance(t, np.ndarray) and t.shape == (B,) and t.dtype == np.float64):
            t = np.full(B, float(t)) if np.ndim(t) == 0 else np.asarray(t, dtype=float).reshape(B)
        sigma, grad, dsdt = np.empty((B, N)), np.empty((B, N, n)), np.empty((B, N))
        for g, s in zip(self.groups, self.slices):
            if g.batched:
                g.evaluate(kin, t, sigma[:, s], grad[:, s], dsdt[:, s])
                continue
            grad[:, s], dsdt[:, s] = 0.0, 0.0
            for b in range(B):
                one = KinState(kin.q[b], kin.frames[b], kin.points[b], kin.jacobians[b])
                g.evaluate(one, float(t[b]), sigma[b, s], grad[b, s], dsdt[b, s])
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
