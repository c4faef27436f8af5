"""Parameters of the sliding-mode supervisor, with the checks of Sec. 5.1 (units in the field comments)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .._checks import nonnegative, positive
from .variants import get

LAWS = ("transpose", "pinv", "qp")
INITIAL = ("raise", "reach")
NON_TRANSVERSAL = ("block", "yield")
#: default yield_tol: measured on Planar6R-Reach (benchmarks/yielding.py), 0.1 left joint-limit pairs to the
#: repeated blocking (17 % of periods stopped), 0.2 and 0.3 gave 12 % and 11 %
YIELD_TOL = 0.2


@dataclass(frozen=True)
class SupervisorParams:
    """Sliding-mode supervisor settings (Sections 3-5). The per-constraint K lives with the constraints.

    Attributes:
        Ts: sampling period (s), Sec. 5.1.4.
        alpha: cutoff of the b_SM filter, eq. (40) (rad/s).
        u_plus: amplitude ||u_SM||_2 of the switching law (rad/s), Sec. 5.1.3 / condition (v).
        law: "transpose" (eq. 36, default), "pinv" (eq. 35) or "qp" (eq. 25); each gives u_SM's direction.
        alpha_ar: cutoff of the auto-regulation filter of Sec. 4.3 / Fig. 5 (rad/s); None turns it off.
        transversality_tol: threshold on the smallest singular value of nabla sigma^T B (Sec. 4.2).
        block_time: repeated unfulfilment (s) after which the motion is stopped (Sec. 4.4).
        block_sigma: violation sigma of a non-transversal constraint after which the arm is stopped; None
            (default) uses each constraint's chattering bound (51), Ts alpha K u_plus.
        block_violation: a guard beyond the paper (None, the default, is the paper's supervisor): while a
            supervised (transversal) constraint's sigma exceeds block_violation times its chattering bound (51),
            the sliding mode has been lost (u_plus too small for the command, faster than f_AR could scale it
            down): the constraint counts as active whatever its phi, and while the commanded motion still drives it
            out the task is stopped as in repeated blocking (Sec. 4.4: q_dot = B b_SM).
        initial: "raise" refuses an initial state outside Phi; "reach" drives it in (footnote 4): until every sigma
            is back within initial_tol (or no constraint is active), repeated blocking waits, and the guard stops a
            command that drives a row beyond block_violation bounds above where it started.
        initial_tol: sigma above this counts as outside at the first step (round-off on a boundary is not).
        report_bound: estimate the lower bound u^phi of (34)/(37), and the active set's smallest singular value,
            every step (costs a few us when active).
        non_transversal: what to do with an active row that fails eq. (44) (nabla sigma_i^T B = 0, as the task
            point's own rows in task mode): "block" (default, the paper's Sec. 4.4) stops the arm when it is driven
            out; "yield" (beyond the paper) supervises it with B = I, so its correction leaves the null space and
            the task gives way along it (``smgym.supervisor.yielding``).
        yield_tol: with non_transversal = "yield", the rows supervised in B must also pass eq. (44) together
            (Sec. 4.2), scale-free: the smallest singular value of their nabla sigma^T B with each row scaled to unit
            norm at least yield_tol (in [0, 1); 0.2 means no two projected gradients within about 16 deg of
            (anti)parallel); below it they all yield. 0 checks the rows one at a time only.
        variant: None (default) for the paper's supervisor, or the name of a variant in
            ``smgym.supervisor.variants.VARIANTS`` (mechanisms beyond the paper; with a variant the bound of
            (37) is estimated every step whatever ``report_bound`` says).
    """

    Ts: float
    alpha: float
    u_plus: float
    law: str = "transpose"
    alpha_ar: float | None = None
    transversality_tol: float = 1e-6
    block_time: float = 0.1
    block_sigma: float | None = None
    block_violation: float | None = None
    initial: str = "raise"
    initial_tol: float = 1e-9
    report_bound: bool = True
    non_transversal: str = "block"
    yield_tol: float = YIELD_TOL
    variant: str | None = None

    def __post_init__(self) -> None:
        get(self.variant)  # ValueError naming an unknown variant and the valid ones
        Ts = positive("Ts", self.Ts)
        positive("u_plus", self.u_plus)
        positive("transversality_tol", self.transversality_tol)
        nonnegative("block_time", self.block_time)
        if self.block_sigma is not None:
            nonnegative("block_sigma", self.block_sigma)
        if self.block_violation is not None:
            positive("block_violation", self.block_violation)
        nonnegative("initial_tol", self.initial_tol)
        if self.law not in LAWS:
            raise ValueError(f"unknown law {self.law!r}; valid laws are {list(LAWS)}")
        if self.non_transversal not in NON_TRANSVERSAL:
            raise ValueError(f"unknown non_transversal policy {self.non_transversal!r}; valid ones are "
                             f"{list(NON_TRANSVERSAL)}")
        if nonnegative("yield_tol", self.yield_tol) >= 1.0:  # the unit-row Gram's smallest eigenvalue is at most 1
            raise ValueError(f"yield_tol must be below 1, got {self.yield_tol!r}")
        if self.initial not in INITIAL:
            raise ValueError(f"unknown initial policy {self.initial!r}; valid ones are {list(INITIAL)}")
        for name in ("alpha", "alpha_ar"):
            value = getattr(self, name)
            if value is None and name == "alpha_ar":
                continue
            a = positive(name, value)
            check_filter(name, a, Ts)

    def chattering_bound(self, K: np.ndarray) -> np.ndarray:
        """eq. (51) per constraint: sigma_max = Ts alpha K ||u_SM||_2, with ||u_SM||_2 = u_plus."""
        return self.Ts * self.alpha * np.asarray(K, dtype=float) * self.u_plus

    @property
    def block_steps(self) -> int:
        return max(1, math.ceil(self.block_time / self.Ts - 1e-9))


def check_filter(name: str, cutoff: float, Ts: float, *, ts_name: str = "Ts", warn: bool = True) -> None:
    """Sec. 5.1.4: the Euler first-order filter needs Ts << pi / cutoff.

    Ts * cutoff >= 1 puts the discrete pole 1 - Ts * cutoff at or below zero: the filter no longer smooths
    (it oscillates, and diverges past 2). That is an error. Above pi / 10 it is a warning (unless ``warn`` is
    off). ``ts_name`` is how the message names Ts (a scenario file keeps it in [simulation]).
    """
    x = Ts * cutoff
    if x >= 1.0:
        raise ValueError(
            f"{ts_name} * {name} = {Ts} * {cutoff} = {x:.3g} >= 1: the Euler filter of eq. (40) is not a low-pass; "
            f"Sec. 5.1.4 requires Ts << pi / {name} (use Ts <= {0.1 * math.pi / cutoff:.3g} s)"
        )
    if warn and x > 0.1 * math.pi:
        warnings.warn(
            f"Ts * {name} = {x:.3g} > pi / 10: Sec. 5.1.4 asks for Ts << pi / {name}; expect a distorted filter",
            stacklevel=3,
        )
