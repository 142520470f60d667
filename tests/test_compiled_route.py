"""The compiled route (Pyomo -> CasADi -> Ipopt) against the reference route (cyipopt), one
model reused across trials by new Param values, the solver cache, what an edited model reports,
and failures. CasADi must load in the tests' process: nothing in it imports OpenSim (the tests
that need OpenSim run it in a process of its own: the `in_opensim` fixture)."""
import numpy as np
import pytest

from model.ocp import build_model, build_problem, set_trial
from solving.solution import solve
from pipelines.processing.process import process_all
from pipelines.study.one_simulation import load_inputs
from pipelines.virtual_lab.record import record_cohort

ACTIVATIONS = ["pf1_activation", "pf2_activation", "df_activation"]


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    root = tmp_path_factory.mktemp("casadi")
    record_cohort(root / "raw", root / "truth", seed=0, verbose=False)
    process_all(root / "raw", root / "processed")
    return root / "processed"


@pytest.fixture(autouse=True)
def private_solver_cache(request, tmp_path, monkeypatch):
    from solving.routes import compiled_route_error
    assert compiled_route_error() is None, f"casadi does not load in the tests' process: {compiled_route_error()}"
    monkeypatch.setattr("solving.compiled_route.COMPILED_DIR", tmp_path / "compiled")
    from solving.compiled_route import compile_model
    monkeypatch.setattr(compile_model, "__defaults__", (None, tmp_path / "compiled"))


@pytest.mark.slow
@pytest.mark.parametrize("tendon", ["rigid", "compliant"])
@pytest.mark.parametrize("cost", ["act", "meta"])
def test_both_routes_reach_the_same_optimum(processed, cost, tendon):
    # one compiled model per structure serves all trials; the reference builds one per trial
    from dataclasses import replace
    from model.defaults import COMPLIANT_TENDON, DEFAULT_SETTINGS, RIGID_TENDON
    settings = replace(DEFAULT_SETTINGS, tendon=COMPLIANT_TENDON if tendon == "compliant" else RIGID_TENDON)
    # with a compliant tendon the isometric ramp's metabolic optimum is flat: at Ipopt's tol (1e-6)
    # the two routes once stopped 1.2e-6 apart in the objective and 1.5e-3 apart in activation, so
    # there both solve to a tighter tol, where they must meet
    options = {"tol": 1e-10} if tendon == "compliant" else None
    m = build_model("slow-fast", cost, nodes=50, settings=settings)
    for trial in ("C01_100rpm_13Nm", "C02_60rpm_44Nm", "C01_isometric"):
        tr, sm = load_inputs(processed, trial)
        set_trial(m, tr, sm, seed=0)
        fast = solve(m, options, route="compiled")
        ref = solve(build_problem(tr, sm, "slow-fast", cost, seed=0, settings=settings), options, route="reference")
        assert (fast.route, ref.route) == ("compiled", "reference")
        print(trial, cost, fast.iterations, ref.iterations, fast.objective, ref.objective)
        assert fast.ok and ref.ok, (fast.message, ref.message)
        assert abs(fast.objective - ref.objective) < 1e-6 * abs(ref.objective)
        print("max activation difference", max(np.abs(fast.series[c] - ref.series[c]).max() for c in ACTIVATIONS))
        for col in ACTIVATIONS:
            np.testing.assert_allclose(fast.series[col], ref.series[col], atol=1e-5)
        assert fast.series.columns.tolist() == ref.series.columns.tolist()


@pytest.mark.slow
def test_a_parameter_update_changes_the_problem(processed):
    a, b = load_inputs(processed, "C01_60rpm_13Nm"), load_inputs(processed, "C03_120rpm_13Nm")
    m = build_model("slow-fast", "meta", nodes=50)
    set_trial(m, *a, seed=0)
    first = solve(m, route="compiled")
    set_trial(m, *b, seed=0)
    reused = solve(m, route="compiled")
    fresh = solve(build_problem(*b, "slow-fast", "meta", seed=0), route="compiled")
    assert first.ok and reused.ok and fresh.ok
    # the reused model solved trial b's problem, not a's: same optimum as a model built for b
    assert abs(reused.objective - fresh.objective) < 1e-9 * abs(fresh.objective)
    assert abs(reused.objective - first.objective) > 1e-3 * abs(first.objective)
    np.testing.assert_allclose(reused.series.ankle_angle_exp_rad, fresh.series.ankle_angle_exp_rad)
    assert reused.series.time_s.iloc[-1] == pytest.approx(b[0].meta["duration_s"])


