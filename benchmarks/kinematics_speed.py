"""Per-call cost of the two kinematic stages of every control period, before and after their rewrite.

For each scenario (default: iiwa-track, paper-6r, paper-puma560) prints the median wall time in microseconds
of ``robot.forward(q)`` and ``constraints.evaluate(kin, t)``, and of each constraint kind alone, for the
previous implementation (kept below, verbatim apart from names, as the reference) and the current one. It
first checks that both agree to 1e-12 (max abs difference) on random configurations and times, for the
scenario's constraints and for a moving copy of them (Sec. 4.6), and stops if they do not.

    .venv/bin/python benchmarks/kinematics_speed.py [--number 20000] [--repeat 7] [--scenarios ...]

Each figure is the median over ``--repeat`` timeit runs of ``--number`` calls. The machine is shared and
noisy: compare figures from one run.
"""

from __future__ import annotations

import argparse
import platform
import timeit

import numpy as np

from smgym import scenario
from smgym.constraints import ConstraintSet, HalfSpace, JointRange, Motion, Sphere
from smgym.robots import KinState, SerialChain
from smgym.robots.transforms import pose, z_to

SCENARIOS = ("iiwa-track", "paper-6r", "paper-puma560")
TOL = 1e-12


# ---------------------------------------------------------------------------- the previous implementation
# Levi-Civita rows for the skew matrices: row (j*3 + i), column l holds -eps_ijl, so that
# (EPS @ z.T).reshape(3, 3 n)[j, i*n + k] = skew(z_k)[i, j].
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0
_EPS_ROWS = (-_EPS).transpose(1, 0, 2).reshape(9, 3)


class OldChain:
    """SerialChain._prepare and forward as they were (prefix product with slicing, gathered points)."""

    def __init__(self, chain: SerialChain):
        self.n = n = chain.n
        self.base = chain.base
        align = np.stack([z_to(a) for a in chain.axes])
        fixed_z = np.empty_like(chain.fixed)
        for k in range(n):
            F = chain.fixed[k].copy()
            if k > 0:
                F = pose(rotation=align[k - 1].T) @ F
            fixed_z[k] = F @ pose(rotation=align[k])
        C0 = np.diag([0.0, 0.0, 1.0, 1.0])
        Cc = np.diag([1.0, 1.0, 0.0, 0.0])
        Cs = np.zeros((4, 4))
        Cs[0, 1], Cs[1, 0] = -1.0, 1.0
        self._basis = np.stack([fixed_z @ C0, fixed_z @ Cc, fixed_z @ Cs], axis=1).reshape(n, 3, 16)
        links = np.array([p.link for p in chain.points], dtype=int)
        self._point_link = links
        offs = np.ones((len(chain.points), 4, 1))
        for i, p in enumerate(chain.points):
            off = np.asarray(p.offset, dtype=float)
            offs[i, :3, 0] = align[p.link - 1].T @ off if p.link > 0 else off
        self._point_offset = offs
        self._mask = (np.arange(n)[None, :] < links[:, None]).astype(float)[:, None, :]
        k = np.arange(n)
        self._diag = (k[None, :] * 3 * n + np.arange(3)[:, None] * n + k[None, :]).ravel()
        self._w = np.ones((n, 1, 3))

    def forward(self, q: np.ndarray) -> KinState:
        n = self.n
        if not isinstance(q, np.ndarray):
            q = np.asarray(q, dtype=float)
        if q.shape != (n,):
            raise ValueError(f"q must have shape ({n},), got {np.shape(q)}")
        T = self._frames(q)
        z = T[1:, :3, 2]
        o = T[1:, :3, 3]
        p = np.matmul(T[self._point_link], self._point_offset)[:, :3, 0]
        S = (_EPS_ROWS @ z.T).reshape(3, 3 * n)
        J = (p @ S).reshape(-1, 3, n) - (o @ S).ravel()[self._diag].reshape(3, n)
        J *= self._mask
        return KinState(q, T, p, J)

    def _frames(self, q: np.ndarray) -> np.ndarray:
        n = self.n
        w = self._w if q.ndim == 1 else np.ones(q.shape + (1, 3))
        np.cos(q, out=w[..., 0, 1])
        np.sin(q, out=w[..., 0, 2])
        A = np.matmul(w, self._basis).reshape(q.shape + (4, 4))
        T = np.empty((n + 1,) + q.shape[:-1] + (4, 4))
        T[0] = self.base
        T[1:] = A if q.ndim == 1 else np.moveaxis(A, -3, 0)
        d = 1
        while d <= n:
            T[d:] = T[:-d] @ T[d:]
            d *= 2
        return T


