"""What `model.ocp.build_model` declared, recorded when it returns, so that a solver can tell a
model as built from one edited after building: the snapshot of its components and expressions
(`snapshot`, compared by identity: `same_snapshot`) and what fixes its structure (`structure_spec`:
what is a constant of its expressions rather than a Param). The ways to solve it (solving/) read
these; nothing here solves.
"""
from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Callable

from model.defaults import CostConstants, ModelSettings
from model.metabolics import scaling_for

if TYPE_CHECKING:
    import pyomo.environ as pyo


def snapshot(m: pyo.ConcreteModel) -> tuple:
    """What a solver made for `m` depends on beyond Params, bounds and fixed values (which are
    read at each solve): its active components (names, kinds, sizes), the expression object of
    every constraint, named Expression and objective, the objective's sense and the reported
    series (model.reporting.report). Pyomo
    expressions are immutable, so an edit after building (a constraint or Expression given a new
    expression, one added, removed or (de)activated) gives a snapshot that differs, compared by
    identity (`same_snapshot`); `build_model` keeps the one it built (m.built_snapshot)."""
    import pyomo.environ as pyo  # here: a batch's parent orders its jobs by structure without Pyomo
    comps = tuple((c.name, c.ctype.__name__, len(c) if c.is_indexed() else 1)
                  for c in m.component_objects(active=True, descend_into=True))
    exprs = tuple(d.expr for ctype in (pyo.Constraint, pyo.Expression, pyo.Objective)
                  for d in m.component_data_objects(ctype, active=True, descend_into=True))
    senses = tuple(o.sense for o in m.component_data_objects(pyo.Objective, active=True, descend_into=True))
    return (comps, tuple(getattr(m, "reported_series", {}))), senses, exprs


def declared_expressions(m: pyo.ConcreteModel) -> dict[int, tuple]:
    """id(data) -> (data, expression) of every constraint and named Expression of `m` as its rules
    made them: `build_model` records it before the cost (a user's function of the model) is
    declared, so a converter may take a component's rule for its datas exactly where each still
    holds the expression recorded here (solving.templates)."""
    import pyomo.environ as pyo
    return {id(d): (d, d.expr) for ctype in (pyo.Constraint, pyo.Expression)
            for d in m.component_data_objects(ctype, descend_into=True)}


def same_snapshot(a: tuple, b: tuple) -> bool:
    """Two snapshots of one model agree: the same components and senses, and the very same
    expression objects."""
    return (a[0] == b[0] and a[1] == b[1] and len(a[2]) == len(b[2])
            and all(x is y for x, y in zip(a[2], b[2])))


def structure_key_settings(settings: ModelSettings, built_in: bool,
                           ankle_support: str = "none") -> tuple[ModelSettings, bool]:
    """What of the settings and the ankle support fixes a model's structure: the settings with
    the cost constants put back to CostConstants' defaults and the muscle set's declared s_meta
    left out when the cost is `built_in` (one of model.ocp.COSTS, which read them as the Params of
    `add_cost_constants`; a user's own cost may read m.cost_constants as numbers, so its constants
    stay part of the structure), and whether the
    plantarflexor has the strength setting's F0 ("none" and "reserve" share a structure:
    `set_ankle_support`). One model from `build_model` serves every trial, fibre combination,
    cost constant and ankle support with the same key (pipelines.study.one_simulation.model_for)."""
    if built_in:
        settings = replace(settings, cost_constants=CostConstants(),
                           muscles=replace(settings.muscles, s_meta=None))
    return settings, ankle_support == "strength"


def structure_spec(n_fibres: int, cost_fn: Callable, built_in: bool, nodes: int, settings: ModelSettings,
                   ankle_support: str = "none") -> str | None:
    """What fixes a model's structure, as text (the compiled route's cache key): the number of
    plantarflexor units (their fibre types are Params), the cost (by its source, so an edited
    user cost is a new structure), nodes, the settings (curve parameters and peak efficiencies,
    with the metabolic scaling calibrated from them: constants in the expressions, so two
    settings must never share a solver; the cost constants only for a user's own cost:
    `structure_key_settings`) and whether the strength setting is used. None if the cost's
    source cannot be read (the model is then not cached across processes)."""
    import inspect
    from dataclasses import asdict
    try:
        cost_src = inspect.getsource(cost_fn)
    except (OSError, TypeError):
        return None
    key_settings, strength = structure_key_settings(settings, built_in, ankle_support)
    return repr((n_fibres, cost_fn.__module__, cost_fn.__qualname__, cost_src, nodes,
                 asdict(key_settings), asdict(scaling_for(settings)), strength))
