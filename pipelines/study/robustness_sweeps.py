"""Which findings hold: one-factor-at-a-time sweeps about the defaults, `python -m pipelines.robustness`.

    python -m pipelines.robustness [--jobs N] [--scheduler ADDR] [--factors f1 f2 ...] [--quick]

At each value of a factor: the three cyclists' six conditions and the isometric ramp, slow-fast,
under both costs (38 simulations), with the scaling rule (model/cost_scaling.py) applied from that
value's own reference simulation, so every point is the study as it would be run with that one
choice changed. Factors (values and sources: docs/modelling-choices.md, "The robustness study"):

- w_meta (w_act = 1 - w_meta): it cannot change the min-activation optimum nor anything
  reported from it, so it makes no new min-activation jobs; the default's are used at every
  value (`act_from_default` in the CSV);
- peak efficiencies (every entry of PEAK_EFFICIENCY_SOURCES) and the lengthening floor of the
  metabolic curve: they leave the min-activation optimum as it is but change the metabolic cost
  reported for it, which the claim "a lower metabolic cost" compares, so the min-activation jobs
  run again with them (same activations, that value's metabolic model);
- the tendon: rigid (the study's) and compliant at each strain at F0 of TENDON_STRAIN_VALUES (it
  changes every optimum, so both costs run at every value);
- the initial guess (seeds 0-4; the scaling rule's reference keeps seed 0);
- the inputs (pipelines.study.robustness_inputs, when present): the mesh (nodes), the virtual lab's
  ankle and knee ranges of motion.

The default point is the study's own jobs (same cache keys, so reused from the study's cache).
Writes paper/results/robustness.csv (one row per simulation), paper/results/robustness_runs.json
(what each sweep cost), paper/figures/robustness.png; pipelines/report/write.py turns them into the
section "Which findings hold". `--factors` runs a subset and keeps the other factors' rows.
"""
from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import pandas as pd

from model.defaults import (DEFAULT_COST_CONSTANTS, DEFAULT_SETTINGS, PEAK_EFFICIENCY_SOURCES, RIGID_TENDON,
                            TENDON_STRAIN_VALUES, ModelSettings, Tendon)
from pipelines.runtime.atomic import write_atomic, write_text_atomic
from pipelines.study.batch import run_batch
from pipelines.study.jobs import Job, reference_job, reference_trial, study_jobs
from pipelines.study.findings import recruitment_order
from pipelines.study.statistics import slow_fast_ratio
from pipelines.study.run import rule_from_row
from pipelines.processing.processed import trial_meta

#: w_meta values (w_act = 1 - w_meta): from equal weights (0.5) up to 0.99, dense near 1,
#: where the study's constraint (metabolic share > 0.7 in every simulation) is met
W_META_VALUES = (0.5, 0.7, 0.9, 0.95, 0.97, 0.98, 0.985, 0.99)
#: lengthening floor of the metabolic curve, fractions of phi(0), from 0.3 up to
#: lengthening as dear as isometric (1.0), but the C2 tail joined to Minetti's slope at v = 0 must fall from phi(0), so 1.0 cannot be
#: represented; 0.99 stands for it (lengthening as dear as isometric to within 1 %; the tail then
#: falls to it within a few hundredths of V0), docs/modelling-choices.md
META_ECC_FLOORS = (0.3, 0.5, 0.7, 0.9, 0.99)
#: seeds of the random initial guess
SEEDS = (0, 1, 2, 3, 4)
#: what --quick runs: two values of one factor, one cyclist, one condition
QUICK_CYCLIST, QUICK_CONDITION = "C01", "60rpm_13Nm"
CSV_COLUMNS = ["factor", "value", "is_default", "cost", "condition", "cyclist", "ratio", "status",
               "metabolic_share", "solve_s", "seed", "nodes", "sim_id", "s_meta", "s_act", "w_meta",
               "metabolic_cost", "first_recruited", "act_from_default", "objective", "cadence_rpm",
               "torque_nm", "cache_key"]


def _weights(s: ModelSettings, w: float) -> ModelSettings:
    return replace(s, cost_constants=replace(s.cost_constants, w_meta=float(w), w_act=round(1.0 - float(w), 12)))


def _efficiencies(s: ModelSettings, source: str) -> ModelSettings:
    slow, fast = PEAK_EFFICIENCY_SOURCES[source]
    return replace(s, peak_efficiency_slow=slow, peak_efficiency_fast=fast)


def _floor(s: ModelSettings, floor: float) -> ModelSettings:
    return replace(s, curves=replace(s.curves, meta_ecc_floor=float(floor)))


