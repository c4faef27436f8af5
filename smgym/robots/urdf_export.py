"""URDF text from a SerialChain: exactly the chain's kinematics, with simple solid-cylinder links for PyBullet.

Joint k's ``<origin>`` is the chain's fixed transform F_k and its ``<axis>`` the chain's axis k, so the URDF
link frames are the chain's builder link frames (``SerialChain.link_frames``) and ``from_urdf`` of the text gives
the chain back. A fixed joint ``tool`` places the tool frame. ``chain.base`` is *not* written: it is the world
pose of ``base_link``, passed to ``pybullet.loadURDF`` as basePosition / baseOrientation (see
``smgym.envs.bullet_arm.BulletArm``).

Links are named ``base_link``, ``link1``..``linkn``, ``tool``; joints keep ``chain.joint_names`` (the tool joint
is ``tool_joint``). Every link but the tool carries a visual and a collision cylinder of radius ``link_radius``
along its segment, from its joint origin to the next joint's origin (the tool for link n); a segment shorter
than 1 nm becomes a sphere. Its ``<inertial>`` is that solid of uniform ``density``, COM at the segment's
midpoint. Colours alternate between consecutive links. ``collision="capsule"`` writes the collision cylinders as
capsules (PyBullet's ``<capsule>``) instead, the shapes of ``smgym.geometry.links.capsules``.

Scenarios with a parametric model (planar, puma560) generate their URDF at run time from the same chain
(``Scenario.urdf_path``). The copies under ``envs/robots`` are for reading; ``smgym urdf SCENARIO OUT.urdf``
writes them and a test checks that they equal the generated text.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from .._checks import positive
from .chain import JointLimits, SerialChain
from .transforms import pose, z_to

_MIN_SEGMENT = 1e-9  # m: shorter segments get a sphere instead of a cylinder
_RIGID_TOL = 1e-9  # how far R^T R may be from I for a transform to count as rigid
_LINK_COLOURS = (("smgym_orange", (0.93, 0.55, 0.14, 1.0)), ("smgym_blue", (0.22, 0.42, 0.69, 1.0)))
_BASE_COLOUR = ("smgym_grey", (0.35, 0.35, 0.35, 1.0))
_TOOL_COLOUR = ("smgym_red", (0.85, 0.1, 0.1, 1.0))
_REGENERATE = "python -m smgym.robots.urdf_export envs/robots"


# ---------------------------------------------------------------------------- numbers and frames
def _f(x: float) -> str:
    """Shortest round-trip text of a float (repr), with -0.0 written as 0.0."""
    return repr(float(x) + 0.0)


def _v(values: Sequence[float]) -> str:
    return " ".join(_f(x) for x in values)


def _attr(text: str) -> str:
    return escape(text, {'"': "&quot;"})


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw (rad) of a rotation R (3, 3), with R = Rz(yaw) Ry(pitch) Rx(roll).

    Inverse of ``transforms.rpy`` to machine precision everywhere, gimbal lock included: yaw first, then roll and
    pitch from Rz(yaw)^T R, whose entries are well conditioned even when cos(pitch) is tiny.
    """
    R = np.asarray(R, dtype=float)
    yaw = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    M = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ R  # = Ry(pitch) Rx(roll)
    return math.atan2(-M[1, 2], M[1, 1]), math.atan2(-M[2, 0], M[0, 0]), yaw


def _check_rigid(what: str, T: np.ndarray) -> None:
    R = T[:3, :3]
    ok = (
        np.all(np.isfinite(T))
        and np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), rtol=0.0, atol=_RIGID_TOL)
        and np.allclose(R.T @ R, np.eye(3), rtol=0.0, atol=_RIGID_TOL)
        and np.linalg.det(R) > 0.0
    )
    if not ok:
        raise ValueError(f"{what} is not a finite rigid transform (rotation + translation), got\n{T}")


def _origin(T: np.ndarray, indent: str) -> str:
    return f'{indent}<origin xyz="{_v(T[:3, 3])}" rpy="{_v(rpy_of(T[:3, :3]))}"/>'


# ---------------------------------------------------------------------------- link solids
class _Solid:
    """A link's solid: geometry XML, its pose in the link frame (4, 4), mass (kg), principal inertia (kg m^2)."""

    __slots__ = ("geometry", "frame", "mass", "inertia")

    def __init__(self, geometry: str, frame: np.ndarray, mass: float, inertia: tuple[float, float, float]):
        self.geometry = geometry
        self.frame = frame
        self.mass = mass
        self.inertia = inertia


