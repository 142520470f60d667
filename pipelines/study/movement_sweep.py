"""Where in movement space the study's findings appear: the slow/fast ratio over the ankle's
range and timing, and over a cadence dependence of its range.

The map: the virtual cohort recorded with every cyclist's ankle range (MAP_RANGES_DEG) and the
ankle pattern's shift in crank angle (MAP_PHASES_DEG) set, processed, and simulated at 60 rpm and
140 rpm / 13 N m (MAP_CONDITIONS) under both costs, slow-fast, each variant with the scaling rule
of eq. 2.4 from its own reference simulation (as the robustness sweeps do). Beside it, a
one-factor sweep of the ankle range's cadence slope (SLOPES_DEG, per 20 rpm above 60 rpm) over
all six conditions; its 0 is the study's own cohort.

Every variant is a lab recording of its own (pipelines.study.robustness_inputs.prepare_variant,
made once and stamped, on the executor's workers); the simulations run through the batch and its
cache. Each row of the table: the settings, the condition, cost and cyclist, the ratio, the
plantarflexor fibres' velocity at peak pedal force, the crank angle of the plantarflexors' peak
activation, the variant's range and phase as measured from its processed trial (the
definitions the real cyclists are placed with: `ankle_timing`), and the solve's status.
"""
from __future__ import annotations

import contextlib
import json
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from model.defaults import DEFAULT_SETTINGS, ModelSettings
from pipelines.runtime.atomic import write_atomic, write_text_atomic
from pipelines.study.batch import run_batch
from pipelines.study.jobs import reference_job, reference_trial, study_jobs
from pipelines.study.run import rule_from_row
from pipelines.processing.processed import trial_metas

#: ankle ranges of motion, deg: from below the submaximal measurements (24-26.9, Ericson et al.
#: 1988; Yum et al. 2021) to the real seated sprint's 50 (docs/modelling-choices.md)
MAP_RANGES_DEG = (20.0, 26.0, 32.0, 38.0, 44.0, 50.0)
#: shifts of the ankle pattern in crank angle, deg, later positive (docs/modelling-choices.md)
MAP_PHASES_DEG = (-30.0, -15.0, 0.0, 15.0, 30.0)
MAP_CONDITIONS = ("60rpm_13Nm", "140rpm_13Nm")
#: the submaximal seated ankle ranges of the literature, deg (Ericson et al. 1988; Yum et al.
#: 2021), placed at the measured shape's own timing
SUBMAXIMAL_RANGE_DEG = (24.0, 26.9)
#: the ankle range's change per 20 rpm above 60 rpm, deg (docs/modelling-choices.md)
SLOPES_DEG = (0.0, -1.5, -3.0)
#: the reduced map of --quick: two ranges, two phases, one cyclist, 60 rpm / 13 N m only
QUICK = {"ranges": (26.0, 44.0), "phases": (0.0, 30.0), "cyclists": ("C01",), "conditions": ("60rpm_13Nm",),
         "slopes": ()}

COLUMNS = ["sweep", "range_deg", "phase_deg", "slope_deg", "condition", "cost", "cyclist", "ratio",
           "fibre_velocity_at_peak_force_m_s", "peak_activation_crank_deg", "measured_range_deg",
           "measured_phase_deg", "status", "sim_id", "cache_key"]


# --- the definitions: the ankle's range and timing of a processed trial ---------------------------

def ankle_timing(crank_angle_rad: np.ndarray, ankle_rad: np.ndarray) -> tuple[float, float]:
    """(range, phase) of an ankle dorsiflexion trace over a crank cycle, deg: its range (max -
    min), and the shift in crank angle (deg, later positive, -180 to 180) of the virtual lab's
    measured ankle shape that correlates best with it (1 degree steps, then parabolic
    refinement). The lab's own variants recover the phase they were recorded with."""
    from pipelines.virtual_lab.kinematics import measured_ankle_shape
    theta = np.mod(np.asarray(crank_angle_rad, dtype=float), 2 * math.pi)
    a = np.asarray(ankle_rad, dtype=float)
    a = a - a.mean()
    shape = measured_ankle_shape()
    shifts = np.radians(np.arange(-180.0, 180.0, 1.0))
    corr = np.array([np.dot(a, shape(theta - s) - shape(theta - s).mean()) for s in shifts])
    k = int(np.argmax(corr))
    y0, y1, y2 = corr[k - 1], corr[k], corr[(k + 1) % len(corr)]
    denom = y0 - 2 * y1 + y2
    frac = 0.5 * (y0 - y2) / denom if denom else 0.0
    phase = math.degrees(shifts[k]) + frac
    return float(np.degrees(np.ptp(a))), float((phase + 180.0) % 360.0 - 180.0)


