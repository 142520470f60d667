"""The compiled route: the Pyomo model's expressions converted to CasADi and solved with
CasADi's `nlpsol("ipopt")`, built once per model structure and solved per trial by new
parameter values.

The Pyomo model stays the only declaration of the problem: `compile_model(m)` converts its
active constraints, objective and variable bounds (every Pyomo expression node has a CasADi
counterpart; named Expressions are converted once and shared), with each variable an entry of x
and each mutable Param an entry of p. An indexed constraint or Expression whose rule stands for
its datas is converted once, from its rule called with a placeholder for the node, and mapped over
the nodes (solving.templates); the rest (scalar Expressions, and any component edited after
building or whose rule reads the node's value) is converted node by node, but for a sum of
templated Expressions (an integral of the objective: its integrand declared per node), the sum of
one vector of the mapped outputs. So the conversion grows with the nodes only by its lookups of
each node's leaves and outputs (0.06 s at 50 nodes, 0.1 s at 200, against 0.6 s and 3.8 s node by
node), and gives the node-by-node conversion's values to rounding (the same Ipopt iterations). Solving a trial then only reads the Params'
and variables' current values (`set_trial` wrote them), so a parameter update really changes
the problem without rebuilding it (tests/test_compiled_route.py checks both).

The same conversion gives one more CasADi Function, `report`, of every quantity the model
reports (model.reporting: the series declared with `report` and every scalar named Expression),
so a Result is read from the model's own expressions at the solution in microseconds.

CasADi builds the Lagrangian's Hessian by algorithmic differentiation when the solver is
created (of the mapped graph written out: `ipopt_options`), which costs about half a second at 50
nodes, and the conversion about a tenth of that. The converted
problem (a Function of x and p giving f and g) and its report Function are saved to
`COMPILED_DIR` under a key, so another process loads them in milliseconds and only creates its
solver: a saved solver, its derivatives included, is eight to ten times the size and takes as long
to save and load as CasADi takes to derive them again, to the same bits. The key (`structure_key`) is one of two:
- for a model exactly as `model.ocp.build_model` built it with a built-in cost (its snapshot,
  model.declaration.snapshot, unchanged by identity): what fixed that structure (m.structure_spec),
  the code that declares and converts it (SOLVER_CODE and all it imports), the Pyomo and CasADi versions and the Ipopt options, known
  before any conversion;
- for anything else (a model edited after building, a user's own cost, whose closure the spec
  cannot see): the SHA-256 of the converted problem itself (the serialised expression graphs
  of objective, constraints and reported quantities) with the Ipopt options, so any change,
  however made, gives a new key.
In a process, a model's compiled problem is reused until its snapshot changes (`compiled` in
solving.solution). Ipopt's options are the reference route's (solving.routes.DEFAULT_IPOPT_OPTIONS);
CasADi's own defaults that differ from plain Ipopt are not used.
"""
from __future__ import annotations

import contextlib
import gc
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pyomo.core.expr as EXPR
import pyomo
import pyomo.environ as pyo
from pyomo.core.expr.numvalue import native_numeric_types

from solving.provenance import code_digest, file_lock
from solving.routes import COMPILED_DIR, DEFAULT_IPOPT_OPTIONS

# Nodes are made by SX.unary and SX.binary, the operations that ca.exp, ca.times, ... reach
# after SWIG's overload resolution over every matrix type: the same nodes (with CasADi's own
# simplifications) at a tenth of the cost per call, which made most of a conversion's time.
_UNARY_OPS = {"exp": ca.OP_EXP, "log": ca.OP_LOG, "sin": ca.OP_SIN, "cos": ca.OP_COS,
              "tan": ca.OP_TAN, "tanh": ca.OP_TANH, "sqrt": ca.OP_SQRT, "asin": ca.OP_ASIN,
              "acos": ca.OP_ACOS, "atan": ca.OP_ATAN, "sinh": ca.OP_SINH, "cosh": ca.OP_COSH}
_UNARY = {**{name: (lambda op: lambda a: ca.SX.unary(op, a))(op) for name, op in _UNARY_OPS.items()},
          "log10": ca.log10}
_binary = ca.SX.binary