@pytest.mark.slow
def test_a_solver_made_by_another_process_is_loaded_and_gives_the_same_optimum(processed, tmp_path):
    from model.ocp import build_model
    from solving.compiled_route import compile_model, ipopt_options, solve_compiled, structure_key
    tr, sm = load_inputs(processed, "C01_isometric")
    m = build_problem(tr, sm, "slow-fast", "act", seed=0)
    made = compile_model(m, cache_dir=tmp_path / "c")
    assert not made.loaded_from_disk and list((tmp_path / "c").glob("*.casadi"))
    first = solve_compiled(made)
    set_trial(m, tr, sm, seed=0)
    loaded = compile_model(build_problem(tr, sm, "slow-fast", "act", seed=0), cache_dir=tmp_path / "c")
    assert loaded.loaded_from_disk and loaded.key == made.key
    second = solve_compiled(loaded)
    assert first[:3] == second[:3]
    np.testing.assert_allclose(first[3], second[3], rtol=0, atol=1e-12)
    # the other built-in cost is the same structure (model.ocp.cost_act: its constants are
    # Params) and other fibres too; another number of nodes is another structure
    other = compile_model(build_problem(tr, sm, "slow-fast", "meta", seed=0), cache_dir=tmp_path / "c")
    assert other.key == made.key and other.loaded_from_disk
    coarser = build_model("slow-fast", "act", nodes=10)
    assert structure_key(coarser, ipopt_options()) != made.key
    same = compile_model(build_problem(tr, sm, "mixed-mixed", "act", seed=0), cache_dir=tmp_path / "c")
    assert same.key == made.key and same.loaded_from_disk


@pytest.mark.slow
@pytest.mark.parametrize("route", ["compiled", "reference"])
def test_an_iteration_limit_fails_the_same_way_on_both_routes(processed, route):
    tr, sm = load_inputs(processed, "C01_isometric")
    r = solve(build_problem(tr, sm, "slow-fast", "act", seed=0), {"max_iter": 3}, route=route)
    assert r.status == "failed" and not r.ok
    assert r.message.startswith("Maximum number of iterations exceeded")
    assert r.series.empty and np.isnan(r.objective)


def test_an_error_in_the_compiled_route_is_reported_as_in_the_reference_route(processed, monkeypatch):
    """An exception inside either route is status "error" with its traceback (solving.solution),
    never a success and never mistaken for Ipopt failing to converge."""
    def broken(m, options=None, cache_dir=None):
        raise RuntimeError("conversion broke")

    monkeypatch.setattr("solving.compiled_route.compile_model", broken)
    tr, sm = load_inputs(processed, "C01_isometric")
    r = solve(build_problem(tr, sm, "slow-fast", "act", seed=0), route="compiled")
    assert r.status == "error" and r.message == "RuntimeError: conversion broke"
    assert "conversion broke" in r.traceback and r.series.empty


@pytest.mark.slow
def test_a_component_added_after_the_first_solve_is_compiled_in(processed):
    import pyomo.environ as pyo
    tr, sm = load_inputs(processed, "C01_isometric")
    m = build_problem(tr, sm, "slow-fast", "act", seed=0)
    free = solve(m, route="compiled")
    t = m.nodes[10]
    m.extra = pyo.Constraint(expr=m.a["pf1", t] == 0.5)
    set_trial(m, tr, sm, seed=0)
    pinned = solve(m, route="compiled")
    assert free.ok and pinned.ok
    assert pinned.series.pf1_activation[10] == pytest.approx(0.5, abs=1e-7)
    assert abs(free.series.pf1_activation[10] - 0.5) > 1e-3


