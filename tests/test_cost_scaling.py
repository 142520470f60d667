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
    # the rule gives s_meta; s_act and the weights stay the settings' own unless a w_meta is given
    s = scaled_settings(DEFAULT_SETTINGS, {"meta_term": 0.08, "act_term": 0.002})
    assert s.cost_constants.s_meta == pytest.approx(0.025) and s.curves == DEFAULT_SETTINGS.curves
    assert (s.cost_constants.w_meta, s.cost_constants.w_act) == (DEFAULT_COST_CONSTANTS.w_meta,
                                                                 DEFAULT_COST_CONSTANTS.w_act)
    w = scaled_settings(DEFAULT_SETTINGS, {"meta_term": 0.08, "act_term": 0.002}, w_meta=0.8)
    assert (w.cost_constants.w_meta, w.cost_constants.w_act) == pytest.approx((0.8, 0.2))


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
        assert m.settings == s.resolved()
        specs.add(m.structure_spec)
    assert len(specs) == 1 + len(variants)
    for s in constants:
        m = build_model("slow-fast", "meta", nodes=10, settings=s)
        assert m.structure_spec == base.structure_spec and m.settings == s.resolved()
        c = s.resolved().cost_constants
        assert m.s_meta.value == c.s_meta and m.w_meta.value == c.w_meta

    def my_cost(m):  # a user's cost reading the constants as numbers
        return m.cost_constants.w_meta * m.int_E / m.T

    mine = {build_model("slow-fast", my_cost, nodes=10, settings=s).structure_spec for s in constants}
    assert len(mine) == 2
    assert build_model("slow-fast", "meta", nodes=10, settings=replace(DEFAULT_SETTINGS)).structure_spec == base.structure_spec
    # the efficiencies reach the model's metabolic scaling (and so its expressions)
    eff = build_model("slow-fast", "meta", nodes=10, settings=variants[-1])
    assert eff.metabolic_scaling.s_slow == pytest.approx(base.metabolic_scaling.s_slow * 0.30 / 0.25)


def test_a_simulation_with_the_derived_constants_has_equal_scaled_terms_at_the_reference(virtual_lab):
    from pipelines.study.one_simulation import simulate
    from pipelines.study.jobs import reference_trial
    processed = virtual_lab[0] / "processed"
    trial, _ = reference_trial(processed)
    assert trial == "C01_60rpm_13Nm"
    before = replace(DEFAULT_SETTINGS, cost_constants=replace(DEFAULT_COST_CONSTANTS, s_meta=1.0))
    ref = simulate(processed, trial, "slow-fast", "act", 0, settings=before)
    assert ref.ok
    derived = scaled_settings(before, ref.terms)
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
    from pipelines.study.batch import cache_key, code_version
    from pipelines.study.jobs import reference_job, study_jobs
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


@pytest.mark.slow
def test_the_defaults_are_the_studys_constants_and_each_named_set_declares_the_rules_s_meta(virtual_lab):
    """A problem built with the defaults is the study's: every muscle set the study runs declares
    the s_meta that the scaling rule gives at its reference simulation (to the 6 digits it is
    written with). Fails after an edit that changes a set's reference terms (a curve, an
    efficiency, the muscles, the lab): declare the rule's new value (the report names it)."""
    from model.defaults import MUSCLE_SETS, REFERENCE_SIMULATION
    from model.muscle_sets import drives_the_knee
    from pipelines.study.one_simulation import simulate
    processed = virtual_lab[0] / "processed"
    cyclist, condition, fibres = REFERENCE_SIMULATION
    for muscles in MUSCLE_SETS.values():
        # a set of knee muscles is run with the knee driven by them (pipelines.study.jobs.other_muscle_sets)
        settings = replace(DEFAULT_SETTINGS, muscles=muscles, knee="muscles" if drives_the_knee(muscles) else "actuator")
        ref = simulate(processed, f"{cyclist}_{condition}", fibres, "act", 0, settings=settings)
        assert ref.ok, ref.message
        rule, _ = equal_terms_scaling(ref.terms["meta_term"], ref.terms["act_term"], DEFAULT_COST_CONSTANTS.s_act)
        assert muscles.s_meta == pytest.approx(rule, rel=1e-5), muscles.name
        assert settings.resolved().cost_constants.s_meta == muscles.s_meta


