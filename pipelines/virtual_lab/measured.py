"""Joint-angle shapes of measured seated pedalling, as Fourier series in crank angle.

The virtual lab's ankle pattern, and the checks of its knee and hip, come from a real seated
recording (Wilkinson, subject 01, trial c0101: `reference_data/wilkinson-seated-sprint/`): OpenSim
inverse kinematics and the pedal loads, 200 Hz. This module reads that recording, finds its crank
angle (a circle fitted to the right pedal's point of application, `pipelines.recordings.crank`), keeps its
steady cycles, and fits each joint angle with a short Fourier series in crank angle:

    q(theta) = a0 + sum_k (a_k cos k theta + b_k sin k theta),   k = 1..K,

theta in rad (0 at top dead centre, increasing with pedalling), q in rad. The fitted coefficients
are committed (`data/measured_kinematics.json`, written by `python -m pipelines.refit.lab_kinematics`)
so that the lab needs neither the recording nor a fit to run; tests refit and compare.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pipelines.recordings.crank import fit_crank_circle, whole_cycles
from pipelines.recordings.reference_data import real_cyclist_dir

if TYPE_CHECKING:
    import pandas as pd

DATA_FILE = Path(__file__).resolve().parent / "data" / "measured_kinematics.json"
IK_FILE = "s01c0101_inverseKinematics.mot"
LOADS_FILE = "s01c0101_externalLoads.mot"
#: harmonics kept: with four, the series follows the steady cycles' samples to about 1 degree
#: (knee, hip) and 2 degrees (ankle) rms, the cycle-to-cycle scatter; see the data file's `fit`
HARMONICS = 4
#: a whole cycle is steady if its mean cadence is within this fraction of both its neighbours'
#: (so the first and last whole cycles never are): excludes the sprint's acceleration (79, 108
#: rpm and the cycle after it) and its run-down (the cycle before 114 rpm, 114 and 71 rpm),
#: keeps the seven cycles at 119-122 rpm between them (3.65-7.15 s)
STEADY_CADENCE_TOLERANCE = 0.05
#: the project's coordinates and how they come from the recording's (OpenSim) coordinates, deg:
#: the thigh's angle from vertical is the pelvis tilt plus hip flexion (sagittal plane; the
#: recording's pelvis list and rotation are a few degrees)
COORDINATES = {
    "knee_flexion": ("knee_angle_r",),
    "ankle_dorsiflexion": ("ankle_angle_r",),
    "hip_flexion": ("pelvis_tilt", "hip_flexion_r"),
}


def read_storage(path: Path) -> dict[str, np.ndarray]:
    """Columns of an OpenSim storage file (.mot/.sto, whitespace-separated) by label; angles
    as written (the header must say inDegrees=yes where it says anything)."""
    lines = Path(path).read_text().splitlines()
    try:
        end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    except StopIteration:
        raise ValueError(f"{path}: not an OpenSim storage file (no 'endheader')") from None
    header = " ".join(lines[:end]).replace(" ", "").lower()
    if "indegrees=no" in header:
        raise ValueError(f"{path}: angles in radians (inDegrees=no); this reader expects degrees")
    labels = lines[end + 1].split()
    data = np.array([[float(v) for v in ln.split()] for ln in lines[end + 2:] if ln.strip()])
    if data.ndim != 2 or data.shape[1] != len(labels):
        raise ValueError(f"{path}: rows do not have the {len(labels)} columns of the header")
    return {name: data[:, j] for j, name in enumerate(labels)}


@dataclass(frozen=True)
class SteadyCycles:
    """The steady cycles of the real recording: crank angle (rad, unwrapped, whole cycles from
    one top dead centre to another) and the project's coordinates (rad) at the same samples."""

    time: np.ndarray
    theta: np.ndarray
    angles: dict[str, np.ndarray]
    cadence_rpm: np.ndarray      # mean cadence of each kept cycle
    rejected_rpm: np.ndarray     # mean cadence of the whole cycles left out
    crank_radius_m: float
    circle_rms_residual_m: float


def steady_cycles(folder: Path | None = None) -> SteadyCycles:
    """Read the real recording and keep its steady whole cycles (STEADY_CADENCE_TOLERANCE)."""
    folder = Path(folder) if folder else real_cyclist_dir()
    ik, loads = read_storage(folder / IK_FILE), read_storage(folder / LOADS_FILE)
    if ik["time"].shape != loads["time"].shape or not np.allclose(ik["time"], loads["time"]):
        raise ValueError(f"{folder}: {IK_FILE} and {LOADS_FILE} have different time columns")
    point = np.stack([loads[f"pointRight{a}"] for a in "XYZ"], 1)
    circle = fit_crank_circle(point)
    theta = circle.angle(point)
    tdc = whole_cycles(theta)
    t = ik["time"]
    rpm = 60.0 / np.diff(t[tdc])
    steady = np.zeros(rpm.size, bool)
    steady[1:-1] = ((np.abs(rpm[1:-1] / rpm[:-2] - 1.0) <= STEADY_CADENCE_TOLERANCE)
                    & (np.abs(rpm[1:-1] / rpm[2:] - 1.0) <= STEADY_CADENCE_TOLERANCE))
    keep = np.zeros(t.size, bool)
    for i in np.flatnonzero(steady):
        keep[tdc[i]:tdc[i + 1]] = True
    angles = {name: np.radians(sum(ik[c] for c in cols))[keep] for name, cols in COORDINATES.items()}
    return SteadyCycles(time=t[keep], theta=theta[keep], angles=angles, cadence_rpm=rpm[steady],
                        rejected_rpm=rpm[~steady], crank_radius_m=circle.radius,
                        circle_rms_residual_m=circle.rms_residual)


