"""Process every recording: `python -m pipelines.processing --raw data/raw --out data/processed`.

For each cyclist (a folder with `<id>_subject.json`): read and check the static and pedalling
trials, calibrate the leg model, then for each pedalling trial run inverse kinematics and
dynamics and muscle-tendon kinematics, choose the most representative whole crank cycle and
resample it to the collocation grid. Writes per cyclist `<id>_model.json` and per trial
`<id>_<condition>.csv` (the grid, SI units) and `.json` (what the optimal-control problem needs
besides); the isometric task (study 2.5) becomes `<id>_isometric.*` for the study's one cyclist.
A trial that fails is reported with its reason and the others go on. With `--truth`, compares
with the virtual lab's truth and writes `--validation` (CSV, one row per trial).
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from collections.abc import Collection
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.runtime.atomic import write_atomic, write_text_atomic
from pipelines.processing.outputs import Report, add_ankle_checks, write_trial
from pipelines.processing.pelvis import pelvis_columns
from pipelines.recordings.markersets import MarkerSet, load_marker_set
from pipelines.processing import plausibility
from pipelines.processing import pipeline_settings
from pipelines.processing.pipeline_settings import Options
from pipelines.processing.plausibility import Checks
from pipelines.processing.calibration import calibrate, save_model
from pipelines.processing.isometric import isometric_peak_force, isometric_trial
from pipelines.recordings.crank import crank_torque, cycle_cadence_and_torque
from pipelines.processing.trial import (FORCE_CHANNELS, TrialError, check_forces, choose_cycle,
                                        clean_markers, grid_table, label_warnings, process_recording)
from pipelines.recordings import RecordingError, read_recording, validate
from pipelines.recordings.recording import FORCE_UNITS
from pipelines.recordings.subject import read_subject
from pipelines.processing.summary import summary_lines  # noqa: F401 - its home was here


def _validate_against_truth(truth_dir: Path, sid: str, label: str, tk, bounds) -> dict:
    path = truth_dir / sid / f"{sid}_{label}.csv"
    tr = pd.read_csv(path)
    if len(tr) != len(tk.time) or not np.allclose(tr.time_s.to_numpy(), tk.time - tk.time[0], atol=1e-6):
        raise TrialError(f"{path}: the truth has {len(tr)} frames, the trial {len(tk.time)}: "
                         "they are not the same recording (is the trial listed under the wrong "
                         "condition?)")
    sel = (tk.time >= bounds[0]) & (tk.time <= bounds[1])
    rmse = lambda a, b: float(np.sqrt(np.mean((a - b) ** 2)))  # noqa: E731
    ankle_t, ankle_true = tk.Q[sel, 7], tr.load_ankle_dorsiflexion_Nm.to_numpy()[sel]
    r2 = float(np.corrcoef(ankle_t, ankle_true)[0, 1] ** 2)
    return {"cyclist": sid, "trial": label,
            "knee_angle_rmse_deg": math.degrees(rmse(tk.q[sel, 6], tr.knee_flexion_rad.to_numpy()[sel])),
            "ankle_angle_rmse_deg": math.degrees(rmse(tk.q[sel, 7], tr.ankle_dorsiflexion_rad.to_numpy()[sel])),
            "ankle_torque_rmse_nm": rmse(ankle_t, ankle_true), "ankle_torque_r2": r2,
            "knee_torque_rmse_nm": rmse(tk.Q[sel, 6], tr.load_knee_flexion_Nm.to_numpy()[sel]),
            "hip_flexion_rmse_deg": math.degrees(rmse(tk.q[sel, 3], tr.hip_flexion_rad.to_numpy()[sel])),
            "marker_rms_mm": float(1000 * tk.marker_rms[sel].mean())}


def _spindle(rec, ms: MarkerSet) -> np.ndarray:
    return np.mean([rec.marker(m) for m in ms.spindle], axis=0)


def _rotated(rec, R: np.ndarray):
    """The recording with its markers in the pipeline's frame (R: rows are the pipeline's axes
    in the recording's frame). Forces are in the crank's frame and need no rotation."""
    return replace(rec, markers=rec.markers @ R.T)


def _cluster_distances(markers: np.ndarray, names: list[str], labels: list[str]):
    """Median distance over frames between each pair of a cluster's markers, and the pairs."""
    idx = [labels.index(n) for n in names]
    pairs = [(i, j) for i in range(len(idx)) for j in range(i + 1, len(idx))]
    pts = markers[:, idx]
    d = np.asarray([np.nanmedian(np.linalg.norm(pts[:, i] - pts[:, j], axis=-1)) for i, j in pairs])
    return d, [(names[i], names[j]) for i, j in pairs]


