"""One pedalling trial from recording to collocation grid.

gap-fill and filter markers and forces -> inverse kinematics -> coordinate rates (cubic spline)
-> crank angle from the spindle markers -> pedal force in the lab -> inverse dynamics ->
muscle-tendon kinematics -> the most representative whole crank cycle -> the grid.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline

from model.leg import COORDINATES, forward_kinematics
from model.muscle_paths import load_paths
from pipelines.recordings.crank import CrankCircle, fit_crank_circle
from pipelines.recordings.markersets import MarkerSet
from pipelines.processing import pipeline_settings
from pipelines.processing.calibration import SubjectModel
from pipelines.processing.filtering import fill_gaps, lowpass
from pipelines.processing.inverse_dynamics import inverse_dynamics
from pipelines.processing.inverse_kinematics import inverse_kinematics, marker_errors
from pipelines.recordings import Recording

FORCE_CHANNELS = ("R_PEDAL_NORMAL", "R_PEDAL_RADIAL")
PATHS = ("gasmed_r", "tibant_r")
ANGLES = ("knee_flexion", "ankle_dorsiflexion")


class TrialError(ValueError):
    """A trial that cannot be processed; names the trial and what to do."""


def clean_markers(rec: Recording, cutoff: float = pipeline_settings.CUTOFF_HZ) -> Recording:
    """Gap-filled, low-pass filtered copy of a recording's markers."""
    from dataclasses import replace
    filled = fill_gaps(rec.markers)
    if np.isnan(filled).any():  # a gap at an end: filter what is there, leave the rest NaN
        ok = np.isfinite(filled).all(axis=(1, 2))
        out = np.full_like(filled, np.nan)
        out[ok] = lowpass(filled[ok], rec.marker_rate, cutoff)
        return replace(rec, markers=out)
    return replace(rec, markers=lowpass(filled, rec.marker_rate, cutoff))


def check_forces(rec: Recording, where: str) -> None:
    for ch in FORCE_CHANNELS:
        x = rec.analog(ch)
        if np.ptp(x) == 0.0:
            raise TrialError(f"{where}: force channel {ch} is constant ({x[0]:g} N throughout); "
                             "check the pedal amplifier and the channel's export")


@dataclass
class TrialKinematics:
    """A processed trial at the marker rate (all SI)."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    crank_angle: np.ndarray        # unwrapped, rad
    circle: CrankCircle
    force_on_foot: np.ndarray      # (n, 3) N, the pedal's force on the foot, lab frame
    spindle: np.ndarray            # (n, 3) m, model spindle centre (point of application)
    Q: np.ndarray                  # (n, 8) generalised forces
    marker_rms: np.ndarray         # (n,) m
    marker_rms_by_name: dict[str, float] = field(default_factory=dict)  # m, over the trial

    def mtu(self, model: SubjectModel) -> dict[str, np.ndarray]:
        paths = {k: v.scaled(model.mtu_scale) for k, v in load_paths().items() if k in PATHS}
        q = {"knee_flexion": self.q[:, 6], "ankle_dorsiflexion": self.q[:, 7]}
        qd = {"knee_flexion": self.qd[:, 6], "ankle_dorsiflexion": self.qd[:, 7]}
        out = {}
        for name, path in paths.items():
            out[f"{name}_length_m"] = path.length(q)
            out[f"{name}_velocity_m_s"] = path.lengthening_velocity(q, qd)
            for c in ANGLES:
                out[f"{name}_moment_arm_{c}_m"] = np.broadcast_to(path.moment_arm(c, q), self.time.shape).astype(float)
        return out


def force_in_lab(fn: np.ndarray, fr: np.ndarray, theta: np.ndarray, circle: CrankCircle) -> np.ndarray:
    """Force of the foot on the pedal in the lab from its crank-frame components."""
    e_r = np.sin(theta)[:, None] * circle.forward + np.cos(theta)[:, None] * circle.up
    e_t = np.cos(theta)[:, None] * circle.forward - np.sin(theta)[:, None] * circle.up
    return fn[:, None] * e_t + fr[:, None] * e_r


def process_recording(rec: Recording, model: SubjectModel, ms: MarkerSet, where: str,
                      clean: Recording | None = None) -> TrialKinematics:
    """The trial at the marker rate; `clean` is clean_markers(rec) if the caller has it."""
    check_forces(rec, where)
    clean = clean_markers(rec) if clean is None else clean
    q, err = inverse_kinematics(model, clean)
    per_marker = {n: float(np.sqrt(np.nanmean(e**2))) for n, e in marker_errors(model, clean, q).items()}
    t = clean.marker_time
    ok = np.isfinite(q).all(axis=1)
    spline = CubicSpline(t[ok], q[ok])
    q, qd, qdd = spline(t), spline(t, 1), spline(t, 2)
    spindle_m = np.mean([clean.marker(m) for m in ms.spindle], axis=0)
    good = np.isfinite(spindle_m).all(axis=1)
    circle = fit_crank_circle(spindle_m[good])
    theta_m = np.interp(t, t[good], circle.angle(spindle_m[good]))
    # forces: filtered at the markers' cut-off, then taken at the marker frames
    forces = lowpass(np.stack([rec.analog(c) for c in FORCE_CHANNELS], -1), rec.analog_rate)
    f = np.stack([np.interp(t, rec.analog_time, forces[:, i]) for i in range(2)], -1)
    on_foot = -force_in_lab(f[:, 0], f[:, 1], theta_m, circle)
    Q = inverse_dynamics(q, qd, qdd, model.leg, on_foot)
    return TrialKinematics(time=t, q=q, qd=qd, qdd=qdd, crank_angle=theta_m, circle=circle,
                           force_on_foot=on_foot, spindle=forward_kinematics(q, model.leg).spindle,
                           Q=Q, marker_rms=err, marker_rms_by_name=per_marker)


def whole_cycle_bounds(theta: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) times of each whole cycle, top dead centre to top dead centre."""
    k = np.floor(theta / (2 * np.pi))
    idx = np.flatnonzero(np.diff(k) > 0)
    spline = CubicSpline(t, theta)
    times = []
    for i in idx:  # linear first guess, then Newton on the spline the grid is sampled from
        target = 2 * np.pi * k[i + 1]
        tc = float(np.interp(target, theta[i:i + 2], t[i:i + 2]))
        for _ in range(4):
            tc -= (spline(tc) - target) / spline(tc, 1)
        times.append(tc)
    return list(zip(times[:-1], times[1:]))


