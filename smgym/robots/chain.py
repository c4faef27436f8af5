"""One serial-chain model of revolute joints: all characteristic points and their Jacobians in one pass.

Frames. Frame 0 is the base. Frame k (k = 1..n) is rigidly attached to link k and sits on joint k, with its
z axis along joint k's axis: frame_k = frame_{k-1} @ F_k @ Rz(q_k), with F_k a fixed transform.
Builders (DH, planar, URDF) whose joint axes are not z are re-expressed in this form once, at construction;
``link_frames`` returns the builder's own link frames when they are needed (tests against PyBullet).

Characteristic points (Sec. 4.5) are rigidly attached to a link at a fixed offset in that link's frame. The
Jacobian of a point on link l is column k = z_k x (p - o_k) for every joint k <= l, zero otherwise (eq. 2).

``forward`` runs once per control period, ``forward_batch`` once per period for B robots: both are one compiled
loop (``smgym.robots.kernels``); the arrays they return are always fresh.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..jit import PARALLEL
from . import kernels
from .transforms import pose, z_to

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Point:
    """A characteristic point on link ``link`` (0 = base, k = the link moved by joint k).

    ``offset`` is the point's position in that link's frame as the builder defines it (metres).
    """

    name: str
    link: int
    offset: tuple[float, float, float]


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, shape (n,) each: position (rad), speed (rad/s), effort (N m), acceleration (rad/s^2).
    inf when unknown (``acceleration`` defaults to inf: a URDF carries none)."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    acceleration: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.acceleration is None:
            object.__setattr__(self, "acceleration", np.full(np.shape(self.velocity), np.inf))

    @staticmethod
    def unknown(n: int) -> JointLimits:
        inf = np.full(n, np.inf)
        return JointLimits(-inf, inf.copy(), inf.copy(), inf.copy())


class KinState:
    """Forward kinematics at one configuration.

    Attributes:
        q: joint positions, shape (n,) rad.
        frames: world transforms of frames 0..n, shape (n + 1, 4, 4); frame k's z axis is joint k's axis.
        points: world positions of the characteristic points, shape (P, 3) m.
        jacobians: point Jacobians d p / d q, shape (P, 3, n) m/rad.
    """

    __slots__ = ("q", "frames", "points", "jacobians")

    def __init__(self, q: np.ndarray, frames: np.ndarray, points: np.ndarray, jacobians: np.ndarray):
        self.q = q
        self.frames = frames
        self.points = points
        self.jacobians = jacobians

    def jacobian_at(self, link: int, positions: np.ndarray) -> np.ndarray:
        """Jacobians, shape (k, 3, n), of world points ``positions`` (k, 3) rigidly attached to ``link``.

        This is how distance witnesses (e.g. from python-fcl) become constraint gradients.
        """
        x = np.atleast_2d(np.asarray(positions, dtype=float))
        n = self.q.shape[0]
        z = self.frames[1 : link + 1, :3, 2]
        o = self.frames[1 : link + 1, :3, 3]
        J = np.zeros((x.shape[0], 3, n))
        if link > 0:
            J[:, :, :link] = np.cross(z[None, :, :], x[:, None, :] - o[None, :, :]).transpose(0, 2, 1)
        return J


class SerialChain:
    """A serial chain of n revolute joints with named characteristic points.

    Args:
        fixed: F_k, shape (n, 4, 4): joint k's frame in frame k-1 at q_k = 0 (before joint k's rotation).
        axes: joint axes in their own frames, shape (n, 3) (need not be z; any unit vector).
        points: the characteristic points.
        base: world pose of frame 0, shape (4, 4).
        tool: the tool (tracking-point) frame in frame n, shape (4, 4); used by ``link_end``.
        joint_names: n names (default q1..qn).
        limits: joint limits (default unknown).
        name: a label.

    The kinematic data (fixed, axes, points, base) are read once, here: change them by building a new chain.
    """

    def __init__(
        self,
        fixed: np.ndarray,
        axes: np.ndarray,
        points: Sequence[Point],
        *,
        base: np.ndarray | None = None,
        tool: np.ndarray | None = None,
        joint_names: Sequence[str] | None = None,
        limits: JointLimits | None = None,
        name: str = "chain",
    ):
        fixed = np.asarray(fixed, dtype=float)
        axes = np.asarray(axes, dtype=float)
        n = fixed.shape[0]
        if fixed.shape != (n, 4, 4) or axes.shape != (n, 3) or n == 0:
            raise ValueError(f"fixed must be (n, 4, 4) and axes (n, 3) with n >= 1, got {fixed.shape}, {axes.shape}")
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError(f"joint axes must be non-zero, got norms {norms}")
        self.name = name
        self.n = n
        self.fixed = fixed.copy()
        self.axes = axes / norms[:, None]
        self.base = np.eye(4) if base is None else np.asarray(base, dtype=float).copy()
        self.tool = np.eye(4) if tool is None else np.asarray(tool, dtype=float).copy()
        self.joint_names = tuple(joint_names) if joint_names is not None else tuple(f"q{k + 1}" for k in range(n))
        if len(self.joint_names) != n or len(set(self.joint_names)) != n:
            raise ValueError(f"need {n} distinct joint names, got {self.joint_names}")
        self.limits = limits if limits is not None else JointLimits.unknown(n)
        self.points = tuple(points)
        self._prepare()

    # ------------------------------------------------------------------ set-up (once)
    def _prepare(self) -> None:
        n = self.n
        # Re-express every joint about its frame's z axis: frame'_k = frame_k @ A_k with A_k z = axis_k.
        align = np.stack([z_to(a) for a in self.axes])  # (n, 3, 3)
        self._align = align
        fixed_z = np.empty_like(self.fixed)
        for k in range(n):
            F = self.fixed[k].copy()
            if k > 0:
                F = pose(rotation=align[k - 1].T) @ F
            fixed_z[k] = F @ pose(rotation=align[k])
        self._fixed_z = fixed_z

        names = [p.name for p in self.points]
        if len(set(names)) != len(names):
            raise ValueError(f"characteristic point names must be distinct, got {names}")
        links = np.array([p.link for p in self.points], dtype=int)
        if np.any(links < 0) or np.any(links > n):
            raise ValueError(f"point links must be in 0..{n}, got {links.tolist()}")
        self._point_link = links
        offs = np.ones((len(self.points), 4, 1))
        for i, p in enumerate(self.points):
            off = np.asarray(p.offset, dtype=float)
            offs[i, :3, 0] = align[p.link - 1].T @ off if p.link > 0 else off
        self._point_offset = offs
        self._offset4 = np.ascontiguousarray(offs[:, :, 0])
        self._link64 = links.astype(np.int64)
        self._index = {name: i for i, name in enumerate(names)}
        self._qshape = (n,)

    # ------------------------------------------------------------------ hot path
    def forward(self, q: np.ndarray) -> KinState:
        """Frames (n + 1, 4, 4), point positions (P, 3) and point Jacobians (P, 3, n) at joint positions ``q`` (n,)
        rad: ``forward_batch`` for a batch of one (the arrays are fresh on every call)."""
        if q.__class__ is not np.ndarray or q.dtype != np.float64:
            q = np.asarray(q, dtype=float)
        if q.shape != self._qshape:
            raise ValueError(f"q must have shape ({self.n},), got {np.shape(q)}")
        n, P = self.n, len(self.points)
        frames, points, jac = np.empty((1, n + 1, 4, 4)), np.empty((1, P, 3)), np.empty((1, P, 3, n))
        kernels.forward(np.ascontiguousarray(q).reshape(1, n), self.base, self._fixed_z, self._link64,
                        self._offset4, frames, points, jac)
        return KinState(q, frames[0], points[0], jac[0])

    def forward_batch(self, q: np.ndarray) -> KinState:
        """``forward`` for B configurations ``q`` (B, n) rad at once: a KinState whose arrays have a leading robot
        axis, q (B, n), frames (B, n + 1, 4, 4), points (B, P, 3) m, jacobians (B, P, 3, n) m/rad (fresh arrays;
        compiled, ``smgym.robots.kernels``, the robots shared among the cores from ``PARALLEL`` of them)."""
        q = np.ascontiguousarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.n:
            raise ValueError(f"q must have shape (B, {self.n}), got {q.shape}")
        B, n, P = q.shape[0], self.n, len(self.points)
        frames, points, jac = np.empty((B, n + 1, 4, 4)), np.empty((B, P, 3)), np.empty((B, P, 3, n))
        run = kernels.forward_parallel if B >= PARALLEL else kernels.forward
        run(q, self.base, self._fixed_z, self._link64, self._offset4, frames, points, jac)
        return KinState(q, frames, points, jac)

    def positions(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frames (..., n + 1, 4, 4) and point positions (..., P, 3) for a batch of configurations (..., n)."""
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (self.n,):
            raise ValueError(f"q must have shape (..., {self.n}), got {q.shape}")
        kin = self.forward_batch(q.reshape(-1, self.n))
        lead = q.shape[:-1]
        return kin.frames.reshape(lead + kin.frames.shape[1:]), kin.points.reshape(lead + kin.points.shape[1:])

    # ------------------------------------------------------------------ look-ups
    @property
    def point_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.points)

    def point_index(self, name: str | int) -> int:
        """Index of a characteristic point given its name (or an index, checked)."""
        if isinstance(name, (int, np.integer)):
            if not 0 <= int(name) < len(self.points):
                raise ValueError(f"point index {name} out of range 0..{len(self.points) - 1}")
            return int(name)
        try:
            return self._index[name]
        except KeyError:
            raise ValueError(f"unknown point {name!r}; {self.name} has points {list(self._index)}") from None

    def joint_index(self, name: str | int) -> int:
        """Index of a joint given its name (or an index, checked)."""
        if isinstance(name, (int, np.integer)):
            if not 0 <= int(name) < self.n:
                raise ValueError(f"joint index {name} out of range 0..{self.n - 1}")
            return int(name)
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise ValueError(f"unknown joint {name!r}; {self.name} has joints {list(self.joint_names)}") from None

    def link_end(self, link: int) -> np.ndarray:
        """The end of link ``link`` in that link's frame (3,): the next joint's origin, or the tool for link n."""
        if not 1 <= link <= self.n:
            raise ValueError(f"link must be in 1..{self.n}, got {link}")
        return (self.fixed[link] if link < self.n else self.tool)[:3, 3].copy()

    def point_along(self, name: str, link: int, fraction: float) -> Point:
        """A point at ``fraction`` (0 = joint, 1 = link end) of the segment from joint ``link`` to its link end."""
        return Point(name, link, tuple(float(fraction) * self.link_end(link)))

    def with_points(self, points: Sequence[Point]) -> SerialChain:
        """The same chain with other characteristic points."""
        return self._replace(points=points)

    def with_limits(self, limits: JointLimits) -> SerialChain:
        """The same chain with other joint limits."""
        return self._replace(limits=limits)

    def _replace(self, **changes) -> SerialChain:
        args = {"points": self.points, "base": self.base, "tool": self.tool, "joint_names": self.joint_names,
                "limits": self.limits, "name": self.name, **changes}
        points = args.pop("points")
        return SerialChain(self.fixed, self.axes, points, **args)

    def link_frames(self, kin: KinState) -> np.ndarray:
        """The builder's own link frames 1..n (n, 4, 4) (undo the z-axis alignment of ``forward``)."""
        F = kin.frames[1:].copy()
        F[:, :3, :3] = F[:, :3, :3] @ self._align.transpose(0, 2, 1)
        return F

    def __repr__(self) -> str:
        return f"SerialChain({self.name!r}, n={self.n}, points={list(self.point_names)})"