def _static_clusters(ms: MarkerSet) -> list[str]:
    return [m.name for seg in ("thigh", "shank", "foot") for m in ms.on(seg) if m.static]


def _check_static(static, ms: MarkerSet, subject, checks: Checks) -> np.ndarray:
    """Static trial: marker units from its size, quiet standing; returns the recording's
    vertical (foot to thigh markers)."""
    labels = static.marker_labels
    thigh = [labels.index(m.name) for m in ms.on("thigh") if m.name in labels]
    foot = [labels.index(m.name) for m in ms.on("foot") if m.name in labels]
    checks.enforce(plausibility.check_static_size(static.markers, thigh, foot, subject.height, static.path))
    checks.enforce(plausibility.check_static_still(static.markers, labels, static.path))
    return plausibility.lab_up_from_static(static.markers, thigh, foot)


def _check_static_scale(static, recs: dict, ms: MarkerSet, checks: Checks) -> None:
    """The static trial in the pedalling trials' units (median of their cluster distances)."""
    names = _static_clusters(ms)
    d_static, _ = _cluster_distances(static.markers, names, static.marker_labels)
    d_trials = [_cluster_distances(r.markers, names, r.marker_labels)[0] for _, r in recs.values()]
    if d_trials:
        checks.enforce(plausibility.check_static_scale(d_static, np.nanmedian(d_trials, axis=0),
                                             f"{static.path} (against the pedalling trials)"))


def _measure(rec, ms: MarkerSet, up: np.ndarray) -> plausibility.CrankMeasurement:
    return plausibility.measure_crank(_spindle(rec, ms), rec.marker_time, up,
                            rec.analog(FORCE_CHANNELS[0]), rec.analog_time)


def _check_pedalling(rec, trial, subject, ms: MarkerSet, static, checks: Checks) -> None:
    """Every plausibility check of one pedalling trial in the pipeline's frame; raises
    Implausible (or TrialError) with the file named."""
    where = rec.path
    checks.enforce(plausibility.check_force_units([rec.analog_units[rec.analog_labels.index(c)] for c in FORCE_CHANNELS],
                                        FORCE_CHANNELS, FORCE_UNITS, where))
    check_forces(rec, where)
    m = _measure(rec, ms, plausibility.LAB_AXES["up"])
    checks.enforce(plausibility.check_crank_turns(m, where))
    checks.enforce(plausibility.check_lab_frame(plausibility.LAB_AXES["up"], m.forward, where))
    if ms.spindle_lateral and ms.spindle_medial:
        checks.enforce(plausibility.check_side(rec.marker(ms.spindle_lateral) - rec.marker(ms.spindle_medial),
                                     plausibility.LAB_AXES["lateral"], ms.side, where))
    checks.enforce(plausibility.check_crank_radius(m, subject.crank_length, where))
    c = trial.condition
    checks.enforce(plausibility.check_cadence(m, c.cadence_rpm, c.label, where))
    checks.enforce(plausibility.check_power(m, c.target_torque_nm, c.power_w, c.label, where))
    d_static, d_trial, pairs = [], [], []
    for seg in ("thigh", "shank", "foot"):   # pairs within each segment, judged together
        names = [x.name for x in ms.on(seg) if x.static]
        ds, p = _cluster_distances(static.markers, names, static.marker_labels)
        d_static.append(ds)
        d_trial.append(_cluster_distances(rec.markers, names, rec.marker_labels)[0])
        pairs += p
    checks.enforce(plausibility.check_clusters_rigid(np.concatenate(d_static), np.concatenate(d_trial), pairs, where))


