"""The collision shapes of a robot's links, each fixed in one of the chain's frames, and its self-collision pairs.

A ``LinkShape`` is a shape rigidly attached to chain link ``link`` (0 = the fixed base, k = the link moved by
joint k) at ``offset`` in the chain's frame ``link`` (``KinState.frames[link]``, whose z axis is joint k's axis):
its world pose is ``kin.frames[link] @ offset``.

Where they come from:

* ``from_urdf_collisions``: every ``<collision>`` of a URDF's links on the chain and of the links rigidly attached
  to them (fixed joints, and movable joints held at a given position, e.g. the Panda's fingers) as the URDF has them
  (box, sphere, cylinder, capsule, and meshes as their convex hulls, ``smgym.geometry.meshes``);
* ``capsules``: for the generated planar and PUMA arms (``smgym.robots.urdf_export``), one capsule per link
  around the segment that the export draws as a cylinder;
* ``capsules`` of a given radius about the chain's axis, for a URDF robot too (``link_shapes = "axes"``): a link as
  its kinematic segment, the characteristic points of Sec. 4.5 made continuous;
* ``as_capsules``: any of these with each shape replaced by a sphere or capsule holding it
  (``smgym.geometry.fit``), whose distances have closed forms;
* ``for_scenario``: whichever a loaded scenario's robot has (``[robot] link_shapes``).

``self_pairs`` picks the pairs of shapes that a self-collision constraint should watch.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from .._checks import finite_array, positive
from ..robots.chain import SerialChain
from ..robots.transforms import pose, rpy, z_to
from ..robots.urdf import Joint, floats, read_tree  # the joint tree exactly as from_urdf reads it
from .distance import Body, signed_distance
from .meshes import load_convex
from .shapes import Box, Capsule, Cylinder, Shape, Sphere

#: the radius (m) of the generated URDFs' link cylinders (``urdf_export.to_urdf``'s default ``link_radius``)
LINK_RADIUS = 0.04
_MIN_SEGMENT = 1e-9  # m: as urdf_export, a shorter segment is a sphere (a capsule of length 0)
_ALWAYS = 0.95  # a pair overlapping in this fraction of the sampled configurations is always in contact


@dataclass(frozen=True)
class LinkShape:
    """A collision shape on a chain link.

    Attributes:
        name: the URDF link's name; a link's second, third... shapes are "name#2", "name#3"...
        link: the chain link: 0 = base (fixed), k = the link moved by joint k (1..n).
        shape: the shape, in its own frame.
        offset: (4, 4) pose of the shape's frame in the chain's frame ``link`` (``KinState.frames[link]``).
    """

    name: str
    link: int
    shape: Shape
    offset: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.link, (int, np.integer)) or isinstance(self.link, bool) or self.link < 0:
            raise ValueError(f"link shape {self.name!r}: link must be an integer >= 0, got {self.link!r}")
        T = finite_array(f"link shape {self.name!r} offset", self.offset, (4, 4))
        object.__setattr__(self, "link", int(self.link))
        object.__setattr__(self, "offset", T)

    @property
    def link_name(self) -> str:
        """The URDF link's name (``name`` without its "#k" suffix)."""
        return self.name.split("#", 1)[0]

    def pose(self, frames: np.ndarray) -> np.ndarray:
        """The shape frame's world pose (4, 4), given the chain's frames (n + 1, 4, 4) (``KinState.frames``)."""
        return frames[self.link] @ self.offset


def poses(shapes: Sequence[LinkShape], frames: np.ndarray) -> np.ndarray:
    """World poses (s, 4, 4) of the shapes' frames, given the chain's frames (n + 1, 4, 4) (``KinState.frames``)."""
    links = np.array([s.link for s in shapes], dtype=int)
    if links.size and links.max() >= frames.shape[0]:
        raise ValueError(f"a shape is on link {links.max()}, but the chain has links 0..{frames.shape[0] - 1}")
    return frames[links] @ np.stack([s.offset for s in shapes]) if links.size else np.zeros((0, 4, 4))