class OldHalfSpace:
    def __init__(self, g: HalfSpace, robot: SerialChain):
        self.normal, self.offset, self.motion = g.normal, g.offset, g.motion
        self._idx = np.array([robot.point_index(p) for p in g.points], dtype=int)

    def evaluate(self, kin, t, sigma, grad, dsdt) -> None:
        p, Jp = kin.points[self._idx], kin.jacobians[self._idx]
        np.einsum("ki,ki->k", self.normal, p, out=sigma)
        sigma -= self.offset
        np.einsum("ki,kin->kn", self.normal, Jp, out=grad)
        if self.motion.moving:
            d, v = self.motion.at(t)
            sigma -= (self.normal * d).sum(axis=1)
            dsdt[:] = -(self.normal * v).sum(axis=1)


class OldSphere:
    def __init__(self, g: Sphere, robot: SerialChain):
        self.center, self.sign, self.motion = g.center, g.sign, g.motion
        self._idx = np.array([robot.point_index(p) for p in g.points], dtype=int)
        self._inv = g.sign / g.radius
        proj = np.eye(3) - g.axis[:, :, None] * g.axis[:, None, :]
        if not (np.abs(g.axis).sum(axis=1) > 0.0).any():
            self._proj = None
        elif np.all(proj == proj[0]):
            self._proj = proj[0]
        else:
            self._proj = proj

    def evaluate(self, kin, t, sigma, grad, dsdt) -> None:
        p, Jp = kin.points[self._idx], kin.jacobians[self._idx]
        if self.motion.moving:
            disp, vel = self.motion.at(t)
            d = p - (self.center + disp)
        else:
            d = p - self.center
        if self._proj is not None:
            d = d @ self._proj if self._proj.ndim == 2 else np.matmul(self._proj, d[:, :, None])[:, :, 0]
        r = np.sqrt((d * d).sum(axis=1))
        np.multiply(self._inv, r, out=sigma)
        sigma -= self.sign
        d *= (self._inv / np.maximum(r, 1e-12))[:, None]
        np.einsum("ki,kin->kn", d, Jp, out=grad)
        if self.motion.moving:
            dsdt[:] = -(d * vel).sum(axis=1)


class OldJointRange:
    def __init__(self, g: JointRange, robot: SerialChain):
        self.mid = g.mid
        self._cols = np.array([robot.joint_index(j) for j in g.joints], dtype=int)
        self._inv = 1.0 / g.half_range
        self._unit = np.zeros((len(g.joints), robot.n))
        self._unit[np.arange(len(g.joints)), self._cols] = self._inv

    def evaluate(self, kin, t, sigma, grad, dsdt) -> None:
        e = kin.q[self._cols] - self.mid
        sigma[:] = np.abs(e) * self._inv - 1.0
        np.multiply(np.sign(e)[:, None], self._unit, out=grad)


OLD_KINDS = {HalfSpace: OldHalfSpace, Sphere: OldSphere, JointRange: OldJointRange}


class OldSet:
    """ConstraintSet.evaluate as it was: one evaluate per kind into slices of fresh arrays."""

    def __init__(self, cs: ConstraintSet):
        self.size, self.n = cs.size, cs.robot.n
        self.groups = [OLD_KINDS[type(g)](g, cs.robot) for g in cs.groups]
        self.slices = list(cs.slices)

    def evaluate(self, kin, t: float = 0.0):
        N = self.size
        sigma = np.empty(N)
        grad = np.empty((N, self.n))
        dsdt = np.zeros(N)
        for g, s in zip(self.groups, self.slices):
            g.evaluate(kin, t, sigma[s], grad[s], dsdt[s])
        return sigma, grad, dsdt


# ---------------------------------------------------------------------------- checks
def moving_copy(cs: ConstraintSet, rng: np.random.Generator) -> ConstraintSet:
    """The same constraints with every plane and sphere centre moving (random velocity and oscillation)."""

    def motion(k: int) -> Motion:
        return Motion(velocity=rng.uniform(-0.2, 0.2, (k, 3)), amplitude=rng.uniform(-0.1, 0.1, (k, 3)),
                      omega=rng.uniform(0.5, 5.0, k), phase=rng.uniform(-np.pi, np.pi, k), count=k)

    out = []
    for g, s in zip(cs.groups, cs.slices):
        k, K = len(g), cs.K[s]
        if isinstance(g, HalfSpace):
            out.append(HalfSpace(g.points, g.normal, g.offset, names=g.names, K=K, motion=motion(k)))
        elif isinstance(g, Sphere):
            for r in range(k):
                axis = g.axis[r] if np.any(g.axis[r]) else None
                out.append(Sphere([g.points[r]], g.center[r], g.radius[r], inside=bool(g.sign[r] > 0), axis=axis,
                                  names=[g.names[r]], K=K[r], motion=motion(1)))
        else:
            out.append(g)
    return ConstraintSet(cs.robot, out)


