"""A serial chain from a URDF's joint origins and axes (how the KUKA iiwa and Franka Panda come in).

Only the kinematic tree is read: for each joint its type, parent, child, ``<origin xyz rpy>``, ``<axis>`` and
``<limit>``. The chain runs from ``base_link`` to ``tip_link``; fixed joints on the way are folded into the
next joint's fixed transform (or into the tool after the last revolute joint). Joints off the path (the
Panda's fingers) are left out.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .chain import JointLimits, Point, SerialChain
from .transforms import pose, rpy

_MOVING = ("revolute", "continuous")


@dataclass(frozen=True)
class Joint:
    """A URDF joint as the chain reads it: origin (4, 4) in the parent link, axis (3,), limits (lower, upper rad,
    velocity rad/s, effort N m)."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float, float, float]  # lower, upper, velocity, effort


def floats(text: str | None, default: Sequence[float], what: str) -> np.ndarray:
    """Three numbers (3,) from a URDF attribute ``text`` (``default`` when absent); an error names ``what``."""
    if text is None:
        return np.asarray(default, dtype=float)
    try:
        v = np.array([float(x) for x in text.split()])
    except ValueError:
        raise ValueError(f"URDF {what}: cannot parse numbers from {text!r}") from None
    if v.shape != (3,):
        raise ValueError(f"URDF {what}: expected 3 numbers, got {text!r}")
    return v


def joints_by_child(root: ET.Element) -> dict[str, Joint]:
    """Every joint of a parsed URDF, keyed by its child link."""
    joints: dict[str, Joint] = {}
    for j in root.findall("joint"):
        name = j.get("name", "?")
        kind = j.get("type")
        parent, child = j.find("parent"), j.find("child")
        if kind is None or parent is None or child is None:
            raise ValueError(f"URDF joint {name!r} needs a type, a parent and a child")
        o = j.find("origin")
        xyz = floats(o.get("xyz") if o is not None else None, (0, 0, 0), f"joint {name} origin xyz")
        ang = floats(o.get("rpy") if o is not None else None, (0, 0, 0), f"joint {name} origin rpy")
        a = j.find("axis")
        axis = floats(a.get("xyz") if a is not None else None, (1, 0, 0), f"joint {name} axis")
        lim = j.find("limit")
        inf = np.inf
        if lim is None:
            limits = (-inf, inf, inf, inf)
        else:
            try:
                limits = tuple(float(lim.get(k, d)) for k, d in
                               (("lower", -inf), ("upper", inf), ("velocity", inf), ("effort", inf)))
            except ValueError:
                raise ValueError(f"URDF joint {name!r}: cannot parse its <limit> attributes") from None
            if kind == "continuous":  # no position limits, whatever lower/upper say; speed and effort stay
                limits = (-inf, inf) + limits[2:]
        joints[child.get("link")] = Joint(
            name, kind, parent.get("link"), child.get("link"), pose(xyz, rpy(*ang)), axis, limits
        )
    return joints


def read_tree(path: Path) -> tuple[ET.Element, dict[str, Joint], list[str]]:
    """A URDF file's parsed root, its joints keyed by child link (``joints_by_child``) and its link names; an
    unreadable file is a ValueError naming it."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise ValueError(f"cannot read URDF {path}: {e}") from None
    return root, joints_by_child(root), [lk.get("name") for lk in root.findall("link")]


def from_urdf(
    path: str | Path,
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    base: np.ndarray | None = None,
    points: Sequence[Point] | None = None,
    name: str | None = None,
) -> SerialChain:
    """A chain from the URDF file ``path``, from ``base_link`` (default: the root) to ``tip_link``.

    ``tip_link`` may be omitted when the tree has a single leaf below the base. ``base`` (4, 4) is the world
    pose of ``base_link``. The default characteristic points are the origins of the moving links (named after
    the links), plus the tip link's origin when fixed joints lie beyond the last revolute joint.
    """
    path = Path(path)
    root, by_child, links = read_tree(path)
    children = set(by_child)
    roots = [lk for lk in links if lk not in children]
    if base_link is None:
        if len(roots) != 1:
            raise ValueError(f"URDF {path.name}: cannot pick a root link among {roots}; give base_link")
        base_link = roots[0]
    elif base_link not in links:
        raise ValueError(f"URDF {path.name} has no link {base_link!r}; links are {links}")
    if tip_link is None:
        parents = {j.parent for j in by_child.values()}
        leaves = [lk for lk in links if lk not in parents and _reaches(lk, base_link, by_child)]
        if len(leaves) != 1:
            raise ValueError(f"URDF {path.name}: several tip links {leaves}; give tip_link")
        tip_link = leaves[0]
    if tip_link not in links:
        raise ValueError(f"URDF {path.name} has no link {tip_link!r}; links are {links}")
    chain: list[Joint] = []
    lk = tip_link
    while lk != base_link:
        if lk not in by_child:
            raise ValueError(f"URDF {path.name}: {tip_link!r} is not below {base_link!r}")
        chain.append(by_child[lk])
        lk = by_child[lk].parent
    chain.reverse()

    fixed, axes, names, lims, moving_links = [], [], [], [], []
    acc = np.eye(4)
    for j in chain:
        acc = acc @ j.origin
        if j.kind in _MOVING:
            fixed.append(acc)
            axes.append(j.axis)
            names.append(j.name)
            lims.append(j.limits)
            moving_links.append(j.child)
            acc = np.eye(4)
        elif j.kind != "fixed":
            raise ValueError(f"URDF {path.name}: joint {j.name!r} of type {j.kind!r} on the chain; only revolute")
    if not fixed:
        raise ValueError(f"URDF {path.name}: no revolute joint between {base_link!r} and {tip_link!r}")
    lim = np.array(lims).T
    limits = JointLimits(lim[0], lim[1], lim[2], lim[3])
    if points is None:
        points = [Point(lk, k + 1, (0.0, 0.0, 0.0)) for k, lk in enumerate(moving_links)]
        if tip_link not in moving_links:
            points.append(Point(tip_link, len(fixed), tuple(acc[:3, 3])))
    return SerialChain(
        np.stack(fixed), np.stack(axes), points, base=base, tool=acc, joint_names=names, limits=limits,
        name=name or path.stem,
    )


def _reaches(link: str, ancestor: str, by_child: dict[str, Joint]) -> bool:
    while link != ancestor:
        if link not in by_child:
            return False
        link = by_child[link].parent
    return True