def _builder_frames(chain: SerialChain) -> np.ndarray:
    """The builder's link frame k in the chain's frame k, (n + 1, 4, 4) (identity for the base): the rotation that
    ``SerialChain`` applied to put joint k's axis on z, undone (it does not depend on q)."""
    kin = chain.forward(np.zeros(chain.n))
    out = np.empty((chain.n + 1, 4, 4))
    out[0] = np.eye(4)
    out[1:] = np.linalg.solve(kin.frames[1:], chain.link_frames(kin))
    out[:, 3] = (0.0, 0.0, 0.0, 1.0)
    out[:, :3, 3] = 0.0
    return out


# ---------------------------------------------------------------------------------------------- generated arms
def capsules(chain: SerialChain, radius: float = LINK_RADIUS) -> tuple[LinkShape, ...]:
    """One capsule of ``radius`` (m) per link of a chain's generated URDF (``urdf_export.to_urdf``): around the
    segment from the link's joint origin to the next joint's origin (the tool for link n; for the base, from its
    origin to joint 1's origin), where the export puts a cylinder of the same radius (a capsule of length 0, a
    sphere, where the segment is shorter than 1 nm, as the export's sphere). Names as the export's links:
    "base_link", "link1".."linkn"."""
    r = positive("link radius", radius)
    align = _builder_frames(chain)
    ends = [chain.fixed[0][:3, 3]] + [chain.link_end(k) for k in range(1, chain.n + 1)]
    out = []
    for k, end in enumerate(ends):
        length = float(np.linalg.norm(end))
        frame = pose(0.5 * end, z_to(end)) if length >= _MIN_SEGMENT else np.eye(4)
        out.append(LinkShape("base_link" if k == 0 else f"link{k}", k,
                             Capsule(r, length if length >= _MIN_SEGMENT else 0.0), align[k] @ frame))
    return tuple(out)


# ---------------------------------------------------------------------------------------------- URDF collisions
def resolve_mesh(filename: str, urdf: Path) -> Path:
    """The file of a URDF ``<mesh filename>``: absolute, ``file://``, relative to the URDF's folder, or
    ``package://PKG/PATH`` (looked up as ``PKG/PATH`` and ``PATH`` in the URDF's folder and its parents, as
    PyBullet and ``smgym.scenario`` read PyBullet's data, whose URDFs write ``package://meshes/...``).

    Raises:
        ValueError: naming the URDF and the filename when no candidate exists.
    """
    folder = Path(urdf).resolve().parent
    text = filename.strip()
    if text.startswith("file://"):
        text = text[len("file://"):]
    candidates: list[Path] = []
    if text.startswith("package://"):
        rest = Path(text[len("package://"):])
        tails = [rest] + ([Path(*rest.parts[1:])] if len(rest.parts) > 1 else [])
        candidates = [base / tail for tail in tails for base in (folder, *folder.parents)]
    elif Path(text).is_absolute():
        candidates = [Path(text)]
    else:
        candidates = [folder / text]
    for c in candidates:
        if c.is_file():
            return c
    raise ValueError(f"URDF {urdf}: mesh file {filename!r} not found (looked for {candidates[0]}"
                     + (f" and {len(candidates) - 1} other places)" if len(candidates) > 1 else ")"))


def _attr(el: ET.Element, key: str, what: str) -> float:
    v = el.get(key)
    if v is None:
        raise ValueError(f"{what}: <{el.tag}> needs a {key!r} attribute")
    try:
        x = float(v)
    except ValueError:
        raise ValueError(f"{what}: <{el.tag} {key}={v!r}> is not a number") from None
    if not math.isfinite(x):
        raise ValueError(f"{what}: <{el.tag} {key}={v!r}> must be finite")
    return x


def _geometry(geom: ET.Element | None, urdf: Path, what: str) -> Shape:
    """The shape of a ``<collision><geometry>``: box, sphere, cylinder, capsule or mesh (its convex hull)."""
    if geom is None or len(geom) != 1:
        raise ValueError(f"{what}: <geometry> must hold exactly one shape")
    g = geom[0]
    with _named(what):
        if g.tag == "box":
            if g.get("size") is None:
                raise ValueError(f"{what}: <box> needs a 'size' attribute")
            return Box(tuple(floats(g.get("size"), (), f"{what} box size")))
        if g.tag == "sphere":
            return Sphere(_attr(g, "radius", what))
        if g.tag == "cylinder":
            return Cylinder(_attr(g, "radius", what), _attr(g, "length", what))
        if g.tag == "capsule":  # PyBullet's (and ROS's) extension: length between the hemispheres' centres
            return Capsule(_attr(g, "radius", what), _attr(g, "length", what))
        if g.tag == "mesh":
            name = g.get("filename")
            if not name:
                raise ValueError(f"{what}: <mesh> needs a filename")
            scale = floats(g.get("scale"), (1.0, 1.0, 1.0), f"{what} mesh scale")
            return load_convex(resolve_mesh(name, urdf), scale)
    raise ValueError(f"{what}: unknown geometry <{g.tag}>; known are box, sphere, cylinder, capsule and mesh")