def _lab_frame(static, recs: dict, ms: MarkerSet, subject, options: Options, checks: Checks,
               report: Report, sid: str):
    """The recording's frame, measured: up from the static trial, forward from the crank circles.
    Returns the rotation into the pipeline's frame (identity if it is already), or raises."""
    up = _check_static(static, ms, subject, checks)
    forwards = []
    for trial, rec in recs.values():
        try:
            m = _measure(rec, ms, up)
        except RecordingError:
            continue
        if np.all(np.isfinite(m.forward)) and m.span_m > 0:
            forwards.append(m.forward)
    if not forwards:
        return np.eye(3)
    forward = np.median(forwards, axis=0)
    finding = plausibility.check_lab_frame(up, forward, f"{sid}: {static.path} and the pedalling trials")
    if finding is None:
        return np.eye(3)
    R = plausibility.lab_frame_rotation(up, forward)
    if options.rotate_lab and R is not None:
        report.warnings.append(f"{sid}: {finding.measured}; recordings rotated into the pipeline's "
                               "frame (x forward, y up) as --rotate-lab asked")
        return R
    raise plausibility.Implausible(finding)


def _replace_output(stage: Path, target: Path, report: Report) -> None:
    """Put this run's output of one cyclist (in `stage`) in place of the last run's, as a
    whole: files of the last run that this run did not write (failed trials) are removed and
    listed in the report."""
    old = {p.name for p in target.glob("*")} if target.is_dir() else set()
    new = {p.name for p in stage.glob("*")}
    report.removed += [str(target / n) for n in sorted(old - new) if not n.startswith(".")]
    trash = target.with_name(f".{target.name}.old")
    if trash.exists():
        shutil.rmtree(trash)
    if target.exists():
        os.replace(target, trash)
    if new:
        os.replace(stage, target)
    else:
        shutil.rmtree(stage)
    if trash.exists():
        shutil.rmtree(trash)


def process_subject(folder: Path, out: Path, ms: MarkerSet, report: Report,
                    truth: Path | None = None, options: Options = Options(),
                    folder_named_by_id: bool = True, nodes: int = pipeline_settings.NODES) -> None:
    """Process one cyclist's folder into out/<id>/ on a grid of `nodes` intervals, replacing its
    earlier output as a whole.
    Failures are recorded in `report` (file named), never raised. In a --raw folder each
    cyclist's folder carries its id (`folder_named_by_id`), so a subject file copied from another
    cyclist is caught; a single named folder (the real cyclist of reference_data/) need not."""
    subject_file = next(folder.glob("*_subject.json"))
    try:
        subject = read_subject(subject_file)
    except (ValueError, FileNotFoundError) as exc:
        report.failed[folder.name] = str(exc)
        return
    if folder_named_by_id and subject.id != folder.name:
        report.failed[folder.name] = (f"{subject_file}: id {subject.id!r} is not the folder's "
                                      f"name {folder.name!r}; rename one of them")
        return
    sid = subject.id
    if subject.marker_set:
        try:
            ms = load_marker_set(subject.marker_set_path())
            if ms.side != "right":
                raise ValueError(f"marker set {ms.name}: side {ms.side!r}; the model is a right leg: "
                                 "mirror the recordings (z -> -z) and use a right-leg marker set")
        except (ValueError, FileNotFoundError) as exc:
            report.failed[f"{sid} (all trials)"] = f"{subject_file}: marker set: {exc}"
            return
    stage = out / f".{sid}.partial"
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir(parents=True)
    try:
        if subject.opensim_only:  # OpenSim route: IK + loads + scaled model, no static trial
            from pipelines.processing.opensim_cyclist import process_opensim_subject
            from pipelines.runtime.own_process import in_own_process
            report.merge(in_own_process(process_opensim_subject, subject, stage, nodes, options.allow))
        else:
            _process_subject(subject, subject_file, stage, ms, report, truth, options, nodes)
    except Exception as exc:  # noqa: BLE001 - one cyclist's fault never ends the run
        report.failed[f"{sid} (all trials)"] = f"{subject_file.parent}: unexpected {type(exc).__name__}: {exc}"
    finally:
        _replace_output(stage, out / sid, report)


