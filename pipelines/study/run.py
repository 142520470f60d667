"""The study's batch and everything computed from it: `python -m pipelines.study`.

Runs (or reuses from the cache) every simulation of the batch with the settings' constants (the
study's: model.defaults), the scaling rule's reference simulation of every muscle set beside them
(the report shows the rule's s_meta next to the declared one; a set that declares none gets the
rule's before its metabolic simulations: model/cost_scaling.py), writes
paper/results/simulations.csv, paper/tables/table1.csv (+ .md) and table1_stats.csv (+ .md),
and returns them as a `StudyResult` (the figures and the report read it: `python -m
pipelines.reproduce`).
"""
from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

import pandas as pd

from dataclasses import dataclass, field

from model.defaults import DEFAULT_SETTINGS, ModelSettings
from model.muscle_sets import MuscleSetError
from pipelines.runtime.atomic import write_atomic, write_text_atomic
from pipelines.study.batch import merge_batch_stats, run_batch
from pipelines.study.jobs import StudyPlan, study_plan
from pipelines.runtime.executor import (Executor, SchedulerUnreachable, add_scheduler_option, executor_note,
                                       make_executor)
from pipelines.study.model_options import add_model_options, settings_from
from pipelines.study.statistics import simulations_table


def rule_from_row(settings: ModelSettings, row: dict, note: str = "") -> tuple[ModelSettings, dict]:
    """The settings by the scaling rule from the reference's result `row` (a run_batch row; s_act
    and the weights the settings' own): their own where they declare the rule's s_meta
    (model.cost_scaling.is_the_rules), else with the rule's; and what the report says about it:
    the rule's s_meta and the one the settings declare ("declared_s_meta", None if none).
    Raises if the reference did not solve."""
    from model.cost_scaling import is_the_rules, scaled_settings
    if row.get("status") != "optimal":
        raise RuntimeError(f"the scaling rule's reference simulation {row.get('sim_id')} did not solve "
                           f"({row.get('status')}: {row.get('message')}); s_meta cannot be set without it")
    derived = scaled_settings(settings, row["terms"])
    c = derived.cost_constants
    info = {"trial": row["trial"], "fibres": row["fibres"], "cost": row["cost"], "seed": row.get("seed"),
            "note": note, "meta_term": row["terms"]["meta_term"], "act_term": row["terms"]["act_term"],
            "s_meta": c.s_meta, "s_act": c.s_act, "w_meta": c.w_meta, "w_act": c.w_act,
            "declared_s_meta": settings.resolved().cost_constants.s_meta, "muscles": settings.muscles.name,
            "cache_key": row.get("cache_key")}
    declared = settings.resolved()
    return (declared if is_the_rules(info["declared_s_meta"], c.s_meta) else derived), info


def run_simulations(processed: Path, out: Path, cache: Path, workers: int | None = None,
                    only: list[str] | None = None, sensitivity: bool = True,
                    progress: bool = True, settings: ModelSettings = DEFAULT_SETTINGS,
                    scheduler: str | None = None, rule_for_every_set: bool = False,
                    executor: Executor | None = None) -> tuple[pd.DataFrame, list[dict], dict, dict]:
    """The run's jobs (pipelines.study.jobs.study_plan: the study's with the settings' constants,
    the trials beyond its design with every other named muscle set too, and the scaling rule's
    reference of each muscle set), solved or taken from the cache, and
    paper/results/simulations.csv, rewritten only when its content changed. A muscle set that
    declares no s_meta (model.muscle_sets) gets the rule's: its reference and the min-activation
    jobs (which read no eq. 2.4 constant) run first, then the rest; with `rule_for_every_set`, so
    does every set. Returns (simulations table, result rows, batch stats, the scaling rule as this
    run found it: `rule_entries`). On `executor` if given (left open for the caller's next
    work), else on make_executor(workers, scheduler)."""
    plan = declared = study_plan(processed, settings, sensitivity, only, rule_for_every_set)
    # one executor for both parts: a LocalCluster starts once (only if either has work), sized
    # for the whole batch
    with contextlib.nullcontext(executor) if executor is not None else make_executor(workers, scheduler) as ex:
        if hasattr(ex, "expect"):
            ex.expect(len(plan.jobs) + len(plan.sets))
        first = None
        if plan.undeclared:  # the rule in earnest: its references first, with the jobs that need no s_meta
            rows, first = run_batch(processed, cache, plan.rule_first(), workers, progress, executor=ex)
            plan = plan.ruled([rule_from_row(s, row, plan.note)[0] for s, row in zip(plan.undeclared, rows)])
        rows, batch_stats = run_batch(processed, cache, [*plan.references, *plan.jobs], workers, progress,
                                      executor=ex)
    if first is not None:
        batch_stats = merge_batch_stats(first, batch_stats)
    references, rows = rows[:len(plan.references)], rows[len(plan.references):]
    sims = simulations_table(rows, processed)
    csv = out / "results" / "simulations.csv"
    text = sims.to_csv(index=False, float_format="%.6g")
    if not csv.is_file() or csv.read_text() != text:
        write_text_atomic(csv, text)
    return sims, rows, batch_stats, rule_entries(declared, plan, references)