@pytest.mark.slow
def test_build_problem_with_the_defaults_is_the_studys_own_simulation(virtual_lab, tmp_path):
    """The README's `build_problem(...)` with the defaults solves to the objective of the study's
    own simulation of that trial (pipelines.study.run, which the reproduction runs)."""
    from model.ocp import build_problem
    from solving.solution import solve
    from pipelines.study.run import run_simulations
    from pipelines.study.one_simulation import load_inputs
    processed = virtual_lab[0] / "processed"
    sims, *_ = run_simulations(processed, tmp_path / "out", tmp_path / "cache", workers=1,
                               only=["C01", "60rpm_13Nm", "slow-fast", "meta", "pedalling"], sensitivity=False,
                               progress=False)
    row = sims[sims.sim_id == "C01_60rpm_13Nm_slow-fast_meta"].iloc[0]
    assert row.status == "optimal" and row.s_meta == DEFAULT_SETTINGS.muscles.s_meta
    r = solve(build_problem(*load_inputs(processed, "C01_60rpm_13Nm"), fibres="slow-fast", cost="meta"))
    assert r.ok
    assert r.objective == pytest.approx(row.objective, rel=1e-6)
    assert r.terms["meta_term_scaled"] == pytest.approx(row.s_meta * row.meta_term, rel=1e-6)


def test_a_set_that_declares_no_s_meta_is_refused_by_the_metabolic_cost_with_what_to_do():
    from model.defaults import STUDY_MUSCLES
    from model.muscle_sets import MuscleSetError
    from model.ocp import build_model
    bare = replace(DEFAULT_SETTINGS, muscles=replace(STUDY_MUSCLES, name="mine", s_meta=None))
    with pytest.raises(MuscleSetError, match="declares no s_meta.*s_meta = "):
        build_model("slow-fast", "meta", nodes=10, settings=bare)
    from model.ocp import PLACEHOLDER_S_META
    assert build_model("slow-fast", "act", nodes=10, settings=bare).s_meta.value == PLACEHOLDER_S_META
    given = replace(bare, cost_constants=replace(DEFAULT_COST_CONSTANTS, s_meta=0.05))
    assert build_model("slow-fast", "meta", nodes=10, settings=given).s_meta.value == 0.05


@pytest.mark.slow
def test_a_set_without_s_meta_gets_the_rules_before_its_metabolic_simulations(virtual_lab, tmp_path):
    """The reproduction applies the rule in earnest to a set that declares no s_meta: its
    reference first, then the metabolic simulations with the rule's value, reported as such."""
    from model.defaults import STUDY_MUSCLES
    from pipelines.study.run import run_simulations
    processed = virtual_lab[0] / "processed"
    mine = replace(DEFAULT_SETTINGS, muscles=replace(STUDY_MUSCLES, name="mine", s_meta=None))
    sims, _, _, scaling = run_simulations(processed, tmp_path / "out", tmp_path / "cache", workers=1,
                                          only=["C01", "60rpm_13Nm", "slow-fast", "pedalling"], sensitivity=False,
                                          progress=False, settings=mine)
    assert scaling["declared_s_meta"] is None and scaling["muscles"] == "mine"
    rule = scaling["act_term"] / scaling["meta_term"]  # s_act = 1: s_meta M = A
    assert scaling["s_meta"] == pytest.approx(rule, rel=1e-12) == scaling["used_s_meta"]
    meta = sims[sims.cost == "meta"].iloc[0]
    assert meta.status == "optimal" and meta.s_meta == pytest.approx(rule, rel=1e-12)
    # the same muscles as the study's: the rule gives the study's declared value again
    assert rule == pytest.approx(STUDY_MUSCLES.s_meta, rel=1e-5)


def test_min_activation_is_eq_2_4_under_its_constants_exactly_and_one_structure_with_it():
    """Eq. 2.3 is declared as eq. 2.4 with w_meta = 0, w_act = s_act = 1 (model.ocp.cost_act):
    its J_phy is the activation term to the last bit at any point, whatever the settings'
    weights, and the two built-in costs share one structure spec (one compiled solver)."""
    import numpy as np
    import pyomo.environ as pyo
    from model.ocp import MIN_ACTIVATION, build_model
    act = build_model("slow-fast", "act", nodes=10)
    meta = build_model("slow-fast", "meta", nodes=10)
    assert act.structure_spec == meta.structure_spec
    assert {k: getattr(act, k).value for k in MIN_ACTIVATION} == MIN_ACTIVATION
    rng = np.random.default_rng(0)
    for v in act.component_data_objects(pyo.Var):
        v.set_value(float(rng.uniform(0.1, 0.9)), skip_validation=True)
    assert pyo.value(act.J_phy) == pyo.value(act.act_term) > 0
    assert pyo.value(act.J_meta_part) == 0.0
