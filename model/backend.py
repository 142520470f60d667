"""One definition, two backends: the model's curves run on floats/numpy arrays and build Pyomo
expressions from the same source.

Every curve in `model/` is written with the few elementary functions below. Each looks at its
arguments: if any is a Pyomo component or expression it returns a Pyomo expression (which Ipopt
differentiates exactly through the NL interface), otherwise it evaluates with numpy and returns a
float for scalar input or an array for array input.
"""
from __future__ import annotations

import sys
from typing import Any, Callable

import numpy as np

Number = Any  # float | np.ndarray | Pyomo expression: the curves accept all three


def is_symbolic(*args: Any) -> bool:
    """True when any argument is a Pyomo component or expression. Pyomo is not imported here:
    no Pyomo object exists before Pyomo is, so a process that only evaluates the curves on
    numbers (the lab, processing, the figures, a rerun) does not pay for its import."""
    numvalue = sys.modules.get("pyomo.core.expr.numvalue")
    return numvalue is not None and any(isinstance(a, numvalue.NumericValue) for a in args)


def _pyo():
    import pyomo.environ
    return pyomo.environ


def _num(x: Any) -> Any:
    x = np.asarray(x, dtype=float)
    return x


def _out(y: np.ndarray) -> Any:
    return float(y) if np.ndim(y) == 0 else y


def exp(x: Number) -> Number:
    return _pyo().exp(x) if is_symbolic(x) else _out(np.exp(_num(x)))


def log(x: Number) -> Number:
    return _pyo().log(x) if is_symbolic(x) else _out(np.log(_num(x)))


def sqrt(x: Number) -> Number:
    return _pyo().sqrt(x) if is_symbolic(x) else _out(np.sqrt(_num(x)))


def sin(x: Number) -> Number:
    return _pyo().sin(x) if is_symbolic(x) else _out(np.sin(_num(x)))


def cos(x: Number) -> Number:
    return _pyo().cos(x) if is_symbolic(x) else _out(np.cos(_num(x)))


def tanh(x: Number) -> Number:
    return _pyo().tanh(x) if is_symbolic(x) else _out(np.tanh(_num(x)))


def split_at_zero(x: Number, nonneg: Callable[[Number], Number],
                  neg: Callable[[Number], Number]) -> Number:
    """`nonneg(x)` where x >= 0, `neg(x)` where x < 0.

    Pyomo: an `Expr_if`, of which Ipopt only ever evaluates the branch taken. numpy: each branch
    sees only its own half-line (the other half is clipped to 0), so a branch that is singular
    outside its domain (Hill's hyperbola at v = -k) never raises a warning.
    """
    if is_symbolic(x):
        return _pyo().Expr_if(IF=x >= 0, THEN=nonneg(x), ELSE=neg(x))
    x = _num(x)
    return _out(np.where(x >= 0, nonneg(np.maximum(x, 0.0)), neg(np.minimum(x, 0.0))))
