"""Distance rows between collision shapes (Sec. 4.6): a link against an obstacle, or two links (self-collision).

For a pair (a, b) at signed distance d (witness points p_a, p_b, unit normal n from a to b; in closed form for
spheres, capsules and boxes, ``smgym.geometry.closest``, through python-fcl for the others,
``smgym.geometry.signed_distance``):

    sigma = (d_safe - s(d)) / scale <= 0                     keep d >= d_safe (sigma in m / scale)
    grad  = -s'(d) n^T (J_b(p_b) - J_a(p_a)) / scale          (n,): the point Jacobians at the witnesses
    dsdt  = -s'(d) n^T v_b(p_b) / scale                       b an obstacle moving at v_b (1/s)

where J_x(p) is the Jacobian of the point p rigidly attached to x's link (0 for an obstacle). s is d itself up to
midway between d_safe and the influence distance d_i, then bends smoothly (C^1) to the constant s(d_i):

    s(d) = d                                  d <= m = (d_safe + d_i) / 2
    s(d) = d - (d - m)^2 / (2 (d_i - m))      m < d < d_i
    s(d) = (m + d_i) / 2                      d >= d_i

so a pair beyond d_i has a constant sigma and a zero gradient, exactly, and its gradient grows continuously as it
comes in. The broad phase (``Distance.broad_phase``) skips the distance query of a pair whose lower bound (a link
shape's bounding sphere against the other link's sphere or the obstacle's axis-aligned box) reaches d_i (its d is
then surely beyond d_i): those rows are reported at the constant, inactive. Obstacle motions translate only (the
boxes move with their origins). The loop over the rows is compiled (``smgym.constraints.distance_kernels``); only the
pairs it has no closed form for come back to Python, one python-fcl query each.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._checks import nonnegative, positive
from ..jit import PARALLEL
from ..robots.chain import KinState, SerialChain
from .base import Constraint
from .distance_kernels import (
    BOX,
    OTHER,
    ROUND,
    distance_bounds,
    distance_rows,
    distance_rows_batch,
    distance_rows_batch_parallel,
    saturate,
    witness_rate,
)


class Distance(Constraint):
    """Distance rows for pairs of placed shapes.

    Args:
        links: the robot's link shapes (``smgym.geometry.links.LinkShape``: name, link, shape, offset (4, 4) in the
            chain frame of ``link``).
        obstacles: obstacles with ``name``, ``shape`` and ``motion`` (``pose(t)`` (4, 4) and ``point_velocity(t, p)``
            (3,) m/s, ``smgym.geometry.motion``).
        pairs: (a, b) per row: a a link shape's name, b an obstacle's or another link shape's name.
        d_safe: the distance to keep (m), shared or per row.
        influence: the distance beyond which a pair is inactive (m, > d_safe), shared or per row.
        scale: sigma's unit (m), default 1.
        names: row names (default "b/a" for an obstacle, "self/a-b" for two links).
        K: approach parameters (s).
        closed_form: pairs of round shapes (spheres, capsules) and boxes in closed form, compiled
            (``smgym.geometry.closest``); False sends every pair through python-fcl.
    """

    kind = "distance"
    batched = True
    _rows = ("d_safe", "influence", "scale")

    def __init__(self, links: Sequence, obstacles: Sequence, pairs: Sequence[tuple[str, str]], *,
                 d_safe=0.02, influence=0.1, scale=1.0, names: Sequence[str] | None = None, K=None,
                 closed_form: bool = True):
        shapes = {s.name: s for s in links}
        bodies = {o.name: o for o in obstacles}
        clash = sorted(set(shapes) & set(bodies))
        if clash:
            raise ValueError(f"distance: names {clash} are both link shapes and obstacles")
        pairs = [tuple(p) for p in pairs]
        for p in pairs:
            if len(p) != 2:
                raise ValueError(f"distance: a pair is (link, obstacle or link), got {p!r}")
            a, b = p
            if a not in shapes:
                raise ValueError(f"distance: unknown link shape {a!r} in pair {p!r}; link shapes are {list(shapes)}")
            if b not in shapes and b not in bodies:
                raise ValueError(f"distance: unknown obstacle or link shape {b!r} in pair {p!r}; obstacles are "
                                 f"{list(bodies)}, link shapes {list(shapes)}")
        if names is None:
            names = [f"self/{a}-{b}" if b in shapes else f"{b}/{a}" for a, b in pairs]
        super().__init__(names, K)
        k = len(pairs)
        self.pairs = pairs
        self.closed_form = bool(closed_form)
        self.links, self.obstacles = tuple(links), tuple(obstacles)
        self.d_safe = np.broadcast_to(np.asarray(d_safe, dtype=float), (k,)).copy()
        self.influence = np.broadcast_to(np.asarray(influence, dtype=float), (k,)).copy()
        self.scale = np.broadcast_to(np.asarray(scale, dtype=float), (k,)).copy()
        for i, name in enumerate(self.names):
            nonnegative(f"distance {name!r} d_safe", self.d_safe[i])
            positive(f"distance {name!r} scale", self.scale[i])
            if not self.influence[i] > self.d_safe[i] or not np.isfinite(self.influence[i]):
                raise ValueError(f"distance {name!r}: influence must be a finite distance above d_safe "
                                 f"({self.d_safe[i]} m), got {self.influence[i]!r}")

    @classmethod
    def concat(cls, items: Sequence[Distance]) -> Distance:
        links = {s.name: s for i in items for s in i.links}
        obstacles = {o.name: o for i in items for o in i.obstacles}
        out = cls(list(links.values()), list(obstacles.values()), [p for i in items for p in i.pairs],
                  d_safe=np.concatenate([i.d_safe for i in items]),
                  influence=np.concatenate([i.influence for i in items]),
                  scale=np.concatenate([i.scale for i in items]),
                  names=[n for i in items for n in i.names], closed_form=all(i.closed_form for i in items))
        out.K = np.concatenate([i.K for i in items])
        return out

    def bind(self, robot: SerialChain) -> None:
        super().bind(robot)
        for s in self.links:
            if not 0 <= s.link <= robot.n:
                raise ValueError(f"distance: link shape {s.name!r} is on link {s.link}; the chain has links "
                                 f"0..{robot.n}")
        S, O = len(self.links), len(self.obstacles)  # noqa: E741
        self._link_of = np.array([s.link for s in self.links], dtype=np.int64)
        self._offsets = np.stack([np.asarray(s.offset, dtype=float) for s in self.links]) if S else np.zeros((0, 4, 4))
        # each link shape's bounding sphere: its centre in the chain frame of its link (S, 4) and radius (S,)
        local = [_bounding_sphere(s.shape) for s in self.links]
        self._centre_local = np.array([o @ np.append(c, 1.0) for o, (c, _) in zip(self._offsets, local)]).reshape(S, 4)
        self._link_r = np.array([r for _, r in local], dtype=float).reshape(S)
        # round link shapes (spheres, capsules) as segments (S, 2, 4) in their link's chain frame, radius (S,)
        self._round = np.array([s.shape.kind in ("sphere", "capsule") for s in self.links], dtype=np.bool_).reshape(S)
        self._seg = np.array([o @ _segment(s.shape) for o, s in zip(self._offsets, self.links)]).reshape(S, 4, 2)
        self._seg = np.ascontiguousarray(self._seg.transpose(0, 2, 1))
        self._seg_r = np.array([getattr(s.shape, "r", 0.0) for s in self.links], dtype=float).reshape(S)
        self._bodies = None  # python-fcl objects, made when a row first needs them (_fcl_rows)
        self._motions = [o.motion for o in self.obstacles]
        # the obstacles: pose (O, 4, 4) (the moving ones' set at each evaluate), velocity and angular velocity
        # (O, 3), their kind for the compiled narrow phase with its sizes, and the axis-aligned box about the origin
        # (the motions translate only)
        self._pose = np.array([o.motion.pose(0.0) for o in self.obstacles], dtype=float).reshape(O, 4, 4)
        self._vel, self._omega = np.zeros((O, 3)), np.zeros((O, 3))
        box = [_aabb(o.shape, T) for o, T in zip(self.obstacles, self._pose)]
        self._box_lo = np.array([lo - T[:3, 3] for (lo, _), T in zip(box, self._pose)]).reshape(O, 3)
        self._box_hi = np.array([hi - T[:3, 3] for (_, hi), T in zip(box, self._pose)]).reshape(O, 3)
        kinds = {"sphere": ROUND, "capsule": ROUND, "box": BOX}
        self._kind = np.array([kinds.get(o.shape.kind, OTHER) for o in self.obstacles], dtype=np.int64).reshape(O)
        self._oseg = np.array([_segment(o.shape).T for o in self.obstacles], dtype=float).reshape(O, 2, 4)
        self._orad = np.array([getattr(o.shape, "r", 0.0) for o in self.obstacles], dtype=float).reshape(O)
        self._ohalf = np.array([0.5 * np.asarray(o.shape.size) if o.shape.kind == "box" else np.zeros(3)
                                for o in self.obstacles], dtype=float).reshape(O, 3)
        self._is_moving = np.array([getattr(o, "moving", True) for o in self.obstacles], dtype=np.bool_).reshape(O)
        self._moving = [j for j, m in enumerate(self._is_moving) if m]
        if not self.closed_form:
            self._round[:] = False
        index = {s.name: i for i, s in enumerate(self.links)}
        index.update({o.name: S + j for j, o in enumerate(self.obstacles)})
        self._a = np.array([index[a] for a, _ in self.pairs], dtype=np.int64)
        self._b = np.array([index[b] for _, b in self.pairs], dtype=np.int64)
        self._obstacle_of = np.where(self._b < S, -1, self._b - S)  # each row's obstacle, -1 for a link-link row
        m = 0.5 * (self.d_safe + self.influence)
        self._m, self._w = m, self.influence - m
        self._far = (self.d_safe - 0.5 * (m + self.influence)) / self.scale  # sigma beyond the influence distance
        self._rowp = np.stack([self.d_safe, m, self._w, self.influence, self.scale, self._far])
        self._todo = np.zeros(len(self.pairs), dtype=np.int64)
        self._work = np.empty((7, 3))
        self.robot_motions: list | None = None  # per robot of a batch: its moving obstacles' motions (see evaluate)
        self._scratch: dict = {}

    def _place(self, t: float) -> None:
        """Put the moving obstacles where they are at ``t`` (s), with their velocities."""
        for j in self._moving:
            motion = self._motions[j]
            self._pose[j] = motion.pose(t)
            self._vel[j] = motion.origin_velocity(t)
            self._omega[j] = motion.angular_velocity(t)

    def broad_phase(self, kin: KinState, t: float) -> np.ndarray:
        """Lower bounds (k,) m on each row's distance: between the link shapes' bounding spheres, or from a link's
        sphere to the obstacle's axis-aligned box (``smgym.constraints.distance_kernels``); a row whose bound
        reaches its influence distance is surely beyond it."""
        self._place(t)
        out = np.empty(len(self.pairs))
        distance_bounds(kin.frames, self._link_of, self._centre_local, self._link_r, self._pose, self._box_lo,
                        self._box_hi, self._a, self._b, self._obstacle_of, out)
        return out

    def evaluate(self, kin: KinState, t, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray) -> None:
        if kin.q.ndim == 2:
            return self._evaluate_batch(kin, t, sigma, grad, dsdt)
        self._place(t)
        count = distance_rows(kin.frames, *self._shapes(), self._pose, self._box_lo, self._box_hi, self._kind,
                              self._oseg, self._orad, self._ohalf, self._vel, self._omega, *self._rows_args(), sigma,
                              grad, dsdt, self._todo, self._work)
        if count:
            self._fcl_rows(kin, t, self._todo[:count], sigma, grad, dsdt, self._pose, self._motions)

    def _shapes(self) -> tuple:
        return self._link_of, self._centre_local, self._link_r, self._seg, self._seg_r, self._round

    def _rows_args(self) -> tuple:
        return self._is_moving, self._a, self._b, self._obstacle_of, self._rowp

    def _evaluate_batch(self, kin: KinState, t: np.ndarray, sigma, grad, dsdt) -> None:
        """B robots (kin with a leading axis, t (B,) s): one compiled loop over them. Their moving obstacles follow
        ``robot_motions`` (one list per robot, in the order of ``moving_obstacles``), or the shared motions at each
        robot's time; the pairs python-fcl must answer are asked robot by robot."""
        B = kin.q.shape[0]
        todo, count, work, (pose, vel, omega) = self._batch_scratch(B)
        motions = None
        if self._moving:
            pose, vel, omega = pose.copy(), vel.copy(), omega.copy()
            motions = self.robot_motions
            for r in range(B):
                own = self._motions if motions is None else _spread(self._motions, self._moving, motions[r])
                tr = float(t[r])
                for j in self._moving:
                    pose[r, j], vel[r, j], omega[r, j] = own[j].pose(tr), own[j].origin_velocity(tr), \
                        own[j].angular_velocity(tr)
        run = distance_rows_batch_parallel if B >= PARALLEL else distance_rows_batch
        run(kin.frames, *self._shapes(), pose, self._box_lo, self._box_hi, self._kind, self._oseg, self._orad,
            self._ohalf, vel, omega, *self._rows_args(), sigma, grad, dsdt, todo, count, work)
        for r in np.flatnonzero(count):
            one = KinState(kin.q[r], kin.frames[r], kin.points[r], kin.jacobians[r])
            own = self._motions if motions is None else _spread(self._motions, self._moving, motions[r])
            self._fcl_rows(one, float(t[r]), todo[r, :count[r]], sigma[r], grad[r], dsdt[r], pose[r], own)

    def _batch_scratch(self, B: int) -> tuple:
        """For B robots, made once: the kernel's scratch (the pairs left to python-fcl (B, k), their counts (B,), the
        narrow phase's (B, 7, 3)) and the obstacles' poses, velocities and angular velocities as (B, ...) views."""
        if B not in self._scratch:
            self._scratch[B] = (np.empty((B, len(self.pairs)), dtype=np.int64), np.empty(B, dtype=np.int64),
                                np.empty((B, 7, 3)), tuple(np.broadcast_to(a, (B,) + a.shape)
                                                           for a in (self._pose, self._vel, self._omega)))
        return self._scratch[B]

    @property
    def moving_obstacles(self) -> list[str]:
        """The names of the obstacles that move, in the order ``robot_motions`` lists their motions."""
        return [self.obstacles[j].name for j in self._moving]

    def _fcl_rows(self, kin: KinState, t: float, rows: np.ndarray, sigma: np.ndarray, grad: np.ndarray,
                  dsdt: np.ndarray, pose: np.ndarray, motions: Sequence) -> None:
        """The rows the compiled narrow phase leaves (a convex mesh or a cylinder in the pair), through python-fcl;
        they arrive inactive (sigma at its constant, zero gradient). ``pose`` (O, 4, 4) and ``motions`` (O,) are
        the obstacles' at ``t``."""
        from ..geometry import Body, normal, signed_distance

        S = len(self.links)
        if self._bodies is None:
            self._bodies = [Body(s.shape) for s in self.links] + [Body(o.shape, T.copy())
                                                                  for o, T in zip(self.obstacles, self._pose)]
        used = np.zeros(len(self._bodies), dtype=bool)
        used[self._a[rows]] = True
        used[self._b[rows]] = True
        links = np.flatnonzero(used[:S])
        for i, T in zip(links, kin.frames[self._link_of[links]] @ self._offsets[links]):
            self._bodies[i].place(T)
        for j in self._moving:
            if used[S + j]:
                self._bodies[S + j].place(pose[j].copy())
        frames = kin.frames
        for i in rows:
            a, b = int(self._a[i]), int(self._b[i])
            A, Bd = self._bodies[a], self._bodies[b]
            d, pa, pb = signed_distance(A, Bd)
            s, ds, active = saturate(d, self._m[i], self._w[i], self.influence[i])
            if not active:
                continue
            scale = self.scale[i]
            sigma[i] = (self.d_safe[i] - s) / scale
            nv = normal(d, pa, pb, A, Bd)
            # -s'(d) / scale n^T (J_b(p_b) - J_a(p_a)), the witnesses' Jacobians
            witness_rate(frames, int(self._link_of[a]), pa, nv, ds / scale, grad, int(i))
            if b < S:
                witness_rate(frames, int(self._link_of[b]), pb, nv, -ds / scale, grad, int(i))
            elif self._is_moving[b - S]:  # an obstacle: its motion moves the witness p_b (Sec. 4.6)
                v = motions[b - S].point_velocity(t, pb)
                dsdt[i] = -ds * float(nv @ v) / scale


