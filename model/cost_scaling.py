"""The scaling rule of eq. 2.4: how s_meta and s_act bring its two terms to the same order.

The study's min-metabolic-activation cost (section 2.6, eq. 2.4) is

    J_phy = w_meta s_meta M + w_act s_act A,
    M = (1/T) int sum_i E_dot_i dt / (m dx)     W kg^-1 m^-1 (pedalling; W kg^-1 isometric)
    A = (1/T) int sum_i a_i^2 dt                dimensionless

and of its constants the study says only: "The scaling factors were adjusted such that the two
cost functions had the same order of magnitude and weighting factors were weighted such that
their sum was equal to one. The scaling and weighting factors were kept constant for all
simulations." (study 2.6).

The rule made explicit here: take one reference simulation (model.defaults.REFERENCE_SIMULATION,
solved under the min-activation cost, eq. 2.3), set s_act = 1 and choose s_meta so that the two
scaled, unweighted terms are equal there,

    s_meta M_ref = s_act A_ref   =>   s_meta = s_act A_ref / M_ref     (units kg m W^-1),

then keep s_meta and s_act fixed for every simulation; w_meta and w_act = 1 - w_meta then say how
much each term weighs at the reference (model.defaults.CostConstants: w_meta chosen by the study's
other constraint, a metabolic share of J_phy above 70 % in every simulation). s_act and the
weights are the settings' own; the rule gives s_meta. Its values for the named muscle sets are
declared with the sets (model.defaults: the study's constants live there, so a problem built with
the defaults is the study's); the reproduction applies the rule again at every run and reports
its value beside the declared one, and applies it in earnest to a set that declares none. The reference is the min-activation optimum because its
terms do not depend on s_meta (that cost does not contain it), so the rule needs one solve and
no iteration; a fixed point of the metabolic optimum would make s_meta depend on itself
(docs/modelling-choices.md, "The scaling rule").
"""
from __future__ import annotations

import math
from dataclasses import replace

from model.defaults import CostConstants, ModelSettings

def equal_terms_scaling(meta_term: float, act_term: float, s_act: float = 1.0) -> tuple[float, float]:
    """(s_meta, s_act) with s_meta meta_term = s_act act_term: the unweighted terms of eq. 2.4,
    scaled, equal at the simulation where `meta_term` (M, W/(kg m)) and `act_term` (A,
    dimensionless) were measured. Both must be positive and finite (a reference without
    activation or metabolic rate cannot set a scale)."""
    for name, x in (("metabolic term", meta_term), ("activation term", act_term), ("s_act", s_act)):
        if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
            raise ValueError(f"the scaling rule needs a positive, finite {name}; got {x!r}")
    return s_act * act_term / meta_term, s_act


def scaled_constants(constants: CostConstants, meta_term: float, act_term: float) -> CostConstants:
    """`constants` with s_meta from `equal_terms_scaling` at their own s_act (the weights, s_phy
    and s_track unchanged)."""
    s_meta, s_act = equal_terms_scaling(meta_term, act_term, constants.s_act)
    return replace(constants, s_meta=s_meta, s_act=s_act)


def scaled_settings(settings: ModelSettings, reference_terms: dict[str, float],
                    w_meta: float | None = None) -> ModelSettings:
    """`settings` with s_meta from the rule applied to a reference simulation's terms (a Result's
    `terms`: "meta_term" and "act_term", model.ocp.add_cost_integrals), and the weights w_meta,
    w_act = 1 - w_meta if `w_meta` is given (None keeps the settings' own). The reference must
    have been solved with the same muscles, curves and peak efficiencies, which fix its terms."""
    try:
        meta, act = reference_terms["meta_term"], reference_terms["act_term"]
    except KeyError as exc:
        raise ValueError(f"the reference simulation's terms lack {exc}; rerun it with this version") from None
    c = scaled_constants(settings.cost_constants, meta, act)
    if w_meta is not None:
        c = replace(c, w_meta=float(w_meta), w_act=round(1.0 - float(w_meta), 12))
    return replace(settings, cost_constants=c)


#: how far (relative) a declared s_meta may lie from the rule's and still be the rule's: the named
#: sets' values (model.defaults) are written to 6 significant digits
DECLARED_PRECISION = 1e-4


def is_the_rules(declared: float | None, rule: float) -> bool:
    """Is the declared s_meta the rule's value (to DECLARED_PRECISION)?"""
    return declared is not None and abs(declared / rule - 1.0) <= DECLARED_PRECISION


#: the CostConstants fields that only eq. 2.4 reads: eq. 2.3 (min-activation) has none of them
EQ24_ONLY_FIELDS = ("s_meta", "s_act", "w_meta", "w_act")


def settings_for_cost(settings: ModelSettings, cost: str) -> ModelSettings:
    """The settings a simulation under `cost` depends on, with s_meta given where it can be
    (ModelSettings.resolved): for "act" (eq. 2.3) the eq. 2.4 constants are put back to
    CostConstants' defaults and the muscle set's s_meta left out, since neither its optimum nor
    anything reported from it reads them; the curves and peak efficiencies stay (they set the
    metabolic cost reported for its solution). So a min-activation job has one cache key whatever
    eq. 2.4's constants are, and can run before the scaling rule's s_meta is known."""
    if cost != "act":
        return settings.resolved()
    defaults = CostConstants()
    return replace(settings, muscles=replace(settings.muscles, s_meta=None), cost_constants=replace(
        settings.cost_constants, **{f: getattr(defaults, f) for f in EQ24_ONLY_FIELDS}))
