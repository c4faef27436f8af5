"""Obstacle motions: an obstacle's pose at time t and the velocity of a world point rigidly attached to it.

The velocity is what the explicit time derivative of a distance constraint needs: for the signed distance sigma
from a link (a) to a moving obstacle (b), with ``n = normal(d, p_a, p_b, a, b)`` pointing from a to b, the part of
d sigma / dt from the obstacle's motion is n . ``point_velocity(t, p_b)``, where point_velocity = v(t) + w(t) x
(p_b - origin(t)) at the obstacle's witness point p_b. Every motion here translates the obstacle (its orientation
stays that of ``start``), so w = 0 and all attached points share the origin's velocity; the formula is kept whole
for motions that turn.

Times in s, positions in m, velocities in m/s, poses (4, 4) homogeneous transforms of the obstacle's frame in the
world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._checks import positive

MOTIONS = ("static", "linear", "circular", "waypoints", "crossing")


def _vector(name: str, value, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as a read-only float array of ``shape`` (None: any length), else ValueError naming it."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"obstacle motion {name} must be finite numbers, got {value!r}") from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"obstacle motion {name} must have shape {want}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"obstacle motion {name} must be finite, got {a.tolist()}")
    a.setflags(write=False)
    return a


def _pose(value) -> np.ndarray:
    """A rigid transform (4, 4): rotation orthonormal with det +1, bottom row (0, 0, 0, 1)."""
    T = _vector("start", value, (4, 4))
    R = T[:3, :3]
    if not (np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0.0
            and np.allclose(T[3], [0.0, 0.0, 0.0, 1.0])):
        raise ValueError("obstacle motion start must be a rigid transform (orthonormal rotation with det +1, bottom "
                         f"row 0 0 0 1), got {T.tolist()}")
    return T


def _speed(value) -> float:
    return positive("obstacle motion speed", value)


class ObstacleMotion:
    """The common interface: ``start`` (4, 4), ``pose(t)`` and ``point_velocity(t, point)``.

    Subclasses give ``origin(t)`` (3,) and ``origin_velocity(t)`` (3,) and, when they turn,
    ``angular_velocity(t)`` (3,) rad/s and ``rotation(t)`` (3, 3).
    """

    start: np.ndarray

    def origin(self, t: float) -> np.ndarray:
        """The frame's origin (3,) m in the world at ``t`` (s)."""
        raise NotImplementedError

    def origin_velocity(self, t: float) -> np.ndarray:
        """The origin's velocity (3,) m/s in the world at ``t`` (s)."""
        raise NotImplementedError

    def rotation(self, t: float) -> np.ndarray:
        """The frame's orientation (3, 3) at ``t``: the start's (translation-only motions)."""
        return self.start[:3, :3]

    def angular_velocity(self, t: float) -> np.ndarray:
        """The frame's angular velocity (3,) rad/s in the world at ``t``: zero (translation-only motions)."""
        return np.zeros(3)

    def pose(self, t: float) -> np.ndarray:
        """The obstacle's pose (4, 4) at time ``t`` (s); a fresh array."""
        T = np.eye(4)
        T[:3, :3] = self.rotation(t)
        T[:3, 3] = self.origin(t)
        return T

    def point_velocity(self, t: float, point: np.ndarray) -> np.ndarray:
        """The velocity (m/s) at ``t`` of the world point(s) ``point`` (3,) or (n, 3) rigidly attached to the
        obstacle: v(t) + w(t) x (point - origin(t)); same shape as ``point``."""
        point = np.asarray(point, dtype=float)
        w = self.angular_velocity(t)
        v = self.origin_velocity(t)
        if not w.any():
            return np.broadcast_to(v, point.shape).copy()
        return v + np.cross(w, point - self.origin(t))


@dataclass(frozen=True, eq=False)
class Static(ObstacleMotion):
    """An obstacle that stays at ``start``."""

    start: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pose(self.start))

    def origin(self, t: float) -> np.ndarray:
        return self.start[:3, 3].copy()

    def origin_velocity(self, t: float) -> np.ndarray:
        return np.zeros(3)


@dataclass(frozen=True, eq=False)
class Linear(ObstacleMotion):
    """Constant ``velocity`` (3,) m/s from ``start`` at t = 0, no rotation."""

    start: np.ndarray
    velocity: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pose(self.start))
        object.__setattr__(self, "velocity", _vector("velocity", self.velocity, (3,)))

    def origin(self, t: float) -> np.ndarray:
        return self.start[:3, 3] + t * self.velocity

    def origin_velocity(self, t: float) -> np.ndarray:
        return self.velocity.copy()


