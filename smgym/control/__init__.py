"""Kinematic controller (eq. 53), reference paths (eqs. 59, 64) and the kinematic framework's Euler step."""

from .controller import KinematicController
from .paths import PATHS, FigureEight, ModifiedHelix, Path
from .simulator import euler

__all__ = ["PATHS", "FigureEight", "KinematicController", "ModifiedHelix", "Path", "euler"]