class _named:
    """Prefix a ValueError raised inside with ``what`` unless it already names it."""

    def __init__(self, what: str):
        self.what = what

    def __enter__(self):
        return self

    def __exit__(self, kind, err, tb):
        if kind is ValueError and self.what not in str(err):
            raise ValueError(f"{self.what}: {err}") from None
        return False


def _joint_motion(j: Joint, value: float) -> np.ndarray:
    """A movable joint's transform (4, 4) from its parent link to its child held at ``value`` (rad or m)."""
    axis = j.axis / np.linalg.norm(j.axis)
    if j.kind == "prismatic":
        return j.origin @ pose(value * axis)
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    R = np.eye(3) + math.sin(value) * K + (1.0 - math.cos(value)) * K @ K
    return j.origin @ pose(rotation=R)


def link_groups(chain: SerialChain, urdf: str | Path, base_link: str | None = None, tip_link: str | None = None,
                held: Mapping[str, float] | None = None) -> dict[str, tuple[int, np.ndarray]]:
    """URDF link name -> (chain link, its frame (4, 4) in the chain's frame of that link), for every link rigid
    with a chain link: the base link and the child link of each chain joint, and every link joined to one of
    those by fixed joints or by movable joints named in ``held`` (held at that position, rad or m), in either
    direction along the tree. Links beyond other movable joints (not held) are left out.

    The chain's joints are found by name (``chain.joint_names``): the chain must come from this URDF
    (``from_urdf``, or ``urdf_export.to_urdf`` of the chain).

    Raises:
        ValueError: for a URDF that cannot be read, unknown base, tip, held or chain joint names, or a chain
            whose joints do not follow each other in the URDF, naming them.
    """
    urdf = Path(urdf)
    root, by_child, links = read_tree(urdf)
    joints = {j.name: j for j in by_child.values()}
    if base_link is None:
        roots = [lk for lk in links if lk not in by_child]
        if len(roots) != 1:
            raise ValueError(f"URDF {urdf.name}: cannot pick a root link among {roots}; give base_link")
        base_link = roots[0]
    for what, lk in (("base_link", base_link), ("tip_link", tip_link)):
        if lk is not None and lk not in links:
            raise ValueError(f"URDF {urdf.name} has no link {lk!r} ({what}); its links are {links}")
    held = {str(k): float(v) for k, v in (held or {}).items()}
    bad = [name for name in held if name not in joints]
    if bad:
        raise ValueError(f"URDF {urdf.name} has no joints {bad} (held); its joints are {list(joints)}")
    missing = [name for name in chain.joint_names if name not in joints]
    if missing:
        raise ValueError(f"URDF {urdf.name} has no joints {missing} of chain {chain.name!r}; its joints are "
                         f"{list(joints)}")

    def rigid(j: Joint) -> np.ndarray | None:  # the parent -> child transform of a joint that does not move
        if j.name in chain.joint_names:
            return None
        if j.kind == "fixed":
            return j.origin
        if j.name in held:
            if j.kind not in ("revolute", "continuous", "prismatic"):
                raise ValueError(f"URDF {urdf.name}: held joint {j.name!r} is {j.kind!r}; only revolute, "
                                 "continuous and prismatic joints can be held")
            return _joint_motion(j, held[j.name])
        return None

    children: dict[str, list[Joint]] = {}
    for j in by_child.values():
        children.setdefault(j.parent, []).append(j)
    align = _builder_frames(chain)
    anchors = [base_link] + [joints[name].child for name in chain.joint_names]
    groups: dict[str, tuple[int, np.ndarray]] = {}
    for k, anchor in enumerate(anchors):
        if anchor in groups:
            raise ValueError(f"URDF {urdf.name}: link {anchor!r} of chain joint {k} is rigid with chain link "
                             f"{groups[anchor][0]}")
        stack = [(anchor, align[k])]
        groups[anchor] = (k, align[k])
        while stack:
            lk, T = stack.pop()
            steps = [(j.child, T @ M) for j in children.get(lk, []) if (M := rigid(j)) is not None]
            up = by_child.get(lk)
            if up is not None and (M := rigid(up)) is not None:
                steps.append((up.parent, T @ np.linalg.inv(M)))
            for other, T2 in steps:
                if other not in groups:
                    groups[other] = (k, T2)
                    stack.append((other, T2))
    for k, name in enumerate(chain.joint_names, start=1):  # joint k must move link k relative to link k - 1
        parent = joints[name].parent
        if groups.get(parent, (None,))[0] != k - 1:
            raise ValueError(f"URDF {urdf.name}: chain joint {name!r} (joint {k}) hangs from link {parent!r}, which "
                             f"is not rigid with chain link {k - 1}; the chain does not come from this URDF")
    if tip_link is not None and groups.get(tip_link, (None,))[0] != chain.n:
        raise ValueError(f"URDF {urdf.name}: tip_link {tip_link!r} is not rigid with the chain's last link")
    return groups


