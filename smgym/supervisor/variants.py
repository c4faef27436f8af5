"""Named variants of the supervisor: mechanisms beyond the paper, chosen by ``SupervisorParams.variant``.

Without a variant (``variant=None``, the default) the supervisor is the paper's. ``VARIANTS`` is the one place the
names live: the CLI's ``--variant``, the scenario key ``[supervisor] variant`` (alias ``variant``, so
``gym.make(..., variant=NAME)`` and ``--set variant=NAME``) and ``SafetyFilter(env, variant=NAME)`` all read it.

"in-band" (compiled with the sample, ``smgym.supervisor.kernels``): the paper's supervisor wherever its auto-
regulation (Sec. 4.3, Fig. 5) can keep eq. (51), and three changes in the samples where it cannot. One sample of
u_AR = 1 raises f_AR by Ts alpha_AR (1 - f_AR), and so phi_i by K_i (nabla sigma_i^T q_dot_cmd) Ts alpha_AR (1 -
f_AR), while the switching law takes back at most Ts alpha K_i u_plus of phi_i per sample, the band (51). On the 6R
case study (sigma7 at f_AR ~ 0.06) one sample of u_AR = 1 raises f_AR by 0.047 (+78 % of the task rate) and phi7 by
1.7e-2, 3.4 times the band, and they come in pairs: phi7 rides above zero in a limit cycle (release, repeated
unfulfilment, fall, release) and sigma7, phi7 through the 1/K filter, settles at 1.37e-2. The variant is *engaged*
in a sample when, for a constraint active at k or k - 1, that release step exceeds ENGAGE times the band; then

1. u_AR = 0 only if a constraint is unfulfilled at k and k - 1 *and not decreasing*, phi_i(k) >= phi_i(k - 1):
   the discrete reaching condition (Sec. 3.2) is lost. The paper's rule also fires while the switching is
   bringing phi_i back, which caps the sliding duty;
2. f_AR rises by Ts alpha_AR max(f_AR, Ts alpha_AR) (1 - f_AR): the paper's step scaled by f_AR, so one release
   raises the task rate by at most Ts alpha_AR (5 % in the case studies) of itself (the fall is the paper's);
3. ||u_SM|| = AMPLITUDE_MARGIN u^phi within [u_plus, AMPLITUDE_MARGIN u_plus], u^phi being the lower bound of
   (37) / (34) that the supervisor estimates each step (Sec. 5.1.3: close to the bound, with a margin).

1 and 2 restore a sliding mode (sigma within (51)); 3 buys back the task rate that the paper's limit cycle got
by keeping u_SM on at almost every sample. Where the variant is not engaged it runs the paper's equations
sample for sample (the PUMA-560 case study never engages it). The yardstick stays (51) with the paper's u_plus.
Figures, and the alternatives measured, are in the README ("A supervisor variant inside eq. (51)").
"""

from __future__ import annotations

from dataclasses import dataclass

# Engage where one release of the paper's auto-regulation would raise some phi_i by more than half the band (51).
# Engaging only above the whole band leaves the 6R's sigma3 (near t = 0.7 s, at 0.8 of the band) to the paper's
# rule, which lets it reach 4.1e-3 of the 5.0e-3; half leaves margin. The PUMA-560 reaches 0.36 of the band at
# most: it never engages.
ENGAGE = 0.5
AMPLITUDE_MARGIN = 1.2  # Sec. 5.1.3's "perhaps some safety margin" over the bound (37), and the amplitude's cap


@dataclass(frozen=True)
class Variant:
    """A named supervisor variant.

    Attributes:
        name: its name (``SupervisorParams.variant``).
        summary: one line for help texts.
        code: how the compiled sample knows it (``smgym.supervisor.kernels``, flags[VARIANT]).
    """

    name: str
    summary: str
    code: int


VARIANTS: dict[str, Variant] = {
    v.name: v for v in (
        Variant("in-band", "where the paper's f_AR release outruns the band (51): f_AR on the reaching "
                "condition, rising in proportion to itself, and ||u_SM|| from the bound (37)", 1),
    )
}
VARIANT_CODES = {None: 0, **{name: v.code for name, v in VARIANTS.items()}}


def engage_limit(alpha: float, u_plus: float, alpha_ar: float) -> float:
    """The in-band variant engages in a sample when max_i (nabla sigma_i^T q_dot_cmd) (1 - f_AR) exceeds this (1/s):
    one release step Ts alpha_AR (1 - f_AR) K_i nabla sigma_i^T q_dot_cmd of phi_i above ENGAGE times the band
    Ts alpha K_i u_plus (K_i and Ts cancel). alpha and alpha_AR in rad/s, u_plus in rad/s."""
    return ENGAGE * alpha * u_plus / alpha_ar


def get(name: str | None) -> Variant | None:
    """The variant called ``name`` (None: the paper's supervisor). ValueError naming it and the valid names."""
    if name is None:
        return None
    try:
        return VARIANTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown supervisor variant {name!r}; valid variants are {list(VARIANTS)}") from None