def _tendon(s: ModelSettings, value) -> ModelSettings:
    """"rigid", or a compliant tendon's strain at F0."""
    return replace(s, tendon=RIGID_TENDON if value == "rigid" else Tendon("compliant", float(value)))


@dataclass(frozen=True)
class SettingsFactor:
    """A factor that changes the model's settings: its values, its default, how a value changes
    the settings, and whether it can change the min-activation optimum."""

    values: tuple
    default: Any
    apply: Callable[[ModelSettings, Any], ModelSettings]
    changes_act: bool = False


SETTINGS_FACTORS: dict[str, SettingsFactor] = {
    "w_meta": SettingsFactor(W_META_VALUES, DEFAULT_COST_CONSTANTS.w_meta, _weights),
    # these two leave the min-activation optimum alone but not the metabolic cost reported for it
    "peak_efficiency": SettingsFactor(tuple(PEAK_EFFICIENCY_SOURCES), next(iter(PEAK_EFFICIENCY_SOURCES)),
                                      _efficiencies, changes_act=True),
    "meta_ecc_floor": SettingsFactor(META_ECC_FLOORS, DEFAULT_SETTINGS.curves.meta_ecc_floor, _floor,
                                     changes_act=True),
    "tendon": SettingsFactor(("rigid", *TENDON_STRAIN_VALUES), "rigid", _tendon, changes_act=True),
}
SEED_FACTOR = "seed"


def inputs_module_present() -> bool:
    """pipelines/study/robustness_inputs.py in this checkout (an installed copy of another checkout
    may not match this code)."""
    return (Path(__file__).resolve().parent / "robustness_inputs.py").is_file()


def input_factors() -> tuple[dict[str, tuple], dict[str, Any], Callable | None, str]:
    """The input factors of pipelines.study.robustness_inputs (values, defaults, prepare_inputs) and a
    note; empty with a note saying why when that module is not there."""
    if not inputs_module_present():
        return {}, {}, None, ("input factors (mesh, ankle and knee range) left out: "
                              "pipelines/study/robustness_inputs.py is not in this checkout")
    try:
        from pipelines.study import robustness_inputs
    except ImportError as exc:
        return {}, {}, None, (f"input factors (mesh, ankle and knee range) left out: "
                              f"pipelines.study.robustness_inputs cannot be imported ({exc})")
    defaults = dict(getattr(robustness_inputs, "INPUT_DEFAULTS", {}))
    if "nodes" in robustness_inputs.INPUT_FACTORS and "nodes" not in defaults:
        from pipelines.processing.pipeline_settings import NODES
        defaults["nodes"] = NODES
    return dict(robustness_inputs.INPUT_FACTORS), defaults, robustness_inputs.prepare_inputs, ""


def all_factors() -> list[str]:
    return [*SETTINGS_FACTORS, SEED_FACTOR, *input_factors()[0]]


@dataclass(frozen=True)
class Point:
    """One value of one factor: where its trials are, its settings before the scaling rule, and
    its seed."""

    factor: str
    value: Any
    is_default: bool
    processed: Path
    settings: ModelSettings = DEFAULT_SETTINGS
    seed: int = 0
    act_from_default: bool = False

    @property
    def key(self) -> str:
        return f"{self.factor}={self.value}"


def _same(a, b) -> bool:
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-12)
    except (TypeError, ValueError):
        return a == b


def sweep_points(factor: str, processed: Path, inputs_root: Path, quick: bool = False,
                 settings: ModelSettings = DEFAULT_SETTINGS) -> list[Point]:
    """The points of one factor about `settings` (the default's among them), inputs prepared
    for input factors."""
    if factor in SETTINGS_FACTORS:
        f = SETTINGS_FACTORS[factor]
        values = _quick_values(f.values, f.default) if quick else f.values
        return [Point(factor, v, _same(v, f.default), processed, f.apply(settings, v),
                      act_from_default=not f.changes_act) for v in values]
    if factor == SEED_FACTOR:
        values = _quick_values(SEEDS, 0) if quick else SEEDS
        return [Point(factor, s, s == 0, processed, settings, seed=int(s)) for s in values]
    chosen, default_value = input_values(factor, processed, quick)
    prepare = input_factors()[2]
    points = [] if any(_same(v, default_value) for v in chosen) else [
        Point(factor, default_value, True, processed, settings)]
    for v in chosen:
        default = _same(v, default_value)
        folder = processed if default else Path(prepare(factor, v, inputs_root, seed=0))
        points.append(Point(factor, v, default, folder, settings))
    return sorted(points, key=lambda p: float(p.value))