def rule_entries(declared: StudyPlan, plan: StudyPlan, references: list[dict]) -> dict:
    """The scaling rule as a run found it, from its references' rows: the report's entry
    (`rule_from_row`, with the settings as `declared` gave them, and the s_meta the metabolic
    simulations used) of the study's settings, with the settings it ran ("settings") and, per
    other muscle set, the same ("other_sets")."""
    from model.cost_scaling import settings_for_cost
    used = {s.muscles.name: settings_for_cost(s, "meta").cost_constants.s_meta for s in plan.sets}
    entries = [rule_from_row(s, row, plan.note)[1] | {"used_s_meta": used[s.muscles.name]}
               for s, row in zip(declared.sets, references)]
    return entries[0] | {"settings": plan.sets[0], "other_sets": {
        s.muscles.name: entry | {"settings": s} for s, entry in zip(plan.sets[1:], entries[1:])}}


#: the code Table 1 and its statistics are computed and written by (`study_statistics` here;
#: what they import is found: pipelines.runtime.stage_cache)
STATISTICS_CODE = ("pipelines.study.statistics", "pipelines.study.run")
TABLES = ("table1", "table1_stats")


@dataclass(frozen=True)
class StudyResult:
    """What a run of the study gives, read by `python -m pipelines.reproduce`, the figures
    (pipelines.figures.result_figures.study_figures) and the report (pipelines.report.write)."""

    sims: pd.DataFrame        # paper/results/simulations.csv: one row per simulation
    rows: dict[str, dict]     # each simulation's cached result (scalars, series file), by sim_id
    batch: dict               # the batch's stats: solved, cached, workers, executor, ...
    scaling: dict             # the scaling rule as this run found it (run_simulations)
    settings: ModelSettings   # the settings the study's simulations used
    ratios: pd.DataFrame      # slow/fast ratios per cyclist and condition
    table1: pd.DataFrame      # Table 1
    stats: pd.DataFrame       # its ANOVA and post hoc tests
    seconds: dict[str, float] = field(default_factory=dict)
    statistics_reused: bool = False
    emg: pd.DataFrame = field(default_factory=pd.DataFrame)  # predictions against measured EMG


def study_statistics(sims: pd.DataFrame, out: Path) -> dict:
    """Table 1 and its statistics from the simulations table, written to out/tables."""
    from pipelines.study.statistics import anova_and_posthoc, markdown_table, ratio_table, table1
    ratios = ratio_table(sims)
    t1 = table1(ratios) if len(ratios) else pd.DataFrame()
    stats = anova_and_posthoc(ratios) if len(ratios) else pd.DataFrame()
    for name, df in zip(TABLES, (t1, stats)):
        write_atomic(out / "tables" / f"{name}.csv", lambda p, df=df: df.to_csv(p, index=False, float_format="%.6g"))
        write_text_atomic(out / "tables" / f"{name}.md", markdown_table(df) if len(df) else "(no data)\n")
    return {"ratios": ratios, "table1": t1, "stats": stats}


