"""Movement of the virtual cyclist: crank, hip on the saddle, ankle pattern, and the leg that
closes the loop on the crank circle.

Everything but the crank angle's time course is a function of crank angle theta (rad, 0 at top
dead centre, increasing in the direction of pedalling), so every cycle repeats the same
movement; theta(t) carries the cadence and its small within-cycle fluctuation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from model.leg import COORDINATES, Leg, Poses, forward_kinematics, joint_axes
from pipelines.virtual_lab import world
from pipelines.virtual_lab.measured import FourierSeries, load_measured, unit_shape

LOOP_CLOSURE_TOL_M = 1e-12
LOOP_CLOSURE_MAX_ITER = 30


@lru_cache(maxsize=1)
def measured_ankle_shape() -> FourierSeries:
    """The real recording's ankle dorsiflexion over the crank cycle, range 1 about mid-range."""
    return unit_shape(load_measured()["ankle_dorsiflexion"])


def ankle_pattern(theta, mid: float, range_: float, phase: float = 0.0):
    """Ankle dorsiflexion (rad) over the crank cycle: the measured shape with this cyclist's
    mid-range and range (rad; settings.ANKLE_MID, ANKLE_RANGE), shifted later in the cycle by
    `phase` (rad of crank angle; settings.ANKLE_PHASE)."""
    return mid + range_ * measured_ankle_shape()(theta - phase if phase else theta)


@dataclass(frozen=True)
class CrankMotion:
    """theta(t) = theta0 + omega t - (delta/2) cos(2 omega t + phase): mean angular velocity
    omega (rad/s) exactly over every whole cycle, fluctuating by +/- delta omega."""

    omega: float
    theta0: float
    delta: float
    phase: float

    def angle(self, t):
        return self.theta0 + self.omega * t - 0.5 * self.delta * np.cos(2 * self.omega * t + self.phase)

    def velocity(self, t):
        return self.omega * (1.0 + self.delta * np.sin(2 * self.omega * t + self.phase))