def _segment_solid(end: np.ndarray, radius: float, density: float, min_mass: float) -> _Solid:
    """The solid cylinder from the link origin to ``end`` (3,) m, or a sphere of ``radius`` if it is too short.

    The inertia is about the COM (the segment's midpoint), in the solid's frame (cylinder axis = z).
    """
    length = float(np.linalg.norm(end))
    if length < _MIN_SEGMENT:
        mass = max(density * 4.0 / 3.0 * math.pi * radius**3, min_mass)
        i = 0.4 * mass * radius**2
        return _Solid(f'<sphere radius="{_f(radius)}"/>', np.eye(4), mass, (i, i, i))
    mass = max(density * math.pi * radius**2 * length, min_mass)
    ixx = mass * (3.0 * radius**2 + length**2) / 12.0
    izz = 0.5 * mass * radius**2
    frame = pose(0.5 * end, z_to(end))
    return _Solid(f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>', frame, mass, (ixx, ixx, izz))


def _material(colour: tuple[str, tuple[float, ...]], indent: str) -> str:
    name, rgba = colour
    return f'{indent}<material name="{name}"><color rgba="{_v(rgba)}"/></material>'


def _link(name: str, solid: _Solid, colour: tuple[str, tuple[float, ...]], *, collision: str | None = "cylinder"
          ) -> list[str]:
    a, b, c = solid.inertia
    lines = [
        f'  <link name="{name}">',
        "    <inertial>",
        _origin(solid.frame, "      "),
        f'      <mass value="{_f(solid.mass)}"/>',
        f'      <inertia ixx="{_f(a)}" ixy="0.0" ixz="0.0" iyy="{_f(b)}" iyz="0.0" izz="{_f(c)}"/>',
        "    </inertial>",
        "    <visual>",
        _origin(solid.frame, "      "),
        f"      <geometry>{solid.geometry}</geometry>",
        _material(colour, "      "),
        "    </visual>",
    ]
    if collision is not None:
        geometry = solid.geometry.replace("<cylinder ", "<capsule ") if collision == "capsule" else solid.geometry
        lines += [
            "    <collision>",
            _origin(solid.frame, "      "),
            f"      <geometry>{geometry}</geometry>",
            "    </collision>",
        ]
    lines.append("  </link>")
    return lines


# ---------------------------------------------------------------------------- joints
def _joint_limits(chain: SerialChain) -> list[tuple[str, str]]:
    """(URDF joint type, <limit> attributes) per joint, checking that PyBullet's motors can use the limits."""
    lim = chain.limits
    n = chain.n
    arrays = [np.asarray(a, dtype=float) for a in (lim.lower, lim.upper, lim.velocity, lim.effort)]
    if any(a.shape != (n,) for a in arrays):
        raise ValueError(f"chain {chain.name!r}: joint limits must have shape ({n},), got {[a.shape for a in arrays]}")
    out = []
    for k, joint in enumerate(chain.joint_names):
        lower, upper, velocity, effort = (float(a[k]) for a in arrays)
        for what, value in (("velocity", velocity), ("effort", effort)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(
                    f"joint {joint!r} of chain {chain.name!r} has {what} limit {value!r}: PyBullet velocity motors "
                    "need finite positive velocity and effort limits; give the chain finite JointLimits"
                )
        motor = f'velocity="{_f(velocity)}" effort="{_f(effort)}"'
        if lower == -math.inf and upper == math.inf:
            out.append(("continuous", motor))
        elif math.isfinite(lower) and math.isfinite(upper) and lower <= upper:
            out.append(("revolute", f'lower="{_f(lower)}" upper="{_f(upper)}" {motor}'))
        else:
            raise ValueError(
                f"joint {joint!r} of chain {chain.name!r} has position limits [{lower!r}, {upper!r}]: need both "
                "finite with lower <= upper (revolute) or both infinite (continuous)"
            )
    return out


def _joint(name: str, kind: str, parent: str, child: str, origin: np.ndarray, axis=None, limit=None) -> list[str]:
    lines = [
        f'  <joint name="{_attr(name)}" type="{kind}">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        _origin(origin, "    "),
    ]
    if axis is not None:
        lines.append(f'    <axis xyz="{_v(axis)}"/>')
    if limit is not None:
        lines += [f"    <limit {limit}/>", '    <dynamics damping="0.0" friction="0.0"/>']
    lines.append("  </joint>")
    return lines


# ---------------------------------------------------------------------------- public API
def to_urdf(
    chain: SerialChain,
    *,
    name: str | None = None,
    link_radius: float = 0.04,
    density: float = 1000.0,
    min_mass: float = 0.1,
    collision: str = "cylinder",
) -> str:
    """URDF text of ``chain``: its joints, links ``base_link``, ``link1``..``linkn`` and a fixed ``tool`` link.

    Args:
        chain: the arm; its limits need finite positive velocity (rad/s) and effort (N m) for every joint, and
            position limits that are both finite (``revolute``) or both infinite (``continuous``).
        name: the robot's name (default ``chain.name``).
        link_radius: radius (m) of the link cylinders (and of the spheres of zero-length links).
        density: density (kg/m^3) of the solid links.
        min_mass: lower bound (kg) on every link's mass.
        collision: the links' collision solids: "cylinder" (the visual cylinders) or "capsule" (PyBullet's
            ``<capsule radius length>``, length between the hemispheres' centres: the cylinders with round ends,
            ``smgym.geometry.links.capsules``). Inertia and visuals are the cylinders' either way.

    ``chain.base`` is not in the text: load the URDF with the base pose as basePosition / baseOrientation.

    Raises:
        ValueError: for infinite or non-positive velocity/effort limits, half-open position limits, non-rigid
            fixed transforms, or non-positive sizes (each naming the joint or value).
    """
    radius = positive("link_radius", link_radius)
    density = positive("density", density)
    min_mass = positive("min_mass", min_mass)
    if collision not in ("cylinder", "capsule"):
        raise ValueError(f"collision must be 'cylinder' or 'capsule', got {collision!r}")
    kinds = _joint_limits(chain)
    n = chain.n
    for k in range(n):
        _check_rigid(f"chain {chain.name!r} fixed transform of joint {chain.joint_names[k]!r}", chain.fixed[k])
    _check_rigid(f"chain {chain.name!r} tool transform", chain.tool)
    robot = chain.name if name is None else str(name)
    links = [f"link{k + 1}" for k in range(n)]
    ends = [chain.fixed[k][:3, 3] for k in range(1, n)] + [chain.tool[:3, 3]]

    label = escape(chain.name).replace("--", "- -")  # "--" may not appear in an XML comment
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by smgym.robots.urdf_export from SerialChain {label!r}; do not edit by hand",
        f"     (regenerate, e.g. {_REGENERATE}). The chain's base pose is not in this file:",
        "     it is the world pose of base_link, given to loadURDF. -->",
        f'<robot name="{_attr(robot)}">',
    ]
    lines += _link("base_link", _segment_solid(chain.fixed[0][:3, 3], radius, density, min_mass), _BASE_COLOUR,
                   collision=collision)
    parent = "base_link"
    for k in range(n):
        kind, limit = kinds[k]
        lines += _joint(chain.joint_names[k], kind, parent, links[k], chain.fixed[k], chain.axes[k], limit)
        solid = _segment_solid(ends[k], radius, density, min_mass)
        lines += _link(links[k], solid, _LINK_COLOURS[k % len(_LINK_COLOURS)], collision=collision)
        parent = links[k]
    lines += _joint("tool_joint", "fixed", parent, "tool", chain.tool)
    tip = _segment_solid(np.zeros(3), 0.5 * radius, density, min_mass)
    lines += _link("tool", tip, _TOOL_COLOUR, collision=None)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def write_urdf(chain: SerialChain, path: str | Path, **kw) -> Path:
    """Write ``to_urdf(chain, **kw)`` to ``path`` (UTF-8, LF line ends; parent folders created); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_urdf(chain, **kw), encoding="utf-8", newline="\n")
    return path


def motor_limits(n: int, velocity: float, effort: float) -> JointLimits:
    """Limits of n continuous joints (no position limits) with one speed (rad/s) and effort (N m) each."""
    velocity = positive("velocity", velocity)
    effort = positive("effort", effort)
    inf = np.full(n, np.inf)
    return JointLimits(-inf, inf.copy(), np.full(n, velocity), np.full(n, effort))