def test_an_unknown_route_is_an_error(processed):
    tr, sm = load_inputs(processed, "C01_isometric")
    with pytest.raises(ValueError, match="unknown solver route"):
        solve(build_problem(tr, sm, "slow-fast", "act", seed=0), route="fast")


def _changed_in_place(m, tr, sm, change, fresh_model):
    """Solve m (compiled route), apply change(m), put the trial in again and solve it again; and
    fresh_model, built with the change, on the reference route. Both solves of the change must
    reach the same optimum. Returns (before, reused, fresh)."""
    before = solve(m, route="compiled")
    change(m)
    set_trial(m, tr, sm, seed=0)
    reused = solve(m, route="compiled")
    fresh = solve(fresh_model, route="reference")
    assert before.ok and reused.ok and fresh.ok, (before.message, reused.message, fresh.message)
    assert abs(reused.objective - fresh.objective) < 1e-6 * abs(fresh.objective)
    return before, reused, fresh


@pytest.mark.slow
def test_new_fibre_types_change_the_problem(processed):
    from model.defaults import FIBRE_COMBINATIONS
    from model.ocp import set_fibres
    tr, sm = load_inputs(processed, "C01_60rpm_13Nm")
    m = build_problem(tr, sm, "slow-fast", "meta", seed=0)
    slow_fast, reused, fresh = _changed_in_place(m, tr, sm, lambda m: set_fibres(m, "mixed-mixed"),
                                                 build_problem(tr, sm, "mixed-mixed", "meta", seed=0))
    assert abs(reused.objective - slow_fast.objective) > 1e-3 * abs(slow_fast.objective)
    assert m.fibre_list == FIBRE_COMBINATIONS["mixed-mixed"]


@pytest.mark.slow
def test_new_cost_constants_change_the_problem(processed):
    """s_meta, s_act, w_meta, w_act are Params (model.ocp.add_cost_constants): the scaling rule
    and the w_meta sweep reuse one compiled solver, and each solve reads the values it is given."""
    from dataclasses import replace

    from model.defaults import DEFAULT_SETTINGS
    from model.ocp import set_cost_constants
    tr, sm = load_inputs(processed, "C01_100rpm_13Nm")
    m = build_problem(tr, sm, "slow-fast", "meta", seed=0)
    other = replace(DEFAULT_SETTINGS.cost_constants, s_meta=1.0, w_meta=0.9, w_act=0.1)
    before, reused, fresh = _changed_in_place(
        m, tr, sm, lambda m: set_cost_constants(m, other),
        build_problem(tr, sm, "slow-fast", "meta", seed=0, cost_constants=other))
    assert abs(reused.objective - before.objective) > 1e-3 * abs(before.objective)
    assert reused.shares["meta_share"] == pytest.approx(fresh.shares["meta_share"], rel=1e-6)
    assert reused.terms["J_meta_part"] == pytest.approx(fresh.terms["J_meta_part"], rel=1e-6)
    assert len(m._compiled) == 1  # one solver served both


@pytest.mark.slow
def test_the_ankle_reserve_is_switched_on_and_off_in_one_model(processed):
    """"none" and "reserve" share a structure (model.ocp.set_ankle_support): with the reserve
    fixed at zero the problem is the study's (the reference route leaves a fixed variable out),
    and freed it takes torque from the muscles; back to "none", nothing of it remains."""
    from model.ocp import set_ankle_support
    tr, sm = load_inputs(processed, "C02_60rpm_44Nm")
    m = build_problem(tr, sm, "slow-fast", "act", seed=0)
    plain, helped, fresh = _changed_in_place(
        m, tr, sm, lambda m: set_ankle_support(m, "reserve"),
        build_problem(tr, sm, "slow-fast", "act", seed=0, ankle_support="reserve"))
    set_ankle_support(m, "none")
    set_trial(m, tr, sm, seed=0)
    again = solve(m, route="compiled")
    assert again.ok
    assert max(abs(v.value) for v in m.tau_res.values()) == 0.0
    assert abs(again.objective - plain.objective) < 1e-9 * abs(plain.objective)
    assert helped.objective < plain.objective  # a free actuator can only lower the cost
    assert len(m._compiled) == 1