@dataclass(frozen=True)
class Sway:
    """Hip-centre sway (m, per axis) and thigh axial rotation (rad), locked to the crank angle:
    each is A (0.8 sin(theta + p1) + 0.2 sin(2 theta + p2)) with phases drawn per trial."""

    amplitude: tuple[float, float, float, float]
    phases: tuple[tuple[float, float], ...]

    def at(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        return np.stack([A * (0.8 * np.sin(theta + p1) + 0.2 * np.sin(2 * theta + p2))
                         for A, (p1, p2) in zip(self.amplitude, self.phases)], axis=-1)


def random_sway(rng: np.random.Generator) -> Sway:
    return Sway(amplitude=(*world.HIP_SWAY_M, world.HIP_ROTATION_AMPLITUDE),
                phases=tuple(tuple(rng.uniform(0, 2 * math.pi, 2)) for _ in range(4)))


def planar_leg_angles(hip, spindle, ankle, leg: Leg):
    """Hip and knee flexion (rad) of a leg in the sagittal plane that puts the spindle at
    `spindle` (..., 2) with the hip centre at `hip` (..., 2) and the given ankle dorsiflexion,
    knee in front of the hip-spindle line."""
    hip, spindle, ankle = np.asarray(hip, float), np.asarray(spindle, float), np.asarray(ankle, float)
    r = np.asarray(leg.spindle[:2])
    # knee -> spindle is Rz(shank angle) w with w fixed by the ankle angle
    w = np.stack([np.cos(ankle) * r[0] - np.sin(ankle) * r[1],
                  -leg.shank_length + np.sin(ankle) * r[0] + np.cos(ankle) * r[1]], axis=-1)
    d_vec = spindle - hip
    d = np.linalg.norm(d_vec, axis=-1)
    L_w = np.linalg.norm(w, axis=-1)
    cos_b = (leg.thigh_length**2 + d**2 - L_w**2) / (2 * leg.thigh_length * d)
    if np.any(np.abs(cos_b) > 1):
        raise ValueError("the leg cannot reach the pedal from this hip position")
    beta = np.arccos(cos_b)
    gamma = np.arctan2(d_vec[..., 1], d_vec[..., 0])
    # of the two triangles, the one with the knee flexed (in front), not hyperextended
    out = []
    for c in (gamma + beta, gamma - beta):
        u = np.stack([np.cos(c), np.sin(c)], -1)
        e = spindle - (hip + leg.thigh_length * u)
        flex = np.arctan2(u[..., 0], -u[..., 1])
        shank = np.arctan2(e[..., 1], e[..., 0]) - np.arctan2(w[..., 1], w[..., 0])
        out.append((flex, np.mod(flex - shank + math.pi, 2 * math.pi) - math.pi))
    flexed = out[0][1] >= out[1][1]
    flex = np.where(flexed, out[0][0], out[1][0])
    knee = np.where(flexed, out[0][1], out[1][1])
    return flex, knee


def close_the_loop(hip: np.ndarray, hip_rotation: np.ndarray, ankle: np.ndarray,
                   spindle: np.ndarray, leg: Leg) -> np.ndarray:
    """Coordinates (n, 8) that put the spindle exactly at `spindle` (n, 3).

    Prescribed: hip centre (n, 3), hip axial rotation (n,) and ankle dorsiflexion (n,); solved:
    hip flexion, hip adduction and knee flexion, by Newton's method on all frames at once,
    started from the planar solution. Raises if any frame does not converge.
    """
    return close_the_loop_posed(hip, hip_rotation, ankle, spindle, leg)[0]


def close_the_loop_posed(hip: np.ndarray, hip_rotation: np.ndarray, ankle: np.ndarray,
                         spindle: np.ndarray, leg: Leg) -> tuple[np.ndarray, Poses]:
    """close_the_loop's coordinates and the leg's poses at them: forward_kinematics of those
    very coordinates, computed by the last convergence check, so a caller that needs the poses
    too (pedal angle, markers) does not compute them again."""
    n = hip.shape[0]
    flex, knee = planar_leg_angles(hip[:, :2], spindle[:, :2], ankle, leg)
    q = np.zeros((n, len(COORDINATES)))
    q[:, :3], q[:, 3], q[:, 5], q[:, 6], q[:, 7] = hip, flex, hip_rotation, knee, ankle
    free = [3, 4, 6]
    for _ in range(LOOP_CLOSURE_MAX_ITER):
        poses = forward_kinematics(q, leg)
        r = poses.spindle - spindle
        if np.max(np.abs(r)) < LOOP_CLOSURE_TOL_M:
            return q, poses
        axes = joint_axes(q, poses)
        J = np.stack([np.cross(axes[j][1], poses.spindle - axes[j][0]) for j in free], axis=-1)
        q[:, free] -= np.linalg.solve(J, r[..., None])[..., 0]
    raise RuntimeError(f"loop closure did not converge (max error {np.max(np.abs(r)):.2e} m)")


def pedal_angle(q: np.ndarray, leg: Leg) -> np.ndarray:
    """Angle of the pedal (= foot x axis) above the horizontal in the sagittal plane, rad."""
    return pedal_angle_of(forward_kinematics(q, leg))


def pedal_angle_of(poses: Poses) -> np.ndarray:
    """pedal_angle from the leg's poses (forward_kinematics) where the caller has them, rad."""
    R = poses.R["foot"]
    return np.arctan2(R[:, 1, 0], R[:, 0, 0])


def spindle_on_crank(theta, crank_centre, crank_length: float, lateral: float) -> np.ndarray:
    """Pedal spindle centre (n, 3) on the crank circle for crank angle theta."""
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    c = np.asarray(crank_centre, dtype=float)
    return np.stack([c[0] + crank_length * np.sin(theta), c[1] + crank_length * np.cos(theta),
                     np.full_like(theta, c[2] + lateral)], axis=-1)