def check(name: str, robot: SerialChain, cs: ConstraintSet, count: int = 300) -> float:
    """Max abs difference between the old and new forward and evaluate; raises if above TOL."""
    rng = np.random.default_rng(0)
    old_robot = OldChain(robot)
    sets = [(cs, OldSet(cs)), (mc := moving_copy(cs, rng), OldSet(mc))]
    lo = np.where(np.isfinite(robot.limits.lower), robot.limits.lower, -np.pi)
    hi = np.where(np.isfinite(robot.limits.upper), robot.limits.upper, np.pi)
    worst = 0.0
    kept = []
    for _ in range(count):
        q = rng.uniform(lo, hi)
        t = float(rng.uniform(0.0, 5.0))
        a, b = old_robot.forward(q), robot.forward(q)
        kept.append((b, a.frames.copy(), a.points.copy(), a.jacobians.copy()))
        for f in ("frames", "points", "jacobians"):
            worst = max(worst, float(np.abs(getattr(a, f) - getattr(b, f)).max()))
        for new, old in sets:
            ev = new.evaluate(b, t)
            for x, y in zip(old.evaluate(a, t), (ev.sigma, ev.grad, ev.dsdt)):
                worst = max(worst, float(np.abs(x - y).max(initial=0.0)))
    # the KinStates kept from earlier calls are untouched by later ones
    for b, frames, points, jac in kept:
        worst = max(worst, float(np.abs(b.frames - frames).max()), float(np.abs(b.points - points).max()),
                    float(np.abs(b.jacobians - jac).max()))
    if not worst <= TOL:
        raise SystemExit(f"{name}: old and new differ by {worst:.3g} > {TOL:g}")
    return worst


# ---------------------------------------------------------------------------- timing
def us(fns, number: int, repeat: int) -> list[float]:
    """Median over ``repeat`` runs of the time per call of each of ``fns`` (microseconds).

    The runs of the functions alternate, so that a change of the machine's load affects them alike.
    """
    runs = [[timeit.timeit(fn, number=number) for fn in fns] for _ in range(repeat)]
    return [float(np.median(col)) / number * 1e6 for col in zip(*runs)]


def measure(name: str, number: int, repeat: int) -> list[tuple[str, float, float, float | None]]:
    """Rows (stage, old us, new us, old kind-only us or None) for one scenario."""
    sc = scenario.load(name)
    robot, cs = sc.robot, sc.constraints
    worst = check(name, robot, cs)
    old_robot, old_set = OldChain(robot), OldSet(cs)
    q = np.asarray(sc.q0, dtype=float)
    t = 0.5
    kin, old_kin = robot.forward(q), old_robot.forward(q)
    rows = [
        ("forward", *us([lambda: old_robot.forward(q), lambda: robot.forward(q)], number, repeat), None),
        ("evaluate", *us([lambda: old_set.evaluate(old_kin, t), lambda: cs.evaluate(kin, t)], number, repeat), None),
    ]
    for g, og in zip(cs.groups, old_set.groups):
        # a set of this kind alone, old and new; and the old kind's own evaluate into views (no set around it)
        solo = ConstraintSet(robot, [g])
        old_solo = OldSet(solo)
        views = np.empty(len(g)), np.empty((len(g), robot.n)), np.zeros(len(g))
        fns = [lambda o=old_solo: o.evaluate(old_kin, t), lambda solo=solo: solo.evaluate(kin, t),
               lambda og=og, views=views: og.evaluate(old_kin, t, *views)]
        rows.append((f"  {g.kind} x{len(g)}", *us(fns, number, repeat)))
    rows.append(("forward + evaluate", rows[0][1] + rows[1][1], rows[0][2] + rows[1][2], None))
    print(f"\n{name}: n = {robot.n}, P = {len(robot.points)}, {cs!r}; max |old - new| = {worst:.1e}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--number", type=int, default=20000, help="calls per timeit run")
    ap.add_argument("--repeat", type=int, default=7, help="timeit runs; the median is reported")
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    args = ap.parse_args()
    print(f"kinematics_speed ({platform.processor() or platform.machine()}, numpy {np.__version__}, "
          f"median of {args.repeat} x {args.number} calls; us per call)")
    for name in args.scenarios:
        rows = measure(name, args.number, args.repeat)
        print(f"| {'stage':<22} | {'old us':>7} | {'new us':>7} | {'speed-up':>8} | {'old kind.evaluate us':>20} |")
        print(f"|{'-' * 24}|{'-' * 9}|{'-' * 9}|{'-' * 10}|{'-' * 22}|")
        for label, old, new, kind in rows:
            extra = "" if kind is None else f"{kind:.2f}"
            print(f"| {label:<22} | {old:7.2f} | {new:7.2f} | {old / new:7.2f}x | {extra:>20} |")
    print("\nPer kind: old and new are a ConstraintSet of that kind alone (fresh outputs included); the last column"
          "\nis the old kind's own evaluate into preallocated views, without the set around it.")

if __name__ == "__main__":
    main()
