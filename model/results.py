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
import traceback as tb
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import pyomo.environ as pyo
from pyomo.core.expr.numvalue import native_numeric_types

from model.muscle_tendon_unit import fibre_length, fibre_velocity
from model.ocp import JOINTS

OK_CONDITIONS = (pyo.TerminationCondition.optimal, pyo.TerminationCondition.locallyOptimal)


@dataclass
class Result:
    status: str                       # "optimal", "failed" (Ipopt did not converge) or "error"
    message: str
    iterations: int
    seed: int
    objective: float
    terms: dict[str, float]           # J, J_phy, J_track, for "meta" the two parts, and the
                                      # unweighted terms of eq. 2.4 for either cost (eq24_terms)
    shares: dict[str, float]          # phy_share = s_phy J_phy / J; meta_share = meta part / J_phy
    timings: dict[str, float]         # build_s, solve_s (Ipopt through cyipopt, with NL set-up)
    series: pd.DataFrame = field(repr=False)
    units: dict[str, str] = field(default_factory=dict)
    traceback: str = ""               # for status "error": where the exception was raised
    route: str = ""                   # the route that solved it: "compiled" or "reference"

    @property
    def ok(self) -> bool:
        return self.status == "optimal"

    def scalars(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("series")
        return d


def _v(x) -> float:
    return float(pyo.value(x))


def _values(var, keys) -> np.ndarray:
    return np.array([var[k].value for k in keys], dtype=float)


def collect(m: pyo.ConcreteModel) -> pd.DataFrame:
    """The solution as a tidy table, one row per node (SI units, names carry them).

    Forces, torques, fibre kinematics and metabolic rates are recomputed from the solved states
    with the numpy backend of the same curve functions the model's expressions come from (one
    definition: model.backend), with the model's own curves and metabolic scaling (its
    settings), which is two orders of magnitude faster than `pyo.value` on every expression."""
    from model.muscle_paths import load_paths
    from model.muscle_tendon_unit import normalised_shortening_velocity
    from model.force import tendon_force
    from model.metabolics import metabolic_rate
    from model.ocp import COORD_OF, numeric_units
    nodes = m.nodes
    T = _v(m.T)
    rows: dict[str, list] = {"time_s": [t * T for t in nodes]}
    q = {j: _values(m.q, [(j, t) for t in nodes]) for j in JOINTS}
    u = {j: _values(m.u, [(j, t) for t in nodes]) for j in JOINTS}
    for j in JOINTS:
        rows[f"{j}_angle_rad"] = q[j]
        rows[f"{j}_velocity_rad_s"] = u[j]
        rows[f"{j}_angle_exp_rad"] = m.experiment["q"][:, JOINTS.index(j)]
    rows["knee_actuator_nm"] = _values(m.tau_act, nodes)
    units = numeric_units(m)
    scale = _v(m.mtu_scale)
    angles = {COORD_OF[j]: q[j] for j in JOINTS}
    paths = {p: load_paths()[p].scaled(scale) for p in m.PATHS}
    arm = {(p, j): np.asarray(paths[p].moment_arm(COORD_OF[j], angles), dtype=float) * np.ones(len(nodes))
           for p, j in m.PJ}
    tau = {j: np.zeros(len(nodes)) for j in JOINTS}
    per_unit = {}
    for un in units:
        i = un.name
        a = _values(m.a, [(i, t) for t in nodes])
        l_mt = np.asarray(paths[un.path].length(angles), dtype=float)
        v_mt = -sum(arm[un.path, j] * u[j] for j in JOINTS if (un.path, j) in arm)
        F = tendon_force(a, l_mt, v_mt, un.mtu, un.fibre, m.curves)
        v_f = fibre_velocity(l_mt, v_mt, un.mtu)
        v_norm = normalised_shortening_velocity(v_f, un.mtu, un.fibre.V0)
        E = metabolic_rate(a, v_norm, un.mtu, un.fibre, m.metabolic_scaling, m.curves)
        for j in JOINTS:
            if (un.path, j) in arm:
                tau[j] = tau[j] + arm[un.path, j] * F
        per_unit[i] = {"excitation": _values(m.e, [(i, t) for t in nodes]), "activation": a,
                       "force_n": F, "fibre_length_m": fibre_length(l_mt, un.mtu),
                       "fibre_velocity_m_s": v_f, "metabolic_rate_w": E}
    for j in JOINTS:
        rows[f"{j}_muscle_torque_nm"] = tau[j]
    rows["ankle_torque_exp_nm"] = m.experiment["ankle_torque"]
    for i, cols in per_unit.items():
        for name, values in cols.items():
            rows[f"{i}_{name}"] = values
    return pd.DataFrame({k: np.asarray(v, dtype=float) for k, v in rows.items()})


def evaluator(known: dict[int, float]):
    """value(expr) for Pyomo expressions at the current variable and Param values, with each
    named Expression evaluated once (memoised) and those in `known` (id -> value, e.g. the
    metabolic rates `collect` computed with numpy) not walked at all: the cost terms then cost
    milliseconds instead of a `pyo.value` walk through every node's muscle model per term."""
    memo = dict(known)

    def value(node):
        if type(node) in native_numeric_types:
            return node
        k = id(node)
        if k in memo:
            return memo[k]
        if node.is_named_expression_type():
            v = value(node.expr)
        elif not node.is_expression_type():
            v = pyo.value(node)
        else:
            v = node._apply_operation([value(a) for a in node.args])
        memo[k] = v
        return v

    return lambda expr: float(value(expr))


def _solve_reference(m: pyo.ConcreteModel, options: dict | None) -> tuple[str, str, int]:
    """Pyomo -> PyNumero's ASL -> cyipopt -> Ipopt."""
    from model.solver import make_solver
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
    return ("optimal" if condition in OK_CONDITIONS else "failed"), message, iterations[0]


def compiled(m: pyo.ConcreteModel, options: dict | None = None):
    """The model's compiled problem (model.casadi_route), made once per model and Ipopt options
    and made again if components were added, removed or (de)activated since."""
    from model.casadi_route import compile_model, fingerprint
    cache = m.__dict__.setdefault("_compiled", {})
    key = repr(sorted((options or {}).items()))
    cp = cache.get(key)
    if cp is None or cp.fingerprint != fingerprint(m):
        cp = cache[key] = compile_model(m, options)
    return cp


def _solve_compiled(m: pyo.ConcreteModel, options: dict | None) -> tuple[str, str, int]:
    """Pyomo -> CasADi -> CasADi's Ipopt, from the model's current Params and variable values."""
    from model.casadi_route import solve_compiled
    status, message, iterations, _ = solve_compiled(compiled(m, options))
    return status, message, iterations


def solve(m: pyo.ConcreteModel, options: dict | None = None, route: str | None = None) -> Result:
    """Solve with Ipopt (model.solver.DEFAULT_IPOPT_OPTIONS, updated by `options`) through
    `route`: "compiled" (CasADi, built once per model and reused for every trial put into it by
    model.ocp.set_trial) or "reference" (cyipopt through PyNumero's ASL); default
    model.solver.default_route(). Both routes report a failure the same way: status "failed"
    with Ipopt's message; an exception while solving is status "error" with its traceback)."""
    from model.solver import compiled_route_error, default_route
    route = route or default_route()
    run = {"compiled": _solve_compiled, "reference": _solve_reference}.get(route)
    if run is None:
        raise ValueError(f"unknown solver route {route!r}: use 'compiled' or 'reference'")
    if route == "compiled" and compiled_route_error():
        # same optimum by the other route (tests/test_casadi_route.py); Result.route says which ran
        warnings.warn(f"compiled route unavailable in this process ({compiled_route_error()}): "
                      "solving by the reference route", stacklevel=2)
        route, run = "reference", _solve_reference
    t0 = time.perf_counter()
    try:
        status, message, iterations = run(m, options)
        trace = ""
    except Exception as exc:  # not Ipopt failing to converge (that returns a status): an error
        status, message, iterations, trace = "error", f"{type(exc).__name__}: {exc}", 0, tb.format_exc()
    solve_s = time.perf_counter() - t0
    terms, shares, series = {}, {}, pd.DataFrame()
    t1 = time.perf_counter()
    if status == "optimal":
        try:
            series = collect(m)
            known = {id(m.E_dot[u.name, t]): E for u in m.units
                     for t, E in zip(m.nodes, series[f"{u.name}_metabolic_rate_w"])}
            value = evaluator(known)
            c = m.cost_constants
            J, J_phy, J_track = value(m.J), value(m.J_phy), value(m.J_track)
            terms = {"J": J, "J_phy": J_phy, "J_track": J_track}
            shares = {"phy_share": c.s_phy * J_phy / J if J else math.nan}
            if hasattr(m, "J_meta_part"):
                terms |= {"J_meta_part": value(m.J_meta_part), "J_act_part": value(m.J_act_part)}
                shares["meta_share"] = terms["J_meta_part"] / J_phy
            terms |= {"int_metabolic_J": value(m.int_E), "int_a2_s": value(m.int_a2)}
            terms |= eq24_terms(terms["int_metabolic_J"], terms["int_a2_s"], _v(m.meta_norm), _v(m.T), c)
        except Exception as exc:  # reading the solution failed: an error, not a solver failure
            status, message, trace = "error", f"{type(exc).__name__}: {exc}", tb.format_exc()
            terms, shares, series = {}, {}, pd.DataFrame()
    results_s = time.perf_counter() - t1
    return Result(status=status, message=message, iterations=iterations, seed=m.seed,
                  objective=terms.get("J", math.nan), terms=terms, shares=shares,
                  timings={"build_s": getattr(m, "build_seconds", math.nan), "solve_s": solve_s,
                           "results_s": results_s},
                  series=series, traceback=trace, route=route)


def eq24_terms(int_metabolic_J: float, int_a2_s: float, meta_norm: float, T: float, c) -> dict[str, float]:
    """The two terms of eq. 2.4 at a solution, whichever cost it minimised: unweighted and
    unscaled, meta_term = (1/T) int E_dot dt / (m dx) (W/(kg m); W/kg for the isometric task) and
    act_term = (1/T) int sum a^2 dt (dimensionless), and scaled by the constants `c`
    (s_meta meta_term, s_act act_term): the quantities the scaling rule
    (model/cost_scaling.py) makes equal at its reference simulation."""
    meta, act = int_metabolic_J / meta_norm / T, int_a2_s / T
    return {"meta_term": meta, "act_term": act, "meta_term_scaled": c.s_meta * meta,
            "act_term_scaled": c.s_act * act}


def error_result(exc: BaseException, seed: int) -> Result:
    """The Result of a simulation that raised `exc` before Ipopt ran (building the problem):
    status "error", with the exception's message and traceback."""
    return Result(status="error", message=f"{type(exc).__name__}: {exc}", iterations=0, seed=seed,
                  objective=math.nan, terms={}, shares={}, timings={}, series=pd.DataFrame(),
                  traceback="".join(tb.format_exception(exc)))