# --- One model, one truth: what is reported is the solved model's own expressions -----------
PASSIVE_ANKLE_STIFFNESS = 5.0  # N m/rad: an edit a user might make, not a modelling constant


def _edit_declaration(m):
    """A user's edit of a built model: every metabolic rate doubled, and a passive ankle torque
    -k q_ankle added to the muscles' (so the skeleton dynamics see it too)."""
    for k in m.E_dot:
        m.E_dot[k].set_value(2 * m.E_dot[k].expr)
    for t in m.t:
        m.tau_mus["ankle", t].set_value(m.tau_mus["ankle", t].expr - PASSIVE_ANKLE_STIFFNESS * m.q["ankle", t])


@pytest.mark.slow
@pytest.mark.parametrize("route", ["compiled", "reference"])
def test_an_edited_declaration_is_what_is_reported(processed, route):
    """The series, terms and shares follow an edit of the model's expressions on both routes:
    each reported value is recomputed here with the library's numpy functions from the reported
    series and must show the edit."""
    from model.metabolics import metabolic_rate
    from model.muscle_paths import load_paths
    from model.muscle_tendon_unit import normalised_shortening_velocity
    from model.ocp import numeric_units
    tr, sm = load_inputs(processed, "C01_100rpm_13Nm")
    plain = build_problem(tr, sm, "slow-fast", "meta", seed=0)
    before = solve(plain, route=route)  # solved once unedited: the edit must not reuse its solver
    m = plain
    _edit_declaration(m)
    set_trial(m, tr, sm, seed=0)
    r = solve(m, route=route)
    assert before.ok and r.ok, (before.message, r.message)
    s = r.series
    t = s.time_s.to_numpy()
    rates = []
    for u in numeric_units(m):
        v_norm = normalised_shortening_velocity(s[f"{u.name}_fibre_velocity_m_s"].to_numpy(), u.mtu, u.fibre.V0)
        E = metabolic_rate(s[f"{u.name}_activation"].to_numpy(), v_norm, u.mtu, u.fibre, m.metabolic_scaling, m.curves)
        np.testing.assert_allclose(s[f"{u.name}_metabolic_rate_w"], 2 * E, rtol=1e-9, atol=1e-12, err_msg=u.name)
        rates.append(2 * E)
    assert r.terms["int_E"] == pytest.approx(np.trapezoid(sum(rates), t), rel=1e-9)
    meta_part = (m.w_meta.value * m.s_meta.value * r.terms["int_E"] / m.meta_norm.value / m.T.value)
    assert r.terms["J_meta_part"] == pytest.approx(meta_part, rel=1e-9)
    assert r.shares["meta_share"] == pytest.approx(meta_part / r.terms["J_phy"], rel=1e-9)
    # the ankle torque: the units' forces on their moment arms, plus the passive torque
    scale = tr.meta["mtu_scale"]
    angles = {"knee_flexion": s.knee_angle_rad.to_numpy(), "ankle_dorsiflexion": s.ankle_angle_rad.to_numpy()}
    arms = {p: load_paths()[p].scaled(scale).moment_arm("ankle_dorsiflexion", angles) for p in ("gasmed_r", "tibant_r")}
    tau = (arms["gasmed_r"] * (s.pf1_force_n + s.pf2_force_n) + arms["tibant_r"] * s.df_force_n
           - PASSIVE_ANKLE_STIFFNESS * s.ankle_angle_rad)
    np.testing.assert_allclose(s.ankle_muscle_torque_nm, tau, rtol=1e-9, atol=1e-9)
    # and the optimum is another problem's: the unedited model's metabolic rates are half
    assert abs(r.objective - before.objective) > 1e-3 * abs(before.objective)


@pytest.mark.slow
def test_a_users_term_is_reported(processed):
    from user_costs import fatigue

    tr, sm = load_inputs(processed, "C01_isometric")
    fast = solve(build_problem(tr, sm, "slow-fast", fatigue, seed=0), route="compiled")
    ref = solve(build_problem(tr, sm, "slow-fast", fatigue, seed=0), route="reference")
    assert fast.ok and ref.ok
    assert fast.terms.keys() == ref.terms.keys() and "J_fatigue" in fast.terms
    assert fast.terms["J_fatigue"] == pytest.approx(ref.terms["J_fatigue"], rel=1e-6)


