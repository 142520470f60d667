"""The study's batch and everything computed from it: `python -m pipelines.study`.

Runs (or reuses from the cache) every simulation of the batch, writes
paper/results/simulations.csv, paper/tables/table1.csv (+ .md) and table1_stats.csv (+ .md),
Figures 2 and 4-7, and returns what the report needs.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import pandas as pd

from pipelines.atomic import write_atomic, write_text_atomic
from pipelines.batch import Job, run_batch, study_jobs
from pipelines.executor import SchedulerUnreachable, add_scheduler_option, executor_note
from pipelines.results_figures import RESULT_FIGURES
from pipelines.statistics import anova_and_posthoc, markdown_table, ratio_table, simulations_table, table1


def _fields(j: Job) -> dict[str, str]:
    cyclist, condition = j.trial.split("_", 1)
    return {"cyclist": cyclist, "condition": condition, "fibres": j.fibres, "cost": j.cost, "task": j.task}


def select(jobs: list[Job], only: list[str] | None) -> list[Job]:
    """The jobs that --only names: each term is a cyclist, a condition label (or 'isometric'), a
    fibre combination, a cost or a task; terms of one kind are alternatives, kinds combine, so
    `--only C01 60rpm_13Nm 140rpm_13Nm` is cyclist C01 at either condition. An unknown term is an
    error that lists the known ones."""
    if not only:
        return jobs
    known: dict[str, set[str]] = {}
    for j in jobs:
        for kind, value in _fields(j).items():
            known.setdefault(kind, set()).add(value)
    wanted: dict[str, set[str]] = {}
    for term in only:
        kinds = [k for k, values in known.items() if term in values]
        if not kinds:
            raise ValueError(f"--only {term!r} matches no simulation; known: " + "; ".join(
                f"{k}: {', '.join(sorted(v))}" for k, v in known.items()))
        for k in kinds:
            wanted.setdefault(k, set()).add(term)
    return [j for j in jobs if all(_fields(j)[k] in v for k, v in wanted.items())]


def run_study(processed: Path, out: Path, cache: Path, workers: int | None = None,
              only: list[str] | None = None, sensitivity: bool = True, progress: bool = True,
              scheduler: str | None = None) -> dict:
    t0 = time.perf_counter()
    jobs = select(study_jobs(processed, sensitivity), only)
    rows, batch_stats = run_batch(processed, cache, jobs, workers, progress, scheduler=scheduler)
    by_id = {r["sim_id"]: r for r in rows}
    sims = simulations_table(rows, processed)
    write_atomic(out / "results" / "simulations.csv", lambda p: sims.to_csv(p, index=False, float_format="%.6g"))
    t_batch = time.perf_counter()
    ratios = ratio_table(sims)
    t1 = table1(ratios) if len(ratios) else pd.DataFrame()
    stats = anova_and_posthoc(ratios) if len(ratios) else pd.DataFrame()
    for name, df in (("table1", t1), ("table1_stats", stats)):
        write_atomic(out / "tables" / f"{name}.csv", lambda p, df=df: df.to_csv(p, index=False, float_format="%.6g"))
        write_text_atomic(out / "tables" / f"{name}.md", markdown_table(df) if len(df) else "(no data)\n")
    t_stats = time.perf_counter()
    figures, failed_figures = [], {}
    # the study's figures show its conditions; a batch without them (an OpenSim-route-only --raw)
    # has its trials in simulations.csv and the report's "A real cyclist" section instead
    study_figures = RESULT_FIGURES if sims.study_condition.astype(bool).any() else {}
    for name, make in study_figures.items():
        try:
            figures += make(sims, by_id, processed, out / "figures")
        except Exception as exc:  # a figure that cannot be drawn is reported, the rest go on
            failed_figures[name] = f"{type(exc).__name__}: {exc}"
    if (sims.task == "isometric").any():  # an OpenSim-route-only --raw has no isometric task
        try:
            from pipelines.figures import fig4
            figures += fig4(out / "figures", processed, rows=by_id)
        except Exception as exc:
            failed_figures["fig4"] = f"{type(exc).__name__}: {exc}"
    try:  # trials outside the study's conditions (the real cyclist), reported apart
        from pipelines.real_cyclist import real_cyclist_figure
        figures += real_cyclist_figure(sims, by_id, processed, out / "figures")
    except Exception as exc:
        failed_figures["real_cyclist"] = f"{type(exc).__name__}: {exc}"
    t_fig = time.perf_counter()
    return {"sims": sims, "ratios": ratios, "table1": t1, "stats": stats, "batch": batch_stats,
            "figures": figures, "failed_figures": failed_figures,
            "seconds": {"batch": t_batch - t0, "statistics": t_stats - t_batch, "figures": t_fig - t_stats}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.study", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper"))
    ap.add_argument("--cache", type=Path, default=Path("data/simulations/cache"))
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    add_scheduler_option(ap)
    ap.add_argument("--only", nargs="*", default=None, help="cyclist, condition, fibres, cost or task")
    ap.add_argument("--no-sensitivity", action="store_true")
    args = ap.parse_args(argv)
    try:
        res = run_study(args.processed, args.out, args.cache, args.jobs, args.only, not args.no_sensitivity,
                        scheduler=args.scheduler)
    except KeyboardInterrupt:
        print("interrupted: finished simulations stay cached", file=sys.stderr)
        return 130
    except SchedulerUnreachable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sims = res["sims"]
    print(f"{len(sims)} simulations ({res['batch']['solved']} solved, {res['batch']['cached']} from the cache), "
          f"{(sims.status != 'optimal').sum()} failed{executor_note(res['batch'])}")
    return 0 if (sims.status == "optimal").all() and not res["failed_figures"] else 1


if __name__ == "__main__":
    sys.exit(main())
