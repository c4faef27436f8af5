"""Reference paths p_ref = v(lambda) (eq. 3) with their derivatives dv/dlambda."""

from __future__ import annotations

import math

import numpy as np

from .._checks import finite_array, positive
from ..jit import njit


class Path:
    """A path v(lambda) for lambda in [0, lambda_end].

    ``params`` names the constructor's arguments as a scenario file gives them: name -> vector length, or 0
    for a number; ``positive`` those that must be > 0. The scenario loader reads and checks exactly these keys,
    so a new path kind needs no loader change.
    """

    m: int
    lambda_end: float
    params: dict[str, int] = {}
    positive: tuple[str, ...] = ("lambda_end",)

    def __call__(self, lam) -> tuple[np.ndarray, np.ndarray]:
        """p_ref (m,) and dv/dlambda (m,) at ``lam``; for B values ``lam`` (B,), (B, m) each."""
        raise NotImplementedError


def _evaluate(kernel, lam, m: int, point: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """p_ref and dv/dlambda (m,) at ``lam``, or (B, m) at B values: the compiled ``kernel`` of a path (its point
    parameter (m,) and two numbers)."""
    lams = np.asarray(lam, dtype=float)
    flat = lams.reshape(-1)
    p, dp = np.empty((flat.shape[0], m)), np.empty((flat.shape[0], m))
    kernel(flat, point, a, b, p, dp)
    shape = lams.shape + (m,)
    return p.reshape(shape), dp.reshape(shape)


@njit(cache=True)
def _figure_eight(lam, center, R, _, p, dp) -> None:
    """eq. (59) and its derivative at each lam (B,) into p, dp (B, 2)."""
    for k in range(lam.shape[0]):
        s, c = math.sin(lam[k]), math.cos(lam[k])
        s2, c2 = math.sin(2.0 * lam[k]), math.cos(2.0 * lam[k])
        p[k, 0], p[k, 1] = center[0] + R * s, center[1] + 0.5 * R * s2
        dp[k, 0], dp[k, 1] = R * c, R * c2


@njit(cache=True)
def _helix(lam, origin, r, descent, p, dp) -> None:
    """eq. (64) and its derivative at each lam (B,) into p, dp (B, 3)."""
    for k in range(lam.shape[0]):
        s, c = math.sin(lam[k]), math.cos(lam[k])
        p[k, 0], p[k, 1], p[k, 2] = origin[0] + r * (c - s * s - 1.0), origin[1] + r * s, origin[2] - descent * lam[k]
        dp[k, 0], dp[k, 1], dp[k, 2] = r * (-s - 2.0 * s * c), r * c, -descent


class FigureEight(Path):
    """eq. (59): x = x_c + R sin(lambda), y = y_c + (R/2) sin(2 lambda), lambda in [0, 2 pi].

    Tangent to the circle of radius R about the centre at lambda = pi/2 and 3 pi/2.
    """

    m = 2
    params = {"center": 2, "radius": 0, "lambda_end": 0}
    positive = ("radius", "lambda_end")

    def __init__(self, center, radius: float, lambda_end: float = 2 * math.pi):
        self.center = finite_array("figure-eight center", center, (2,))
        self.radius = positive("figure-eight radius", radius)
        self.lambda_end = positive("lambda_end", lambda_end)

    def __call__(self, lam) -> tuple[np.ndarray, np.ndarray]:
        return _evaluate(_figure_eight, lam, 2, self.center, self.radius, 0.0)


class ModifiedHelix(Path):
    """eq. (64): x = x0 + r (cos(lambda) - sin^2(lambda) - 1), y = y0 + r sin(lambda), z = z0 - c lambda.

    ``origin`` is (x0, y0, z0) in m, ``radius`` r in m, ``descent`` c in m/rad; lambda in [0, 4 pi].
    """

    m = 3
    params = {"origin": 3, "radius": 0, "descent": 0, "lambda_end": 0}
    positive = ("radius", "lambda_end")

    def __init__(self, origin, radius: float, descent: float, lambda_end: float = 4 * math.pi):
        self.origin = finite_array("helix origin", origin, (3,))
        self.radius = positive("helix radius", radius)
        self.descent = float(descent)
        self.lambda_end = positive("lambda_end", lambda_end)

    def __call__(self, lam) -> tuple[np.ndarray, np.ndarray]:
        return _evaluate(_helix, lam, 3, self.origin, self.radius, self.descent)


class TiltedFigureEight(Path):
    """eq. (59) in 3-D, in any plane: p = c + sin(lambda) a + (1/2) sin(2 lambda) b, lambda in [0, 2 pi].

    ``center`` c (m) is the crossing point, ``axis1`` a (m) the semi-axis vector of the long stroke (the
    lobes reach c +/- a) and ``axis2`` b (m) the vector whose half spans the lobes' width (c +/- b/2, at
    lambda = pi/4, 3 pi/4, ...). a and b span the path's plane, so a tilt is just a choice of a and b:
    a = R e1, b = R e2 with orthonormal e1, e2 is the paper's figure eight (59) in the plane (e1, e2).
    dv/dlambda = cos(lambda) a + cos(2 lambda) b (m/rad). Closed and smooth (p and dv/dlambda are 2 pi
    periodic): with ``lambda_end`` = 2 pi (rad) the path ends where it starts, at c.
    """

    m = 3
    params = {"center": 3, "axis1": 3, "axis2": 3, "lambda_end": 0}

    def __init__(self, center, axis1, axis2, lambda_end: float = 2 * math.pi):
        self.center = finite_array("figure-eight center", center, (3,))
        self.axis1 = finite_array("figure-eight axis1", axis1, (3,))
        self.axis2 = finite_array("figure-eight axis2", axis2, (3,))
        n1, n2 = np.linalg.norm(self.axis1), np.linalg.norm(self.axis2)
        if n1 == 0.0 or n2 == 0.0 or np.linalg.norm(np.cross(self.axis1, self.axis2)) <= 1e-9 * n1 * n2:
            raise ValueError(f"figure-eight axis1 {self.axis1.tolist()} and axis2 {self.axis2.tolist()} must be "
                             "non-zero and not parallel (they span the path's plane)")
        self.lambda_end = positive("lambda_end", lambda_end)

    def __call__(self, lam) -> tuple[np.ndarray, np.ndarray]:
        s, c = np.sin(lam), np.cos(lam)
        s2, c2 = np.sin(2 * lam), np.cos(2 * lam)
        outer = np.multiply.outer
        p = self.center + outer(s, self.axis1) + outer(0.5 * s2, self.axis2)
        dp = outer(c, self.axis1) + outer(c2, self.axis2)
        return p, dp


PATHS = {"figure_eight": FigureEight, "modified_helix": ModifiedHelix, "tilted_figure_eight": TiltedFigureEight}
