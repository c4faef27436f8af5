"""Gymnasium wrappers of smgym environments."""

from .goal import GoalConditioned
from .safety_filter import SafetyFilter

__all__ = ["GoalConditioned", "SafetyFilter"]