def from_urdf_collisions(chain: SerialChain, urdf: str | Path, base_link: str | None = None,
                         tip_link: str | None = None, held: Mapping[str, float] | None = None
                         ) -> tuple[LinkShape, ...]:
    """The ``<collision>`` shapes of the URDF links rigid with the chain's links (``link_groups``), each with its
    ``<origin>`` composed into the chain frame of its link; meshes become their convex hulls (scaled by their
    ``scale``), as PyBullet makes of them. Links with no collision give nothing.

    ``held`` names movable joints off the chain held at a position (rad or m), e.g. the Panda's fingers at 0.04 m
    (``Scenario.fixed_joints``): their links ride on the link they hang from. Without it they are left out.

    Raises:
        ValueError: as ``link_groups``, and for an unreadable collision (unknown geometry, bad numbers, a mesh
            file missing or flat), naming the URDF, the link and the value.
    """
    urdf = Path(urdf)
    groups = link_groups(chain, urdf, base_link, tip_link, held)
    root = read_tree(urdf)[0]
    out: list[LinkShape] = []
    for lk in root.findall("link"):
        name = lk.get("name")
        if name not in groups:
            continue
        k, T = groups[name]
        for i, col in enumerate(lk.findall("collision")):
            what = f"URDF {urdf.name} link {name!r} collision {i + 1}"
            o = col.find("origin")
            xyz = floats(o.get("xyz") if o is not None else None, (0, 0, 0), f"{what} origin xyz")
            ang = floats(o.get("rpy") if o is not None else None, (0, 0, 0), f"{what} origin rpy")
            shape = _geometry(col.find("geometry"), urdf, what)
            out.append(LinkShape(name if i == 0 else f"{name}#{i + 1}", k, shape, T @ pose(xyz, rpy(*ang))))
    return tuple(out)


def as_capsules(shapes: Sequence[LinkShape]) -> tuple[LinkShape, ...]:
    """Each shape replaced by a sphere or capsule that holds it (``smgym.geometry.fit.round_stand_in``: a mesh's
    smallest principal-axis capsule), same names and links."""
    from .fit import round_stand_in

    out = []
    for s in shapes:
        shape, frame = round_stand_in(s.shape)
        out.append(LinkShape(s.name, s.link, shape, s.offset @ frame))
    return tuple(out)


# ---------------------------------------------------------------------------------------------- scenarios
LINK_SHAPES = ("collisions", "capsules", "axes")


def for_robot(chain: SerialChain, urdf: str | Path | None, base_link: str | None = None, tip_link: str | None = None,
              held: Mapping[str, float] | None = None, radius: float | None = None,
              link_shapes: str = "collisions") -> tuple[LinkShape, ...]:
    """A URDF robot's collisions (``from_urdf_collisions``; with ``link_shapes="capsules"``, ``as_capsules`` of
    them), or with ``urdf`` None (a parametric model: planar, puma560) or ``link_shapes="axes"`` the capsules of
    ``radius`` about the chain's links from joint origin to joint origin (``capsules``: a generated URDF's links; m,
    default ``LINK_RADIUS``, the radius of the generated URDF's cylinders)."""
    if link_shapes not in LINK_SHAPES:
        raise ValueError(f"unknown link_shapes {link_shapes!r}; valid are {list(LINK_SHAPES)}")
    if urdf is not None and link_shapes != "axes":
        shapes = from_urdf_collisions(chain, urdf, base_link, tip_link, held=held)
        return as_capsules(shapes) if link_shapes == "capsules" else shapes
    return capsules(chain, LINK_RADIUS if radius is None else radius)


