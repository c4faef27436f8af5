"""The planar chain of n equal links (eq. 54): every joint turns about z, every link is L along x."""

from __future__ import annotations

import numpy as np

from .._checks import positive
from .chain import JointLimits, Point, SerialChain
from .transforms import translation


def planar(n: int, L: float = 1.0, *, limits: JointLimits | None = None) -> SerialChain:
    """A planar nR arm in the xy plane with links of length ``L`` (m), joint 1 at the origin.

    Characteristic points ``p1..pn`` are the link end-points of eq. (54); ``pn`` is the end effector.
    ``limits`` are optional joint limits, shape (n,) each (default unknown).
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    L = positive("L", L)
    fixed = np.stack([np.eye(4)] + [translation(x=L)] * (n - 1))
    axes = np.tile([0.0, 0.0, 1.0], (n, 1))
    points = [Point(f"p{k + 1}", k + 1, (L, 0.0, 0.0)) for k in range(n)]
    return SerialChain(fixed, axes, points, tool=translation(x=L), limits=limits, name=f"planar{n}r")
