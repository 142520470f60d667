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

from model.defaults import DEFAULT_SETTINGS
from pipelines.runtime.atomic import write_atomic, write_text_atomic
from pipelines.study.batch import run_batch, study_jobs
from pipelines.study.run import reference_job, rule_from_row
from pipelines.study.simulation import reference_trial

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
    for meta_file in sorted(Path(processed).glob("*/*.json")):
        if meta_file.name.endswith("_model.json"):
            continue
        meta = json.loads(meta_file.read_text())
        if meta.get("route") != "opensim" or meta.get("task") != "pedalling":
            continue
        r, p = trial_timing(meta_file.with_suffix(".csv"))
        out.append({"trial": meta_file.stem, "cadence_rpm": meta.get("cadence_rpm"),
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
            quick: bool = False, progress: bool = True, seed: int = 0) -> dict:
    """The map and the slope sweep (module docstring) on `executor`; writes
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
    rows, stats = [], {"solved": 0, "cached": 0}
    for sweep, s, folder in points:
        trial, note = reference_trial(folder)
        ref_rows, st = run_batch(folder, cache, [reference_job(trial, DEFAULT_SETTINGS, seed)], workers,
                                 progress=False, executor=executor)
        stats["solved"] += st["solved"]
        stats["cached"] += st["cached"]
        if ref_rows[0].get("status") != "optimal":
            failed[json.dumps(s)] = f"the scaling rule's reference did not solve: {ref_rows[0].get('message')}"
            continue
        settings = rule_from_row(DEFAULT_SETTINGS, ref_rows[0], note)[0]
        conditions = (QUICK["conditions"] if quick else MAP_CONDITIONS) if sweep == "map" else None
        jobs = _jobs(folder, settings, conditions or _all_conditions(), cyclists)
        got, st = run_batch(folder, cache, jobs, workers, progress, executor=executor)
        stats["solved"] += st["solved"]
        stats["cached"] += st["cached"]
        rows += _rows(sweep, s, folder, [r | {"sim_id": j.sim_id} for j, r in zip(jobs, got)])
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
                       scheduler: str | None = None, quick: bool = False, progress: bool = True) -> dict:
    """run_map on an executor of its own (make_executor(workers, scheduler))."""
    import os
    from pipelines.runtime.executor import make_executor
    workers = workers or os.cpu_count() or 1
    with contextlib.ExitStack() as stack:
        ex = stack.enter_context(make_executor(workers, scheduler))
        return run_map(processed, out, cache, inputs_root, ex, workers, quick, progress)


# --- the report's section -----------------------------------------------------------------------

def _cells(table: pd.DataFrame) -> pd.DataFrame:
    """Per (range, phase) cell of the map: the mean ratio over the cyclists of each cost and
    condition, as columns act_60rpm_13Nm, meta_140rpm_13Nm, ..."""
    m = table[(table.sweep == "map") & (table.status == "optimal")]
    g = m.groupby(["range_deg", "phase_deg", "cost", "condition"]).ratio.mean().reset_index()
    g["key"] = g.cost + "_" + g.condition
    return g.pivot_table(index=["range_deg", "phase_deg"], columns="key", values="ratio").reset_index()


def _region(cells: pd.DataFrame, holds: pd.Series) -> str:
    c = cells[holds]
    if not len(c):
        return f"none of the {len(cells)} cells"
    per_range = "; ".join(f"{r:g} deg at phases {', '.join(f'{p:+g}' for p in sorted(g.phase_deg))}"
                          for r, g in c.groupby("range_deg"))
    return f"{len(c)} of {len(cells)} cells: ankle range {per_range}"


def _nearest(cells: pd.DataFrame, range_deg: float, phase_deg: float) -> pd.Series:
    """The map's cell nearest a range and phase, each in steps of the map's own spacing."""
    step = {c: float(np.min(np.diff(np.unique(cells[c])))) if cells[c].nunique() > 1 else 1.0
            for c in ("range_deg", "phase_deg")}
    d = ((cells.range_deg - range_deg) / step["range_deg"]) ** 2 + ((cells.phase_deg - phase_deg) / step["phase_deg"]) ** 2
    return cells.loc[d.idxmin()]


def map_section(csv: Path, runs_json: Path | None = None) -> list[str]:
    """The REPORT's "Where the findings appear" from movement_map.csv (and its runs)."""
    table = pd.read_csv(csv)
    runs = json.loads(runs_json.read_text()) if runs_json and Path(runs_json).is_file() else {}
    L = ["## Where the findings appear", "",
         "The virtual cohort recorded with every cyclist's ankle range and the ankle pattern's timing "
         "(a shift of the measured shape in crank angle, later positive) set, and simulated at 60 and "
         "140 rpm / 13 N m, slow-fast, both costs, each variant with the scaling rule from its own "
         "reference simulation (`python -m pipelines.robustness --map`; settings: "
         "docs/modelling-choices.md). Ratio: slow / fast mean activation, mean over the cyclists; "
         "figure: `figures/movement_map.png`.", ""]
    ok = table.status == "optimal"
    L.append(f"- Solves: {int(ok.sum())} of {len(table)} optimal ({100 * ok.mean():.1f} %)"
             + (f"; wall time {runs['wall_s']:.0f} s (lab variants {runs['inputs_s']:.0f} s, simulations "
                f"{runs['simulations_s']:.0f} s; {runs.get('solved', 0)} solved, {runs.get('cached', 0)} "
                "from the cache)" if runs else "") + ".")
    cells = _cells(table)
    need = {"meta_60rpm_13Nm", "meta_140rpm_13Nm", "act_60rpm_13Nm", "act_140rpm_13Nm"}
    if len(cells) and need <= set(cells.columns):
        slow_first = cells.meta_60rpm_13Nm > 1
        switch = slow_first & (cells.meta_140rpm_13Nm < 1)
        lower = cells.meta_140rpm_13Nm < cells.meta_60rpm_13Nm
        act_not = (cells.act_60rpm_13Nm <= 1)
        only_meta = slow_first & act_not
        L += [f"- Slow fibres first at 60 rpm under the metabolic cost (ratio above 1): {_region(cells, slow_first)}.",
              f"- The study's cadence switch, slow-first at 60 rpm and fast-first at 140 rpm under the "
              f"metabolic cost: {_region(cells, switch)}.",
              f"- The ratio at least lower at 140 than at 60 rpm under the metabolic cost: {_region(cells, lower)}.",
              f"- Only the metabolic cost slow-first at 60 rpm (the min-activation ratio at most 1 there): "
              f"{_region(cells, only_meta)}.",
              f"- The min-activation ratio over the map: {cells.act_60rpm_13Nm.min():.2f} to "
              f"{cells.act_60rpm_13Nm.max():.2f} at 60 rpm, {cells.act_140rpm_13Nm.min():.2f} to "
              f"{cells.act_140rpm_13Nm.max():.2f} at 140 rpm; the metabolic ratio "
              f"{cells.meta_60rpm_13Nm.min():.2f} to {cells.meta_60rpm_13Nm.max():.2f} and "
              f"{cells.meta_140rpm_13Nm.min():.2f} to {cells.meta_140rpm_13Nm.max():.2f}."]
        lo, hi = SUBMAXIMAL_RANGE_DEG
        sub = _nearest(cells, (lo + hi) / 2, 0.0)
        L.append(f"- The submaximal literature's ankle ranges ({lo:g}-{hi:g} deg, Ericson et al. 1988; Yum et al. "
                 f"2021) at the measured shape's timing sit at the cell {sub.range_deg:g} deg / "
                 f"{sub.phase_deg:+g} deg: metabolic {sub.meta_60rpm_13Nm:.2f} at 60 and "
                 f"{sub.meta_140rpm_13Nm:.2f} at 140 rpm, min-activation {sub.act_60rpm_13Nm:.2f} and "
                 f"{sub.act_140rpm_13Nm:.2f}.")
        for rc in runs.get("real_cyclists", []):
            near = _nearest(cells, rc["range_deg"], rc["phase_deg"])
            L.append(f"- The real cyclist's trial {rc['trial']} (the OpenSim route, {rc['cadence_rpm']:.0f} rpm, "
                     f"{rc['torque_nm']:.0f} N m) measures an ankle range of {rc['range_deg']:.1f} deg and a "
                     f"phase of {rc['phase_deg']:+.1f} deg (the same definitions); its nearest cell, "
                     f"{near.range_deg:g} deg / {near.phase_deg:+g} deg: metabolic {near.meta_60rpm_13Nm:.2f} "
                     f"at 60 and {near.meta_140rpm_13Nm:.2f} at 140 rpm, min-activation "
                     f"{near.act_60rpm_13Nm:.2f} and {near.act_140rpm_13Nm:.2f}.")
    s = table[(table.sweep == "cadence_slope") & ok]
    if len(s):
        g = s.groupby(["slope_deg", "cost", "condition"]).ratio.mean().unstack("condition")
        parts = []
        for (slope, cost), r in g.iterrows():
            if "60rpm_13Nm" in r and "140rpm_13Nm" in r:
                parts.append(f"{slope:+g} deg/20 rpm, {cost}: {r['60rpm_13Nm']:.2f} at 60 and "
                             f"{r['140rpm_13Nm']:.2f} at 140 rpm")
        L.append("- The ankle range's cadence slope (every condition; 0 is the study's cohort): "
                 + "; ".join(parts) + ".")
    meas = table[(table.sweep == "map") & ok]
    if len(meas):
        err_r = (meas.measured_range_deg - meas.range_deg).abs().max()
        err_p = ((meas.measured_phase_deg - meas.phase_deg + 180) % 360 - 180).abs().max()
        L.append(f"- The variants' processed trials measure within {err_r:.1f} deg of their range and "
                 f"{err_p:.1f} deg of their phase (the grid's 7.2 deg of crank angle per node).")
    return L + [""]