def _spread(motions: Sequence, moving: Sequence[int], own: Sequence) -> list:
    """``motions`` (one per obstacle) with the moving ones ``moving`` replaced by a robot's own ``own``."""
    out = list(motions)
    for j, mo in zip(moving, own):
        out[j] = mo
    return out


def _segment(shape) -> np.ndarray:
    """A round shape's segment as homogeneous columns (4, 2) in its frame: a capsule's axis from z = -length/2 to
    +length/2, a sphere's centre twice; zeros for other shapes (the compiled narrow phase leaves them)."""
    half = 0.5 * shape.length if shape.kind == "capsule" else 0.0
    out = np.zeros((4, 2))
    if shape.kind in ("sphere", "capsule"):
        out[2] = (-half, half)
        out[3] = 1.0
    return out


def _bounding_sphere(shape) -> tuple[np.ndarray, float]:
    """A sphere holding ``shape``: centre (3,) in its frame and radius (m); a convex's about its box's middle."""
    if shape.kind == "convex":
        v = shape.vertices
        c = 0.5 * (v.min(axis=0) + v.max(axis=0))
        return c, float(np.sqrt(((v - c) ** 2).sum(axis=1).max()))
    return np.zeros(3), float(shape.radius)


def _aabb(shape, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The world axis-aligned box (lo (3,), hi (3,)) of ``shape`` with its frame at ``T`` (4, 4)."""
    R, p = T[:3, :3], T[:3, 3]
    if shape.kind == "convex":
        w = shape.vertices @ R.T + p
        return w.min(axis=0), w.max(axis=0)
    if shape.kind == "box":
        half = np.abs(R) @ (0.5 * np.asarray(shape.size))
    elif shape.kind == "sphere":
        half = np.full(3, shape.r)
    else:  # cylinder, capsule: the axis (z) segment's extent plus the radius in every direction
        half = np.abs(R[:, 2]) * (0.5 * shape.length) + shape.r
    return p - half, p + half