#: Ipopt's messages for its return statuses, as the reference route (cyipopt) reports them, so a
#: failure of either route reads the same.
IPOPT_MESSAGES = {
    "Solve_Succeeded": "Optimal Solution Found.",
    "Solved_To_Acceptable_Level": "Solved To Acceptable Level.",
    "Infeasible_Problem_Detected": "Converged to a point of local infeasibility. Problem may be infeasible.",
    "Search_Direction_Becomes_Too_Small": "Search direction is becoming too small.",
    "Diverging_Iterates": "Iterates diverging; problem might be unbounded.",
    "User_Requested_Stop": "Stopping optimization at current point as requested by user.",
    "Feasible_Point_Found": "Feasible point for square problem found.",
    "Maximum_Iterations_Exceeded": "Maximum number of iterations exceeded (can be specified by an option).",
    "Restoration_Failed": "Restoration phase failed, algorithm doesn't know how to proceed.",
    "Error_In_Step_Computation": "An unrecoverable error occurred while Ipopt tried to compute the search direction.",
    "Maximum_CpuTime_Exceeded": "Maximum CPU time exceeded.",
    "Maximum_WallTime_Exceeded": "Maximum wallclock time exceeded.",
    "Not_Enough_Degrees_Of_Freedom": "Problem has too few degrees of freedom.",
    "Invalid_Problem_Definition": "Problem has inconsistent variable bounds or constraint sides.",
    "Invalid_Option": "Invalid option encountered.",
    "Invalid_Number_Detected": "Invalid number in NLP function or derivative detected.",
}
OK_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _sum(a):
    total = a[0]
    for b in a[1:]:
        total = _binary(ca.OP_ADD, total, b)
    return total


def _operation(node):
    """The CasADi function of a Pyomo expression node's converted arguments."""
    if isinstance(node, EXPR.Expr_ifExpression):
        return lambda a: ca.if_else(a[0], a[1], a[2])
    if isinstance(node, EXPR.InequalityExpression):
        return (lambda a: ca.lt(a[0], a[1])) if node.strict else (lambda a: ca.le(a[0], a[1]))
    if isinstance(node, EXPR.RangedExpression):
        lo = ca.lt if node.strict[0] else ca.le
        hi = ca.lt if node.strict[1] else ca.le
        return lambda a: ca.logic_and(lo(a[0], a[1]), hi(a[1], a[2]))
    if isinstance(node, EXPR.DivisionExpression):
        return lambda a: _binary(ca.OP_DIV, a[0], a[1])
    if isinstance(node, EXPR.ProductExpression):  # MonomialTermExpression too
        return lambda a: _binary(ca.OP_MUL, a[0], a[1])
    if isinstance(node, EXPR.PowExpression):
        return lambda a: _binary(ca.OP_POW, a[0], a[1])
    if isinstance(node, EXPR.NegationExpression):
        return lambda a: -a[0]
    if isinstance(node, EXPR.AbsExpression):
        return lambda a: ca.SX.unary(ca.OP_FABS, a[0])
    if isinstance(node, EXPR.UnaryFunctionExpression):
        fn = _UNARY.get(node.getname())
        if fn is not None:
            return lambda a: fn(a[0])
    if isinstance(node, EXPR.SumExpressionBase):  # SumExpression, LinearExpression
        return _sum
    raise TypeError(f"the compiled route cannot convert a {type(node).__name__} "
                    f"({node}); use --solver-route reference")