def input_values(factor: str, processed: Path, quick: bool = False) -> tuple[tuple, Any]:
    """The values an input factor's sweep visits and its default (the study's own: for a range
    the lab draws per cyclist, what its processed trials have, `measured_default`)."""
    values, defaults, _, note = input_factors()
    if factor not in values:
        raise ValueError(f"unknown factor {factor!r}; known: {', '.join(all_factors())}" + (f" ({note})" if note else ""))
    if factor not in defaults:  # the lab draws it per cyclist: the default is what its data have
        defaults[factor] = measured_default(factor, processed)
    chosen = _quick_values(values[factor], defaults.get(factor)) if quick else values[factor]
    return chosen, defaults[factor]


def _prepare_input(factor: str, value, root: str) -> str:
    """On a worker: one input variant's processed trials (made once: prepare_inputs)."""
    return str(input_factors()[2](factor, value, Path(root), seed=0))


def prepare_input_variants(factors: list[str], processed: Path, inputs_root: Path, executor,
                           quick: bool = False) -> None:
    """Every input variant the sweeps `factors` read, made beside each other on the executor's
    workers before the sweeps (recording and processing a variant takes seconds, the workers
    would otherwise wait while this process makes them one after another); a variant already
    made returns at once. One that fails here is made again by its sweep, which reports why."""
    if not inputs_module_present():
        return
    tasks = {}
    for factor in factors:
        if factor not in input_factors()[0]:
            continue
        try:
            chosen, default = input_values(factor, processed, quick)
        except Exception:  # noqa: BLE001 - its sweep fails with the reason
            continue
        tasks |= {f"{factor}={v}": (factor, v, str(inputs_root)) for v in chosen if not _same(v, default)}
    for _ in executor.run(_prepare_input, tasks):
        pass


def measured_default(factor: str, processed: Path) -> float:
    """The study's own value of an input factor the virtual lab draws per cyclist (ankle range,
    knee range from the bike fit): the mean over its processed pedalling trials, deg, to 0.1."""
    from pipelines.study.robustness_inputs import measure_achieved
    from pipelines.virtual_lab.cohort import cohort_ids
    cohort = set(cohort_ids())  # the sweeps vary the virtual cohort, not the real cyclist
    trials = [t for name, t in measure_achieved(processed).items() if name.split("_")[0] in cohort]
    values = [t[factor] for t in trials if factor in t]
    if not values:
        raise ValueError(f"{processed}: no processed pedalling trial to measure the default {factor} from")
    return round(sum(values) / len(values), 1)


def _quick_values(values: tuple, default) -> tuple:
    """Two values: the default (if in the sweep) and the last other one."""
    others = [v for v in values if not _same(v, default)]
    first = [v for v in values if _same(v, default)][:1] or list(values[:1])
    return tuple(first + others[-1:])


def point_jobs(point: Point, settings: ModelSettings, quick: bool) -> list[Job]:
    """The point's simulations: slow-fast, both costs, at the study's conditions (and the
    isometric task); only the min-metabolic-activation ones when the default's act results are
    used."""
    from pipelines.recordings.conditions import CONDITIONS_BY_LABEL
    jobs = []
    for j in study_jobs(point.processed, sensitivity=False, seed=point.seed, settings=settings):
        cyclist, condition = j.trial.split("_", 1)
        if j.fibres != "slow-fast" or (j.task == "pedalling" and condition not in CONDITIONS_BY_LABEL):
            continue
        if quick and (cyclist != QUICK_CYCLIST or condition != QUICK_CONDITION):
            continue
        if point.act_from_default and j.cost == "act" and not point.is_default:
            continue
        jobs.append(replace(j, sim_id=f"{point.key}:{j.sim_id}"))
    return jobs


def _reference_settings(point: Point) -> ModelSettings:
    """The settings the point's reference simulation runs with: the point's curves and
    efficiencies (they fix the metabolic term), the default cost constants (the min-activation
    optimum does not depend on them), so points differing only in w_meta share one reference."""
    return replace(point.settings, cost_constants=DEFAULT_SETTINGS.cost_constants)


def _by_folder(items: list, folder: Callable) -> dict[Path, list]:
    groups: dict[Path, list] = {}
    for it in items:
        groups.setdefault(Path(folder(it)), []).append(it)
    return groups


