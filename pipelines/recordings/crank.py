"""The crank from the markers: centre and radius of the spindle's circle, crank angle, torque.

The pedal spindle centre (mean of the marker set's spindle markers) travels on a circle about the
bottom bracket. A plane fitted to it (SVD) and a circle fitted in that plane (algebraic least
squares, Kasa 1976) give the crank centre and length; the crank angle is measured in that plane
from top dead centre (the circle's highest point, lab y up) and increases in the direction of
pedalling, whichever way the lab's axes point.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UP = np.array([0.0, 1.0, 0.0])  # the lab's vertical (ISB/OpenSim: y up)


@dataclass(frozen=True)
class CrankCircle:
    centre: np.ndarray   # (3,), m
    radius: float        # m
    up: np.ndarray       # unit vector in the crank plane pointing to top dead centre
    forward: np.ndarray  # unit vector in the plane, the spindle's direction at top dead centre
    rms_residual: float  # m, distance of the samples from the fitted circle

    def angle(self, spindle: np.ndarray) -> np.ndarray:
        """Crank angle (rad, unwrapped) of spindle positions (n, 3)."""
        d = spindle - self.centre
        return np.unwrap(np.arctan2(d @ self.forward, d @ self.up))


def fit_crank_circle(spindle: np.ndarray, up: np.ndarray = UP) -> CrankCircle:
    """Fit the crank circle to spindle positions (n, 3), m, ignoring NaN rows; `up`: the lab's
    vertical (top dead centre is the circle's point furthest along it)."""
    p = spindle[np.all(np.isfinite(spindle), axis=1)]
    if p.shape[0] < 10:
        raise ValueError("fewer than 10 spindle positions: cannot fit the crank circle")
    mean = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - mean, full_matrices=False)
    normal = vt[2]
    up = up - (up @ normal) * normal
    up /= np.linalg.norm(up)
    side = np.cross(normal, up)
    u, v = (p - mean) @ side, (p - mean) @ up
    A = np.column_stack([u, v, np.ones_like(u)])
    a, b, c = np.linalg.lstsq(A, u**2 + v**2, rcond=None)[0]
    cu, cv = a / 2, b / 2
    radius = float(np.sqrt(c + cu**2 + cv**2))
    centre = mean + cu * side + cv * up
    residual = np.hypot(u - cu, v - cv) - radius
    # forward = the direction of travel at the top: make the angle increase with time
    phi = np.unwrap(np.arctan2(u - cu, v - cv))
    forward = side if phi[-1] > phi[0] else -side
    return CrankCircle(centre=centre, radius=radius, up=up, forward=forward,
                       rms_residual=float(np.sqrt(np.mean(residual**2))))


def whole_cycles(theta: np.ndarray) -> np.ndarray:
    """Indices of the first and following top-dead-centre crossings (theta = 2 pi k)."""
    k = np.floor(theta / (2 * np.pi))
    return np.flatnonzero(np.diff(k) > 0) + 1


def crank_torque(force_on_foot: np.ndarray, point: np.ndarray, circle: CrankCircle) -> np.ndarray:
    """Torque of the foot on the crank about its axis, N m, positive driving it, from the pedal's
    force on the foot (n, 3) applied at `point` (n, 3) (the foot's force on the pedal is minus it)."""
    d = point - circle.centre
    axis = np.cross(circle.up, circle.forward)  # positive rotation: up -> forward
    return np.einsum("ni,ni->n", np.cross(d, -force_on_foot), np.broadcast_to(axis, d.shape))


def cycle_cadence_and_torque(t: np.ndarray, torque: np.ndarray, bounds: tuple[float, float]) -> dict[str, float]:
    """Cadence (rpm, from the cycle's duration), mean crank torque (N m, over the cycle, from the
    samples `torque` at times `t`) and mean power (W) of one whole cycle."""
    fine = np.linspace(*bounds, 1001)
    mean = float(np.trapezoid(np.interp(fine, t, torque), fine) / (bounds[1] - bounds[0]))
    cadence = 60.0 / (bounds[1] - bounds[0])
    return {"cadence_rpm": cadence, "torque_nm": mean, "power_w": mean * 2 * np.pi * cadence / 60}
