"""The ``[resolution]`` table: how the Jacobians are inverted (``smgym.resolution.Resolver``): ``rcond``, the
relative cutoff below which singular values count as zero (dimensionless), and ``damping``, the rho of the damped
least-squares inverse of eq. (8) (in the singular values' units; 0: the plain pseudo-inverse)."""

from __future__ import annotations

from ..resolution import Resolver
from .reader import Reader

#: what each key of [resolution] means: (unit, meaning); the manual's reference shows it
KEYS = {"resolution": {
    "rcond": ("1", "singular values below rcond times the largest count as zero"),
    "damping": ("singular-value units", "rho of the damped least-squares inverse (8); 0 the plain pseudo-inverse"),
}}


def read_resolution(r: Reader, n: int) -> Resolver:
    rcond, damping = r.num("rcond", 1e-6, gt=0), r.num("damping", 0.0, ge=0)
    with r.building():
        resolver = Resolver(n, rcond=rcond, damping=damping)
    r.done()
    return resolver