class _Converter:
    """Pyomo expression -> CasADi SX, memoised on node identity (shared subtrees stay shared).
    A variable becomes a symbol when first met, so `used` lists the variables that appear."""

    def __init__(self, position: dict[int, int], p_index: dict[int, int], p: ca.SX,
                 outside: dict[int, tuple] | None = None):
        self.position, self.p_index, self.p = position, p_index, p
        self.symbols: dict[int, ca.SX] = {}  # position among all variables -> symbol
        # named Expressions converted elsewhere (solving.templates): id -> their source, and the
        # symbols that stand for them here, with those sources
        self.outside = outside or {}
        self.inputs: list[tuple[ca.SX, tuple]] = []
        self.memo: dict[int, Any] = {}
        self.converters: dict[type, Any] = {}
        self.keep: list = []  # keeps converted nodes alive so their ids stay unique

    def __call__(self, node):
        kind = type(node)
        if kind in native_numeric_types:
            return float(node)
        key = id(node)
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        convert = self.converters.get(kind)
        if convert is None:
            convert = self.converters[kind] = self._converter_for(node)
        out = convert(node)
        self.memo[key] = out
        self.keep.append(node)
        return out

    def _converter_for(self, node):
        """How a node of this class is converted: the class decides it, but for the few whose
        operation depends on the node's own flags or function (_PER_NODE)."""
        if node.is_expression_type():
            if node.is_named_expression_type():
                return self._named
            if type(node) in _PER_NODE:
                return lambda n: _operation(n)([self(arg) for arg in n.args])
            if isinstance(node, EXPR.SumExpressionBase):
                return self._sum
            op = _operation(node)
            return lambda n: op([self(arg) for arg in n.args])
        if node.is_variable_type():
            return self._variable
        if node.is_parameter_type():
            return self._parameter
        return self._constant

    def _named(self, node):
        source = self.outside.get(id(node))
        if source is None:
            return self(node.expr)
        sym = ca.SX.sym(f"o{len(self.inputs)}")
        self.inputs.append((sym, (source,)))
        return sym

    def _sum(self, node):
        """A sum; one of named Expressions converted elsewhere only (an integral's terms: a
        templated integrand at every node) is the sum of one vector input, in the same order."""
        get = self.outside.get
        sources = tuple(get(id(arg)) for arg in node.args)
        if len(sources) < 2 or None in sources:
            return _sum([self(arg) for arg in node.args])
        sym = ca.SX.sym(f"o{len(self.inputs)}", len(sources))
        self.inputs.append((sym, sources))
        return ca.sum1(sym)

    def _variable(self, node):
        k = self.position[id(node)]
        sym = self.symbols.get(k)
        if sym is None:
            sym = self.symbols[k] = ca.SX.sym(f"x{k}")
        return sym

    def _parameter(self, node):
        k = self.p_index.get(id(node))
        return self._constant(node) if k is None else self.p[k]

    @staticmethod
    def _constant(node):  # numeric constants and immutable Params
        return float(pyo.value(node))

    def used(self) -> list[int]:
        return sorted(self.symbols)


_PER_NODE = (EXPR.InequalityExpression, EXPR.RangedExpression, EXPR.UnaryFunctionExpression,
             EXPR.NPV_UnaryFunctionExpression)


@dataclass
class CompiledProblem:
    """A model's NLP in CasADi: variables, Params, constraints (with their Pyomo bounds) and
    the created Ipopt solver."""

    variables: list            # Pyomo VarData, in x order
    params: list               # Pyomo ParamData, in p order
    constraints: list          # Pyomo ConstraintData, in g order
    solver: Any                # casadi.Function from nlpsol
    key: str | None
    loaded_from_disk: bool
    report: Any = None         # casadi.Function (x_report, p) -> every reported quantity
    report_variables: list = field(default_factory=list)  # Pyomo VarData, in x_report order
    snapshot: tuple = ()       # model.declaration.snapshot of the model it was made for
    options: dict = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    sense: float = 1.0

    def bounds(self) -> tuple[np.ndarray, ...]:
        lbx = np.array([-math.inf if v.lb is None else v.lb for v in self.variables], dtype=float)
        ubx = np.array([math.inf if v.ub is None else v.ub for v in self.variables], dtype=float)
        for k, v in enumerate(self.variables):
            if v.fixed:
                lbx[k] = ubx[k] = v.value
        lbg = np.array([0.0 if c.equality else -math.inf if c.lower is None else pyo.value(c.lower)
                        for c in self.constraints], dtype=float)
        ubg = np.array([0.0 if c.equality else math.inf if c.upper is None else pyo.value(c.upper)
                        for c in self.constraints], dtype=float)
        return lbx, ubx, lbg, ubg

    def x0(self) -> np.ndarray:
        return np.array([0.0 if v.value is None else v.value for v in self.variables], dtype=float)

    def p_values(self) -> np.ndarray:
        return np.array([p.value for p in self.params], dtype=float)

    def evaluate_report(self) -> np.ndarray:
        """Every reported quantity (model.reporting.reported_expressions' order) at the
        model's current variable and Param values."""
        x = np.array([v.value for v in self.report_variables], dtype=float)
        return np.asarray(self.report(x, self.p_values()), dtype=float).ravel()


