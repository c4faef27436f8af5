"""The ``[supervisor]`` table: the parameters of Secs. 3-5 (the default K in s, the cutoffs alpha and alpha_ar in
rad/s, u_plus in rad/s, the law, block_time in s, the initial check, the non-transversal policy, the variant); Ts
comes from [simulation]."""

from __future__ import annotations

from ..supervisor import INITIAL, LAWS, VARIANTS, SupervisorParams, check_filter
from ..supervisor.params import NON_TRANSVERSAL, YIELD_TOL
from .reader import Reader

#: what each key of [supervisor] means: (unit, meaning); the manual's reference shows it
KEYS = {"supervisor": {
    "K": ("s", "the default K of phi = sigma + K sigma_dot (a constraint may set its own)"),
    "alpha": ("rad/s", "the cutoff of the filter (40) on the switching term"),
    "u_plus": ("rad/s", "the switching amplitude u+ (condition (v))"),
    "law": ("-", "the direction of b_SM: eq. (36) transpose, eq. (35) pinv, eq. (25) qp"),
    "alpha_ar": ("rad/s", "the cutoff of the auto-regulation filter (Fig. 5); absent: no auto-regulation"),
    "transversality_tol": ("1", "the threshold on the smallest singular value of grad sigma^T B (Sec. 4.2)"),
    "block_time": ("s", "repeated unfulfilment after which the motion is stopped (Sec. 4.4)"),
    "block_sigma": ("sigma units", "a non-transversal row's violation that stops the arm (default its bound (51))"),
    "block_violation": ("bounds (51)", "a guard beyond the paper: a row this many bounds out counts as active"),
    "initial": ("-", "outside a constraint at the start: raise, or reach (drive the arm in)"),
    "initial_tol": ("sigma units", "how far out the start may be and still count as inside"),
    "non_transversal": ("-", "a row the null space cannot move: block the task, or yield (slow it)"),
    "yield_tol": ("1", "yielding: the scaled rows supervised in B must pass eq. (44) together by this margin"),
    "variant": ("-", "a named supervisor variant (``smgym.supervisor.variants``); absent: the paper's"),
}}


def read_supervisor(r: Reader, Ts: float) -> tuple[SupervisorParams, float]:
    """[supervisor]: the parameters of Secs. 3-5 (Ts comes from [simulation]) and the default K (s)."""
    default_K = r.num("K", gt=0)
    values = {
        "Ts": Ts, "alpha": r.num("alpha", gt=0), "u_plus": r.num("u_plus", gt=0),
        "law": r.text("law", "transpose", choices=LAWS), "alpha_ar": r.num("alpha_ar", None, gt=0),
        "transversality_tol": r.num("transversality_tol", 1e-6, gt=0), "block_time": r.num("block_time", 0.1, ge=0),
        "block_sigma": r.num("block_sigma", None, ge=0), "block_violation": r.num("block_violation", None, gt=0),
        "initial": r.text("initial", "raise", choices=INITIAL), "initial_tol": r.num("initial_tol", 1e-9, ge=0),
        "non_transversal": r.text("non_transversal", "block", choices=NON_TRANSVERSAL),
        "yield_tol": r.num("yield_tol", YIELD_TOL, ge=0),
        "variant": r.text("variant", choices=VARIANTS) if r.has("variant") else None,  # None: the paper's
    }
    for key in ("alpha", "alpha_ar"):  # Sec. 5.1.4, reported under the cutoff's own key
        if values[key] is not None:
            with r.building(key):
                check_filter(key, values[key], Ts, ts_name="simulation.Ts", warn=False)
    with r.building():
        params = SupervisorParams(**values)
    r.done()
    return params, default_K