def _process_subject(subject, subject_file: Path, out: Path, ms: MarkerSet, report: Report,
                     truth: Path | None, options: Options, nodes: int = pipeline_settings.NODES) -> None:
    t0 = time.perf_counter()
    sid = subject.id
    checks = Checks(options.allow)
    try:
        checks.enforce(*plausibility.check_subject_ranges(subject.values(), str(subject_file)))
        static_trial = subject.static
        if not subject.pedalling:
            raise ValueError(f"{subject_file}: no pedalling trial listed")
    except ValueError as exc:
        report.failed[f"{sid} (all trials)"] = str(exc)
        return
    recs, usable, cranks, ergometers = {}, [], {}, {}
    try:
        static = validate(read_recording(subject.trial_path(static_trial)),
                          ms.static_labels() + list(ms.spindle_axial))
        report.warnings += static.notes
    except RecordingError as exc:
        report.failed[f"{sid} (all trials)"] = f"static trial unusable: {exc}"
        return
    for trial in subject.pedalling:
        try:
            rec = read_recording(subject.trial_path(trial))
            if trial.ergometer is not None:  # no pedal markers: the spindle from the crank angle
                rec, cranks[trial.label], ergometers[trial.label] = _with_crank_spindle(
                    rec, trial, subject, ms, static)
                report.findings.append(cranks[trial.label].finding)
            elif ms.spindle_computed:
                raise RecordingError(rec.path, f"marker set {ms.name} computes the spindle from the "
                                     "crank angle, and the subject file names no ergometer file for "
                                     "this trial", "add the trial's 'ergometer' entry (file and channels)")
            rec = validate(rec, ms.labels, FORCE_CHANNELS)
            report.warnings += rec.notes
            recs[trial.label] = (trial, rec)
        except (RecordingError, plausibility.Implausible, ValueError) as exc:
            report.failed[f"{sid}_{trial.label}"] = str(exc)
    try:
        R = _lab_frame(static, recs, ms, subject, options, checks, report, sid)
        _check_static_scale(static, recs, ms, checks)
    except (plausibility.Implausible, RecordingError) as exc:
        report.failed[f"{sid} (all trials)"] = str(exc)
        return
    if not np.allclose(R, np.eye(3)):
        static = _rotated(static, R)
        recs = {k: (t, _rotated(r, R)) for k, (t, r) in recs.items()}
    cyclist_wide = len(checks.overridden)     # overrides so far concern every trial
    per_trial: dict[str, list] = {}
    for label, (trial, rec) in list(recs.items()):
        n0 = len(checks.overridden)
        try:
            _check_pedalling(rec, trial, subject, ms, static, checks)
            per_trial[label] = checks.overridden[n0:]
        except (plausibility.Implausible, TrialError, RecordingError) as exc:
            report.failed[f"{sid}_{label}"] = str(exc)
            del recs[label], checks.overridden[n0:]
    t0 = report.timed("read and check", t0)
    cleaned = {}  # label: clean_markers(rec), for the calibration and then the trial itself
    for label, (trial, rec) in recs.items():
        try:
            cleaned[label] = clean_markers(rec)
            usable.append(cleaned[label])
        except ValueError as exc:
            report.failed[f"{sid}_{label}"] = f"{rec.path}: {exc}"
    t0 = report.timed("filter", t0)
    try:
        model = calibrate(subject, clean_markers(static), usable, ms)
        n0 = len(checks.overridden)
        checks.enforce(*plausibility.check_segment_lengths(
            {"thigh": float(np.linalg.norm(model.leg.knee)), "shank": float(np.linalg.norm(model.leg.ankle))},
            subject.height, f"{sid}: calibration from {static.path}"))
        if not all(np.all(np.isfinite(v)) for v in (model.leg.knee, model.leg.ankle, model.leg.spindle)):
            raise ValueError("the calibrated joint centres are not finite")
    except (ValueError, np.linalg.LinAlgError) as exc:
        report.failed[f"{sid} (all trials)"] = f"calibration failed: {exc}"
        for label in recs:
            report.failed.setdefault(f"{sid}_{label}", "not processed: the cyclist's calibration failed")
        return
    cyclist_findings = checks.overridden[:cyclist_wide] + checks.overridden[n0:]
    save_model(model, out / f"{sid}_model.json")
    t0 = report.timed("calibrate", t0)
    for label, (trial, rec) in recs.items():
        name = f"{sid}_{label}"
        n_overridden = len(checks.overridden)
        try:
            t0 = _write_pedalling_trial(out, name, trial, rec, cleaned.get(label), model, subject, ms, static, R,
                                        cyclist_findings + per_trial[label], checks, report, truth, nodes,
                                        (cranks.get(label), ergometers.get(label)), t0)
            report.processed.append(name)
        except (plausibility.Implausible, TrialError, ValueError, np.linalg.LinAlgError) as exc:
            report.failed[name] = str(exc)
            del checks.overridden[n_overridden:]
    if sid == pipeline_settings.ISOMETRIC_CYCLIST:
        _write_isometric_trial(out, sid, model, static, ms, report, nodes)
        report.timed("isometric", t0)
    for f in checks.overridden:
        report.warnings.append(f"{sid}: check {f.check} overridden (--allow {f.check}): {f.message}")


