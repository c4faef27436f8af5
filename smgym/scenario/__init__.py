"""Scenario files: a robot, its constraints, a reference and the paper's parameters, as TOML data in ``envs/``.

A scenario is found by name (``envs/scenarios/NAME.toml``) or by path. Numbers may be written as simple
expressions of ``pi`` ("pi/3", "-pi/2", "4*pi"). Every key is checked: an unknown key, a missing one or a bad
value is a ``ScenarioError`` that names the file and the key.

One module reads each table of the file:

* ``robot`` ([robot], [[robot.points]]; ``inertials``: the file [robot] inertials names), ``task``, ``simulation``,
  ``supervisor``, ``constraints`` ([[constraints]]; ``distance``: its distance and self_collision kinds),
  ``obstacles`` ([[obstacles]]), ``goal``, ``reference`` ([reference] and [controller]), ``env``, ``resolution``,
  ``display`` ([render] and [plot]); ``loader`` the file's top-level keys, and ``build`` and ``load``;
* ``reader`` the typed access they share (numbers, expressions of pi, range checks, errors naming the key),
  ``errors`` the exceptions, ``files`` the lookup of names (``SMGYM_SCENARIOS``) and ``based_on``, ``overrides``
  the ``--set`` keys and their aliases, ``cache`` the generated URDFs, ``model`` the ``Scenario`` dataclass.
"""

from .env import EnvSpec
from .errors import ScenarioError, UnknownKeys, UnknownSetting
from .files import available, locate, scenario_dirs
from .goal import GoalSpec
from .loader import build, load
from .model import Scenario
from .overrides import apply_overrides, parse_overrides, parse_value, settings

__all__ = ["EnvSpec", "GoalSpec", "Scenario", "ScenarioError", "UnknownKeys", "UnknownSetting", "apply_overrides",
           "available", "build", "load", "locate", "parse_overrides", "parse_value", "scenario_dirs", "settings"]
