"""The sliding-mode supervisor (Sections 3-4): switching law, filter, auto-regulation, blocking."""

from .autoregulation import AutoRegulation
from .batch import BatchSupervisor
from .blocking import Blocking
from .laws import MinNormQP, make_law, pinv, transpose
from .lowpass import LowPass
from .params import INITIAL, LAWS, NON_TRANSVERSAL, YIELD_TOL, SupervisorParams, check_filter
from .supervisor import InitialStateError, SlidingModeSupervisor, StepInfo
from .variants import VARIANTS
from .yielding import Yielding

__all__ = [
    "INITIAL",
    "LAWS",
    "NON_TRANSVERSAL",
    "YIELD_TOL",
    "VARIANTS",
    "AutoRegulation",
    "BatchSupervisor",
    "Blocking",
    "InitialStateError",
    "LowPass",
    "MinNormQP",
    "SlidingModeSupervisor",
    "StepInfo",
    "SupervisorParams",
    "Yielding",
    "check_filter",
    "make_law",
    "pinv",
    "transpose",
]
