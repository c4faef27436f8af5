"""Obstacles: a named collision shape in the world, static or moving (``smgym.geometry.motion``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .motion import ObstacleMotion, Static
from .shapes import Shape


@dataclass(frozen=True)
class Obstacle:
    """``shape`` with its frame at ``motion.pose(t)`` (4, 4) in the world; ``name`` names its distance rows.
    ``collide`` False makes it a keep-out zone: its rows hold as any other's, but on PyBullet it is drawn only, with
    no collision body (the arm's meshes may enter it, as long as the rows' link shapes keep out)."""

    name: str
    shape: Shape
    motion: ObstacleMotion
    collide: bool = True

    @staticmethod
    def fixed(name: str, shape: Shape, pose: np.ndarray) -> Obstacle:
        """An obstacle that stays at ``pose`` (4, 4)."""
        return Obstacle(name, shape, Static(pose))

    @property
    def moving(self) -> bool:
        return not isinstance(self.motion, Static)