def run_factor(factor: str, processed: Path, cache: Path, inputs_root: Path, executor, workers: int,
               quick: bool = False, progress: bool = True,
               settings: ModelSettings = DEFAULT_SETTINGS) -> tuple[pd.DataFrame, dict]:
    """One sweep: its inputs, the scaling rule at each point, its simulations; returns its rows
    (CSV_COLUMNS) and what it cost."""
    from pipelines.study.statistics import simulations_table
    t0 = time.perf_counter()
    points = sweep_points(factor, processed, inputs_root, quick, settings)
    t_inputs = time.perf_counter() - t0
    # the scaling rule at every point, from its reference simulation (cached like any job); points
    # whose reference settings agree share one. Every folder's references are one batch, and then
    # every folder's simulations: no worker waits for the last job of one input variant
    groups = _by_folder(points, lambda p: p.processed)
    ref_jobs, ref_folders, ref_of, notes = [], [], {}, {}
    for folder, pts in groups.items():
        trial, notes[folder] = reference_trial(folder)
        for k, s in enumerate(dict.fromkeys(_reference_settings(p) for p in pts)):
            ref_of[folder, s] = len(ref_jobs)
            ref_jobs.append(replace(reference_job(trial, s), sim_id=f"{reference_job(trial, s).sim_id}-{k}"))
            ref_folders.append(folder)
    ref_rows, _ = run_batch(ref_folders, cache, ref_jobs, workers, progress, executor=executor)
    refs = {}
    for folder, pts in groups.items():
        for p in pts:
            declared = p.settings.resolved()
            if p.factor == "w_meta" and declared.cost_constants.s_meta is not None:
                refs[p.key] = declared  # one factor at a time: the declared s_meta, this w_meta
            else:  # the rule again (the declared s_meta where it gives that)
                row = ref_rows[ref_of[folder, _reference_settings(p)]]  # run_batch keeps the jobs' order
                refs[p.key] = rule_from_row(p.settings, row, notes[folder])[0]
    t_refs = time.perf_counter() - t0 - t_inputs
    jobs, folders, owner = [], [], {}
    for folder, pts in groups.items():
        for p in pts:
            for j in point_jobs(p, refs[p.key], quick):
                jobs.append(j)
                folders.append(folder)
                owner[j.sim_id] = p.key
    rows, stats = run_batch(folders, cache, jobs, workers, progress, executor=executor)
    stats = {"solved": stats["solved"], "cached": stats["cached"]}
    # a cached result keeps the sim_id it was first computed under (the study's): name it
    # by this sweep's job (run_batch keeps the jobs' order)
    rows = [r | {"sim_id": j.sim_id} for j, r in zip(jobs, rows)]
    tables = []
    for folder in groups:
        mine = [r for r, f in zip(rows, folders) if f == folder]
        sims = simulations_table(mine, folder)
        sims["point"] = [owner[s] for s in sims.sim_id]
        sims["nodes"] = [_nodes(folder, r["trial"]) for r in mine]
        sims["first_recruited"] = [first_recruited(r) for r in mine]
        sims["cache_key"] = [r.get("cache_key") for r in mine]
        tables.append(sims)
    sims = pd.concat(tables, ignore_index=True)
    table = _rows(sims, points)
    wall = time.perf_counter() - t0
    solve = float(pd.to_numeric(sims.solve_s, errors="coerce").fillna(0).sum())
    build = float(pd.to_numeric(sims.build_s, errors="coerce").fillna(0).sum())
    parts = {"preparing inputs": t_inputs, "Ipopt solves (compiling each new structure's solver included)": solve,
             "model builds": build}
    run = {"values": len(points), "wall_s": wall, "workers": workers, "inputs_s": t_inputs,
           "scaling_rule_s": t_refs, "solve_s_sum": solve, "build_s_sum": build,
           "dominated_by": max(parts, key=parts.get) if stats["solved"] or t_inputs > 1 else "reading the cache",
           **stats}
    return table, run


def _nodes(folder: Path, trial: str) -> int | None:
    meta = trial_meta(folder, trial)
    return meta.get("nodes")


def first_recruited(row: dict) -> str | None:
    """The isometric ramp's recruitment order (pipelines.study.findings.recruitment_order)."""
    if row.get("task") != "isometric" or row.get("status") != "optimal":
        return None
    from pipelines.study.statistics import population_series
    s = pd.read_csv(row["series_file"])
    a = population_series(s, row.get("muscle_units"))
    slow = "pf1" if row.get("pf1_type") == "slow" else "pf2"
    fast = "pf2" if slow == "pf1" else "pf1"
    return recruitment_order(s.time_s.to_numpy(), a[slow], a[fast])