class RobotSpec(Protocol):
    """What ``for_scenario`` reads of a loaded scenario (a ``smgym.scenario.Scenario`` is one; any object with these
    attributes will do, so that this room does not import the scenario package, which imports it)."""

    raw: Mapping  # the scenario file's tables: its [robot] table's base_link, tip_link and link_shapes
    robot: SerialChain
    urdf: Path | None  # None for a parametric model (planar, puma560)
    fixed_joints: Mapping[str, float]  # rad or m
    link_radius: float | None  # m


def for_scenario(sc: RobotSpec, radius: float | None = None) -> tuple[LinkShape, ...]:
    """The link shapes of a loaded scenario (``smgym.scenario.load``; any ``RobotSpec``): ``for_robot`` with its
    base and tip links, its ``fixed_joints`` held, its ``[robot] link_shapes``, and ``radius`` (default the
    scenario's ``[robot] link_radius``)."""
    spec = sc.raw.get("robot", {})
    return for_robot(sc.robot, sc.urdf, spec.get("base_link"), spec.get("tip_link"), sc.fixed_joints,
                     sc.link_radius if radius is None else radius, spec.get("link_shapes", "collisions"))


# ---------------------------------------------------------------------------------------------- self-collision
def self_pairs(chain: SerialChain, shapes: Sequence[LinkShape], q_samples: np.ndarray,
               ignore: Iterable[tuple[str, str]] = ()) -> list[tuple[int, int]]:
    """The candidate self-collision pairs (i, j), i < j, of indices into ``shapes``.

    Left out: shapes on the same or adjacent links (link indices differing by at most 1; the base is link 0),
    pairs that overlap (signed distance < 0) at the first sample (the rest pose) or in at least 95 % of the
    samples ``q_samples`` (k, n) rad (always in contact: a constraint could never hold), and the ``ignore``
    pairs of names: a name is a shape's (``"panda_hand#2"``) or a URDF link's (all its shapes).

    Raises:
        ValueError: for names in ``ignore`` that no shape has (naming them), malformed pairs, or ``q_samples``
            that are not finite (k >= 1, n).
    """
    q = finite_array("q_samples", q_samples, (None, chain.n))
    if q.shape[0] == 0:
        raise ValueError("q_samples needs at least one configuration (the rest pose first)")
    names = {s.name for s in shapes} | {s.link_name for s in shapes}
    pairs = []
    for pair in ignore:
        if isinstance(pair, str) or len(pair) != 2:
            raise ValueError(f"ignore pairs must be (name, name), got {pair!r}")
        pairs.append((str(pair[0]), str(pair[1])))
    unknown = sorted({n for pair in pairs for n in pair if n not in names})
    if unknown:
        raise ValueError(f"ignore names {unknown} are no shape's or link's; the shapes are {[s.name for s in shapes]}")
    ignored = {frozenset(p) for p in pairs}

    def skip(a: LinkShape, b: LinkShape) -> bool:
        return any(frozenset((x, y)) in ignored for x in (a.name, a.link_name) for y in (b.name, b.link_name))

    candidates = [(i, j) for i in range(len(shapes)) for j in range(i + 1, len(shapes))
                  if abs(shapes[i].link - shapes[j].link) > 1 and not skip(shapes[i], shapes[j])]
    if not candidates:
        return []
    frames, _ = chain.positions(q)  # (k, n + 1, 4, 4)
    bodies = [Body(s.shape) for s in shapes]
    overlap = np.zeros(len(candidates), dtype=int)
    first = np.zeros(len(candidates), dtype=bool)
    for t in range(q.shape[0]):
        P = poses(shapes, frames[t])
        for b, T in zip(bodies, P):
            b.place(T)
        for c, (i, j) in enumerate(candidates):
            if signed_distance(bodies[i], bodies[j])[0] < 0.0:
                overlap[c] += 1
                first[c] |= t == 0
    always = overlap >= _ALWAYS * q.shape[0]
    return [pair for pair, f, a in zip(candidates, first, always) if not (f or a)]
