"""Collision geometry: link and obstacle shapes, their motions, and signed distances through python-fcl."""

from .distance import Body, normal, signed_distance
from .shapes import KINDS, Box, Capsule, Convex, Cylinder, Shape, Sphere, make

__all__ = ["KINDS", "Body", "Box", "Capsule", "Convex", "Cylinder", "Shape", "Sphere", "make", "normal",
           "signed_distance"]
