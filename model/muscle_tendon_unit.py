"""A muscle-tendon unit with a rigid tendon and constant-thickness pennation.

Geometry (Zajac 1989; rigid tendon as in the study, section 2.2): the fibre of length l and
pennation angle alpha keeps its thickness h = l0 sin(alpha0), and the tendon keeps its slack
length l_ts, so

    l_mt = l_ts + l cos(alpha),   l sin(alpha) = h,
    l    = sqrt(h^2 + (l_mt - l_ts)^2),
    dl/dt = cos(alpha) dl_mt/dt,
    force along the tendon = F_fibre cos(alpha).

All lengths in m, velocities in m/s (lengthening positive, as OpenSim reports them), forces in N.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from model.backend import Number, sqrt


@dataclass(frozen=True)
class MuscleTendonUnit:
    """Architecture of one muscle-tendon unit.

    name : OpenSim name of the muscle whose path and properties it takes.
    F0 : maximum isometric force, N.
    l0 : optimal fibre length, m.
    l_ts : tendon slack length, m.
    alpha0 : pennation angle at l0, rad.
    """

    name: str
    F0: float
    l0: float
    l_ts: float
    alpha0: float

    @property
    def thickness(self) -> float:
        """h = l0 sin(alpha0), m: the constant height of the pennate fibre."""
        return self.l0 * math.sin(self.alpha0)

    def scaled(self, s: float) -> "MuscleTendonUnit":
        """Lengths (l0, l_ts) scaled by s, as OpenSim's scale tool scales a muscle whose path
        it scales by s; F0 and pennation unchanged."""
        return replace(self, l0=self.l0 * s, l_ts=self.l_ts * s)

    def with_force(self, F0: float, name: str | None = None) -> "MuscleTendonUnit":
        """The same unit with another F0 (e.g. one of two parallel fibre populations)."""
        return replace(self, F0=F0, name=name or self.name)


def fibre_length(l_mt: Number, mtu: MuscleTendonUnit) -> Number:
    """Fibre length l (m) from muscle-tendon length l_mt (m): sqrt(h^2 + (l_mt - l_ts)^2)."""
    return sqrt(mtu.thickness**2 + (l_mt - mtu.l_ts) ** 2)


def cos_pennation(l_mt: Number, mtu: MuscleTendonUnit) -> Number:
    """cos(alpha) = (l_mt - l_ts) / l, dimensionless."""
    return (l_mt - mtu.l_ts) / fibre_length(l_mt, mtu)


def fibre_velocity(l_mt: Number, v_mt: Number, mtu: MuscleTendonUnit) -> Number:
    """Fibre lengthening velocity dl/dt (m/s) from l_mt (m) and dl_mt/dt (m/s): cos(alpha) v_mt."""
    return cos_pennation(l_mt, mtu) * v_mt


def normalised_shortening_velocity(v_fibre: Number, mtu: MuscleTendonUnit, V0: float) -> Number:
    """v = -dl/dt / (V0 l0): the argument of the force-velocity and metabolic curves."""
    return -v_fibre / (V0 * mtu.l0)
