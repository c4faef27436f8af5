"""The file that ``[robot] inertials`` names: a TOML table per URDF link of its mass (kg), centre of mass ``origin``
(3,) m in the link frame, and ``inertia`` [xx, yy, zz, xy, xz, yz] (kg m^2) about it."""

from __future__ import annotations

import re
from pathlib import Path

from .cache import cached_urdf
from .files import tomllib
from .reader import Reader

#: what each key of an inertials file's link table means: (unit, meaning); the manual's reference shows it
KEYS = {"inertials.<link>": {
    "mass": ("kg", "the link's mass"),
    "origin": ("m", "its centre of mass in the link frame (3,)"),
    "inertia": ("kg m^2", "[xx, yy, zz, xy, xz, yz] about the centre of mass"),
}}


def with_inertials(r: Reader, urdf: Path, file: Path) -> Path:
    """[robot] inertials: a TOML file (relative to the scenario) of link name -> {mass (kg), origin (3,) m, the
    centre of mass in the link frame, inertia [xx, yy, zz, xy, xz, yz] (kg m^2) about it}, replacing those links'
    <inertial> in the URDF (its kinematics unchanged). Returns the cached copy, mesh paths made absolute."""
    path = (file.parent / r.text("inertials")).resolve()
    try:
        table = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise r.err("inertials", f"cannot read {path}: {e}") from None
    text = urdf.read_text()
    for link, spec in table.items():
        lr = Reader(spec, f"inertials.{link}", path)
        mass, com = lr.num("mass", gt=0), [repr(float(v)) for v in lr.vec("origin", 3)]
        xx, yy, zz, xy, xz, yz = (repr(float(v)) for v in lr.vec("inertia", 6))
        lr.done()
        block = (f'<inertial><origin rpy="0 0 0" xyz="{" ".join(com)}"/><mass value="{float(mass)!r}"/>'
                 f'<inertia ixx="{xx}" iyy="{yy}" izz="{zz}" ixy="{xy}" ixz="{xz}" iyz="{yz}"/></inertial>')
        pattern = re.compile(rf'(<link name="{re.escape(link)}">(?:(?!</link>).)*?)<inertial>.*?</inertial>', re.S)
        text, k = pattern.subn(lambda m, b=block: m.group(1) + b, text, count=1)
        if k != 1:
            raise r.err("inertials", f"{path}: the URDF {urdf} has no link {link!r} with an <inertial>")
    text = re.sub(r'filename="(?:package://)?(?![/\\])', f'filename="{urdf.parent.as_posix()}/', text)
    return cached_urdf(urdf.stem, text)
