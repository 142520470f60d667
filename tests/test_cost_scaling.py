"""The scaling rule of eq. 2.4 (model/cost_scaling.py) and the settings every model carries."""
import math
from dataclasses import replace

import pytest

from model.cost_scaling import equal_terms_scaling, scaled_constants, scaled_settings
from model.defaults import DEFAULT_COST_CONSTANTS, DEFAULT_SETTINGS


def test_the_rule_on_known_terms_gives_the_expected_s_meta():
    # M = 0.08 W/(kg m), A = 0.002: equal when s_meta = A / M = 0.025 (s_act = 1)
    s_meta, s_act = equal_terms_scaling(0.08, 0.002)
    assert (s_meta, s_act) == pytest.approx((0.025, 1.0), rel=1e-12)
    assert s_meta * 0.08 == pytest.approx(s_act * 0.002, rel=1e-12)
    # another s_act scales s_meta with it; the weights and the other constants are kept
    assert equal_terms_scaling(0.5, 0.2, s_act=2.0) == pytest.approx((0.8, 2.0))
    c = scaled_constants(DEFAULT_COST_CONSTANTS, 0.08, 0.002)
    assert c == replace(DEFAULT_COST_CONSTANTS, s_meta=pytest.approx(0.025), s_act=1.0)
    assert (c.w_meta, c.w_act, c.s_phy, c.s_track) == (DEFAULT_COST_CONSTANTS.w_meta, DEFAULT_COST_CONSTANTS.w_act,
                                                       DEFAULT_COST_CONSTANTS.s_phy, DEFAULT_COST_CONSTANTS.s_track)
    from model.cost_scaling import RULE_W_META
    s = scaled_settings(DEFAULT_SETTINGS, {"meta_term": 0.08, "act_term": 0.002})
    assert s.cost_constants.s_meta == pytest.approx(0.025) and s.curves == DEFAULT_SETTINGS.curves
    assert (s.cost_constants.w_meta, s.cost_constants.w_act) == pytest.approx((RULE_W_META, 1 - RULE_W_META))
    kept = scaled_settings(DEFAULT_SETTINGS, {"meta_term": 0.08, "act_term": 0.002}, w_meta=None)
    assert kept.cost_constants.w_meta == DEFAULT_SETTINGS.cost_constants.w_meta


@pytest.mark.parametrize("meta, act", [(0.0, 0.1), (0.1, 0.0), (math.nan, 0.1), (0.1, math.inf), (-1.0, 0.1)])
def test_the_rule_refuses_a_reference_without_a_scale(meta, act):
    with pytest.raises(ValueError, match="scaling rule"):
        equal_terms_scaling(meta, act)


def test_two_settings_give_two_model_structures():
    """The compiled route caches solvers by structure_spec: the curves and peak efficiencies are
    baked into the expressions, so every one that differs must give another spec (and the same
    settings the same spec); the cost constants of the built-in costs are Params
    (model.ocp.add_cost_constants) and share one, while a user's own cost, which may read
    m.cost_constants as numbers, gets one per value."""
    from model.ocp import build_model
    base = build_model("slow-fast", "meta", nodes=10)
    c, p = DEFAULT_SETTINGS.cost_constants, DEFAULT_SETTINGS.curves
    constants = [replace(DEFAULT_SETTINGS, cost_constants=replace(c, s_meta=0.03)),
                 replace(DEFAULT_SETTINGS, cost_constants=replace(c, w_meta=0.95, w_act=0.05))]
    variants = [replace(DEFAULT_SETTINGS, curves=replace(p, meta_ecc_floor=0.9)),
                replace(DEFAULT_SETTINGS, peak_efficiency_slow=0.25, peak_efficiency_fast=0.2)]
    specs = {base.structure_spec}
    for s in variants:
        m = build_model("slow-fast", "meta", nodes=10, settings=s)
        assert m.settings == s
        specs.add(m.structure_spec)
    assert len(specs) == 1 + len(variants)
    for s in constants:
        m = build_model("slow-fast", "meta", nodes=10, settings=s)
        assert m.structure_spec == base.structure_spec and m.settings == s
        assert m.s_meta.value == s.cost_constants.s_meta and m.w_meta.value == s.cost_constants.w_meta

    def my_cost(m):  # a user's cost reading the constants as numbers
        return m.cost_constants.w_meta * m.int_E / m.T

    mine = {build_model("slow-fast", my_cost, nodes=10, settings=s).structure_spec for s in constants}
    assert len(mine) == 2
    assert build_model("slow-fast", "meta", nodes=10, settings=replace(DEFAULT_SETTINGS)).structure_spec == base.structure_spec
    # the efficiencies reach the model's metabolic scaling (and so its expressions)
    eff = build_model("slow-fast", "meta", nodes=10, settings=variants[-1])
    assert eff.metabolic_scaling.s_slow == pytest.approx(base.metabolic_scaling.s_slow * 0.30 / 0.25)


def test_a_simulation_with_the_derived_constants_has_equal_scaled_terms_at_the_reference(virtual_lab):
    from pipelines.study.simulate import simulate
    from pipelines.study.run import reference_trial
    processed = virtual_lab[0] / "processed"
    trial, _ = reference_trial(processed)
    assert trial == "C01_60rpm_13Nm"
    ref = simulate(processed, trial, "slow-fast", "act", 0)
    assert ref.ok
    derived = scaled_settings(DEFAULT_SETTINGS, ref.terms)
    again = simulate(processed, trial, "slow-fast", "act", 0, settings=derived)
    assert again.ok
    # the min-activation optimum does not depend on s_meta, and there the scaled terms are equal
    assert again.terms["act_term"] == pytest.approx(ref.terms["act_term"], rel=1e-6)
    assert again.terms["meta_term_scaled"] == pytest.approx(again.terms["act_term_scaled"], rel=1e-6)
    assert ref.terms["meta_term_scaled"] != pytest.approx(ref.terms["act_term_scaled"], rel=1e-2)


def test_a_min_activation_job_does_not_carry_the_eq24_constants(virtual_lab):
    """Eq. 2.3 reads none of s_meta, s_act, w_meta, w_act: a min-activation job has one cache key
    whatever they are (so it can run before the rule's constants are known), a metabolic job one
    per value; the curves still count for both (they set the reported metabolic cost)."""
    from model.cost_scaling import settings_for_cost
    from pipelines.study.batch import cache_key, code_version, study_jobs
    from pipelines.study.run import reference_job
    processed = virtual_lab[0] / "processed"
    other = replace(DEFAULT_SETTINGS, cost_constants=replace(DEFAULT_COST_CONSTANTS, s_meta=0.03, w_meta=0.95,
                                                             w_act=0.05))
    floor = replace(DEFAULT_SETTINGS, curves=replace(DEFAULT_SETTINGS.curves, meta_ecc_floor=0.3))
    version = code_version()

    def keys(settings):
        return {j.sim_id: cache_key(j, processed, version) for j in study_jobs(processed, False, settings=settings)}
    a, b, c = keys(DEFAULT_SETTINGS), keys(other), keys(floor)
    acts = [k for k in a if k.endswith("_act")]
    metas = [k for k in a if k.endswith("_meta")]
    assert acts and metas
    assert all(a[k] == b[k] for k in acts) and all(a[k] != b[k] for k in metas)
    assert all(a[k] != c[k] for k in acts + metas)
    ref = reference_job("C01_60rpm_13Nm", other)
    assert cache_key(ref, processed, version) == a["C01_60rpm_13Nm_slow-fast_act"]
    assert settings_for_cost(other, "meta") is other
