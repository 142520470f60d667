"""Metabolic rate (Minetti & Alexander 1997, fibre-type scaled), mechanical power, efficiency.

    E_dot = a F0 (V0 l0) s(V0) phi(v),   v = shortening velocity / (V0 l0),

phi is Minetti & Alexander's rate function (a smooth C2 branch continues it into lengthening),
and s(V0) is a fibre-type scaling factor, calibrated so that the peak mechanical efficiency of
the slow and the fast type equals a published value (study section 2.3). Units: W.

What is linear in V0 is the whole factor that scales the rate function, C(V0) = s(V0) V0 (so
E_dot = a F0 l0 C(V0) phi(v)): then a type at the mean V0 of slow and fast, the mixed type, has the
mean of their metabolic rates at every normalised velocity, as the study says ("the scaling factor
for a mixed muscle fibre type predicted a metabolic rate that was the average of the purely slow
and fast muscle fibre types", section 2.3). A linear s would give the mixed type 0.944 of that mean.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from model.backend import Number, split_at_zero
from model.curves import c2_tail, force_velocity
from model.defaults import (DEFAULT_CURVES, FAST, MINETTI_DENOMINATOR, MINETTI_NUMERATOR,
                            PEAK_EFFICIENCY_FAST, PEAK_EFFICIENCY_SLOW, SLOW, CurveParameters,
                            ModelSettings)
from model.fibres import FibreType
from model.muscle_tendon_unit import MuscleTendonUnit


def minetti_polynomial(v: Number) -> Number:
    """Minetti & Alexander's phi(v) = (0.054 + 0.506 v + 2.46 v^2) / (1 - 1.13 v + 12.8 v^2 -
    1.64 v^3), as published (for shortening, v = shortening velocity / V0 >= 0)."""
    n0, n1, n2 = MINETTI_NUMERATOR
    d0, d1, d2, d3 = MINETTI_DENOMINATOR
    return (n0 + n1 * v + n2 * v**2) / (d0 + d1 * v + d2 * v**2 + d3 * v**3)


def minetti_derivatives_at_zero() -> tuple[float, float, float]:
    """(phi, dphi/dv, d2phi/dv2) of `minetti_polynomial` at v = 0, from its coefficients
    (series of N(v) / D(v) to second order)."""
    n0, n1, n2 = MINETTI_NUMERATOR
    d0, d1, d2, _ = MINETTI_DENOMINATOR
    n0, n1, n2, d1, d2 = n0 / d0, n1 / d0, n2 / d0, d1 / d0, d2 / d0
    return n0, n1 - n0 * d1, 2.0 * (n2 - n1 * d1 + n0 * (d1 * d1 - d2))


def metabolic_rate_function(v: Number, p: CurveParameters = DEFAULT_CURVES) -> Number:
    """phi(v), dimensionless: Minetti & Alexander for v >= 0; for lengthening (v < 0) a C2
    `c2_tail` that falls monotonically from phi(0) towards meta_ecc_floor * phi(0)."""
    phi0, d1, d2 = minetti_derivatives_at_zero()
    return split_at_zero(v, minetti_polynomial,
                           lambda s: c2_tail(-s, phi0, -d1, d2, p.meta_ecc_floor * phi0))


def unscaled_efficiency(v: Number, k: float, p: CurveParameters = DEFAULT_CURVES) -> Number:
    """f_V(v) v / phi(v): efficiency of a fully active fibre at l0 before fibre-type scaling."""
    return force_velocity(v, k, p) * v / metabolic_rate_function(v, p)


def golden_section_maximum(f, lo: float, hi: float, xatol: float = 1e-10) -> tuple[float, float]:
    """(x, f(x)) at the maximum of a unimodal f on [lo, hi] by golden-section search to xatol;
    here rather than scipy.optimize, whose import costs most of a second per process."""
    r = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(c), f(d)
    while b - a > xatol:
        if fc > fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)
    x = 0.5 * (a + b)
    return x, f(x)


@lru_cache(maxsize=None)
def peak_unscaled_efficiency(k: float, p: CurveParameters = DEFAULT_CURVES) -> tuple[float, float]:
    """(v at the peak, peak value) of `unscaled_efficiency` over shortening 0 < v < 1."""
    x, peak = golden_section_maximum(lambda v: float(unscaled_efficiency(v, k, p)), 1e-6, 1.0 - 1e-6)
    return float(x), float(peak)


@dataclass(frozen=True)
class MetabolicScaling:
    """The fibre-type scaling of the rate function, from the calibrated slow and fast points
    (V0_slow, s_slow) and (V0_fast, s_fast), s dimensionless, V0 in l0/s.

    `rate_coefficient(V0)` = C(V0) = s(V0) V0 (1/s) is linear in V0 through the two points, so the
    type at their mean V0 has the mean of their rates (study 2.3); `factor(V0)` = C(V0)/V0 is s.
    """

    V0_slow: float
    s_slow: float
    V0_fast: float
    s_fast: float

    def rate_coefficient(self, V0: float) -> float:
        """C(V0) = s(V0) V0, 1/s: metabolic rate of a fully active fibre over F0 l0 phi(v)."""
        w = (V0 - self.V0_slow) / (self.V0_fast - self.V0_slow)
        c_slow, c_fast = self.s_slow * self.V0_slow, self.s_fast * self.V0_fast
        return c_slow + w * (c_fast - c_slow)

    def factor(self, V0: float) -> float:
        """s(V0) = C(V0) / V0, dimensionless (equals s_slow and s_fast at the calibrated types)."""
        return self.rate_coefficient(V0) / V0


@lru_cache(maxsize=None)
def calibrate_metabolic_scaling(slow: FibreType = SLOW, fast: FibreType = FAST,
                                eta_slow: float = PEAK_EFFICIENCY_SLOW,
                                eta_fast: float = PEAK_EFFICIENCY_FAST,
                                p: CurveParameters = DEFAULT_CURVES) -> MetabolicScaling:
    """Choose s for the slow and fast types so their peak efficiency is eta_slow and eta_fast:
    efficiency = f_V v / (s phi) does not depend on V0, so s = peak(f_V v / phi) / eta."""
    return MetabolicScaling(V0_slow=slow.V0, s_slow=peak_unscaled_efficiency(slow.k, p)[1] / eta_slow,
                            V0_fast=fast.V0, s_fast=peak_unscaled_efficiency(fast.k, p)[1] / eta_fast)


DEFAULT_SCALING = calibrate_metabolic_scaling()


def scaling_for(settings: ModelSettings) -> MetabolicScaling:
    """The fibre-type scaling of a simulation's settings: calibrated at SLOW and FAST to the
    settings' peak efficiencies with the settings' curves (DEFAULT_SCALING for DEFAULT_SETTINGS)."""
    return calibrate_metabolic_scaling(SLOW, FAST, settings.peak_efficiency_slow,
                                       settings.peak_efficiency_fast, settings.curves)


def normalised_power(v: Number, fibre: FibreType, p: CurveParameters = DEFAULT_CURVES) -> Number:
    """Mechanical power of a fully active fibre at l0 over F0 l0, 1/s: f_V(v) v V0."""
    return force_velocity(v, fibre.k, p) * v * fibre.V0


def normalised_metabolic_rate(v: Number, fibre: FibreType,
                              scaling: MetabolicScaling = DEFAULT_SCALING,
                              p: CurveParameters = DEFAULT_CURVES) -> Number:
    """Metabolic rate of a fully active fibre over F0 l0, 1/s: C(V0) phi(v), C(V0) = s(V0) V0."""
    return scaling.rate_coefficient(fibre.V0) * metabolic_rate_function(v, p)


def efficiency(v: Number, fibre: FibreType, scaling: MetabolicScaling = DEFAULT_SCALING,
               p: CurveParameters = DEFAULT_CURVES) -> Number:
    """Mechanical efficiency = power / metabolic rate of a fully active fibre at l0, for
    shortening (v > 0); dimensionless."""
    return normalised_power(v, fibre, p) / normalised_metabolic_rate(v, fibre, scaling, p)


def metabolic_rate(a: Number, v: Number, mtu: MuscleTendonUnit, fibre: FibreType,
                   scaling: MetabolicScaling = DEFAULT_SCALING,
                   p: CurveParameters = DEFAULT_CURVES) -> Number:
    """E_dot = a F0 l0 C(V0) phi(v), W (C = s(V0) V0, see `MetabolicScaling`), for activation a and normalised shortening velocity v.
    Linear in activation and independent of fibre length, as in the study (section 2.3)."""
    return a * mtu.F0 * mtu.l0 * normalised_metabolic_rate(v, fibre, scaling, p)


def mechanical_power(force: Number, v_fibre: Number) -> Number:
    """Power delivered by a fibre, W: force (N) times shortening velocity (-v_fibre, m/s);
    positive while it shortens, negative while it is stretched."""
    return -force * v_fibre
