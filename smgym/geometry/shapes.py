"""Collision shapes of links and obstacles, in their own frames (metres), and their python-fcl geometries.

Each shape is centred on its frame's origin; the round shapes' axis is the frame's z axis (as URDF and
python-fcl have them). ``radius`` is each shape's bounding radius about that origin, for the broad phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._checks import finite_array, positive

KINDS = ("sphere", "box", "cylinder", "capsule", "convex")


@dataclass(frozen=True)
class Sphere:
    """A sphere of ``radius`` (m)."""

    r: float
    kind = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "r", positive("sphere radius", self.r))

    @property
    def radius(self) -> float:
        return self.r

    def fcl(self):
        import fcl

        return fcl.Sphere(self.r)


@dataclass(frozen=True)
class Box:
    """A box of full side lengths ``size`` (3,) (m) along x, y, z."""

    size: tuple[float, float, float]
    kind = "box"

    def __post_init__(self) -> None:
        s = finite_array("box size", self.size, (3,))
        for a, v in zip("xyz", s):
            positive(f"box size along {a}", v)
        object.__setattr__(self, "size", tuple(float(v) for v in s))

    @property
    def radius(self) -> float:
        return 0.5 * math.sqrt(sum(v * v for v in self.size))

    def fcl(self):
        import fcl

        return fcl.Box(*self.size)


@dataclass(frozen=True)
class Cylinder:
    """A cylinder of ``r`` (m) and ``length`` (m) along z, centred."""

    r: float
    length: float
    kind = "cylinder"

    def __post_init__(self) -> None:
        object.__setattr__(self, "r", positive("cylinder radius", self.r))
        object.__setattr__(self, "length", positive("cylinder length", self.length))

    @property
    def radius(self) -> float:
        return math.hypot(self.r, 0.5 * self.length)

    def fcl(self):
        import fcl

        return fcl.Cylinder(self.r, self.length)


@dataclass(frozen=True)
class Capsule:
    """A capsule: the points within ``r`` (m) of the segment of ``length`` (m) along z, centred (the distance
    between the centres of its two hemispheres)."""

    r: float
    length: float
    kind = "capsule"

    def __post_init__(self) -> None:
        object.__setattr__(self, "r", positive("capsule radius", self.r))
        length = float(self.length)
        if not (math.isfinite(length) and length >= 0.0):
            raise ValueError(f"capsule length must be a finite number >= 0, got {self.length!r}")
        object.__setattr__(self, "length", length)

    @property
    def radius(self) -> float:
        return self.r + 0.5 * self.length

    def fcl(self):
        import fcl

        return fcl.Capsule(self.r, self.length)


@dataclass(frozen=True)
class Convex:
    """A convex polytope: ``vertices`` (k, 3) m and triangular ``faces`` (f, 3) (vertex indices, counter-clockwise
    seen from outside), e.g. a mesh's convex hull (``smgym.geometry.meshes``)."""

    vertices: np.ndarray = field(repr=False)
    faces: np.ndarray = field(repr=False)
    kind = "convex"

    def __post_init__(self) -> None:
        v = finite_array("convex vertices", self.vertices, (None, 3))
        f = np.asarray(self.faces)
        if v.shape[0] < 4:
            raise ValueError(f"convex vertices: a polytope needs at least 4, got {v.shape[0]}")
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 4 or not np.issubdtype(f.dtype, np.integer) \
                or f.min() < 0 or f.max() >= v.shape[0]:
            raise ValueError(f"convex faces must be (f >= 4, 3) vertex indices below {v.shape[0]}, got shape "
                             f"{f.shape}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f.astype(np.int64))

    @property
    def radius(self) -> float:
        return float(np.sqrt((self.vertices**2).sum(axis=1).max()))

    def fcl(self):
        import fcl

        polygons = np.hstack([np.full((self.faces.shape[0], 1), 3), self.faces]).ravel()
        return fcl.Convex(self.vertices, self.faces.shape[0], polygons)


Shape = Sphere | Box | Cylinder | Capsule | Convex


def make(kind: str, **size) -> Shape:
    """A shape from a scenario table: ``kind`` in KINDS with its sizes (sphere: r; box: size; cylinder and capsule:
    r, length). Unknown kinds and keys are errors naming them."""
    table = {"sphere": (Sphere, ("r",)), "box": (Box, ("size",)), "cylinder": (Cylinder, ("r", "length")),
             "capsule": (Capsule, ("r", "length"))}
    if kind not in table:
        raise ValueError(f"unknown shape {kind!r}; valid shapes are {list(table)} (and 'convex' from a mesh file)")
    cls, keys = table[kind]
    bad, missing = sorted(set(size) - set(keys)), [k for k in keys if k not in size]
    if bad or missing:
        raise ValueError(f"a {kind} takes {list(keys)}; " + (f"unknown {bad}" if bad else f"missing {missing}"))
    return cls(**size)