def trial_timing(csv: Path) -> tuple[float, float]:
    """ankle_timing of a processed trial (its grid's crank angle and ankle)."""
    g = pd.read_csv(csv, usecols=["crank_angle_rad", "ankle_dorsiflexion_rad"])
    return ankle_timing(g.crank_angle_rad.to_numpy(), g.ankle_dorsiflexion_rad.to_numpy())


def real_cyclist_positions(processed: Path) -> list[dict]:
    """The OpenSim-route trials among the processed ones, each with its measured ankle range and
    phase (ankle_timing)."""
    out = []
    for csv, meta in trial_metas(processed):
        if meta.get("route") != "opensim" or meta.get("task") != "pedalling":
            continue
        r, p = trial_timing(csv)
        out.append({"trial": csv.stem, "cadence_rpm": meta.get("cadence_rpm"),
                    "torque_nm": meta.get("torque_nm"), "range_deg": r, "phase_deg": p})
    return out


# --- the variants and their simulations ---------------------------------------------------------

def _prepare(settings: dict[str, float], root: str, seed: int, cyclists: tuple[str, ...] | None) -> str:
    """On a worker: one lab variant's processed trials (made once: prepare_variant)."""
    from pipelines.study.robustness_inputs import prepare_variant
    return str(prepare_variant(settings, Path(root), seed, cyclists=cyclists, default_raw=None))


def variant_settings(quick: bool = False) -> list[tuple[str, dict[str, float]]]:
    """(sweep, lab settings) of every variant: the map's grid, then the cadence slopes other
    than 0 (0 is the study's own cohort)."""
    ranges, phases = (QUICK["ranges"], QUICK["phases"]) if quick else (MAP_RANGES_DEG, MAP_PHASES_DEG)
    out = [("map", {"ankle_range_deg": r, "ankle_phase_deg": p}) for r in ranges for p in phases]
    out += [("cadence_slope", {"ankle_range_slope_deg": s}) for s in (QUICK["slopes"] if quick else SLOPES_DEG) if s]
    return out


def _jobs(folder: Path, settings, conditions, cyclists):
    jobs = []
    for j in study_jobs(folder, sensitivity=False, settings=settings):
        cyclist, condition = j.trial.split("_", 1)
        if j.task == "pedalling" and j.fibres == "slow-fast" and condition in conditions \
                and (cyclists is None or cyclist in cyclists):
            jobs.append(j)
    return jobs


def _peak_activation_crank_deg(r, trial_csv: Path) -> float:
    if r["status"] != "optimal":
        return math.nan
    from pipelines.study.statistics import population_series
    series = pd.read_csv(r["series_file"], usecols=lambda c: c.endswith("_activation"))
    a = population_series(series, r.get("muscle_units"))
    g = pd.read_csv(trial_csv, usecols=["crank_angle_rad"])
    k = int(np.argmax(a["pf1"] + a["pf2"]))
    return float(np.degrees(g.crank_angle_rad.to_numpy()[k]) % 360.0)


def _rows(sweep: str, settings: dict[str, float], folder: Path, rows: list[dict]) -> list[dict]:
    from pipelines.processing.processed import load_trial
    from pipelines.study.statistics import simulations_table, slow_fast_ratio
    from pipelines.study.velocity_at_peak_force import velocity_at_peak_force
    ratios = slow_fast_ratio(simulations_table(rows, folder)).to_numpy()
    out, measured, velocity = [], {}, {}
    for r, ratio in zip(rows, ratios):
        trial = r["trial"]
        csv = folder / trial.split("_")[0] / f"{trial}.csv"
        if trial not in measured:
            measured[trial] = trial_timing(csv)
            velocity[trial] = velocity_at_peak_force(load_trial(csv))["gasmed_fibre_velocity_m_s"]
        cyclist, condition = trial.split("_", 1)
        out.append({"sweep": sweep, "range_deg": settings.get("ankle_range_deg", math.nan),
                    "phase_deg": settings.get("ankle_phase_deg", 0.0),
                    "slope_deg": settings.get("ankle_range_slope_deg", 0.0), "condition": condition,
                    "cost": r["cost"], "cyclist": cyclist, "ratio": float(ratio),
                    "fibre_velocity_at_peak_force_m_s": velocity[trial],
                    "peak_activation_crank_deg": _peak_activation_crank_deg(r, csv),
                    "measured_range_deg": measured[trial][0], "measured_phase_deg": measured[trial][1],
                    "status": r["status"], "sim_id": r["sim_id"], "cache_key": r.get("cache_key")})
    return out