def ipopt_options(options: dict | None = None) -> dict:
    """The reference route's Ipopt options for nlpsol: plain Ipopt's own settings, nothing of
    CasADi's (no printing, no timing output, no CasADi-side error on failure)."""
    ipopt = {k: v for k, v in {**DEFAULT_IPOPT_OPTIONS, **(options or {})}.items() if k != "sb"}
    # no NLP gradient function: only CasADi's post-processing of the Params' multipliers uses
    # it, and every process would spend time deriving it
    # expanded: the converted graph maps each templated component's Function over its nodes, and
    # Ipopt's derivatives of it, left mapped, cost six times as much per iteration as the same
    # expressions written out (solving.templates); written out they cost what CasADi's algorithmic
    # differentiation of the node-by-node conversion cost, to the same bits
    return {"ipopt": {**ipopt, "sb": "yes"}, "print_time": False, "error_on_fail": False,
            "calc_lam_p": False, "no_nlp_grad": True, "expand": True}


def _pieces(m: pyo.ConcreteModel):
    """Every variable, mutable Param and active constraint, and the objective, in a fixed order."""
    constraints = list(m.component_data_objects(pyo.Constraint, active=True, descend_into=True, sort=True))
    objectives = list(m.component_data_objects(pyo.Objective, active=True, descend_into=True))
    if len(objectives) != 1:
        raise ValueError(f"{m.name}: the compiled route needs exactly one active objective, found {len(objectives)}")
    variables = list(m.component_data_objects(pyo.Var, descend_into=True, sort=True))
    params = [p for p in m.component_data_objects(pyo.Param, descend_into=True, sort=True)
              if type(p) not in native_numeric_types and p.parent_component().mutable]
    return variables, params, constraints, objectives[0]


#: the modules whose code makes a compiled solver: the problem's declaration and this conversion
#: (what they import, with the data they read, is found: solving.provenance.code_digest)
SOLVER_CODE = ("model.ocp", "solving.compiled_route")


def model_source_hash() -> str:
    """SHA-256 of the code that declares and converts the problem (SOLVER_CODE and all it
    imports): a saved problem is only reused by the code that made it."""
    return code_digest(SOLVER_CODE)


def built_unedited(m: pyo.ConcreteModel) -> bool:
    """Is `m` exactly as model.ocp.build_model built it, with one of its own costs?"""
    from model.declaration import same_snapshot, snapshot
    from model.ocp import COSTS
    built = getattr(m, "built_snapshot", None)
    spec = getattr(m, "structure_spec", None)
    return (built is not None and spec is not None and getattr(m, "cost_fn", None) in COSTS.values()
            and same_snapshot(built, snapshot(m)))


def structure_key(m: pyo.ConcreteModel, opts: dict) -> str | None:
    """Key of the saved problem of a model exactly as build_model made it with a built-in cost:
    its structure (`m.structure_spec`: fibres, cost, nodes, constants, curves), the code that makes it (model_source_hash),
    the Pyomo and CasADi versions and the Ipopt options. None for any other model: its key is
    then the converted problem's (`problem_key`)."""
    if not built_unedited(m):
        return None
    text = repr((m.structure_spec, model_source_hash(), sorted(_flat(opts).items()),
                 pyomo.version.version, ca.__version__))
    return "s" + hashlib.sha256(text.encode()).hexdigest()[:24]


def problem_key(f, report: Any, opts: dict) -> str:
    """SHA-256 of the converted problem itself (objective, constraints and the reported
    quantities as serialised CasADi graphs), the Ipopt options and CasADi's version."""
    h = hashlib.sha256()
    for part in (f.serialize(), report.serialize(), repr(sorted(_flat(opts).items())), ca.__version__):
        h.update(part.encode())
    return "c" + h.hexdigest()[:24]


