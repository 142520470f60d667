"""Muscle-tendon lengths and moment arms as polynomials of the joint angles.

Fitted to the reference model's paths (OpenSim 4.6, LaiUhlrich2022.osim) by
`python -m pipelines.refit.path_coefficients`, which writes `model/data/muscle_paths.json` with the fit's
errors; the pipeline and the optimal-control problem then need no OpenSim, and Pyomo
differentiates the polynomials exactly.

    l_mt(q) = s * [sum_k c_k prod_j q_j^(e_kj) + d H(q_h - q_c)]      (m; q in rad)
    r_j(q)  = -d l_mt / d q_j                                         (m; OpenSim's moment-arm sign)
    H(x)    = (x + sqrt(x^2 + eps^2)) / 2

with s the subject's scale factor (1 for the reference model). The hinge term (d, m/rad, at q_c
in coordinate q_h, rounded over eps) is there only for a path that comes off a wrap object inside
the fitted range: its length has a kink there (a jump in moment arm) that no polynomial follows,
and H is its smooth (algebraic, twice differentiable) version. Coordinates are the leg's
`knee_flexion` and `ankle_dorsiflexion` (OpenSim's knee_angle_r and ankle_angle_r).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

from model.backend import Number, sqrt

DATA_FILE = Path(__file__).resolve().parent / "data" / "muscle_paths.json"


@dataclass(frozen=True)
class MusclePath:
    """A fitted path: `exponents[k][j]` is the power of `coordinates[j]` in term k; a hinge of
    `hinge_coefficient` (d, m/rad) at `hinge_at` (q_c, rad) in `hinge_coordinate`, rounded over
    `hinge_width` (eps, rad), where the path comes off a wrap object (None: no hinge)."""

    name: str
    coordinates: tuple[str, ...]
    exponents: tuple[tuple[int, ...], ...]
    coefficients: tuple[float, ...]
    scale: float = 1.0
    hinge_coordinate: str | None = None
    hinge_at: float = 0.0
    hinge_width: float = 0.0
    hinge_coefficient: float = 0.0

    def scaled(self, s: float) -> "MusclePath":
        from dataclasses import replace
        return replace(self, scale=self.scale * s)

    def _args(self, q: dict[str, Number]) -> list[Number]:
        return [q[c] for c in self.coordinates]

    def length(self, q: dict[str, Number]) -> Number:
        """Muscle-tendon length, m, for joint angles q (rad) keyed by coordinate name."""
        terms = list(zip(self.exponents, self.coefficients))
        if self.hinge_coordinate is None:
            return self.scale * horner(terms, self._args(q))
        x = q[self.hinge_coordinate] - self.hinge_at
        return self.scale * (horner(terms, self._args(q)) + self.hinge_coefficient * hinge(x, self.hinge_width))

    def moment_arm(self, coordinate: str, q: dict[str, Number]) -> Number:
        """r = -d l_mt / d q, m (zero for a coordinate the path does not cross)."""
        if coordinate not in self.coordinates:
            return 0.0
        j = self.coordinates.index(coordinate)
        terms = [(tuple(ei - 1 if i == j else ei for i, ei in enumerate(e)), c * e[j])
                 for e, c in zip(self.exponents, self.coefficients) if e[j]]
        if coordinate != self.hinge_coordinate:
            return -self.scale * horner(terms, self._args(q))
        x = q[coordinate] - self.hinge_at
        return -self.scale * (horner(terms, self._args(q)) + self.hinge_coefficient * hinge_slope(x, self.hinge_width))

    def lengthening_velocity(self, q: dict[str, Number], qdot: dict[str, Number]) -> Number:
        """d l_mt / dt = -sum_j r_j qdot_j, m/s."""
        return -sum(self.moment_arm(c, q) * qdot[c] for c in self.coordinates)


def hinge(x: Number, eps: float) -> Number:
    """H(x) = (x + sqrt(x^2 + eps^2)) / 2: max(x, 0) rounded over |x| < eps (rad); H(0) = eps/2."""
    return 0.5 * (x + sqrt(x * x + eps * eps))


def hinge_slope(x: Number, eps: float) -> Number:
    """dH/dx = (1 + x / sqrt(x^2 + eps^2)) / 2, from 0 to 1 across the hinge."""
    return 0.5 * (1.0 + x / sqrt(x * x + eps * eps))


def horner(terms: Sequence[tuple[tuple[int, ...], float]], x: Sequence[Number]) -> Number:
    """sum_k c_k prod_j x_j^(e_kj) in nested (Horner) form: grouped by the power of x_0, each
    group a polynomial in the other coordinates, so a degree-n polynomial costs about n products
    per coordinate instead of one power per term and coordinate (smaller expression trees)."""
    if not x:
        return sum(c for _, c in terms)
    groups: dict[int, list] = {}
    for e, c in terms:
        groups.setdefault(e[0], []).append((e[1:], c))
    result, previous = None, None
    for p in sorted(groups, reverse=True):
        inner = horner(groups[p], x[1:])
        if result is None:
            result = inner
        else:
            result = result * (x[0] if previous - p == 1 else x[0] ** (previous - p)) + inner
        previous = p
    return result * x[0] ** previous if previous else result


def fit_design(x: Sequence, exponents) -> "np.ndarray":  # noqa: F821
    """Design matrix of the polynomial terms at points x (n, n_coordinates)."""
    import numpy as np
    x = np.asarray(x, dtype=float)
    return np.stack([np.prod(x ** np.asarray(e), axis=1) for e in exponents], axis=1)


@lru_cache(maxsize=None)
def load_paths(path: Path = DATA_FILE) -> dict[str, MusclePath]:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: fitted muscle paths missing; run "
                                "`python -m pipelines.refit.path_coefficients` (needs the opensim extra)")
    data = json.loads(path.read_text())
    return {name: MusclePath(name=name, coordinates=tuple(d["coordinates"]),
                             exponents=tuple(tuple(e) for e in d["exponents"]),
                             coefficients=tuple(d["coefficients"]),
                             **({"hinge_coordinate": d["hinge"]["coordinate"], "hinge_at": d["hinge"]["at_rad"],
                                 "hinge_width": d["hinge"]["width_rad"],
                                 "hinge_coefficient": d["hinge"]["coefficient_m_per_rad"]} if "hinge" in d else {}))
            for name, d in data["paths"].items()}