def _write_pedalling_trial(out: Path, name: str, trial, rec, cleaned, model, subject, ms: MarkerSet, static,
                           R: np.ndarray, findings: list, checks: Checks, report: Report, truth: Path | None,
                           nodes: int, ergometer: tuple, t0: float) -> float:
    """One pedalling trial of a calibrated cyclist: inverse kinematics and dynamics, its checks,
    the simulated cycle's grid and metadata (with the ergometer's outputs and EMG where it has an
    ergometer file), written. Returns the time for the next stage's timing; raises what
    `_process_subject` reports as the trial's failure."""
    sid, label = subject.id, trial.label
    n_overridden = len(checks.overridden)
    tk = process_recording(rec, model, ms, rec.path, cleaned)
    checks.enforce(plausibility.check_ik_residual(tk.marker_rms_by_name, rec.path),
                   plausibility.check_joint_angles({"hip_flexion": tk.q[:, 3], "knee_flexion": tk.q[:, 6],
                                          "ankle_dorsiflexion": tk.q[:, 7]}, rec.path, unit="rad"),
                   plausibility.check_pedal_load(tk.force_on_foot, subject.mass, rec.path))
    t0 = report.timed("IK + ID", t0)
    index, bounds = choose_cycle(tk, rec.path)
    grid = grid_table(tk, model, bounds, nodes)
    grid = grid.assign(**pelvis_columns(static, cleaned if cleaned is not None else rec, ms,
                                        bounds[0] + grid.time_s.to_numpy()))
    c = trial.condition
    # measured, and checked against the label (the right pedal's torque twice over: the
    # conditions are whole-crank torques, the lab records one pedal)
    measured = cycle_cadence_and_torque(
        tk.time, 2 * crank_torque(tk.force_on_foot, tk.spindle, tk.circle), bounds)
    warnings = label_warnings(c, measured, name)
    report.warnings += warnings
    meta = {"subject": sid, "trial": label, "task": "pedalling", "source": str(rec.path),
            "cadence_rpm": c.cadence_rpm, "torque_nm": c.torque_nm, "power_w": c.power_w,
            "cycle_index": index, "cycle_start_s": bounds[0], "cycle_end_s": bounds[1],
            "duration_s": bounds[1] - bounds[0], "nodes": nodes,
            "crank_length_m": float(tk.circle.radius),
            "pedal_distance_m": 2 * math.pi * float(tk.circle.radius),
            "model_mass_kg": model.mass, "mtu_scale": model.mtu_scale,
            "model_file": f"{sid}_model.json", "study_condition": trial.in_study,
            **{f"measured_{k}": v for k, v in measured.items()}, "warnings": warnings,
            "lab_frame_rotation": R.tolist(),
            "checks_overridden": [f"{f.check}: {f.message}" for f in findings + checks.overridden[n_overridden:]]}
    if ergometer[0] is not None:
        meta |= _ergometer_outputs(out, name, tk, bounds, *ergometer)
        left_out = [c["warning"] for c in meta.get("emg", {}).get("left_out", {}).values()]
        report.warnings += left_out
        meta["warnings"] = warnings + left_out
    meta = add_ankle_checks(meta, grid, out / f"{name}.csv")
    if truth and (truth / sid / f"{name}.csv").is_file():
        report.validation.append(_validate_against_truth(truth, sid, label, tk, bounds))
    write_trial(out, name, grid, meta)
    return report.timed("cycle + write", t0)