def _edits():
    import pyomo.environ as pyo

    def added(m):
        m.extra = pyo.Constraint(expr=m.a["pf1", m.nodes[10]] == 0.5)

    def deactivated(m):  # the activations of ten nodes set free of their dynamics
        for i in m.UNITS:
            for t in m.nodes[10:20]:
                m.activation_dynamics[i, t].deactivate()

    def fixed(m):
        m.e["pf2", m.nodes[20]].fix(0.3)

    return {"an added constraint": added, "a deactivated constraint": deactivated,
            "an edited expression": _edit_declaration, "a fixed variable": fixed}


@pytest.mark.slow
@pytest.mark.parametrize("edit", list(_edits()))
def test_no_edit_of_a_built_model_reuses_a_solver_made_for_another_problem(processed, tmp_path, edit):
    """Neither the saved solver of the unedited structure (another process's) nor the one this
    model compiled before its edit serves the edited model: each solve reaches the optimum a
    fresh reference-route model with the same edit reaches."""
    from solving.compiled_route import compile_model
    change = _edits()[edit]
    tr, sm = load_inputs(processed, "C01_isometric")
    cache = tmp_path / "c"
    unedited = compile_model(build_problem(tr, sm, "slow-fast", "act", seed=0), cache_dir=cache)
    # another process's model, edited after building, with the same disk cache
    m = build_problem(tr, sm, "slow-fast", "act", seed=0)
    change(m)
    cp = compile_model(m, cache_dir=cache)
    ref_model = build_problem(tr, sm, "slow-fast", "act", seed=0)
    change(ref_model)
    ref = solve(ref_model, route="reference")
    assert ref.ok
    if edit == "a fixed variable":  # a bound: the same problem's solver, which reads it at each solve
        assert cp.key == unedited.key
    else:
        assert cp.key != unedited.key and not cp.loaded_from_disk
    # this process: solved unedited first, then edited in place
    m2 = build_problem(tr, sm, "slow-fast", "act", seed=0)
    first = solve(m2, route="compiled")
    change(m2)
    set_trial(m2, tr, sm, seed=0)
    if edit == "a fixed variable":
        m2.e["pf2", m2.nodes[20]].fix(0.3)  # set_trial's fresh guess leaves it fixed, at its guess
    again = solve(m2, route="compiled")
    assert first.ok and again.ok
    assert abs(again.objective - ref.objective) < 1e-6 * abs(ref.objective), edit
    assert abs(again.objective - first.objective) > 1e-6 * abs(first.objective), edit
    # and the same edit made in a third model loads the edited problem's own saved solver
    m3 = build_problem(tr, sm, "slow-fast", "act", seed=0)
    change(m3)
    again_cp = compile_model(m3, cache_dir=cache)
    assert again_cp.key == cp.key and again_cp.loaded_from_disk


def test_every_operation_converts_to_the_value_pyomo_gives():
    """Each Pyomo operation the compiled route knows, converted node by node, evaluates to
    Pyomo's own value of the expression (a wrong CasADi operation for any would not)."""
    import casadi as ca
    import pyomo.environ as pyo
    from solving.compiled_route import _Converter
    m = pyo.ConcreteModel()
    m.x = pyo.Var(initialize=0.3)
    m.y = pyo.Var(initialize=1.7)
    m.p = pyo.Param(initialize=2.5, mutable=True)
    m.c = pyo.Param(initialize=0.25)  # immutable: a constant
    x, y, p = m.x, m.y, m.p
    cases = [x + y + p + 1.0, x * y, p * x, x / y, 3.0 / y, x ** y, y ** 2, x ** p, -x, abs(-x), x - y,
             pyo.exp(x), pyo.log(y), pyo.log10(y), pyo.sin(x), pyo.cos(x), pyo.tan(x), pyo.tanh(x),
             pyo.sqrt(y), pyo.asin(x), pyo.acos(x), pyo.atan(y), pyo.sinh(x), pyo.cosh(x), m.c * x,
             pyo.Expr_if(IF=x <= y, THEN=x, ELSE=y), pyo.Expr_if(IF=x >= y, THEN=x, ELSE=y),
             pyo.Expr_if(IF=pyo.inequality(0.0, x, y), THEN=p, ELSE=-p), 2.0 * pyo.exp(x * y) / (1.0 + y)]
    p_sym = ca.SX.sym("p", 1)
    conv = _Converter({id(x): 0, id(y): 1}, {id(p): 0}, p_sym)
    converted = [conv(e) for e in cases]
    symbols = ca.vertcat(*(conv.symbols[k] for k in conv.used()))
    values = ca.Function("f", [symbols, p_sym], [ca.vertcat(*converted)])([x.value, y.value], [p.value])
    np.testing.assert_allclose(np.asarray(values).ravel(), [pyo.value(e) for e in cases], rtol=1e-14)


