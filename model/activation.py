"""First-order excitation-activation dynamics with a smooth switch of time constants."""
from __future__ import annotations

from model.backend import Number, tanh
from model.defaults import DEFAULT_CURVES, CurveParameters
from model.fibres import FibreType


def activation_rate(u: Number, a: Number, fibre: FibreType,
                    p: CurveParameters = DEFAULT_CURVES) -> Number:
    """da/dt (1/s) for excitation u and activation a (both 0..1).

        da/dt = (u - a) / tau(u, a),
        1/tau = s / tau_act + (1 - s) / tau_deact,   s = (1 + tanh(b (u - a))) / 2.

    The tanh switch (De Groote et al. 2016, Ann Biomed Eng 44:2922) makes the rate C-infinity in
    u and a while keeping the time constants of the study: tau_act while u > a (activation),
    tau_deact while u < a (deactivation). Unlike Thelen (2003) and De Groote, the time constants
    are not scaled by (0.5 + 1.5 a), so they are exactly those of the fibre type.
    """
    s = 0.5 + 0.5 * tanh(p.act_smoothing * (u - a))
    return (u - a) * (s / fibre.tau_act + (1.0 - s) / fibre.tau_deact)