def compile_model(m: pyo.ConcreteModel, options: dict | None = None,
                  cache_dir: Path | None = COMPILED_DIR) -> CompiledProblem:
    """Convert `m` to CasADi, or load the conversion another process saved for the same problem
    in `cache_dir` (None: no cache across processes), and create its Ipopt solver. The key:
    `structure_key` if it has one (loaded without converting), else the converted problem's
    (`problem_key`: converted, then loaded if saved)."""
    from model.declaration import snapshot
    from model.reporting import reported_expressions
    t0 = time.perf_counter()
    all_vars, params, constraints, objective = _pieces(m)
    _, _, reported = reported_expressions(m)
    opts = ipopt_options(options)
    snap = snapshot(m)
    sizes = (len(params), len(constraints), len(reported))
    key = structure_key(m, opts) if cache_dir is not None else None
    seconds = {"structure_s": time.perf_counter() - t0}

    def convert():
        t = time.perf_counter()
        converted = _convert(all_vars, params, constraints, objective, reported, m, snap)
        seconds["convert_s"] = time.perf_counter() - t
        return converted

    t1 = time.perf_counter()
    if key is not None:  # known before converting: load without converting if it is saved
        with _compiling(_path(cache_dir, key)):  # another process making it: wait, then load
            built = _load(_path(cache_dir, key), *sizes)
            if built is None:
                nlp, report, used, report_used = convert()
                t1 = time.perf_counter()
                built = _keep(_path(cache_dir, key), nlp, report, used, report_used)
    else:  # the converted problem is its own key
        nlp, report, used, report_used = convert()
        t1 = time.perf_counter()
        key = problem_key(nlp, report, opts) if cache_dir is not None else None
        with _compiling(_path(cache_dir, key)):
            built = (_load(_path(cache_dir, key), *sizes)
                     or _keep(_path(cache_dir, key), nlp, report, used, report_used))
    problem, report, used, report_used, loaded = built
    solver = ca.nlpsol("solver", "ipopt", problem, opts)  # outside the lock: each process its own
    seconds["load_s" if loaded else "solver_s"] = time.perf_counter() - t1
    return CompiledProblem([all_vars[k] for k in used], params, constraints, solver, key, loaded,
                           report=report, report_variables=[all_vars[k] for k in report_used],
                           snapshot=snap, options=dict(options or {}),
                           sense=1.0 if objective.sense == pyo.minimize else -1.0, seconds=seconds)


def _path(cache_dir: Path | None, key: str | None) -> Path | None:
    return cache_dir / f"{model_source_hash()[:12]}-{key}.casadi" if cache_dir and key else None


@contextlib.contextmanager
def _compiling(path: Path | None):
    """Hold `path`'s lock file while its problem is loaded or converted: two processes that need
    one structure at once (batch workers, two runs sharing data/compiled) convert it once, and the
    second loads what the first saved instead of spending the same seconds again."""
    if path is None:
        yield
        return
    with file_lock(path.with_suffix(".lock")):
        yield


def _load(path: Path | None, n_params: int, n_constraints: int, n_reported: int):
    """(problem, report, positions of the problem's variables, of the report's, True) from
    `path` if a whole one is there for a problem of this size, else None."""
    if path is None or not (path.is_file() and path.with_suffix(".json").is_file()):
        return None
    try:
        layout = json.loads(path.with_suffix(".json").read_text())
        problem = ca.Function.load(str(path))
        report = ca.Function.load(str(_report_path(path)))
        if (problem.name_in(), problem.name_out()) != (["x", "p"], ["f", "g"]) or (
                problem.size1_in("x"), problem.size1_in("p"), problem.size1_out("g"),
                report.size1_in(0), report.size1_in(1), report.size1_out(0)) != (
                len(layout["x"]), n_params, n_constraints, len(layout["report_x"]), n_params, n_reported):
            return None  # not this model's problem after all: rebuild
    except Exception:  # a truncated or incompatible file: rebuild it
        return None
    return problem, report, layout["x"], layout["report_x"], True


def _report_path(path: Path) -> Path:
    return path.with_name(path.stem + ".report.casadi")


def _convert(all_vars, params, constraints, objective, reported, m=None, snap=None):
    """The problem and the reported quantities converted to CasADi: (problem Function (x, p) ->
    (f, g), report Function, positions of the problem's variables, of the report's). The
    components solving.templates can template are converted once each and mapped over their
    nodes; the rest (scalar Expressions, whatever cannot be templated) node by node here, the
    sums of templated Expressions (the objective's integrals) as sums of their mapped outputs."""
    gc_was_on = gc.isenabled()
    gc.disable()  # the graphs are made of many small objects, none of them garbage yet
    try:
        return _convert_all(all_vars, params, constraints, objective, reported, m, snap)
    finally:
        if gc_was_on:
            gc.enable()


