"""Redundancy resolution: SVD pseudo-inverse and null-space projector, weighted and damped (eqs. 5-8)."""

from .projector import NullSpace
from .svd import Resolution, Resolver

__all__ = ["NullSpace", "Resolution", "Resolver"]
