"""Record one cyclist's session: a static trial and the six pedalling conditions.

For each trial the lab builds the movement (kinematics.py), observes the markers (markers.py),
measures the pedal forces (pedal_forces.py), writes one C3D file, and keeps its own truth
(coordinates, crank and pedal angles, net joint loads from dynamics.py) apart, for tests and the
validation report only.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from model.leg import COORDINATES, Poses, forward_kinematics
from pipelines.runtime.atomic import write_atomic, write_text_atomic
from pipelines.recordings.conditions import CONDITIONS, Condition
from pipelines.recordings.markersets import MarkerSet
from pipelines.recordings import Recording, write_recording
from pipelines.recordings.subject import Subject, Trial, write_subject
from pipelines.virtual_lab import world
from pipelines.virtual_lab.cohort import Cyclist
from pipelines.virtual_lab.dynamics import generalised_forces
from pipelines.virtual_lab.kinematics import (CrankMotion, Sway, ankle_pattern, close_the_loop_posed,
                                              pedal_angle, pedal_angle_of, random_sway, spindle_on_crank)
from pipelines.virtual_lab.markers import observe, place_markers
from pipelines.virtual_lab.pedal_forces import (PedalProfile, cyclist_profile,
                                                pedal_to_crank)

ANALOG_LABELS = ["R_PEDAL_NORMAL", "R_PEDAL_RADIAL"]
ANALOG_DESCRIPTIONS = [
    "force of the foot on the right pedal, normal to the crank arm, positive driving the crank",
    "force of the foot on the right pedal, along the crank arm, positive outwards",
]
TRUTH_FLOAT = "%.10g"


@dataclass(frozen=True)
class PedallingTrial:
    """Everything that defines one pedalling trial's movement and forces."""

    cyclist: Cyclist
    condition: Condition
    crank: CrankMotion
    sway: Sway
    profile: PedalProfile
    force_scale: float
    modulation_values: tuple[float, ...]
    n_frames: int

    @property
    def crank_centre(self) -> np.ndarray:
        return np.asarray(world.CRANK_CENTRE)

    def coordinates(self, t: np.ndarray) -> np.ndarray:
        return self.posed(t)[0]

    def posed(self, t: np.ndarray) -> tuple[np.ndarray, Poses]:
        """Coordinates (n, 8) at times t and the leg's poses at them (close_the_loop_posed)."""
        c = self.cyclist
        theta = self.crank.angle(t)
        sway = self.sway.at(theta)
        hip = self.crank_centre + np.array(c.hip_offset) + np.array([0, 0, world.PEDAL_LATERAL_M]) + sway[:, :3]
        spindle = spindle_on_crank(theta, self.crank_centre, c.crank_length, world.PEDAL_LATERAL_M)
        mid, range_ = c.ankle_at(self.condition.cadence_rpm)
        return close_the_loop_posed(hip, sway[:, 3], ankle_pattern(theta, mid, range_, c.ankle_phase),
                                    spindle, c.leg)

    def cycles_from_start(self, t: np.ndarray) -> np.ndarray:
        return (self.crank.angle(t) - self.crank.angle(0.0)) / (2 * math.pi)

    def modulation(self, t: np.ndarray) -> np.ndarray:
        k = np.arange(-1, len(self.modulation_values) - 1) + 0.5
        return np.interp(self.cycles_from_start(t), k, self.modulation_values)

    def pedal_forces(self, t: np.ndarray, q: np.ndarray | None = None,
                     poses: Poses | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free (normal-to-crank, radial) force of the foot on the pedal at times t, N;
        from the coordinates q at t and their poses (forward_kinematics of q) if given."""
        if q is None:
            q, poses = self.posed(t)
        theta = self.crank.angle(t)
        n, tang = self.profile(theta)
        angle = pedal_angle(q, self.cyclist.leg) if poses is None else pedal_angle_of(poses)
        fn, fr = pedal_to_crank(n, tang, angle, theta)
        s = self.force_scale * self.modulation(t)
        return s * fn, s * fr


def force_in_ground(f_normal, f_radial, theta) -> np.ndarray:
    """(n, 3) force of the foot on the pedal in ground from its crank-frame components."""
    e_t = np.stack([np.cos(theta), -np.sin(theta), np.zeros_like(theta)], -1)
    e_r = np.stack([np.sin(theta), np.cos(theta), np.zeros_like(theta)], -1)
    return f_normal[:, None] * e_t + f_radial[:, None] * e_r


def design_trial(c: Cyclist, cond: Condition, profile: PedalProfile,
                 rng: np.random.Generator) -> tuple[PedallingTrial, tuple[np.ndarray, Poses]]:
    """The trial, its force scale set so that the right leg delivers half the condition's mean
    power, and the leg's coordinates and poses at the analog samples (`PedallingTrial.posed`),
    which its recording reuses: closing the loop at the analog rate is most of the lab's time."""
    omega = cond.omega
    delta = world.CADENCE_FLUCTUATION["high_torque" if cond.torque_nm > world.HIGH_TORQUE_NM else "low_torque"]
    # speed peaks just after each leg's downstroke (crank at about 135 and 315 degrees)
    theta0 = float(rng.uniform(0, 2 * math.pi))
    phase = math.pi / 2 - 2 * (math.radians(135.0) - theta0)
    crank = CrankMotion(omega=omega, theta0=theta0, delta=delta, phase=phase)
    duration = (world.CYCLES_PER_TRIAL + float(rng.uniform(0.3, 0.7))) * 2 * math.pi / omega
    n_frames = int(math.ceil(duration * world.MARKER_RATE_HZ))
    mod = 1.0 + world.FORCE_CYCLE_SD * rng.standard_normal(world.CYCLES_PER_TRIAL + 3)
    trial = PedallingTrial(c, cond, crank, random_sway(rng), profile, 1.0, tuple(mod), n_frames)
    # scale: the right leg delivers half the condition's mean power over the whole cycles
    t = _analog_times(n_frames)
    posed = trial.posed(t)
    cyc = trial.cycles_from_start(t)
    whole = cyc < np.floor(cyc[-1])
    fn, _ = trial.pedal_forces(t, *posed)
    power_right = np.mean(fn[whole] * c.crank_length * crank.velocity(t[whole]))
    scale = 0.5 * cond.power_w / power_right
    return PedallingTrial(c, cond, crank, trial.sway, profile, scale, tuple(mod), n_frames), posed


def _analog_times(n_frames: int) -> np.ndarray:
    """The analog samples' times over a trial of `n_frames` marker frames, s."""
    return np.arange(n_frames * int(world.ANALOG_RATE_HZ / world.MARKER_RATE_HZ)) / world.ANALOG_RATE_HZ


def _truth_frame(t, q, extra: dict[str, np.ndarray]) -> pd.DataFrame:
    cols = {"time_s": t}
    for j, name in enumerate(COORDINATES):
        unit = "m" if name.startswith("hip_t") else "rad"
        cols[f"{name}_{unit}"] = q[:, j]
    cols.update(extra)
    return pd.DataFrame(cols)


def record_static(c: Cyclist, marker_set: MarkerSet, local: dict, rng: np.random.Generator) -> tuple[Recording, pd.DataFrame]:
    """Standing in the model's neutral pose (every joint angle zero), facing +x, pedals off."""
    n = int(round(world.STATIC_DURATION_S * world.MARKER_RATE_HZ))
    q = np.zeros((n, len(COORDINATES)))
    ankle_y = c.ankle_height + world.SHOE_SOLE_M
    q[:, :3] = (1.5, ankle_y + c.leg.shank_length + c.leg.thigh_length, world.HIP_LATERAL_M)
    labels = marker_set.static_labels()
    markers = observe(forward_kinematics(q, c.leg), marker_set, local, rng, labels, gaps=False)
    n_a = n * int(world.ANALOG_RATE_HZ / world.MARKER_RATE_HZ)
    analogs = world.FORCE_NOISE_N * rng.standard_normal((n_a, 2))
    rec = Recording(path="", marker_labels=labels, marker_rate=world.MARKER_RATE_HZ, markers=markers,
                    analog_labels=ANALOG_LABELS, analog_rate=world.ANALOG_RATE_HZ, analogs=analogs,
                    analog_units=["N", "N"], analog_descriptions=ANALOG_DESCRIPTIONS, subject=c.id)
    return rec, _truth_frame(np.arange(n) / world.MARKER_RATE_HZ, q, {})


def record_pedalling(trial: PedallingTrial, analog_posed: tuple[np.ndarray, Poses],
                     marker_set: MarkerSet, local: dict,
                     rng: np.random.Generator) -> tuple[Recording, pd.DataFrame]:
    """The trial's recording and truth; `analog_posed`: its coordinates and poses at the analog
    samples, as design_trial returned them."""
    c = trial.cyclist
    t = np.arange(trial.n_frames) / world.MARKER_RATE_HZ
    q, poses = trial.posed(t)  # poses: forward_kinematics(q, c.leg), computed once
    markers = observe(poses, marker_set, local, rng, marker_set.labels, gaps=True)
    t_a = _analog_times(trial.n_frames)
    fn, fr = trial.pedal_forces(t_a, *analog_posed)
    analogs = np.stack([fn, fr], -1) + world.FORCE_NOISE_N * rng.standard_normal((t_a.size, 2))
    rec = Recording(path="", marker_labels=marker_set.labels, marker_rate=world.MARKER_RATE_HZ,
                    markers=markers, analog_labels=ANALOG_LABELS, analog_rate=world.ANALOG_RATE_HZ,
                    analogs=analogs, analog_units=["N", "N"],
                    analog_descriptions=ANALOG_DESCRIPTIONS, subject=c.id)
    # truth at the marker frames
    theta = trial.crank.angle(t)
    fn_m, fr_m = trial.pedal_forces(t, q, poses)
    on_foot = -force_in_ground(fn_m, fr_m, theta)
    Q = generalised_forces(trial.coordinates, t, c.leg, on_foot)
    extra = {"crank_angle_rad": theta, "crank_velocity_rad_s": trial.crank.velocity(t),
             "pedal_angle_rad": pedal_angle_of(poses),
             "spindle_x_m": poses.spindle[:, 0], "spindle_y_m": poses.spindle[:, 1],
             "spindle_z_m": poses.spindle[:, 2],
             "pedal_force_normal_N": fn_m, "pedal_force_radial_N": fr_m}
    for j, name in enumerate(COORDINATES):
        extra[f"load_{name}_{'N' if name.startswith('hip_t') else 'Nm'}"] = Q[:, j]
    return rec, _truth_frame(t, q, extra)


def _write_truth_csv(df: pd.DataFrame, path: Path) -> None:
    """The truth as CSV, TRUTH_FLOAT per value: the bytes pandas' to_csv writes, formatted a
    row at a time (pandas formats value by value, a tenth of the lab's time)."""
    values = df.to_numpy(dtype=float)
    if np.isnan(values).any():  # pandas writes a NaN as an empty field
        write_atomic(path, lambda p: df.to_csv(p, index=False, float_format=TRUTH_FLOAT))
        return
    row = ",".join([TRUTH_FLOAT] * values.shape[1])
    write_text_atomic(path, "\n".join([",".join(df.columns), *(row % tuple(r) for r in values.tolist()), ""]))


def record_session(index: int, c: Cyclist, marker_set: MarkerSet, kautz: dict, seed: int,
                   raw_dir: Path, truth_dir: Path) -> Subject:
    """Write this cyclist's C3D files and subject file under raw_dir/<id>, truth under
    truth_dir/<id>. Every random draw comes from SeedSequence([seed, index, trial])."""
    def rng(k: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([seed, index, k]))

    raw, truth = raw_dir / c.id, truth_dir / c.id
    local = place_markers(c, marker_set, rng(0))
    trials = [Trial(file=f"{c.id}_static.c3d", type="static")]
    rec, df = record_static(c, marker_set, local, rng(1))
    write_recording(rec, raw / trials[0].file)
    _write_truth_csv(df, truth / f"{c.id}_static.csv")
    design = {}
    for k, cond in enumerate(CONDITIONS, start=2):
        group = world.KAUTZ_GROUP["high" if cond.torque_nm > world.HIGH_TORQUE_NM else "low"]
        r = rng(k)
        profile = cyclist_profile(r, group, kautz)
        trial, analog_posed = design_trial(c, cond, profile, r)
        rec, df = record_pedalling(trial, analog_posed, marker_set, local, r)
        name = f"{c.id}_{cond.label}"
        trials.append(Trial(file=f"{name}.c3d", type="pedalling", condition=cond))
        write_recording(rec, raw / f"{name}.c3d")
        _write_truth_csv(df, truth / f"{name}.csv")
        design[cond.label] = {"force_scale": trial.force_scale, "theta0_rad": trial.crank.theta0,
                              "cadence_fluctuation": trial.crank.delta, "kautz_group": group}
    subject = Subject(id=c.id, sex=c.sex, height=c.height, mass=c.mass,
                      crank_length=c.crank_length, knee_width=c.knee_width,
                      ankle_width=c.ankle_width, trials=tuple(trials), folder=raw)
    write_subject(subject, raw / f"{c.id}_subject.json")
    cyclist = asdict(c)
    for name, default in (("ankle_phase", world.ANKLE_PHASE), ("ankle_range_slope", world.ANKLE_RANGE_SLOPE),
                          ("ankle_mid_slope", world.ANKLE_MID_SLOPE)):
        if cyclist[name] == default:  # the default lab's truth as it was before these settings
            del cyclist[name]
    meta = {"seed": seed, "cyclist": _jsonable(cyclist),
            "crank_centre_m": list(world.CRANK_CENTRE), "pedal_lateral_m": world.PEDAL_LATERAL_M,
            "markers_local_m": {k: [float(x) for x in v] for k, v in local.items()},
            "trials": design}
    write_text_atomic(truth / f"{c.id}_truth.json", json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return subject


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x
