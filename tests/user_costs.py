"""A cost of a user's own, as the README writes one: a fatigue-like cost, the integral of a^3 over
every unit, named as a scalar Expression so that it is a reported term with no other file edited."""
import pyomo.environ as pyo


def fatigue(m: pyo.ConcreteModel) -> pyo.Expression:
    """(1/T) sum_i int a_i^3 dt (rectangles over the interior nodes), dimensionless."""
    m.J_fatigue = pyo.Expression(expr=sum(m.h * m.a[i, t] ** 3 for i in m.UNITS for t in m.interior) / m.T)
    return m.J_fatigue