def _both_conversions(m):
    """The model converted with its components templated (solving.templates) and node by node."""
    from model.reporting import reported_expressions
    from solving.compiled_route import _convert, _pieces
    all_vars, params, constraints, objective = _pieces(m)
    reported = reported_expressions(m)[2]
    return (_convert(all_vars, params, constraints, objective, reported, m),
            _convert(all_vars, params, constraints, objective, reported, None), params)


@pytest.mark.parametrize("muscles, tendon, edited", [("study", "rigid", False), ("study", "compliant", False),
                                                     ("leg", "rigid", False), ("study", "rigid", True)])
def test_the_templated_conversion_is_the_node_by_node_one(muscles, tendon, edited):
    """Each indexed component converted once from its rule and mapped over the nodes gives the
    node-by-node conversion's objective, constraints and reported quantities to rounding (a
    template's Pyomo nodes may be of another class than a data's, e.g. a product for a monomial),
    at a random point; an edited Expression (and what reads it) is converted as edited."""
    from dataclasses import replace

    from model.defaults import COMPLIANT_TENDON, DEFAULT_SETTINGS, MUSCLE_SETS, RIGID_TENDON
    from model.muscle_sets import drives_the_knee
    from solving.compiled_route import _pieces, _templated
    settings = replace(DEFAULT_SETTINGS, muscles=MUSCLE_SETS[muscles],
                       tendon=COMPLIANT_TENDON if tendon == "compliant" else RIGID_TENDON,
                       knee="muscles" if drives_the_knee(MUSCLE_SETS[muscles]) else "actuator")
    m = build_model("slow-fast", "meta", nodes=12, settings=settings)
    if edited:
        _edit_declaration(m)
    (problem, report, used, report_used), (problem1, report1, used1, report_used1), params = _both_conversions(m)
    assert (used, report_used) == (used1, report_used1)
    all_vars = _pieces(m)[0]
    layers, source_of = _templated(m, {id(v): k for k, v in enumerate(all_vars)}, {id(q): k for k, q in enumerate(params)})
    templated = {g.component.name for layer in layers for g in layer.groups}
    assert {"skeleton_cse", "activation_dynamics", "path_length", "dq_disc_eq"} <= templated
    # the edit: the metabolic rates and the ankle's torque, and the skeleton that reads that torque
    assert all((name in templated) is not edited for name in ("E_dot", "tau_mus", "skeleton"))
    rng = np.random.default_rng(0)
    x, xr = rng.uniform(0.1, 0.9, len(used)), rng.uniform(0.1, 0.9, len(report_used))
    p = rng.uniform(0.5, 1.5, len(params))
    f, g = (np.asarray(v, dtype=float) for v in problem(x, p))
    f1, g1 = (np.asarray(v, dtype=float) for v in problem1(x, p))
    np.testing.assert_allclose(f, f1, rtol=1e-14, atol=0)
    np.testing.assert_allclose(g, g1, rtol=1e-14, atol=1e-14 * np.max(np.abs(g1)))
    np.testing.assert_allclose(np.asarray(report(xr, p), dtype=float), np.asarray(report1(xr, p), dtype=float),
                               rtol=1e-13, atol=0)