def fourier_design(theta, harmonics: int) -> np.ndarray:
    """Columns 1, cos theta, sin theta, ..., cos K theta, sin K theta."""
    theta = np.asarray(theta, dtype=float)
    cols = [np.ones_like(theta)]
    for k in range(1, harmonics + 1):
        cols += [np.cos(k * theta), np.sin(k * theta)]
    return np.stack(cols, -1)


@dataclass(frozen=True)
class FourierSeries:
    """q(theta) = a0 + sum_k (a_k cos k theta + b_k sin k theta); coefficients in rad."""

    coefficients: tuple[float, ...]   # a0, a1, b1, a2, b2, ...

    @property
    def harmonics(self) -> int:
        return (len(self.coefficients) - 1) // 2

    def __call__(self, theta):
        return fourier_design(theta, self.harmonics) @ np.asarray(self.coefficients)

    def extremes(self, n: int = 3600) -> tuple[float, float]:
        """(least, greatest) value over a cycle, rad."""
        q = self(np.linspace(0.0, 2 * math.pi, n, endpoint=False))
        return float(q.min()), float(q.max())


def fit_fourier(theta: np.ndarray, q: np.ndarray, harmonics: int = HARMONICS) -> FourierSeries:
    """Least-squares Fourier series of q (rad) in crank angle theta (rad)."""
    c = np.linalg.lstsq(fourier_design(theta, harmonics), q, rcond=None)[0]
    return FourierSeries(tuple(float(v) for v in c))


def cycle_mean(theta: np.ndarray, q: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Mean over whole cycles of q at the crank angles `grid` (rad in [0, 2 pi)), by linear
    interpolation within each cycle."""
    k = np.floor(theta / (2 * math.pi))
    curves = []
    for c in np.unique(k):
        sel = k == c
        if np.ptp(theta[sel]) < 1.9 * math.pi:  # a partial cycle at either end
            continue
        phase = theta[sel] - 2 * math.pi * c
        curves.append(np.interp(grid, phase, q[sel], period=2 * math.pi))
    return np.mean(curves, axis=0)


def load_measured(path: Path = DATA_FILE) -> dict[str, FourierSeries]:
    """The committed Fourier series of the real recording, by project coordinate."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: not found; run python -m pipelines.refit.lab_kinematics")
    data = json.loads(Path(path).read_text())
    return {name: FourierSeries(tuple(d["coefficients_rad"])) for name, d in data["series"].items()}


def unit_shape(series: FourierSeries):
    """The series rescaled to range 1 about its mid-range: (q - (max + min)/2) / (max - min),
    as a function of theta. Measured shape, without the measured cyclist's range."""
    lo, hi = series.extremes()
    c = np.asarray(series.coefficients, dtype=float).copy()
    c[0] -= 0.5 * (lo + hi)
    return FourierSeries(tuple(c / (hi - lo)))


#: crank-angle grid (rad) on which lab and recording are compared: 5-degree steps
COMPARISON_GRID = np.radians(np.arange(0.0, 360.0, 5.0))


def recording_curves(cycles: SteadyCycles, grid: np.ndarray = COMPARISON_GRID) -> dict[str, np.ndarray]:
    """Cycle-mean of each coordinate of the real recording (rad) on `grid`."""
    return {name: cycle_mean(cycles.theta, q, grid) for name, q in cycles.angles.items()}


def recording_spread(cycles: SteadyCycles, grid: np.ndarray = COMPARISON_GRID) -> dict[str, np.ndarray]:
    """Standard deviation over the steady cycles of each coordinate (rad) on `grid`."""
    k = np.floor(cycles.theta / (2 * math.pi))
    out = {}
    for name, q in cycles.angles.items():
        curves = [np.interp(grid, cycles.theta[k == c] - 2 * math.pi * c, q[k == c], period=2 * math.pi)
                  for c in np.unique(k)]
        out[name] = np.std(curves, axis=0, ddof=1)
    return out


def lab_curves(truth: "pd.DataFrame", grid: np.ndarray = COMPARISON_GRID) -> dict[str, np.ndarray]:
    """Cycle-mean (rad) on `grid` of the lab's truth coordinates (a trial's truth CSV), for the
    coordinates the recording has."""
    theta = truth["crank_angle_rad"].to_numpy()
    return {name: cycle_mean(theta, truth[f"{name}_rad"].to_numpy(), grid) for name in COORDINATES}


def shape_correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two curves on the same crank-angle grid: equal shape and phase
    give 1 whatever their mean and range."""
    return float(np.corrcoef(a, b)[0, 1])


def gasmed_lengthening_velocity(knee, ankle, cadence_rpm: float, theta) -> np.ndarray:
    """gasmed_r muscle-tendon lengthening velocity (m/s, reference-model path) at crank angles
    theta (rad) for knee flexion and ankle dorsiflexion given as functions of crank angle (rad)
    at a steady cadence: dl/dt = dl/dq . dq/dtheta . omega."""
    from model.muscle_paths import load_paths
    theta = np.asarray(theta, dtype=float)
    omega, h = 2 * math.pi * cadence_rpm / 60.0, 1e-5
    q = {"knee_flexion": knee(theta), "ankle_dorsiflexion": ankle(theta)}
    qdot = {n: omega * (f(theta + h) - f(theta - h)) / (2 * h)
            for n, f in (("knee_flexion", knee), ("ankle_dorsiflexion", ankle))}
    return np.asarray(load_paths()["gasmed_r"].lengthening_velocity(q, qdot), dtype=float)