def run_map(processed: Path, out: Path, cache: Path, inputs_root: Path, executor, workers: int,
            quick: bool = False, progress: bool = True, seed: int = 0,
            settings: ModelSettings = DEFAULT_SETTINGS) -> dict:
    """The map and the slope sweep (module docstring) on `executor`, with the model's `settings`
    (muscle set and constants; each variant's s_meta by the scaling rule); writes
    out/results/movement_map.csv and movement_map_runs.json. Returns {"table", "runs", "paths"}."""
    t0 = time.perf_counter()
    cyclists = QUICK["cyclists"] if quick else None
    variants = variant_settings(quick)
    tasks = {f"variant:{i}": (s, str(inputs_root), seed, cyclists) for i, (_, s) in enumerate(variants)}
    folders, failed = {}, {}
    for outcome in executor.run(_prepare, tasks):
        i = int(outcome.key.split(":")[1])
        if outcome.returned:
            folders[i] = Path(outcome.value)
        else:
            failed[json.dumps(variants[i][1])] = (outcome.error or outcome.crashed).splitlines()[0]
    t_inputs = time.perf_counter() - t0
    points = [(sweep, s, folders[i]) for i, (sweep, s) in enumerate(variants) if i in folders]
    if not quick:
        points.append(("cadence_slope", {"ankle_range_slope_deg": 0.0}, Path(processed)))
    # every variant's reference in one batch, then every variant's simulations in one: no worker
    # waits for the last job of one variant before the next variant's start
    refs = [(reference_trial(folder), folder) for _, _, folder in points]
    ref_rows, st = run_batch([folder for _, folder in refs], cache,
                             [reference_job(trial, settings, seed) for (trial, _), _ in refs], workers,
                             progress=False, executor=executor)
    stats = {"solved": st["solved"], "cached": st["cached"]}
    jobs, folders, owner = [], [], []
    for k, ((sweep, s, folder), ((_, note), _), ref) in enumerate(zip(points, refs, ref_rows)):
        if ref.get("status") != "optimal":
            failed[json.dumps(s)] = f"the scaling rule's reference did not solve: {ref.get('message')}"
            continue
        ruled = rule_from_row(settings, ref, note)[0]
        conditions = (QUICK["conditions"] if quick else MAP_CONDITIONS) if sweep == "map" else None
        mine = _jobs(folder, ruled, conditions or _all_conditions(), cyclists)
        jobs += mine
        folders += [folder] * len(mine)
        owner += [k] * len(mine)
    got, st = run_batch(folders, cache, jobs, workers, progress, executor=executor)
    stats["solved"] += st["solved"]
    stats["cached"] += st["cached"]
    rows = []
    for k, (sweep, s, folder) in enumerate(points):
        mine = [r | {"sim_id": j.sim_id} for j, r, o in zip(jobs, got, owner) if o == k]
        if mine:
            rows += _rows(sweep, s, folder, mine)
    t_sims = time.perf_counter() - t0 - t_inputs
    table = pd.DataFrame(rows, columns=COLUMNS)
    runs = {"wall_s": time.perf_counter() - t0, "inputs_s": t_inputs, "simulations_s": t_sims,
            "variants": len(variants), "variants_failed": failed, "quick": quick, **stats,
            "real_cyclists": real_cyclist_positions(processed),
            "computed_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}
    csv, js = out / "results" / "movement_map.csv", out / "results" / "movement_map_runs.json"
    write_atomic(csv, lambda p: table.to_csv(p, index=False, float_format="%.6g"))
    write_text_atomic(js, json.dumps(runs, indent=1, default=str) + "\n")
    return {"table": table, "runs": runs, "paths": [csv, js]}


def _all_conditions() -> tuple[str, ...]:
    from pipelines.recordings.conditions import CONDITIONS
    return tuple(c.label for c in CONDITIONS)


def run_map_standalone(processed: Path, out: Path, cache: Path, inputs_root: Path, workers: int | None = None,
                       scheduler: str | None = None, quick: bool = False, progress: bool = True,
                       settings: ModelSettings = DEFAULT_SETTINGS) -> dict:
    """run_map on an executor of its own (make_executor(workers, scheduler))."""
    import os
    from pipelines.runtime.executor import make_executor
    workers = workers or os.cpu_count() or 1
    with contextlib.ExitStack() as stack:
        ex = stack.enter_context(make_executor(workers, scheduler))
        return run_map(processed, out, cache, inputs_root, ex, workers, quick, progress, settings=settings)
