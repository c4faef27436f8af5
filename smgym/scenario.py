"""Scenario files: a robot, its constraints, a reference and the paper's parameters, as TOML data in ``envs/``.

A scenario is found by name (``envs/scenarios/NAME.toml``) or by path. Numbers may be written as simple
expressions of ``pi`` ("pi/3", "-pi/2", "4*pi"). Every key is checked: an unknown key, a missing one or a bad
value is a ``ScenarioError`` that names the file and the key.
"""

from __future__ import annotations

import ast
import copy
import hashlib
import math
import operator
import os
import re
import sys
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .constraints import ConstraintSet, HalfSpace, JointRange, Motion, Sphere
from .control import PATHS, KinematicController
from .control.paths import Path as RefPath
from .resolution import Resolver
from .robots import JointLimits, Point, SerialChain, Task, from_urdf, planar, puma560
from .supervisor import INITIAL, LAWS, VARIANTS, SupervisorParams, check_filter
from .supervisor.params import NON_TRANSVERSAL, YIELD_TOL

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ScenarioError(ValueError):
    """A scenario that cannot be found or is malformed."""


class UnknownSetting(ScenarioError):
    """An override whose key the scenario does not have; ``key`` is the key as given."""

    def __init__(self, message: str, key: str):
        super().__init__(message)
        self.key = key


class UnknownKeys(ScenarioError):
    """A table with keys the loader does not read: ``where`` (the table, "supervisor", "constraints[0]"), the
    ``keys`` it does not know and the ``valid`` ones (both as dotted keys)."""

    def __init__(self, message: str, where: str, keys: list[str], valid: list[str]):
        super().__init__(message)
        self.where, self.keys, self.valid = where, keys, valid


def _dotted(where: str, key: str) -> str:
    """The dotted key of ``key`` in table ``where`` ("constraints[0]", "K" -> "constraints.0.K")."""
    prefix = re.sub(r"\[(\d+)\]", r".\1", where)
    return key if prefix == "scenario" else f"{prefix}.{key}"


# ---------------------------------------------------------------------------------------------- locating
def scenario_dirs() -> list[Path]:
    """Where scenario names are looked up: $SMGYM_SCENARIOS, the installed data, the source tree."""
    dirs = []
    if os.environ.get("SMGYM_SCENARIOS"):
        dirs.append(Path(os.environ["SMGYM_SCENARIOS"]))
    here = Path(__file__).resolve().parent
    dirs += [here / "_data" / "envs" / "scenarios", here.parent / "envs" / "scenarios"]
    return [d for d in dirs if d.is_dir()]


def available() -> list[str]:
    """Names of the scenarios that can be loaded by name."""
    return sorted({p.stem for d in scenario_dirs() for p in d.glob("*.toml")})


