"""What a solved model reports, read from its own components.

Two kinds of quantity, both found from the model, so an edited declaration is what is reported:
- time series: every component declared with `report(m, component, column)` (states, controls
  and the named Expressions of the muscle chain, next to the equations they belong to), one
  value per node;
- terms: the objective J and every scalar named Expression of the model (J_phy, J_track,
  J_reserve, int_a2, int_E, meta_term, act_term, J_meta_part, ...). A user's cost that names its
  own parts (`m.J_passive = pyo.Expression(...)`) adds its terms by naming them.

`reported_expressions(m)` lists them in one fixed order; the compiled route evaluates that list
with one CasADi Function (solving.compiled_route), the reference route with Pyomo's evaluation
(`evaluate_with_pyomo`).
"""
from __future__ import annotations

from typing import Any

import pyomo.environ as pyo
from pyomo.core.expr.numvalue import native_numeric_types


def report(m: pyo.ConcreteModel, component, column: str) -> None:
    """Declare `component` (a Var, Expression or Param indexed by (key, t) or by t alone) a
    reported time series of `solving.solution.Result.series`: one column f"{key}_{column}" per key
    (or `column` alone), one row per node, evaluated at the solution."""
    m.__dict__.setdefault("reported_series", {})[column] = component


def term_components(m: pyo.ConcreteModel) -> dict[str, Any]:
    """name -> the objective ("J") and every scalar named Expression of the model, in the
    order they were declared."""
    terms: dict[str, Any] = {}
    for obj in m.component_data_objects(pyo.Objective, active=True, descend_into=True):
        terms["J"] = obj
    for c in m.component_objects(pyo.Expression, active=True, descend_into=True):
        if not c.is_indexed():
            terms[c.name] = c
    return terms


def series_columns(m: pyo.ConcreteModel) -> list[tuple[str, list]]:
    """(column, [data at each node]) for every reported series, in declaration order."""
    out = []
    for column, comp in getattr(m, "reported_series", {}).items():
        if comp.dim() == 1:
            out.append((column, [comp[t] for t in m.nodes]))
            continue
        keys = list(dict.fromkeys(k[0] for k in comp.index_set()))
        for key in keys:
            out.append((f"{key}_{column}", [comp[key, t] for t in m.nodes]))
    return out


def reported_expressions(m: pyo.ConcreteModel) -> tuple[list[tuple[str, int]], dict[str, Any], list]:
    """(series layout, terms, flat list of every reported expression): the layout holds one
    (column, number of nodes) per series, the flat list the series' nodes column by column
    and then the terms, in `terms`' order."""
    layout, flat = [], []
    for column, data in series_columns(m):
        layout.append((column, len(data)))
        flat.extend(data)
    terms = term_components(m)
    flat.extend(terms.values())
    return layout, terms, flat


def evaluate_with_pyomo(exprs: list) -> list[float]:
    """The values of Pyomo expressions at the current variable and Param values, each shared
    subexpression (named Expressions: the muscle chain every series and term reuses) evaluated
    once."""
    memo: dict[int, float] = {}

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

    return [float(value(e)) for e in exprs]