def choose_cycle(tk: TrialKinematics, where: str) -> tuple[int, tuple[float, float]]:
    """The whole cycle closest to the trial's mean cycle in knee and ankle angle and crank
    torque (each normalised by its between-cycle s.d.): the most representative one."""
    cycles = whole_cycle_bounds(tk.crank_angle, tk.time)
    if not cycles:
        raise TrialError(f"{where}: no whole crank cycle (top dead centre to top dead centre); "
                         "record at least one full revolution")
    if len(cycles) == 1:
        return 0, cycles[0]
    u = np.linspace(0, 1, 101)
    torque = tk.circle.radius * np.einsum("ni,ni->n", -tk.force_on_foot,
                                          np.cos(tk.crank_angle)[:, None] * tk.circle.forward
                                          - np.sin(tk.crank_angle)[:, None] * tk.circle.up)
    series = [tk.q[:, 6], tk.q[:, 7], torque]
    curves = np.array([[np.interp(a + u * (b - a), tk.time, s) for s in series] for a, b in cycles])
    mean, sd = curves.mean(0), curves.std(0).mean(axis=1, keepdims=True) + 1e-12
    score = np.sqrt((((curves - mean) / sd) ** 2).mean(axis=(1, 2)))
    i = int(np.argmin(score))
    return i, cycles[i]


def grid_table(tk: TrialKinematics, model: SubjectModel, bounds: tuple[float, float],
               nodes: int = pipeline_settings.NODES) -> pd.DataFrame:
    """The cycle resampled at nodes + 1 equally spaced times from one top dead centre to the next."""
    t0, t1 = bounds
    tg = np.linspace(t0, t1, nodes + 1)
    cols: dict[str, np.ndarray] = {"time_s": tg - t0}

    def at(x):
        return CubicSpline(tk.time, x)(tg) if x.ndim == 1 else CubicSpline(tk.time, x, axis=0)(tg)

    theta = at(tk.crank_angle)
    # the cycle starts at a top dead centre (2 pi k): count angles from it
    cols["crank_angle_rad"] = theta - 2 * np.pi * np.round(theta[0] / (2 * np.pi))
    for arr, suffix in ((tk.q, ""), (tk.qd, "_dot"), (tk.qdd, "_ddot")):
        v = at(arr)
        for j, name in enumerate(COORDINATES):
            unit = ("m" if name.startswith("hip_t") else "rad") + {"": "", "_dot": "_s", "_ddot": "_s2"}[suffix]
            cols[f"{name}{suffix}_{unit}"] = v[:, j]
    f, sp, Q = at(tk.force_on_foot), at(tk.spindle), at(tk.Q)
    for i, ax in enumerate("xyz"):
        cols[f"pedal_force_on_foot_{ax}_N"] = f[:, i]
    for i, ax in enumerate("xyz"):
        cols[f"spindle_{ax}_m"] = sp[:, i]
    for j, name in enumerate(COORDINATES):
        cols[f"load_{name}_{'N' if name.startswith('hip_t') else 'Nm'}"] = Q[:, j]
    for k, v in tk.mtu(model).items():
        cols[k] = at(np.asarray(v))
    return pd.DataFrame(cols)


def label_warnings(condition, measured: dict[str, float], where: str) -> list[str]:
    """Warnings where a subject file's cadence or torque label (a Condition, or a Trial holding
    one, or None) disagrees with the measurement by more than settings.LABEL_TOLERANCE."""
    condition = getattr(condition, "condition", condition)
    if condition is None:
        return []
    out = []
    for key, label in (("cadence_rpm", condition.cadence_rpm), ("torque_nm", condition.torque_nm)):
        off = abs(measured[key] - label) / abs(label)
        if off > pipeline_settings.LABEL_TOLERANCE:
            out.append(f"{where}: measured {key} {measured[key]:.1f} disagrees with the subject "
                       f"file's label {label:g} by {100 * off:.0f} % (over {100 * pipeline_settings.LABEL_TOLERANCE:.0f} %); "
                       "check the label")
    return out