def locate(name_or_path: str | os.PathLike) -> Path:
    """The file of a scenario given by name or path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file {p} does not exist")
        return p
    for d in scenario_dirs():
        f = d / f"{name_or_path}.toml"
        if f.is_file():
            return f
    raise ScenarioError(f"unknown scenario {str(name_or_path)!r}; available scenarios are {available()}")


# ---------------------------------------------------------------------------------------------- values
_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
        ast.Pow: operator.pow, ast.USub: operator.neg, ast.UAdd: operator.pos}


def _expr(node: ast.AST) -> float:
    if isinstance(node, ast.Expression):
        return _expr(node.body)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_expr(node.left), _expr(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_expr(node.operand))
    raise ValueError


@contextmanager
def _wrapped(prefix: str) -> Iterator[None]:
    """Turn a ValueError raised inside into one ScenarioError prefixed ``prefix``; a ScenarioError (already
    naming its file and key) passes through as it is."""
    try:
        yield
    except ScenarioError:
        raise
    except ValueError as e:
        raise ScenarioError(f"{prefix}: {e}") from None


class _Reader:
    """Typed access to one table of a scenario, with errors that name the file and key.

    Every number can be range-checked where it is read (``gt``, ``ge``: strict and non-strict lower bounds, ``le``
    an upper one; ``integer``), so a bad value is reported under its own key
    (``simulation.t_max: must be > 0, got -1``).
    """

    def __init__(self, table: Mapping, where: str, file: str):
        if not isinstance(table, Mapping):
            raise ScenarioError(f"{file}: [{where}] must be a table, got {table!r}")
        self.table, self.where, self.file = table, where, file
        self.used: set[str] = set()

    def err(self, key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.file}: {self.where}.{key}: {msg}")

    def building(self, key: str | None = None):
        """A context in which a ValueError of an object built from this table becomes one ScenarioError, under
        ``key`` if given (else the table); a ScenarioError raised while reading passes through (no second prefix)."""
        return _wrapped(f"{self.file}: {self.where}.{key}" if key is not None else f"{self.file}: [{self.where}]")

    def has(self, key: str) -> bool:
        return key in self.table

    def raw(self, key: str, default=...):
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                raise self.err(key, "missing")
            return default
        return self.table[key]

    def num(self, key: str, default=..., *, gt: float | None = None, ge: float | None = None,
            le: float | None = None, integer: bool = False) -> float | None:
        v = self.raw(key, default)
        if v is None:
            return None
        x = self.to_num(key, v)
        self._check(key, np.array([x]), gt, ge, le, integer, f"{x:g}")
        return x

    def to_num(self, key: str, v) -> float:
        if isinstance(v, bool):
            raise self.err(key, f"expected a number, got {v!r}")
        if isinstance(v, (int, float)):
            x = float(v)
        elif isinstance(v, str):
            try:
                x = _expr(ast.parse(v, mode="eval"))
            except (SyntaxError, ValueError, ZeroDivisionError, OverflowError):
                raise self.err(key, f"cannot read {v!r} as a number (numbers or expressions of pi)") from None
        else:
            raise self.err(key, f"expected a number, got {v!r}")
        if not math.isfinite(x):
            raise self.err(key, f"must be finite, got {v!r}")
        return x

    def vec(self, key: str, length: int | None = None, default=..., *, gt: float | None = None,
            ge: float | None = None) -> np.ndarray | None:
        v = self.raw(key, default)
        if v is None:
            return None
        if not isinstance(v, list):
            v = [v]
        out = np.array([self.to_num(key, x) for x in v])
        if length is not None and out.shape != (length,):
            raise self.err(key, f"expected {length} numbers, got {len(out)}")
        self._check(key, out, gt, ge, None, False, out.tolist())
        return out

    def _check(self, key: str, x: np.ndarray, gt, ge, le, integer: bool, shown) -> None:
        if gt is not None and not np.all(x > gt):
            raise self.err(key, f"must be > {gt:g}, got {shown}")
        if ge is not None and not np.all(x >= ge):
            raise self.err(key, f"must be >= {ge:g}, got {shown}")
        if le is not None and not np.all(x <= le):
            raise self.err(key, f"must be <= {le:g}, got {shown}")
        if integer and not np.all(x == np.round(x)):
            raise self.err(key, f"must be an integer, got {shown}")

    def text(self, key: str, default=..., choices: Iterable[str] | None = None) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            raise self.err(key, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.err(key, f"unknown value {v!r}; valid values are {sorted(choices)}")
        return v

    def texts(self, key: str, default=...) -> list:
        v = self.raw(key, default)
        if v is None:
            return None
        if isinstance(v, (str, int)):
            v = [v]
        if not isinstance(v, list) or not v:
            raise self.err(key, f"expected a non-empty list, got {v!r}")
        return list(v)

    def done(self) -> None:
        extra = sorted(set(self.table) - self.used)
        if extra:
            raise UnknownKeys(f"{self.file}: [{self.where}] has unknown keys {extra}; valid keys are "
                              f"{sorted(self.used)}", self.where, [_dotted(self.where, k) for k in extra],
                              sorted(_dotted(self.where, k) for k in self.used))


# ---------------------------------------------------------------------------------------------- scenario
@dataclass(frozen=True)
class EnvSpec:
    """The ``[env]`` table: how a Gymnasium environment runs the scenario.

    frame_skip: control steps (of Ts) per agent step. q0_noise: half-width (rad) of a uniform perturbation
    of q0 at reset (0: start at q0). success_tolerance: goal distance (m) that counts as reached.
    """

    frame_skip: int = 1
    q0_noise: float = 0.0
    success_tolerance: float = 0.02


@dataclass(frozen=True)
class GoalSpec:
    """The ``[goal]`` table of a reach scenario: goals are the task point at random joint configurations.

    A configuration is drawn uniformly within ``lower``..``upper`` (rad, default the robot's limits or
    [-pi, pi]) and kept when every constraint has sigma <= -margin, so each goal is reachable inside the
    constraints. ``max_tries`` draws at most per goal. With ``region`` ((m,) lower, (m,) upper, in the task's
    coordinates), a goal must also lie in that box (a shelf's compartment, say). ``margin_for`` gives the rows
    whose names start with a prefix their own margin (``{"self/" = 0.0}``: self-collision rows need only hold).
    """

    margin: float = 0.05
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    max_tries: int = 10000
    region: tuple[np.ndarray, np.ndarray] | None = None
    margin_for: dict = field(default_factory=dict)

    def margins(self, names: Sequence[str]) -> np.ndarray:
        """Each row's margin (N,): ``margin_for``'s for the first prefix a name starts with, else ``margin``."""
        return np.array([next((v for k, v in self.margin_for.items() if n.startswith(k)), self.margin)
                         for n in names], dtype=float)


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "smgym" / "urdf"


@dataclass
class Scenario:
    """A loaded scenario: every room's object, built from the file."""

    name: str
    title: str
    file: Path
    raw: dict
    robot: SerialChain
    task: Task
    constraints: ConstraintSet
    reference: RefPath
    controller: KinematicController
    resolver: Resolver
    supervisor: SupervisorParams
    q0: np.ndarray
    ep0: np.ndarray | None
    t_max: float
    plot: dict = field(default_factory=dict)
    env: EnvSpec = field(default_factory=lambda: EnvSpec())
    goal: GoalSpec | None = None
    render: dict = field(default_factory=dict)
    urdf: Path | None = None
    fixed_joints: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # what loading changed beyond the file (dropped checks)
    link_radius: float | None = None  # m, [robot] link_radius of a parametric model: its generated URDF's links
    obstacles: tuple = ()  # smgym.geometry.obstacles.Obstacle, from [[obstacles]]

    def urdf_path(self) -> Path:
        """The robot's URDF: the scenario's file, or one generated from the model's parameters (cached)."""
        if self.urdf is not None:
            return self.urdf
        from .robots.urdf_export import to_urdf

        radius = {} if self.link_radius is None else {"link_radius": self.link_radius}
        return _cached_urdf(self.robot.name, to_urdf(self.robot, **radius))

    @property
    def Ts(self) -> float:
        return self.supervisor.Ts

    def initial_error(self) -> np.ndarray:
        """e_p(0) = p_ref(0) - p(q0) implied by q0 (Sec. 6.1's sign convention)."""
        p_ref, _ = self.reference(0.0)
        return p_ref - self.task.position(self.robot.forward(self.q0))


def load(name_or_path: str | os.PathLike, overrides: Mapping[str, object] | Iterable[str] | None = None) -> Scenario:
    """Load a scenario by name or path; ``overrides`` are dotted keys ("supervisor.u_plus") or KEY=VALUE.

    An override of the initial configuration (``q0``) drops the file's ``ep0`` check, which ties the paper's
    e_p(0) to the file's own q0; ``Scenario.notes`` says so.
    """
    file = locate(name_or_path)
    raw = _read(file)
    notes = []
    if not overrides:
        return build(raw, file, notes)
    pairs = parse_overrides(overrides)
    given = raw
    raw = apply_overrides(raw, pairs, str(file), new_keys=True)
    dotted = {_ALIASES.get(k, k): k for k in pairs}
    sim = raw.get("simulation")
    if "simulation.q0" in dotted and "simulation.ep0" not in dotted and isinstance(sim, dict) and "ep0" in sim:
        del sim["ep0"]
        sim.pop("ep0_tolerance", None)
        notes.append("simulation.q0 is overridden, so the file's ep0 check (the paper's e_p(0) for its own q0) "
                     "is dropped")
    try:
        return build(raw, file, notes)
    except UnknownKeys as e:  # an override added a key the loader does not read: name it as the user gave it
        for key in e.keys:
            if key in dotted:
                raise UnknownSetting(f"{file}: --set {dotted[key]}: unknown key; valid keys are "
                                     f"{sorted(set(e.valid) | set(_valid_keys(given)))}", dotted[key]) from None
        raise


def _read(file: Path, depth: int = 0) -> dict:
    """A scenario file's tables, its ``based_on`` scenario merged in (``_based``)."""
    try:
        with open(file, "rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{file}: not valid TOML: {e}") from None
    return _based(raw, file, depth)


def _based(raw: dict, file: Path, depth: int = 0) -> dict:
    """A file with ``based_on = "NAME"`` is that scenario (from the same folder, so that relative paths mean the
    same) with this file's tables merged in key by key, its arrays of tables (``[[constraints]]``,
    ``[[obstacles]]``, ``[[robot.points]]``) appended, its other values replacing the base's, and the base's
    constraints of the kinds in ``drop_constraints`` left out."""
    if "based_on" not in raw:
        if "drop_constraints" in raw:
            raise ScenarioError(f"{file}: drop_constraints needs based_on")
        return raw
    name, drop = raw.pop("based_on"), raw.pop("drop_constraints", [])
    if not isinstance(name, str) or depth > 8:
        raise ScenarioError(f"{file}: based_on must name a scenario (at most 8 deep), got {name!r}")
    base_file = file.parent / f"{name}.toml"
    if not base_file.is_file():
        raise ScenarioError(f"{file}: based_on {name!r}: no {base_file.name} beside it")
    base = _read(base_file, depth + 1)
    kinds = {e.get("kind") for e in base.get("constraints", []) if isinstance(e, dict)}
    if not isinstance(drop, list) or not set(drop) <= kinds:
        raise ScenarioError(f"{file}: drop_constraints {drop!r}: the base {name!r} has constraint kinds "
                            f"{sorted(k for k in kinds if k)}")
    base["constraints"] = [e for e in base.get("constraints", []) if e.get("kind") not in drop]

    def merge(into: dict, new: dict) -> dict:
        for k, v in new.items():
            if isinstance(v, dict) and isinstance(into.get(k), dict):
                merge(into[k], v)
            elif isinstance(v, list) and v and all(isinstance(e, dict) for e in v) and isinstance(into.get(k), list):
                into[k] = into[k] + v
            else:
                into[k] = v
        return into

    return merge(base, raw)


def build(raw: dict, file: Path, notes: Iterable[str] = ()) -> Scenario:
    """Build a scenario from its parsed TOML ``raw``."""
    fname = str(file)
    top = _Reader(raw, "scenario", fname)
    name = top.text("name", file.stem)
    title = top.text("title", name)
    top.text("description", "")
    robot, urdf, fixed, link_radius = _robot(_Reader(top.raw("robot"), "robot", fname), file)
    task_r = _Reader(top.raw("task"), "task", fname)
    point, axes = task_r.raw("point"), task_r.texts("axes")
    with task_r.building():
        task = Task.of(robot, point, axes)
    task_r.done()

    sim = _Reader(top.raw("simulation"), "simulation", fname)
    Ts = sim.num("Ts", gt=0)
    q0 = sim.vec("q0", robot.n)
    ep0 = sim.vec("ep0", task.m, default=None)
    ep0_tol = sim.num("ep0_tolerance", 1e-3, gt=0)
    t_max = sim.num("t_max", gt=0)
    if t_max < Ts:
        raise sim.err("t_max", f"must be at least one period (simulation.Ts = {Ts:g} s), got {t_max:g}")
    sim.done()

    params, default_K = _supervisor(_Reader(top.raw("supervisor"), "supervisor", fname), Ts)

    entries = top.raw("constraints")
    if not isinstance(entries, list):
        raise ScenarioError(f"{fname}: constraints must be an array of tables ([[constraints]])")
    obstacles = _obstacles(top.raw("obstacles", []), file)
    geometry = _Geometry(robot, urdf, top.raw("robot"), fixed, link_radius, obstacles)
    items = [_constraint(_Reader(e, f"constraints[{i}]", fname), geometry) for i, e in enumerate(entries)]
    with _wrapped(f"{fname}: constraints"):
        cset = ConstraintSet(robot, items, default_K=default_K)

    goal = _goal(_Reader(top.raw("goal"), "goal", fname), robot.n, task.m) if top.has("goal") else None
    reference = controller = None
    if goal is None or top.has("reference"):  # a tracking scenario (a reach scenario may have neither)
        ref_r = _Reader(top.raw("reference"), "reference", fname)
        reference = _reference(ref_r)
        if reference.m != task.m:
            raise ref_r.err("path", f"the path has {reference.m} coordinates but the task has {task.m}")
        ctl = _Reader(top.raw("controller"), "controller", fname)
        Kp_max, lambda_dot_max = ctl.num("Kp_max", gt=0), ctl.num("lambda_dot_max", gt=0)
        with ctl.building():
            controller = KinematicController(Kp_max, lambda_dot_max)
        ctl.done()
    env = _env(_Reader(top.raw("env", {}), "env", fname))
    render = top.raw("render", {})
    if not isinstance(render, Mapping):
        raise ScenarioError(f"{fname}: [render] must be a table, got {render!r}")
    res = _Reader(top.raw("resolution", {}), "resolution", fname)
    rcond, damping = res.num("rcond", 1e-6, gt=0), res.num("damping", 0.0, ge=0)
    with res.building():
        resolver = Resolver(robot.n, rcond=rcond, damping=damping)
    res.done()
    plot = _plot(_Reader(top.raw("plot", {}), "plot", fname), robot)
    top.done()

    sc = Scenario(name, title, file, raw, robot, task, cset, reference, controller, resolver, params, q0, ep0,
                  t_max, plot, env, goal, dict(render), urdf, fixed, list(notes), link_radius, tuple(obstacles))
    if ep0 is not None:
        implied = sc.initial_error()
        if np.max(np.abs(implied - ep0)) > ep0_tol:
            raise ScenarioError(
                f"{fname}: simulation.ep0 = {ep0.tolist()} disagrees with q0: p_ref(0) - p(q0) = "
                f"{np.round(implied, 6).tolist()} (tolerance {ep0_tol}); an override of q0 drops this check"
            )
    return sc


def _supervisor(r: _Reader, Ts: float) -> tuple[SupervisorParams, float]:
    """[supervisor]: the parameters of Secs. 3-5 (Ts comes from [simulation]) and the default K (s)."""
    default_K = r.num("K", gt=0)
    values = {
        "Ts": Ts, "alpha": r.num("alpha", gt=0), "u_plus": r.num("u_plus", gt=0),
        "law": r.text("law", "transpose", choices=LAWS), "alpha_ar": r.num("alpha_ar", None, gt=0),
        "transversality_tol": r.num("transversality_tol", 1e-6, gt=0), "block_time": r.num("block_time", 0.1, ge=0),
        "block_sigma": r.num("block_sigma", None, ge=0), "block_violation": r.num("block_violation", None, gt=0),
        "initial": r.text("initial", "raise", choices=INITIAL), "initial_tol": r.num("initial_tol", 1e-9, ge=0),
        "non_transversal": r.text("non_transversal", "block", choices=NON_TRANSVERSAL),
        "yield_tol": r.num("yield_tol", YIELD_TOL, ge=0),
        "variant": r.text("variant", choices=VARIANTS) if r.has("variant") else None,  # None: the paper's
    }
    for key in ("alpha", "alpha_ar"):  # Sec. 5.1.4, reported under the cutoff's own key
        if values[key] is not None:
            with r.building(key):
                check_filter(key, values[key], Ts, ts_name="simulation.Ts", warn=False)
    with r.building():
        params = SupervisorParams(**values)
    r.done()
    return params, default_K


def _plot(r: _Reader, robot: SerialChain) -> dict:
    """[plot]: joints ("raw", Fig. 9, or "normalized", Fig. 12), frames (Figs. 10a-b), trace_points (Fig. 13)."""
    out = {}
    if r.has("joints"):
        out["joints"] = r.text("joints", choices=("raw", "normalized"))
    if r.has("frames"):
        out["frames"] = int(r.num("frames", ge=1, integer=True))
    if r.has("trace_points"):
        out["trace_points"] = r.texts("trace_points")
        with r.building("trace_points"):
            for p in out["trace_points"]:
                robot.point_index(p)
    r.done()
    return out


def _cached_urdf(stem: str, text: str) -> Path:
    """A URDF written once per content into the cache (or the temporary folder): its path."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    for folder in (_cache_dir(), Path(tempfile.gettempdir()) / "smgym-urdf"):
        out = folder / f"{stem}-{digest}.urdf"
        try:
            if not out.is_file():
                out.parent.mkdir(parents=True, exist_ok=True)
                tmp = out.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(text)
                tmp.replace(out)  # atomic: parallel workers never see half a file
            return out
        except OSError:
            continue  # a read-only cache: try the temporary folder
    raise ScenarioError(f"cannot write the generated URDF {stem} ({_cache_dir()} and {tempfile.gettempdir()} are "
                        "not writable)")


def _with_inertials(r: _Reader, urdf: Path, file: Path) -> Path:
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
        lr = _Reader(spec, f"inertials.{link}", path)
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
    return _cached_urdf(urdf.stem, text)


def _data_path(text: str, file: Path) -> Path:
    """A file named in a scenario: relative to the scenario ``file``, or ``pybullet_data:PATH`` inside PyBullet's
    data."""
    if text.startswith("pybullet_data:"):
        import pybullet_data

        return Path(pybullet_data.getDataPath()) / text.split(":", 1)[1]
    return (file.parent / text).resolve()


def _urdf_file(r: _Reader, file: Path) -> Path:
    """[robot] file: relative to the scenario file, or ``pybullet_data:PATH`` inside PyBullet's data."""
    path = _data_path(r.text("file"), file)
    if not path.is_file():
        raise r.err("file", f"no URDF at {path}")
    return path


def _robot(r: _Reader, file: Path) -> tuple[SerialChain, Path | None, dict, float | None]:
    model = r.text("model", choices=("planar", "puma560", "urdf"))
    urdf = link_radius = shapes = None
    if model == "planar":
        n, L = int(r.num("n", ge=1, integer=True)), r.num("L", gt=0)
        with r.building():
            robot = planar(n, L)
    elif model == "puma560":
        flange, tool = r.num("wrist_to_flange", 0.0, ge=0), r.num("tool_length", 0.0, ge=0)
        with r.building():
            robot = puma560(wrist_to_flange=flange, tool_length=tool)
    else:
        urdf = _urdf_file(r, file)
        base_link, tip_link = r.raw("base_link", None), r.raw("tip_link", None)
        with r.building():
            robot = from_urdf(urdf, base_link=base_link, tip_link=tip_link)
        if r.has("inertials"):
            urdf = _with_inertials(r, urdf, file)
        # the distance rows' link shapes (smgym.geometry.links): the URDF's collisions, capsules holding them, or
        # capsules of link_radius about the chain's axis (joint origin to joint origin)
        from .geometry.links import LINK_SHAPES

        shapes = r.text("link_shapes", "collisions", choices=LINK_SHAPES)
    if model != "urdf" or shapes == "axes":  # m: the generated URDF's link cylinders (and the collision capsules)
        link_radius = r.num("link_radius", None, gt=0)
    robot = _limits(r, robot)
    fixed = r.raw("fixed_joints", {})
    if not isinstance(fixed, Mapping):
        raise r.err("fixed_joints", f"expected a table of joint name = position, got {fixed!r}")
    fixed = {str(k): r.to_num(f"fixed_joints.{k}", v) for k, v in fixed.items()}
    extra = r.raw("points", [])
    if extra:
        pts = list(robot.points)
        for i, spec in enumerate(extra):
            pr = _Reader(spec, f"robot.points[{i}]", r.file)
            name, link = pr.text("name"), int(pr.num("link", ge=0, integer=True))
            if pr.has("fraction"):
                fraction = pr.num("fraction", ge=0, le=1)
                with pr.building("link"):
                    pts.append(robot.point_along(name, link, fraction))
            else:
                offset = tuple(pr.vec("offset", 3))
                with pr.building("link"):
                    pts.append(Point(name, link, offset))
            pr.done()
        with r.building("points"):
            robot = robot.with_points(pts)
    r.done()
    return robot, urdf, fixed, link_radius


def _limits(r: _Reader, robot: SerialChain) -> SerialChain:
    """[robot] velocity (rad/s), effort (N m) and acceleration (rad/s^2), one number or one per joint, override the
    model's limits (a model has no acceleration limits of its own: inf, Assumption 1)."""
    lim = robot.limits
    new = {}
    for key in ("velocity", "effort", "acceleration"):
        v = r.vec(key, default=None, gt=0)
        if v is None:
            continue
        if v.size == 1:
            v = np.full(robot.n, v[0])
        if v.shape != (robot.n,):
            raise r.err(key, f"expected one positive number or {robot.n}, got {v.tolist()}")
        new[key] = v
    if not new:
        return robot
    return robot.with_limits(JointLimits(lim.lower, lim.upper, new.get("velocity", lim.velocity),
                                         new.get("effort", lim.effort), new.get("acceleration", lim.acceleration)))


def _env(r: _Reader) -> EnvSpec:
    fs = r.num("frame_skip", 1, ge=1, integer=True)
    noise = r.num("q0_noise", 0.0, ge=0)
    tol = r.num("success_tolerance", 0.02, gt=0)
    r.done()
    return EnvSpec(int(fs), noise, tol)


def _goal(r: _Reader, n: int, m: int) -> GoalSpec:
    margin = r.num("margin", 0.05, ge=0)
    tries = r.num("max_tries", 10000, ge=1, integer=True)
    lower, upper = r.vec("lower", n, default=None), r.vec("upper", n, default=None)
    if lower is not None and upper is not None and np.any(lower >= upper):
        raise r.err("upper", f"must exceed goal.lower {lower.tolist()} in every joint, got {upper.tolist()}")
    region = None
    if r.has("region_lower") or r.has("region_upper"):
        region = (r.vec("region_lower", m), r.vec("region_upper", m))
        if np.any(region[0] >= region[1]):
            raise r.err("region_upper", f"must exceed goal.region_lower {region[0].tolist()} in every coordinate, "
                        f"got {region[1].tolist()}")
    table = r.raw("margin_for", {})
    if not isinstance(table, Mapping):
        raise r.err("margin_for", f"expected a table of row-name prefix = margin, got {table!r}")
    margin_for = {str(k): r.to_num(f"margin_for.{k}", v) for k, v in table.items()}
    bad = {k: v for k, v in margin_for.items() if not v >= 0}
    if bad:
        raise r.err("margin_for", f"margins must be >= 0, got {bad}")
    g = GoalSpec(margin, lower, upper, int(tries), region, margin_for)
    r.done()
    return g


def _motion(r: _Reader, count: int) -> Motion | None:
    spec = r.raw("motion", None)
    if spec is None:
        return None
    m = _Reader(spec, f"{r.where}.motion", r.file)
    values = {"velocity": m.vec("velocity", 3, default=[0, 0, 0]),
              "amplitude": m.vec("amplitude", 3, default=[0, 0, 0]),
              "omega": m.num("omega", 0.0), "phase": m.num("phase", 0.0)}
    with m.building():
        motion = Motion(**values, count=count)
    m.done()
    return motion


_KINDS = ("half_space", "inside_sphere", "outside_sphere", "inside_circle", "outside_circle", "joint_range",
          "distance", "self_collision")


def _obstacles(entries, file: Path) -> list:
    """[[obstacles]]: name, shape (sphere, box, cylinder, capsule with their sizes, or mesh: file, scale), position,
    rpy (rad, URDF order), and an optional [obstacles.motion] table (kind and its keys, smgym.geometry.motion)."""
    from .geometry import make
    from .geometry.motion import make_motion
    from .geometry.obstacles import Obstacle
    from .robots.transforms import pose, rpy

    if not isinstance(entries, list):
        raise ScenarioError(f"{file}: obstacles must be an array of tables ([[obstacles]])")
    out, seen = [], set()
    for i, e in enumerate(entries):
        r = _Reader(e, f"obstacles[{i}]", str(file))
        name = r.text("name")
        if name in seen:
            raise r.err("name", f"repeated obstacle name {name!r}")
        seen.add(name)
        kind = r.text("shape", choices=("sphere", "box", "cylinder", "capsule", "mesh"))
        if kind == "mesh":
            from .geometry.meshes import load_convex

            mesh = r.text("file")
            scale = r.vec("scale", 3, default=[1.0, 1.0, 1.0], gt=0)
            with r.building("file"):
                shape = load_convex(_data_path(mesh, file), scale)
        else:
            sizes = {"sphere": ("r",), "box": ("size",), "cylinder": ("r", "length"), "capsule": ("r", "length")}
            size = {k: (r.vec(k, 3, gt=0) if k == "size" else r.num(k, gt=0)) for k in sizes[kind]}
            with r.building("shape"):
                shape = make(kind, **size)
        start = pose(r.vec("position", 3), rpy(*r.vec("rpy", 3, default=[0.0, 0.0, 0.0])))
        spec = r.raw("motion", None)
        with r.building("motion"):
            if spec is None:
                motion = make_motion("static", start)
            else:
                m = _Reader(spec, f"{r.where}.motion", r.file)
                mkind = m.text("kind")
                params = {k: m.raw(k) for k in spec if k != "kind"}
                motion = make_motion(mkind, start, **params)
        collide = r.raw("collide", True)  # false: a keep-out zone, no body for PyBullet's contacts
        if not isinstance(collide, bool):
            raise r.err("collide", f"expected true or false, got {collide!r}")
        r.done()
        out.append(Obstacle(name, shape, motion, collide))
    return out


class _Geometry:
    """What the distance kinds of one scenario share: the robot's link shapes (``smgym.geometry.links``: a URDF
    robot's collisions, its fixed_joints held; capsules of [robot] link_radius for the model arms), made when first
    asked for, and the obstacles."""

    def __init__(self, robot, urdf, robot_table: Mapping, fixed: Mapping, link_radius: float | None, obstacles: list):
        self.robot, self.urdf, self.table, self.fixed = robot, urdf, robot_table, fixed
        self.link_radius, self.obstacles = link_radius, obstacles
        self._links = None

    def links(self):
        if self._links is None:
            from .geometry.links import for_robot

            self._links = for_robot(self.robot, self.urdf, self.table.get("base_link"), self.table.get("tip_link"),
                                    self.fixed, self.link_radius, self.table.get("link_shapes", "collisions"))
        return self._links


def _distance(r: _Reader, kind: str, geometry: _Geometry, names, K):
    """A distance (link, obstacle) or self_collision (link, link) kind: sigma = (d_safe - d) / scale."""
    from .constraints import Distance

    links = geometry.links()
    shape_names = [s.name for s in links]
    d_safe = r.num("d_safe", 0.02, ge=0)
    influence = r.num("influence", max(0.1, 2 * d_safe + 0.05), gt=0)
    scale = r.num("scale", 1.0, gt=0)
    chosen = r.texts("links", None) or shape_names
    unknown = sorted(set(chosen) - set(shape_names))
    if unknown:
        raise r.err("links", f"unknown link shapes {unknown}; the robot's are {shape_names}")
    if kind == "distance":
        obstacle_names = [o.name for o in geometry.obstacles]
        others = r.texts("obstacles", None) or obstacle_names
        unknown = sorted(set(others) - set(obstacle_names))
        if unknown or not others:
            raise r.err("obstacles", f"unknown obstacles {unknown}; the scenario's are {obstacle_names}")
        pairs = [(a, b) for b in others for a in chosen]
    else:
        from .geometry.links import self_pairs

        ignore = [tuple(p) for p in r.raw("ignore", [])]
        samples = int(r.num("samples", 200, ge=1, integer=True))
        q = _samples(geometry.robot, samples)
        with r.building("ignore"):
            index = self_pairs(geometry.robot, links, q, ignore=ignore)
        keep = set(chosen)
        pairs = [(links[i].name, links[j].name) for i, j in index if links[i].name in keep and links[j].name in keep]
    with _wrapped(f"{r.file}: {r.where} ({kind})"):
        return Distance(links, geometry.obstacles, pairs, d_safe=d_safe, influence=influence, scale=scale,
                        names=names, K=K)


def _samples(robot, count: int) -> np.ndarray:
    """``count`` configurations (count, n) for the self-collision pair check: the zero pose first, then seeded draws
    within the joint limits (+-pi where a joint has none)."""
    lim = robot.limits
    lo = np.where(np.isfinite(lim.lower), lim.lower, -math.pi)
    hi = np.where(np.isfinite(lim.upper), lim.upper, math.pi)
    q = np.random.default_rng(0).uniform(lo, hi, (count, robot.n))
    q[0] = np.clip(0.0, lo, hi)
    return q


def _constraint(r: _Reader, geometry: _Geometry | None = None):
    kind = r.text("kind", choices=_KINDS)
    names = r.texts("names", None)
    K = r.raw("K", None)
    K = None if K is None else (r.vec("K", gt=0) if isinstance(K, list) else r.num("K", gt=0))
    building = _wrapped(f"{r.file}: {r.where} ({kind})")
    if kind in ("distance", "self_collision"):
        if geometry is None:
            raise r.err("kind", f"{kind} constraints need the scenario's geometry")
        c = _distance(r, kind, geometry, names, K)
    elif kind == "joint_range":
        joints = r.texts("joints")
        if r.has("max"):  # eqs. (57), (58): |q| <= q_max
            q_max = r.vec("max", gt=0)
            with building:
                c = JointRange(joints, 0.0, q_max, names=names, K=K)
        elif r.has("range"):  # eq. (63)
            mid, motion_range = r.vec("mid"), r.vec("range", gt=0)
            with building:
                c = JointRange.from_range(joints, mid, motion_range, names=names, K=K)
        else:
            lower, upper = r.vec("lower"), r.vec("upper")
            if lower.shape == upper.shape and np.any(lower >= upper):
                raise r.err("upper", f"must exceed lower {lower.tolist()} in every joint, got {upper.tolist()}")
            with building:
                c = JointRange.from_limits(joints, lower, upper, names=names, K=K)
    else:
        points = r.texts("points")
        motion = _motion(r, len(points))
        if kind == "half_space":
            normal, offset = r.vec("normal", 3), r.vec("offset")
            with building:
                c = HalfSpace(points, normal, offset, names=names, K=K, motion=motion)
        else:
            inside = kind.startswith("inside")
            axis = r.vec("axis", 3, default=[0, 0, 1]) if kind.endswith("circle") else None
            center, radius = r.vec("center"), r.vec("radius", gt=0)
            with building:
                c = Sphere(points, center, radius, inside=inside, axis=axis, names=names, K=K, motion=motion)
    r.done()
    return c


def _reference(r: _Reader) -> RefPath:
    kind = r.text("path", choices=tuple(PATHS))
    cls = PATHS[kind]
    args = {}
    for key, size in cls.params.items():
        gt = 0 if key in cls.positive else None
        args[key] = r.vec(key, size, gt=gt) if size else r.num(key, gt=gt)
    with r.building():
        ref = cls(**args)
    r.done()
    return ref


# ---------------------------------------------------------------------------------------------- overrides
_ALIASES = {
    "K": "supervisor.K", "alpha": "supervisor.alpha", "u_plus": "supervisor.u_plus",
    "alpha_ar": "supervisor.alpha_ar", "law": "supervisor.law", "block_time": "supervisor.block_time",
    "block_violation": "supervisor.block_violation", "initial": "supervisor.initial", "variant": "supervisor.variant",
    "non_transversal": "supervisor.non_transversal", "yield_tol": "supervisor.yield_tol",
    "Kp_max": "controller.Kp_max", "lambda_dot_max": "controller.lambda_dot_max", "Ts": "simulation.Ts",
    "t_max": "simulation.t_max", "q0": "simulation.q0", "control_dt": "simulation.Ts",
    "frame_skip": "env.frame_skip", "q0_noise": "env.q0_noise", "success_tolerance": "env.success_tolerance",
}


def parse_value(text: str) -> object:
    """A --set value: any TOML value (number, string, array), else the text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(overrides: Mapping[str, object] | Iterable[str]) -> dict[str, object]:
    """Overrides as a dict key -> value: a mapping as it is, or KEY=VALUE strings parsed by ``parse_value``."""
    if isinstance(overrides, Mapping):
        return dict(overrides)
    pairs = {}
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        pairs[k.strip()] = parse_value(v.strip())
    return pairs


def apply_overrides(raw: dict, overrides: Mapping[str, object] | Iterable[str], file: str = "scenario", *,
                    new_keys: bool = False) -> dict:
    """A copy of ``raw`` with dotted keys replaced. Keys must exist in the file or be a known setting, or, with
    ``new_keys``, be new keys in an existing table (``load`` then lets the table's reader judge them)."""
    out = copy.deepcopy(raw)
    for key, value in parse_overrides(overrides).items():
        dotted = _ALIASES.get(key, key)
        parts = dotted.split(".")
        node = out
        for i, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                try:
                    node = node[int(part)]
                    continue
                except (ValueError, IndexError):
                    raise ScenarioError(f"{file}: --set {key}: no entry {part!r} in {'.'.join(parts[:i])}") from None
            if part not in node and dotted in _ALIASES.values():
                node[part] = {}  # a known setting in a table the file leaves out
            if part not in node or not isinstance(node[part], (dict, list)):
                raise UnknownSetting(f"{file}: --set {key}: unknown section {'.'.join(parts[:i + 1])!r}; "
                                     f"valid keys are {_valid_keys(raw)}", key)
            node = node[part]
        leaf = parts[-1]
        if isinstance(node, list):
            raise ScenarioError(f"{file}: --set {key}: give a key inside the list entry")
        if leaf not in node and dotted not in _ALIASES.values() and not new_keys:
            raise UnknownSetting(f"{file}: --set {key}: unknown key; valid keys are {_valid_keys(raw)}", key)
        node[leaf] = value
    return out


def settings(name_or_path: str | os.PathLike) -> list[str]:
    """The keys a scenario accepts as overrides: its dotted keys (its base's too, ``based_on``) and the aliases."""
    return _valid_keys(_read(locate(name_or_path)))


def _valid_keys(raw: dict) -> list[str]:
    keys = set(_ALIASES)
    for sec, table in raw.items():
        if isinstance(table, dict):
            keys.update(f"{sec}.{k}" for k in table)
        elif isinstance(table, list):
            keys.add(f"{sec}.N.KEY")
    return sorted(keys)