def _rows(sims: pd.DataFrame, points: list[Point]) -> pd.DataFrame:
    """The CSV's rows: every simulation of every point, with the default's min-activation rows
    repeated at the points that use them."""
    sims = sims.copy()
    sims["ratio"] = slow_fast_ratio(sims)
    out = []
    for p in points:
        own = sims[sims.point == p.key]
        rows = own.assign(act_from_default=False)
        if p.act_from_default and not p.is_default:
            default = next((q for q in points if q.is_default), None)
            if default is not None:
                act = sims[(sims.point == default.key) & (sims.cost == "act")]
                rows = pd.concat([rows, act.assign(act_from_default=True)], ignore_index=True)
        out.append(rows.assign(factor=p.factor, value=p.value, is_default=p.is_default))
    d = pd.concat(out, ignore_index=True)
    d["metabolic_share"] = d.meta_share
    return d[CSV_COLUMNS]


def write_outputs(table: pd.DataFrame, runs: dict, out: Path) -> list[Path]:
    """robustness.csv (rows of other factors already there kept) and robustness_runs.json;
    returns the paths written (the figure is the stage's: pipelines.robustness)."""
    csv, js = out / "results" / "robustness.csv", out / "results" / "robustness_runs.json"
    prev = json.loads(js.read_text()) if js.is_file() else {}
    if csv.is_file() and not runs.get("quick") and not prev.get("quick", True):
        # a subset of the factors: the other factors' rows and timings of a full run stay
        old = pd.read_csv(csv)
        table = pd.concat([old[~old.factor.isin(table.factor.unique())], table], ignore_index=True)
        runs["sweeps"] = {**{k: v for k, v in prev.get("sweeps", {}).items() if k not in runs["sweeps"]},
                          **runs["sweeps"]}
    write_atomic(csv, lambda p: table.to_csv(p, index=False, float_format="%.6g"))
    write_text_atomic(js, json.dumps(runs, indent=1, default=str) + "\n")
    return [csv, js]


def run_robustness(processed: Path, out: Path, cache: Path, inputs_root: Path, factors: list[str] | None = None,
                   workers: int | None = None, scheduler: str | None = None, quick: bool = False,
                   executor=None, progress: bool = True, settings: ModelSettings = DEFAULT_SETTINGS) -> dict:
    """Every sweep named (default: all), about `settings` (the model's: muscle set and constants), through one executor (`make_executor(workers,
    scheduler)` unless given); writes the outputs. Returns {"table", "runs", "paths"}."""
    import os
    from pipelines.runtime.executor import SchedulerUnreachable, make_executor
    from pipelines.runtime.machine import machine_description
    names = factors or all_factors()
    if quick:
        names = names[:1]
    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    tables, sweeps, failed = [], {}, {}
    with contextlib.nullcontext(executor) if executor is not None else make_executor(workers, scheduler) as ex:
        prepare_input_variants(names, processed, inputs_root, ex, quick)
        t_prepared = time.perf_counter() - t0
        for f in names:
            try:
                table, run = run_factor(f, processed, cache, inputs_root, ex, workers, quick, progress, settings)
            except (KeyboardInterrupt, SchedulerUnreachable):  # every sweep would fail alike
                raise
            except Exception as exc:  # noqa: BLE001 - one sweep that cannot run does not cost the others
                failed[f] = f"{type(exc).__name__}: {exc}"
                print(f"  {f}: failed ({failed[f]})", file=sys.stderr)
                continue
            tables.append(table)
            sweeps[f] = run
            if progress:
                print(f"  {f}: {run['values']} values, {run['solved']} solved, {run['cached']} cached, "
                      f"{run['wall_s']:.1f} s (dominated by {run['dominated_by']})")
    note = input_factors()[3]
    notes = ([note] if note else []) + [f"the sweep {f} could not run: {why}" for f, why in failed.items()]
    runs = {"sweeps": sweeps, "wall_s": time.perf_counter() - t0, "input_variants_s": t_prepared, "workers": workers,
            "scheduler": scheduler or "a Dask LocalCluster on this machine", "machine": machine_description(), "quick": quick,
            "notes": notes, "failed_sweeps": failed, "computed_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}
    if not tables:
        raise RuntimeError("no sweep could run: " + "; ".join(notes))
    table = pd.concat(tables, ignore_index=True)
    paths = write_outputs(table, runs, out)
    return {"table": table, "runs": runs, "paths": paths, "all_rows": pd.read_csv(paths[0])}
