"""Gymnasium wrappers of smgym environments."""

from .safety_filter import SafetyFilter

__all__ = ["SafetyFilter"]