@dataclass(frozen=True, eq=False)
class Circular(ObstacleMotion):
    """The origin goes round the line through ``center`` (3,) along ``axis`` (3,; kept as a unit vector), on the
    circle through the start position in the plane square to that line, at tangential ``speed`` (m/s),
    counter-clockwise seen from the tip of ``axis`` (right-handed; flip the axis to go the other way). Translation
    only: the orientation stays the start's.

    ``radius`` R (m) = the start position's distance from that line; angular rate speed / R rad/s, period
    2 pi R / speed.
    """

    start: np.ndarray
    center: np.ndarray
    axis: np.ndarray
    speed: float
    radius: float = field(init=False)
    _base: np.ndarray = field(init=False, repr=False)
    _u: np.ndarray = field(init=False, repr=False)
    _w: np.ndarray = field(init=False, repr=False)
    _rate: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        start = _pose(self.start)
        center = _vector("center", self.center, (3,))
        axis = _vector("axis", self.axis, (3,))
        speed = _speed(self.speed)
        n = float(np.linalg.norm(axis))
        if not n > 1e-12:
            raise ValueError(f"obstacle motion axis must be a non-zero vector, got {axis.tolist()}")
        a = axis / n
        a.setflags(write=False)
        r0 = start[:3, 3] - center
        u = r0 - (r0 @ a) * a
        radius = float(np.linalg.norm(u))
        if not radius > 1e-9:
            raise ValueError(f"obstacle motion start position {start[:3, 3].tolist()} lies on the circle's axis "
                             f"(center {center.tolist()}, axis {axis.tolist()}): the radius would be 0")
        for name, value in (("start", start), ("center", center), ("axis", a), ("_base", center + (r0 @ a) * a),
                            ("_u", u), ("_w", np.cross(a, u)), ("_rate", speed / radius), ("speed", speed),
                            ("radius", radius)):
            object.__setattr__(self, name, value)

    def origin(self, t: float) -> np.ndarray:
        th = self._rate * t
        return self._base + math.cos(th) * self._u + math.sin(th) * self._w

    def origin_velocity(self, t: float) -> np.ndarray:
        th = self._rate * t
        return self._rate * (math.cos(th) * self._w - math.sin(th) * self._u)


@dataclass(frozen=True, eq=False)
class Waypoints(ObstacleMotion):
    """A piecewise-linear path from the start position through ``points`` (k, 3) at constant ``speed`` (m/s),
    then, with ``loop``, straight back to the start and round again; without it, back along the same points to the
    start and out again (ping-pong). Translation only. The velocity is each segment's (piecewise constant; at a
    corner, the next segment's). Zero-length segments (a point repeating the one before) are skipped. ``arc`` is
    the arc length (m) at each node of one period's path, from 0 to the period's length.
    """

    start: np.ndarray
    points: np.ndarray
    speed: float
    loop: bool = True
    _nodes: np.ndarray = field(init=False, repr=False)
    arc: np.ndarray = field(init=False, repr=False)
    _dirs: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        start = _pose(self.start)
        pts = _vector("points", self.points, (None, 3))
        if pts.shape[0] < 1:
            raise ValueError("obstacle motion points must hold at least 1 waypoint, got 0")
        speed = _speed(self.speed)
        if not isinstance(self.loop, (bool, np.bool_)):
            raise ValueError(f"obstacle motion loop must be True or False, got {self.loop!r}")
        p0 = start[:3, 3]
        out = np.vstack([p0, pts])
        nodes = np.vstack([out, p0]) if self.loop else np.vstack([out, out[-2::-1]])
        seg = np.diff(nodes, axis=0)
        length = np.linalg.norm(seg, axis=1)
        keep = length > 1e-12
        if not keep.any():
            raise ValueError(f"obstacle motion points all coincide with the start position {p0.tolist()}")
        nodes = np.vstack([nodes[:-1][keep], nodes[-1]])
        seg, length = seg[keep], length[keep]
        for name, value in (("start", start), ("points", pts), ("speed", speed), ("loop", bool(self.loop)),
                            ("_nodes", nodes), ("arc", np.concatenate([[0.0], np.cumsum(length)])),
                            ("_dirs", seg / length[:, None])):
            object.__setattr__(self, name, value)

    @property
    def period(self) -> float:
        """The time (s) of one round (the start back to the start)."""
        return float(self.arc[-1]) / self.speed

    def _segment(self, t: float) -> tuple[int, float]:
        """(the segment index, the arc length into it in m) at ``t``."""
        s = (self.speed * t) % self.arc[-1]
        i = min(int(np.searchsorted(self.arc, s, side="right")) - 1, len(self._dirs) - 1)
        return i, s - self.arc[i]

    def origin(self, t: float) -> np.ndarray:
        i, s = self._segment(t)
        return self._nodes[i] + s * self._dirs[i]

    def origin_velocity(self, t: float) -> np.ndarray:
        i, _ = self._segment(t)
        return self.speed * self._dirs[i]


