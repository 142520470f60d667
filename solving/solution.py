"""Solve a problem and collect what it found: `solve(m) -> Result`.

A Result holds the time series (states, controls, muscle forces, fibre lengths and velocities,
metabolic rates), the cost and its terms with the shares they reached, Ipopt's status, message
and iteration count, and timings. A solve that does not end at Ipopt's optimum is returned with
`status = "failed"` and Ipopt's message, never as a success. An exception while handing the
problem to Ipopt or reading its solution (a bug, or input the problem cannot be built from) is
not a failure to converge: it is returned with `status = "error"` and its traceback, and the
batch does not retry it from other seeds.
"""
from __future__ import annotations

import math
import time
import traceback
import warnings

import numpy as np
import pandas as pd
import pyomo.environ as pyo

from model.declaration import same_snapshot, snapshot
from solving.result import Result
from model.reporting import evaluate_with_pyomo, reported_expressions

OK_CONDITIONS = (pyo.TerminationCondition.optimal, pyo.TerminationCondition.locallyOptimal)


def read_solution(m: pyo.ConcreteModel, cp=None) -> tuple[pd.DataFrame, dict[str, float]]:
    """The solution as a tidy table, one row per node (SI units, names carry them), and the
    cost terms: every quantity the model reports (model.reporting) evaluated from its own
    components at the current variable and Param values, by the compiled problem `cp`'s report
    Function (solving.compiled_route) or, without one, by Pyomo's evaluation. Beside them only the
    recording: time and the inverse-dynamics ankle torque the trial was processed to."""
    layout, term_parts, flat = reported_expressions(m)
    values = cp.evaluate_report() if cp is not None else np.array(evaluate_with_pyomo(flat))
    if len(values) != len(flat):
        raise RuntimeError(f"{m.name}: {len(values)} reported values for {len(flat)} reported quantities")
    T = float(pyo.value(m.T))
    columns: dict[str, np.ndarray] = {"time_s": np.array([t * T for t in m.nodes])}
    k = 0
    for column, n in layout:
        columns[column] = values[k:k + n]
        k += n
    columns["ankle_torque_exp_nm"] = np.asarray(m.experiment["ankle_torque"], dtype=float)
    terms = {name: float(v) for name, v in zip(term_parts, values[k:])}
    return pd.DataFrame(columns), terms


def shares_of(terms: dict[str, float], m: pyo.ConcreteModel) -> dict[str, float]:
    """phy_share = s_phy J_phy / J and, where the cost has a metabolic part, meta_share =
    J_meta_part / J_phy."""
    J, J_phy = terms["J"], terms["J_phy"]
    shares = {"phy_share": float(pyo.value(m.s_phy)) * J_phy / J if J else math.nan}
    if "J_meta_part" in terms:
        shares["meta_share"] = terms["J_meta_part"] / J_phy if J_phy else math.nan
    return shares


def _solve_reference(m: pyo.ConcreteModel, options: dict | None,
                     clock: dict[str, float]) -> tuple[str, str, int, None]:
    """Pyomo -> PyNumero's ASL -> cyipopt -> Ipopt (its NL set-up, made at every solve, is counted
    in the solve: `clock` is left as it is)."""
    from solving.routes import make_solver
    iterations = [0]

    def count(nlp, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm,
              regularization_size, alpha_du, alpha_pr, ls_trials):
        iterations[0] = int(iter_count)
        return True

    solver = make_solver(options)
    solver.config.intermediate_callback = count
    res = solver.solve(m, load_solutions=False)
    condition = res.solver.termination_condition
    message = res.solver.message
    message = message.decode() if isinstance(message, bytes) else str(message)
    if condition in OK_CONDITIONS:
        m.solutions.load_from(res)
    return ("optimal" if condition in OK_CONDITIONS else "failed"), message, iterations[0], None