def _write_isometric_trial(out: Path, sid: str, model, static, ms: MarkerSet, report: Report, nodes: int) -> None:
    """The isometric task of the cyclist, in its calibrated model's static posture, written; a
    failure is reported, not raised."""
    try:
        tk = isometric_trial(model, _static_hip(model, static, ms), nodes)
        grid = grid_table(tk, model, (0.0, pipeline_settings.ISOMETRIC_DURATION_S), nodes)
        meta = {"subject": sid, "trial": "isometric", "task": "isometric",
                "duration_s": pipeline_settings.ISOMETRIC_DURATION_S, "nodes": nodes,
                "peak_external_force_n": isometric_peak_force(model), "pedal_distance_m": 0.0,
                "model_mass_kg": model.mass, "mtu_scale": model.mtu_scale,
                "model_file": f"{sid}_model.json"}
        if not np.isfinite(grid.select_dtypes("number").to_numpy()).all():
            raise ValueError("the isometric task has non-finite values")
        write_trial(out, f"{sid}_isometric", grid, meta)
        report.processed.append(f"{sid}_isometric")
    except (ValueError, np.linalg.LinAlgError) as exc:
        report.failed[f"{sid}_isometric"] = f"{sid}_model.json: isometric task failed: {exc}"


def _with_crank_spindle(rec, trial, subject, ms: MarkerSet, static):
    """A trial without pedal markers and its ergometer file: the recording with the spindle
    computed from the crank angle and the pipeline's force channels (crank_from_angle), the fit,
    and the ergometer read."""
    from pipelines.processing.crank_from_angle import crank_from_angle
    from pipelines.recordings.ergometer import read_ergometer
    if not ms.spindle_computed:
        raise RecordingError(rec.path, f"the subject file names an ergometer file, and marker set "
                             f"{ms.name} has no computed spindle marker", "use a marker set whose "
                             "spindle marker is 'computed = true' (e.g. sit_stand.toml)")
    validate(rec, ms.recorded)
    erg = read_ergometer(subject.folder / trial.ergometer.file, trial.ergometer)
    crank = crank_from_angle(rec, erg, static, ms, subject.crank_length, rec.path)
    return crank.recording, crank, erg