class Crossing(ObstacleMotion):
    """Back and forth across a box at constant speed, on a path drawn afresh by ``reseed`` (each episode).

    The path runs along axis ``along`` (0, 1, 2: x, y, z) from the box's face at ``low[along]`` to the one at
    ``high[along]`` (or back, when ``reverse``), the other coordinates drawn uniformly inside ``low``..``high``
    at each end, at a speed drawn in ``speed`` = (min, max) m/s; then back along the same segment (ping-pong).
    Before any ``reseed`` it is the straight line through the box's middle at the mean speed. Translation only.
    """

    def __init__(self, start: np.ndarray, low, high, speed, along: int = 1, reverse: bool = False):
        self.start = _pose(start)
        self.low, self.high = _vector("crossing low", low, (3,)), _vector("crossing high", high, (3,))
        if np.any(self.low >= self.high):
            raise ValueError(f"obstacle motion crossing high must exceed low {self.low.tolist()} in every "
                             f"coordinate, got {self.high.tolist()}")
        sp = _vector("crossing speed", speed, (2,))
        if not (0.0 < sp[0] <= sp[1]):
            raise ValueError(f"obstacle motion crossing speed must be (min, max) with 0 < min <= max m/s, got "
                             f"{sp.tolist()}")
        if along not in (0, 1, 2) or isinstance(along, bool):
            raise ValueError(f"obstacle motion crossing along must be 0, 1 or 2 (x, y, z), got {along!r}")
        if not isinstance(reverse, bool):
            raise ValueError(f"obstacle motion crossing reverse must be true or false, got {reverse!r}")
        self.speed_range, self.along, self.reverse = sp, int(along), reverse
        mid = 0.5 * (self.low + self.high)
        self._path(mid, mid, float(sp.mean()))

    def _path(self, a_mid: np.ndarray, b_mid: np.ndarray, speed: float) -> None:
        k = self.along
        a, b = a_mid.copy(), b_mid.copy()
        a[k], b[k] = (self.high[k], self.low[k]) if self.reverse else (self.low[k], self.high[k])
        self.a, self.b, self.speed = a, b, speed
        d = b - a
        self.length = float(np.linalg.norm(d))
        self.direction = d / self.length

    def reseed(self, rng: np.random.Generator) -> None:
        """Draw a new path (its two ends and its speed) from ``rng``."""
        a, b = rng.uniform(self.low, self.high), rng.uniform(self.low, self.high)
        self._path(a, b, float(rng.uniform(*self.speed_range)))

    def _phase(self, t: float) -> tuple[float, float]:
        """(distance from a along the path (m), direction sign) at ``t``."""
        s = (self.speed * t) % (2.0 * self.length)
        return (s, 1.0) if s < self.length else (2.0 * self.length - s, -1.0)

    def origin(self, t: float) -> np.ndarray:
        s, _ = self._phase(t)
        return self.a + s * self.direction

    def origin_velocity(self, t: float) -> np.ndarray:
        _, sign = self._phase(t)
        return (sign * self.speed) * self.direction


_KEYS = {"static": (Static, ()), "linear": (Linear, ("velocity",)), "circular": (Circular, ("center", "axis", "speed")),
         "waypoints": (Waypoints, ("points", "speed", "loop")),
         "crossing": (Crossing, ("low", "high", "speed", "along", "reverse"))}
_OPTIONAL = {"waypoints": ("loop",), "crossing": ("along", "reverse")}


def make_motion(kind: str, start: np.ndarray, **params) -> ObstacleMotion:
    """A motion from a scenario table: ``kind`` in MOTIONS, the obstacle's ``start`` pose (4, 4) and its
    parameters (linear: velocity; circular: center, axis, speed; waypoints: points, speed, optional loop=True;
    crossing: low, high, speed = [min, max], optional along = 1 and reverse = false, drawn afresh by ``reseed``).
    Unknown kinds and keys, missing keys and bad values are ValueErrors naming them."""
    if kind not in _KEYS:
        raise ValueError(f"unknown obstacle motion {kind!r}; valid motions are {list(MOTIONS)}")
    cls, keys = _KEYS[kind]
    optional = _OPTIONAL.get(kind, ())
    bad = sorted(set(params) - set(keys))
    missing = [k for k in keys if k not in params and k not in optional]
    if bad or missing:
        raise ValueError(f"a {kind} obstacle motion takes {list(keys)}; "
                         + (f"unknown {bad}" if bad else f"missing {missing}"))
    return cls(start, **params)
