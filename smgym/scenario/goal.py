"""The ``[goal]`` table of a reach scenario: where goals are drawn (joint bounds in rad, a task-space box in the
task's coordinates, m) and how far inside the constraints they must be (margins in the constraints' sigma)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .reader import Reader

#: what each key of [goal] means: (unit, meaning); the manual's reference shows it
KEYS = {"goal": {
    "margin": ("sigma units", "a goal's configuration keeps every sigma <= -margin"),
    "margin_for": ("sigma units", "other margins for rows by name prefix (a table: prefix = margin)"),
    "max_tries": ("-", "draws before giving up"),
    "lower": ("rad", "the joint box goals are drawn in: lower bounds (default the joint limits)"),
    "upper": ("rad", "upper bounds"),
    "region_lower": ("m", "the task-space box a goal must lie in: lower corner"),
    "region_upper": ("m", "upper corner"),
}}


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


def read_goal(r: Reader, n: int, m: int) -> GoalSpec:
    """[goal] of a robot with ``n`` joints and a task of ``m`` coordinates."""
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
