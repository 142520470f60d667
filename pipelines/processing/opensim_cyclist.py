"""Processing of a cyclist whose trials come processed in OpenSim (the OpenSim route,
pipelines.processing.opensim_route): the same outputs as the C3D route (`<id>_model.json`, and
per trial `<id>_<label>.csv` + `.json`), so nothing downstream knows where a trial came from."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from pipelines.processing import pipeline_settings
from pipelines.processing.calibration import save_model
from pipelines.processing.outputs import Report, add_ankle_checks, write_trial
from pipelines.processing.trial import TrialError, grid_table
from pipelines.recordings import RecordingError
from pipelines.recordings.checks import Checks
from pipelines.recordings.subject import Subject


def trial_meta(subject: Subject, trial, route, index: int, bounds, measured: dict,
               nodes: int = pipeline_settings.NODES) -> dict:
    tk, model = route.tk, route.model
    return {"subject": subject.id, "trial": trial.label, "task": "pedalling", "route": "opensim",
            "source": ", ".join(route.info["source_files"]), **measured,
            "study_condition": False,
            "cadence_label_rpm": trial.condition.cadence_rpm if trial.condition else None,
            "torque_label_nm": trial.condition.torque_nm if trial.condition else None,
            "cycle_index": index, "cycle_start_s": bounds[0], "cycle_end_s": bounds[1],
            "duration_s": bounds[1] - bounds[0], "nodes": nodes,
            "crank_length_m": float(tk.circle.radius),
            "pedal_distance_m": 2 * np.pi * float(tk.circle.radius),
            "model_mass_kg": model.mass, "mtu_scale": model.mtu_scale,
            "model_file": f"{subject.id}_model.json", "opensim_route": route.info,
            **({"pelvis_tilt_rad": route.info["pelvis_tilt_rad"]} if "pelvis_tilt_rad" in route.info else {})}


def process_opensim_subject(subject: Subject, out: Path, nodes: int = pipeline_settings.NODES,
                            allow: frozenset[str] = frozenset()) -> Report:
    """Every trial of an OpenSim-route cyclist, written into `out` (the cyclist's folder); what
    was processed and what failed, in a Report. The leg model comes from the first trial's
    scaled model (`<id>_model.json`); a trial with another model file is refused (one cyclist,
    one model). `allow`: plausibility checks overridden on purpose (--allow), each recorded in
    the trial's JSON and the report. It imports OpenSim, whose bundled libcasadi clashes with
    casadi's, so processing runs it in a process of its own (pipelines.runtime.own_process)."""
    report = Report()
    from pipelines.processing.opensim_route import (choose_steady_cycle, id_agreement,
                                                    label_warnings, measured_condition,
                                                    opensim_id_tool, process_opensim_trial)
    sid = subject.id
    models = {t.model for t in subject.pedalling}
    if len(models) > 1:
        report.failed[f"{sid} (all trials)"] = (f"{subject.folder}: trials name {len(models)} models "
                                                f"({', '.join(sorted(models))}); give one cyclist one scaled model")
        return report
    saved = False
    for trial in subject.pedalling:
        name = f"{sid}_{trial.label}"
        t0 = time.perf_counter()
        checks = Checks(allow)
        try:
            route = process_opensim_trial(subject, trial, checks)
            t0 = report.timed("OpenSim route", t0)
            index, bounds = choose_steady_cycle(route, str(subject.folder / trial.loads))
            measured = measured_condition(route, bounds)
            warnings = label_warnings(trial, measured, name)
            for w in warnings:
                print(f"WARNING {w}", file=sys.stderr)
            report.warnings += warnings
            ref = opensim_id_tool(route, subject, trial, bounds)
            route.info["opensim_inverse_dynamics"] = id_agreement(route, ref)
            t0 = report.timed("OpenSim ID check", t0)
            if not saved:
                save_model(route.model, out / f"{sid}_model.json")
                saved = True
            grid = grid_table(route.tk, route.model, bounds, nodes)
            meta = trial_meta(subject, trial, route, index, bounds, measured, nodes) | {
                "warnings": warnings, "checks_overridden": [f"{f.check}: {f.message}" for f in checks.overridden]}
            meta = add_ankle_checks(meta, grid, out / f"{name}.csv", pipeline_settings.OPENSIM_ANKLE_SUPPORT)
            write_trial(out, name, grid, meta)
            report.processed.append(name)
            report.warnings += [f"{sid}: check {f.check} overridden (--allow {f.check}): {f.message}"
                                for f in checks.overridden]
            report.timed("cycle + write", t0)
        except (RecordingError, TrialError, ValueError, np.linalg.LinAlgError, RuntimeError) as exc:
            report.failed[name] = str(exc)
    return report
