"""The sliding-mode supervisor (Sections 3-4): switching law, filter, auto-regulation, blocking, in one compiled
sample for B robots (``BatchSupervisor``; ``SlidingModeSupervisor`` is its batch of one)."""

from .batch import BatchSupervisor, InitialStateError, StepInfo
from .laws import MinNormQP
from .params import INITIAL, LAWS, NON_TRANSVERSAL, YIELD_TOL, SupervisorParams, check_filter
from .supervisor import SlidingModeSupervisor
from .variants import VARIANTS

__all__ = [
    "INITIAL",
    "LAWS",
    "NON_TRANSVERSAL",
    "YIELD_TOL",
    "VARIANTS",
    "BatchSupervisor",
    "InitialStateError",
    "MinNormQP",
    "SlidingModeSupervisor",
    "StepInfo",
    "SupervisorParams",
    "check_filter",
]
