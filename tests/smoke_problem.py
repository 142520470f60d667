"""A small Pyomo.DAE problem that exercises the whole solver chain in well under a second.

One fibre's activation a(t) tracks a smooth target over T = 1 s by choosing its excitation u(t),
with the library's activation dynamics, discretised exactly as the study's problems are
(`dae.finite_difference`, scheme FORWARD, 50 elements):

    min (1/T) int (a - a_target)^2 + W_U u^2 dt   s.t.  da/dt = activation_rate(u, a),
    0 <= u, a <= 1,  a(0) = a_target(0).
"""
from __future__ import annotations

import math

import pyomo.dae as dae
import pyomo.environ as pyo

from model.activation import activation_rate
from model.defaults import SLOW
from model.fibres import FibreType

SMOKE_NODES = 50
SMOKE_DURATION = 1.0  # s
#: weight on excitation effort: small, so tracking dominates but u stays determined
SMOKE_EFFORT_WEIGHT = 1e-3


def smoke_target(t: float) -> float:
    """Target activation: a raised cosine from 0.1 to 0.7 and back over the second."""
    return 0.1 + 0.3 * (1.0 - math.cos(2.0 * math.pi * t / SMOKE_DURATION))


def build_smoke_problem(fibre: FibreType = SLOW, nodes: int = SMOKE_NODES) -> pyo.ConcreteModel:
    m = pyo.ConcreteModel(name="activation tracking smoke test")
    m.t = dae.ContinuousSet(bounds=(0.0, SMOKE_DURATION))
    m.a = pyo.Var(m.t, bounds=(0.0, 1.0), initialize=0.5)
    m.u = pyo.Var(m.t, bounds=(0.0, 1.0), initialize=0.5)
    m.da = dae.DerivativeVar(m.a, wrt=m.t)

    @m.Constraint(m.t)
    def activation_dynamics(m, t):
        if t == m.t.last():  # a forward difference has no derivative at the last node
            return pyo.Constraint.Skip
        return m.da[t] == activation_rate(m.u[t], m.a[t], fibre)

    m.a[0].fix(smoke_target(0.0))
    pyo.TransformationFactory("dae.finite_difference").apply_to(
        m, wrt=m.t, nfe=nodes, scheme="FORWARD")
    h = SMOKE_DURATION / nodes
    m.J = pyo.Objective(expr=sum(
        h * ((m.a[t] - smoke_target(t)) ** 2 + SMOKE_EFFORT_WEIGHT * m.u[t] ** 2)
        for t in list(m.t)[:-1]) / SMOKE_DURATION)
    return m
