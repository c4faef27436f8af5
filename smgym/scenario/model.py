"""The ``Scenario`` dataclass: a loaded scenario, every table's object built (SI units: m, rad, s)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..constraints import ConstraintSet
from ..control import KinematicController
from ..control.paths import Path as RefPath
from ..resolution import Resolver
from ..robots import SerialChain, Task
from ..supervisor import SupervisorParams
from .cache import cached_urdf
from .env import EnvSpec
from .goal import GoalSpec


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
        from ..robots.urdf_export import to_urdf

        radius = {} if self.link_radius is None else {"link_radius": self.link_radius}
        return cached_urdf(self.robot.name, to_urdf(self.robot, **radius))

    @property
    def Ts(self) -> float:
        return self.supervisor.Ts

    def initial_error(self) -> np.ndarray:
        """e_p(0) = p_ref(0) - p(q0) implied by q0 (Sec. 6.1's sign convention)."""
        p_ref, _ = self.reference(0.0)
        return p_ref - self.task.position(self.robot.forward(self.q0))