def _ergometer_outputs(out: Path, name: str, tk, bounds, crank, erg) -> dict:
    """The ergometer route's entries of a trial's metadata, and its EMG envelopes over the trial's
    whole cycles (emg/<name>.csv beside the grid, pipelines.processing.emg.cycle_envelopes) of
    the channels that carry a muscle's signal; the others, and why, under "emg"'s "left_out"
    (every channel's check values under "checks")."""
    from scipy.interpolate import CubicSpline
    from pipelines.processing.emg import cycle_envelopes
    from pipelines.processing.emg_checks import screen_channels
    from pipelines.processing.trial import whole_cycle_bounds
    # what reading the files noted (the route's own note is crank.summary(), in numbers)
    reading = [n for n in crank.recording.notes if n not in crank.notes] + list(erg.notes)
    meta = {"crank_from_angle": crank.summary(), "ergometer_file": erg.path, "reading_notes": reading,
            "crank_from_angle_file": f"crank/{name}.csv"}
    # the foot markers and the computed spindle, to look at the fit against (pipelines.figures.emg_figure)
    rec = crank.recording
    cols = {"time_s": rec.marker_time}
    for m in (*crank.foot_markers, *crank.spindle_markers[:1]):
        for i, ax in enumerate("xyz"):
            cols[f"{m}_{ax}_m"] = rec.marker(m)[:, i]
    table = pd.DataFrame(cols)
    write_atomic(out / "crank" / f"{name}.csv", lambda p: table.to_csv(p, index=False, float_format="%.6g"))
    if erg.emg:
        # a channel that carries no muscle's signal is left out, and says why (emg_checks)
        kept, left_out, checks = screen_channels(erg.emg, erg.muscles, erg.path)
        meta["emg"] = {"muscles": {c: m for c, m in erg.muscles.items() if c in kept},
                       "left_out": left_out, "checks": checks}
        if kept:
            cycles = whole_cycle_bounds(tk.crank_angle, tk.time)
            chosen = int(np.argmin([abs(a - bounds[0]) for a, _ in cycles]))
            table, scale = cycle_envelopes(kept, crank.fit.offset_s, cycles, chosen,
                                           CubicSpline(tk.time, tk.crank_angle))
            write_atomic(out / "emg" / f"{name}.csv", lambda p: table.to_csv(p, index=False, float_format="%.6g"))
            meta["emg"] |= {"file": f"emg/{name}.csv", "normalisation_v": scale,
                            "cycles": len(cycles), "simulated_cycle": chosen,
                            "normalisation": "each channel divided by the peak of its mean envelope over "
                                             "the trial's whole cycles"}
    return meta


def _static_hip(model, static, ms) -> np.ndarray:
    """Hip centre in the static trial (frames there are the lab's, so: thigh markers' static
    positions less their positions in the thigh frame)."""
    names = [n for n, (s, _) in model.markers.items() if s == "thigh" and n in static.marker_labels]
    return np.mean([np.nanmean(static.marker(n), axis=0) - np.asarray(model.markers[n][1])
                    for n in names], axis=0)


