"""Collision geometry: link and obstacle shapes, their motions, and signed distances through python-fcl."""

from .distance import Body, normal, signed_distance
from .motion import MOTIONS, Circular, Linear, ObstacleMotion, Static, Waypoints, make_motion
from .shapes import KINDS, Box, Capsule, Convex, Cylinder, Shape, Sphere, make

__all__ = ["KINDS", "MOTIONS", "Body", "Box", "Capsule", "Circular", "Convex", "Cylinder", "Linear",
           "ObstacleMotion", "Shape", "Sphere", "Static", "Waypoints", "make", "make_motion", "normal",
           "signed_distance"]