def compiled(m: pyo.ConcreteModel, options: dict | None = None):
    """The model's compiled problem (solving.compiled_route), made once per model and Ipopt options
    and made again if the model was edited since (model.declaration.snapshot: a component added,
    removed or (de)activated, an expression replaced, another reported series)."""
    from solving.compiled_route import compile_model
    cache = m.__dict__.setdefault("_compiled", {})
    key = repr(sorted((options or {}).items()))
    cp = cache.get(key)
    if cp is None or not same_snapshot(cp.snapshot, snapshot(m)):
        cp = cache[key] = compile_model(m, options)
    return cp


def _solve_compiled(m: pyo.ConcreteModel, options: dict | None, clock: dict[str, float]):
    """Pyomo -> CasADi -> CasADi's Ipopt, from the model's current Params and variable values.
    `clock` gets setup_s: the seconds this call spent making the model's compiled problem (its
    conversion and solver, or their loading; 0 when this process had it), and convert_s and
    solver_s when it made them."""
    from solving.compiled_route import solve_compiled
    t0 = time.perf_counter()
    before = m.__dict__.get("_compiled", {}).copy()
    cp = compiled(m, options)
    clock["setup_s"] = time.perf_counter() - t0
    if cp not in before.values():
        clock |= {k: v for k, v in cp.seconds.items() if k in ("convert_s", "solver_s", "load_s")}
    status, message, iterations, _ = solve_compiled(cp)
    return status, message, iterations, cp


def solve(m: pyo.ConcreteModel, options: dict | None = None, route: str | None = None) -> Result:
    """Solve with Ipopt (solving.routes.DEFAULT_IPOPT_OPTIONS, updated by `options`) through
    `route`: "compiled" (CasADi, built once per model and reused for every trial put into it by
    model.ocp.set_trial) or "reference" (cyipopt through PyNumero's ASL); default
    solving.routes.default_route(). Both routes report a failure the same way: status "failed"
    with Ipopt's message; an exception while solving is status "error" with its traceback)."""
    from solving.routes import compiled_route_error, default_route
    route = route or default_route()
    run = {"compiled": _solve_compiled, "reference": _solve_reference}.get(route)
    if run is None:
        raise ValueError(f"unknown solver route {route!r}: use 'compiled' or 'reference'")
    if route == "compiled" and compiled_route_error():
        # same optimum by the other route (tests/test_compiled_route.py); Result.route says which ran
        warnings.warn(f"compiled route unavailable in this process ({compiled_route_error()}): "
                      "solving by the reference route", stacklevel=2)
        route, run = "reference", _solve_reference
    t0, cpu0 = time.perf_counter(), time.thread_time()
    cp, clock = None, {"setup_s": 0.0}
    try:
        status, message, iterations, cp = run(m, options, clock)
        trace = ""
    except Exception as exc:  # not Ipopt failing to converge (that returns a status): an error
        status, message, iterations, trace = "error", f"{type(exc).__name__}: {exc}", 0, traceback.format_exc()
    # Ipopt's own time: the compiled problem's making (clock's setup_s) is not the solve's
    solve_s = time.perf_counter() - t0 - clock["setup_s"]
    ipopt_cpu_s = max(time.thread_time() - cpu0 - clock["setup_s"], 0.0)
    terms, shares, series = {}, {}, pd.DataFrame()
    t1 = time.perf_counter()
    if status == "optimal":
        try:
            series, terms = read_solution(m, cp)
            shares = shares_of(terms, m)
        except Exception as exc:  # reading the solution failed: an error, not a solver failure
            status, message, trace = "error", f"{type(exc).__name__}: {exc}", traceback.format_exc()
            terms, shares, series = {}, {}, pd.DataFrame()
    results_s = time.perf_counter() - t1
    return Result(status=status, message=message, iterations=iterations, seed=m.seed,
                  objective=terms.get("J", math.nan), terms=terms, shares=shares,
                  timings={"build_s": getattr(m, "build_seconds", math.nan), **clock, "solve_s": solve_s,
                           "ipopt_cpu_s": ipopt_cpu_s, "results_s": results_s},
                  series=series, traceback=trace, route=route)