@dataclass(frozen=True)
class Task:
    """The tracking task: coordinates ``axes`` of the point ``point`` (eq. 1: p = l(q), m = len(axes))."""

    point: int
    axes: tuple[int, ...]

    @staticmethod
    def of(chain: SerialChain, point: str | int, axes: Sequence[str | int]) -> Task:
        ax = tuple(_AXES[a] if isinstance(a, str) and a in _AXES else a for a in axes)
        if not ax or any(not isinstance(a, (int, np.integer)) or not 0 <= a < 3 for a in ax) or len(set(ax)) != len(ax):
            raise ValueError(f"task axes must be distinct names from x, y, z, got {list(axes)}")
        return Task(chain.point_index(point), tuple(int(a) for a in ax))

    def __post_init__(self) -> None:
        ax = self.axes
        contiguous = list(ax) == list(range(ax[0], ax[0] + len(ax)))
        # a slice when the axes are consecutive (x y, x y z): a view instead of a gather
        object.__setattr__(self, "_sel", slice(ax[0], ax[0] + len(ax)) if contiguous else list(ax))

    @property
    def m(self) -> int:
        return len(self.axes)

    def position(self, kin: KinState) -> np.ndarray:
        """Task position p, shape (m,) (or (B, m) for a batched kin)."""
        return kin.points[..., self.point, self._sel]

    def jacobian(self, kin: KinState) -> np.ndarray:
        """Task Jacobian J, shape (m, n) (eq. 2) (or (B, m, n) for a batched kin)."""
        return kin.jacobians[..., self.point, self._sel, :]