def _convert_all(all_vars, params, constraints, objective, reported, m, snap=None):
    position = {id(v): k for k, v in enumerate(all_vars)}
    p_index = {id(q): k for k, q in enumerate(params)}
    layers, source_of = _templated(m, position, p_index, snap)
    p = ca.SX.sym("p", len(params))
    conv = _Converter(position, p_index, p, {k: v for k, v in source_of.items()})
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 20000))
    try:
        f = conv(objective.expr)
        f = f if objective.sense == pyo.minimize else -f
        # an equality's side moves into g so that its value (possibly a Param) is read
        # at each solve, with bounds 0 = 0
        walked, g_sources = [], []
        for c in constraints:
            src = source_of.get(id(c))
            if src is None:
                src = ("w", len(walked))
                walked.append(conv(c.body) - conv(c.lower) if c.equality else conv(c.body))
            g_sources.append(src)
        r_sources = []
        for e in reported:
            src = source_of.get(id(e))
            if src is None and type(e) not in native_numeric_types:  # a state, a control, a Param: read
                src = (("x", position[id(e)]) if e.is_variable_type() else
                       ("p", p_index[id(e)]) if id(e) in p_index else None)
            if src is None:
                src = ("w", len(walked))
                walked.append(conv(e))
            r_sources.append(src)
    finally:
        sys.setrecursionlimit(limit)
    # one graph of every variable met; then the problem's and the report's own variables: a
    # variable used nowhere (e.g. a derivative at the last node) is left out, as the reference
    # route leaves it out (it would only make the Hessian singular); fixed variables stay, with
    # equal bounds, so a new fixed value is read at each solve
    rest = ca.Function("rest", [ca.vertcat(*conv.symbols.values()), p, ca.vertcat(*(s for s, _ in conv.inputs))],
                       [f, ca.vertcat(*walked) if walked else ca.SX(0, 1)])
    met = sorted(set(conv.symbols) | {src[1] for layer in layers for slot in layer.slots
                                      for src in slot if src[0] == "x"}
                 | {src[1] for src in r_sources if src[0] == "x"})
    x_all, p_mx = ca.MX.sym("x", len(met)), ca.MX.sym("p", len(params))
    f_mx, pick = _assemble(layers, rest, list(conv.symbols), conv.inputs, met, x_all, p_mx)
    full = ca.Function("full", [x_all, p_mx], [f_mx, pick(g_sources), pick(r_sources)])
    used = [k for k, d in zip(met, full.which_depends("i0", ["o0", "o1"], 1, False)) if d]
    report_used = [k for k, d in zip(met, full.which_depends("i0", ["o2"], 1, False)) if d]
    problem = _restricted(full, "nlp", met, used, p_mx, (0, 1), ["x", "p"], ["f", "g"])
    report = _restricted(full, "report", met, report_used, p_mx, (2,))
    return problem, report, used, report_used


def _templated(m, position: dict[int, int], p_index: dict[int, int], snap=None):
    """(layers, id(data) -> source) of the components solving.templates converts once each;
    `snap`, the model's current snapshot, if known."""
    from model.declaration import same_snapshot
    from solving import templates
    if m is None:
        return [], {}
    built = getattr(m, "built_snapshot", None)
    unedited = snap is not None and built is not None and same_snapshot(snap, built)
    groups = templates.select(templates.find_groups(m, unedited))
    while True:
        try:
            layers = templates.build_layers(groups, position, p_index, _operation)
            break
        except templates.Dropped as dropped:  # not templated after all, with what reads it
            groups = templates.without(groups, dropped.gid)
    source_of = {}
    for layer in layers:
        for g in layer.groups:
            for col, d in enumerate(g.datas):
                source_of[id(d)] = ("o", layer.number, g.row, layer.column[g.nodes[col]])
    return layers, source_of


