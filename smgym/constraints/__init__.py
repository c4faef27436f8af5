"""Constraints sigma(q, t) <= 0 with gradients and time derivatives, evaluated together (Sec. 2.4, 4.5, 4.6)."""

from .base import Constraint, ConstraintSet, Evaluation
from .distance import Distance
from .halfspace import HalfSpace
from .joint import JointRange
from .motion import Motion
from .points import PointConstraint
from .sphere import Sphere, inside_circle, inside_sphere, outside_circle, outside_sphere

__all__ = [
    "Constraint",
    "ConstraintSet",
    "Distance",
    "Evaluation",
    "HalfSpace",
    "JointRange",
    "Motion",
    "PointConstraint",
    "Sphere",
    "inside_circle",
    "inside_sphere",
    "outside_circle",
    "outside_sphere",
]
