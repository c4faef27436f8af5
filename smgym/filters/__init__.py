"""Safety filters for the environments' control loop: one interface, several filters."""

from __future__ import annotations

from .base import ArmState, Filter, PassThrough
from .cbf_qp import CBFQPFilter
from .recording import Recording
from .sliding_mode import SlidingModeFilter

FILTERS = {"none": PassThrough, "sliding-mode": SlidingModeFilter, "cbf-qp": CBFQPFilter}


def make_filter(name: str | Filter | None, scenario, **params) -> Filter:
    """A filter for ``scenario`` by name ("sliding-mode", "cbf-qp", "none"), or ``name`` itself if it is a Filter."""
    if isinstance(name, Filter):
        if params:
            raise ValueError(f"parameters {sorted(params)} given with a filter object; set them on the object")
        return name
    if name is None:
        name = "none"
    if name not in FILTERS:
        raise ValueError(f"unknown filter {name!r}; valid filters are {sorted(FILTERS)} or a Filter object")
    if name == "none":
        if params:
            raise ValueError(f"the 'none' filter takes no parameters, got {sorted(params)}")
        return PassThrough(scenario.robot.n, scenario.constraints.size)
    return FILTERS[name](scenario, **params)


__all__ = ["FILTERS", "ArmState", "CBFQPFilter", "Filter", "PassThrough", "Recording", "SlidingModeFilter",
           "make_filter"]