def _assemble(layers, rest, rest_vars: list[int], rest_inputs, met: list[int], x, p):
    """The MX graph: each layer's Function mapped over its nodes, on inputs gathered from x, p,
    constants and earlier layers' outputs, then the node-by-node rest. Returns (f, pick) where
    pick(sources) gathers any list of sources into one vector."""
    at = {k: i for i, k in enumerate(met)}
    consts: dict[float, int] = {}
    pieces = [x, p]
    offset = {"x": 0, "p": x.numel(), "o": []}

    def index(src) -> int:
        kind = src[0]
        if kind == "x":
            return at[src[1]]
        if kind == "p":
            return offset["p"] + src[1]
        if kind == "c":
            return -1 - consts.setdefault(src[1], len(consts))  # placed once constants are known
        if kind == "o":
            base, rows = offset["o"][src[1]]
            return base + src[3] * rows + src[2]
        return offset["w"] + src[1]

    # constants first: every slot's constants are known before any layer is called
    for layer in layers:
        for slot in layer.slots:
            for src in slot:
                if src[0] == "c":
                    consts.setdefault(src[1], len(consts))
    pieces.append(ca.MX(ca.DM(list(consts))) if consts else ca.MX(0, 1))
    c_base = x.numel() + p.numel()
    size = c_base + len(consts)

    def resolve(idx):
        return [c_base + (-1 - i) if i < 0 else i for i in idx]

    for layer in layers:
        pool = ca.vertcat(*pieces)
        idx = resolve([index(src) for slot in zip(*layer.slots) for src in slot]) if layer.slots else []
        n = len(layer.nodes)
        inputs = ca.reshape(pool[idx], len(layer.slots), n) if layer.slots else ca.MX(0, n)
        out = layer.function.map(n, "serial")(inputs)
        offset["o"].append((size, len(layer.groups)))
        pieces.append(ca.vec(out))
        size += out.numel()
    pool = ca.vertcat(*pieces)
    xr = pool[[at[k] for k in rest_vars]] if rest_vars else ca.MX(0, 1)
    o = pool[resolve([index(src) for _, srcs in rest_inputs for src in srcs])] if rest_inputs else ca.MX(0, 1)
    f, walked = rest(xr, p, o)
    offset["w"] = size
    pool = ca.vertcat(pool, walked)

    def pick(sources):
        return pool[resolve([index(s) for s in sources])] if sources else ca.MX(0, 1)

    return f, pick


def _restricted(full, name: str, met: list[int], used: list[int], p, outputs: tuple,
                names_in=None, names_out=None):
    """`full`'s outputs as a Function of the variables in `used` only (the others are zero)."""
    x = ca.MX.sym("x", len(used))
    x_all = ca.MX.zeros(len(met), 1)
    at = {k: i for i, k in enumerate(met)}
    if used:
        x_all[[at[k] for k in used]] = x
    out = full(x_all, p)
    args = ([x, p], [out[k] for k in outputs])
    return ca.Function(name, *args, names_in, names_out) if names_in else ca.Function(name, *args)


def _keep(path: Path | None, problem, report, used: list[int], report_used: list[int]):
    """The converted problem (the Function nlpsol takes), saved to `path` with the report
    Function: (problem, report, positions, report positions, False)."""
    if path is not None:
        _save_atomic(problem, report, path, used, report_used)
    return problem, report, used, report_used, False


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out |= _flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v}
    return out


def _save_atomic(problem, report, path: Path, used: list[int], report_used: list[int]) -> None:
    """The problem, its report Function and the positions of their variables (path.json,
    written last: a problem is only loaded when all three exist)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    prefix = path.name.split("-")[0]
    for old in path.parent.glob("*.casadi"):  # problems made by another version of model/
        if not old.name.startswith(prefix + "-"):
            for stale in (old, old.with_suffix(".json"), old.with_suffix(".lock")):
                stale.unlink(missing_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        for fn, target in ((problem, path), (report, _report_path(path))):
            fn.save(str(tmp))
            tmp.replace(target)
        tmp.write_text(json.dumps({"x": used, "report_x": report_used}))
        tmp.replace(path.with_suffix(".json"))
    except Exception:  # serialisation is an optimisation: without it the next process rebuilds
        tmp.unlink(missing_ok=True)


def solve_compiled(cp: CompiledProblem) -> tuple[str, str, int, np.ndarray | None]:
    """Solve from the model's current variable values and Params. Returns (status "optimal" or
    "failed", Ipopt's message, iterations, x at the solution or None); the solution is written
    back into the Pyomo variables only when it is optimal, as the reference route does."""
    lbx, ubx, lbg, ubg = cp.bounds()
    sol = cp.solver(x0=cp.x0(), p=cp.p_values(), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = cp.solver.stats()
    status = stats.get("return_status", "unknown")
    iterations = int(stats.get("iter_count", 0))
    message = IPOPT_MESSAGES.get(status, status)
    if status not in OK_STATUSES:
        return "failed", message, iterations, None
    xs = np.asarray(sol["x"], dtype=float).ravel()
    if not np.all(np.isfinite(xs)):
        return "failed", "Invalid number in the solution.", iterations, None
    for v, val in zip(cp.variables, xs):
        v.set_value(float(val), skip_validation=True)
    return "optimal", message, iterations, xs