def statistics_of(sims: pd.DataFrame, out: Path) -> tuple[dict, bool]:
    """`study_statistics`, or the last run's tables when simulations.csv and the statistics'
    code are those it was computed from (kept exactly, pickled beside the tables: the
    statistics' libraries take a second to load). Returns (tables, reused)."""
    import pickle
    from pipelines.runtime.stage_cache import Stage, stamp_path
    tables_file = out / "tables" / ".statistics.pickle"
    stage = Stage("statistics", stamp_path(out / "tables", "statistics"),
                  inputs=[out / "results" / "simulations.csv"], code=STATISTICS_CODE, options={"out": str(out)})
    if stage.up_to_date() is not None:
        return pickle.loads(tables_file.read_bytes()), True
    stage.begin()
    tables = study_statistics(sims, out)
    write_atomic(tables_file, lambda p: p.write_bytes(pickle.dumps(tables)))
    stage.done([tables_file, *(out / "tables" / f"{n}.{ext}" for n in TABLES for ext in ("csv", "md"))])
    return tables, False


def run_study(processed: Path, out: Path, cache: Path, workers: int | None = None,
              only: list[str] | None = None, sensitivity: bool = True, progress: bool = True,
              settings: ModelSettings = DEFAULT_SETTINGS, scheduler: str | None = None,
              executor: Executor | None = None) -> StudyResult:
    """The scaling rule, the batch with its constants (`run_simulations`, on `executor` if given)
    and its tables (`statistics_of`); the figures: pipelines.figures.result_figures.study_figures."""
    t0 = time.perf_counter()
    sims, rows, batch_stats, scaling = run_simulations(processed, out, cache, workers, only, sensitivity,
                                                       progress, settings, scheduler, executor=executor)
    t_batch = time.perf_counter()
    tables, reused = statistics_of(sims, out)
    by_id = {r["sim_id"]: r for r in rows}
    emg = emg_table(sims, by_id, processed, out)
    return StudyResult(sims=sims, rows=by_id, batch=batch_stats, scaling=scaling,
                       settings=scaling["settings"], **tables, statistics_reused=reused, emg=emg,
                       seconds={"batch": t_batch - t0, "statistics": time.perf_counter() - t_batch})


def emg_table(sims: pd.DataFrame, rows: dict[str, dict], processed: Path, out: Path) -> pd.DataFrame:
    """The predictions against the measured EMG (pipelines.study.emg_comparison), written to
    out/results/emg_comparison.csv when any trial has EMG (removed when none has)."""
    from pipelines.study.emg_comparison import COMPARISON_FILE, emg_comparison
    table = emg_comparison(sims, rows, processed)
    path = out / "results" / COMPARISON_FILE
    if len(table):
        write_atomic(path, lambda p: table.to_csv(p, index=False, float_format="%.6g"))
    else:
        path.unlink(missing_ok=True)
    return table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.study", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper"))
    ap.add_argument("--cache", type=Path, default=Path("data/simulations/cache"))
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    add_scheduler_option(ap)
    add_model_options(ap)
    ap.add_argument("--only", nargs="*", default=None, help="cyclist, condition, fibres, cost or task")
    ap.add_argument("--no-sensitivity", action="store_true")
    args = ap.parse_args(argv)
    try:
        res = run_study(args.processed, args.out, args.cache, args.jobs, args.only, not args.no_sensitivity,
                        settings=settings_from(args), scheduler=args.scheduler)
    except KeyboardInterrupt:
        print("interrupted: finished simulations stay cached", file=sys.stderr)
        return 130
    except (SchedulerUnreachable, MuscleSetError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sims, sc = res.sims, res.scaling
    print(f"scaling rule: s_meta = {sc['s_meta']:.6g}, s_act = {sc['s_act']:g} from {sc['note']}")
    print(f"{len(sims)} simulations ({res.batch['solved']} solved, {res.batch['cached']} from the cache), "
          f"{(sims.status != 'optimal').sum()} failed{executor_note(res.batch)}")
    return 0 if (sims.status == "optimal").all() else 1


if __name__ == "__main__":
    sys.exit(main())