def process_all(raw: Path, out: Path, truth: Path | None = None,
                marker_set: Path | None = None, options: Options = Options(),
                nodes: int = pipeline_settings.NODES, cyclists: Collection[str] | None = None) -> Report:
    """Process every cyclist folder of `raw` (or only the folders named in `cyclists`) into
    `out`, each trial's cycle on `nodes` + 1 grid points (settings.NODES by default)."""
    if int(nodes) != nodes or nodes < 2:
        raise ValueError(f"nodes = {nodes!r}: give a whole number of grid intervals, at least 2")
    ms = load_marker_set(marker_set) if marker_set else load_marker_set()
    if ms.side != "right":
        raise ValueError(f"marker set {ms.name}: side {ms.side!r}; the model is a right leg: "
                         "mirror the recordings (z -> -z) and use a right-leg marker set")
    Checks(options.allow)  # unknown --allow names are an error before anything runs
    report = Report()
    folders = sorted(p.parent for p in raw.glob("*/*_subject.json"))
    if cyclists is not None:
        missing = set(cyclists) - {f.name for f in folders}
        if missing:
            raise FileNotFoundError(f"{raw}: no folders of the cyclists {', '.join(sorted(missing))}")
        folders = [f for f in folders if f.name in cyclists]
    if not folders:
        raise FileNotFoundError(f"{raw}: no cyclist folders with a *_subject.json; run the "
                                "virtual lab (python -m pipelines.virtual_lab) or point --raw "
                                "at your recordings (docs/virtual-lab.md)")
    for folder in folders:
        process_subject(folder, out, ms, report, truth, options, nodes=int(nodes))
    write_text_atomic(out / "processing_report.json", report.to_json())
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.processing", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--raw", type=Path, default=Path("data/raw"))
    ap.add_argument("--out", type=Path, default=Path("data/processed"))
    ap.add_argument("--truth", type=Path, default=None, help="virtual lab truth (validation only)")
    ap.add_argument("--validation", type=Path, default=Path("paper/results/pipeline_validation.csv"))
    ap.add_argument("--marker-set", type=Path, default=None, help="marker-set TOML file")
    ap.add_argument("--allow", action="append", default=[], metavar="CHECK",
                    choices=plausibility.OVERRIDABLE,
                    help="override a plausibility check on purpose (repeatable; the report lists "
                    f"it): {', '.join(plausibility.OVERRIDABLE)}")
    ap.add_argument("--rotate-lab", action="store_true",
                    help="rotate recordings whose lab frame is not x forward / y up into it "
                    "(measured from the static trial and the crank; the report says so)")
    ap.add_argument("--nodes", type=int, default=pipeline_settings.NODES,
                    help=f"grid intervals of each trial's cycle (default {pipeline_settings.NODES}, the study's)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        report = process_all(args.raw, args.out, args.truth, args.marker_set,
                             Options(frozenset(args.allow), args.rotate_lab), nodes=args.nodes)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"processed {len(report.processed)} trials into {args.out} "
          f"in {time.perf_counter() - t0:.2f} s")
    for stage, s in report.seconds.items():
        print(f"  {stage:<16s} {s:7.3f} s")
    if report.validation:
        v = pd.DataFrame(report.validation)
        write_atomic(args.validation, lambda p: v.to_csv(p, index=False, float_format="%.4f"))
        print(f"validation against the truth -> {args.validation}")
        print(v.drop(columns=["cyclist"]).describe().loc[["mean", "max"]].round(3).to_string())
    print_findings(report)
    for path in report.removed:
        print(f"removed stale {path} (not produced by this run)", file=sys.stderr)
    for name, why in report.failed.items():
        print(f"FAILED {name}: {why}", file=sys.stderr)
    return 1 if report.failed else 0


def print_findings(report: Report) -> None:
    """What the data decided (on stdout: it asks nothing of the user), then each warning (on
    stderr, WARNING: a user must look at it)."""
    for f in report.findings:
        print(f"  found: {f}")
    for w in report.warnings:
        print(f"WARNING {w}", file=sys.stderr)


def process_cyclist_folders(folders: list[Path], out: Path, options: Options = Options()) -> Report:
    """Process cyclists' folders one after the other (the real cyclists beside the cohort); one
    Report of them all."""
    report = Report()
    for folder in folders:
        report.merge(process_cyclist_folder(folder, out, options))
    return report


def process_cyclist_folder(folder: Path, out: Path, options: Options = Options()) -> Report:
    """Process one cyclist's folder (the real cyclist beside the virtual cohort); the Report."""
    report = Report()
    process_subject(Path(folder), out, load_marker_set(), report, options=options, folder_named_by_id=False)
    print_findings(report)
    for name, why in report.failed.items():
        print(f"FAILED {name}: {why}", file=sys.stderr)
    return report


if __name__ == "__main__":
    sys.exit(main())
