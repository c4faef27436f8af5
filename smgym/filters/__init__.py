"""Safety filters for the control loop: one interface, several filters, for one arm (``Filter``) and for B arms at
once (``BatchFilter``)."""

from __future__ import annotations

from .base import ArmState, BatchFilter, BatchPassThrough, Filter, PassThrough, PerRobot
from .cbf_qp import CBFQPFilter
from .recording import Recording
from .sliding_mode import BatchSlidingMode, SlidingModeFilter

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


def make_batch_filter(name, scenario, B: int, *, actuation: str = "ideal", **params) -> BatchFilter:
    """A batched filter for B robots of ``scenario``: "none", "sliding-mode" (one compiled call for all robots) or
    "cbf-qp" (one QP per robot), with the same parameters as ``make_filter``."""
    if name is None or name == "none":
        if params:
            raise ValueError(f"the 'none' filter takes no parameters, got {sorted(params)}")
        return BatchPassThrough(B, scenario.robot.n, scenario.constraints.size)
    if isinstance(name, Filter):
        raise ValueError("a vector environment needs a filter per robot: pass the filter's name and parameters "
                         f"(filter='sliding-mode', ...), not a {type(name).__name__} object")
    if name == "sliding-mode":
        return BatchSlidingMode(scenario, B, actuation=actuation, **params)
    told = {"actuation": actuation} if name == "cbf-qp" else {}
    return PerRobot([make_filter(name, scenario, **told, **params) for _ in range(B)])


__all__ = ["FILTERS", "ArmState", "BatchFilter", "BatchPassThrough", "BatchSlidingMode", "CBFQPFilter", "Filter",
           "PassThrough", "PerRobot", "Recording", "SlidingModeFilter", "make_batch_filter", "make_filter"]
