"""The run's own accounting: where a run that solved simulations spent its wall time, against
what it could not avoid, its solves.

The floor is Ipopt's CPU (each result's `ipopt_cpu_s`: the solve alone, without the making of
its compiled problem) summed per worker and averaged over the workers that solved; the ratio is
the run's wall time over it. The overhead is broken into what the run measured of itself: the
compiled problems' conversion and solver creation (each result's `setup_s`) and the models'
builds with their trials' parameters (`build_s`), both per worker, the workers' start, the stages
(virtual lab, processing, figures, the result figures), the report and the set-up check; what is
left is "other" (reading solutions, a worker waiting for work, scheduling, statistics). A run that solved nothing keeps the accounting of the run that computed
its results (`ACCOUNTING_FILE` beside them) and adds only its own wall time.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from pipelines.runtime.atomic import write_text_atomic

ACCOUNTING_FILE = "run_accounting.json"


@dataclass
class RunClock:
    """What pipelines.reproduce measured of a run as it went: its start (time.perf_counter),
    each stage's seconds, the result figures' and the set-up check's."""

    started: float
    stage_seconds: dict[str, float] = field(default_factory=dict)
    result_figures_s: float = 0.0
    setup_check_s: float = 0.0
    cache: Path | None = None  # the results' cache: every result the run solved is read there


def per_worker(rows: list[dict]) -> dict[str, dict[str, float]]:
    """Each worker's (the result's `worker`) Ipopt CPU, compiled-problem set-up, model builds and
    count of the results in `rows`, one per cache key."""
    workers: dict[str, dict[str, float]] = {}
    for r in {r.get("cache_key", id(r)): r for r in rows}.values():
        t = r.get("timings", {})
        w = workers.setdefault(str(r.get("worker", "unknown")),
                               {"ipopt_cpu_s": 0.0, "setup_s": 0.0, "build_s": 0.0, "simulations": 0})
        w["ipopt_cpu_s"] += float(t.get("ipopt_cpu_s", t.get("solve_s", 0.0)) or 0.0)
        w["setup_s"] += float(t.get("setup_s", 0.0) or 0.0)
        w["build_s"] += float(t.get("build_s", 0.0) or 0.0)
        w["simulations"] += 1
    return workers


def account(clock: RunClock, solved_rows: list[dict], startup_s: float | None, report_s: float,
            wall_s: float) -> dict:
    """The accounting of a run that solved `solved_rows` (see the module's docstring)."""
    workers = per_worker(solved_rows)
    n = max(len(workers), 1)
    floor = sum(w["ipopt_cpu_s"] for w in workers.values()) / n
    stage = {k.split(" (")[0]: v for k, v in clock.stage_seconds.items()}
    overhead = {"conversion and solver creation": sum(w["setup_s"] for w in workers.values()) / n,
                "model builds": sum(w["build_s"] for w in workers.values()) / n,
                "starting the workers": startup_s or 0.0,
                "the virtual lab": stage.get("virtual lab", 0.0),
                "processing": stage.get("processing", 0.0),
                "figures 1 and 3": stage.get("figures", 0.0),
                "the result figures": clock.result_figures_s,
                "the report": report_s,
                "the set-up check": clock.setup_check_s}
    return {"computed_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "wall_s": wall_s,
            "solved": sum(int(w["simulations"]) for w in workers.values()), "workers": workers,
            "floor_s": floor, "ratio": wall_s / floor if floor > 0 else None, "overhead_s": overhead,
            "other_s": wall_s - floor - sum(overhead.values())}


def keep_or_load(results: Path, acc: dict | None) -> dict | None:
    """This run's accounting written beside the results (atomically) when it solved anything;
    else the one the run that computed them wrote, if any."""
    if acc is not None:
        write_text_atomic(results / ACCOUNTING_FILE, json.dumps(acc, indent=1))
        return acc
    return load_accounting(results)


def load_accounting(results: Path) -> dict | None:
    """The accounting kept beside the results, if a run wrote one."""
    try:
        return json.loads((results / ACCOUNTING_FILE).read_text())
    except (OSError, ValueError):
        return None


def summary(acc: dict) -> str:
    """One line: wall, floor and ratio."""
    ratio = "-" if acc.get("ratio") is None else f"{acc['ratio']:.1f}"
    return (f"wall {acc['wall_s']:.1f} s for {acc['solved']} solves; Ipopt's CPU {acc['floor_s']:.1f} s per "
            f"worker over {len(acc['workers'])}: {ratio} times that floor")


def accounting_lines(acc: dict | None, this_run_s: float, solved_now: bool) -> list[str]:
    """The report's paragraph on the run that computed the results."""
    if acc is None:
        return []
    cpu = ", ".join(f"{w['ipopt_cpu_s']:.1f} s ({int(w['simulations'])} solves)" for w in acc["workers"].values())
    parts = ", ".join(f"{k} {v:.1f} s" for k, v in acc["overhead_s"].items())
    L = [f"**The run that computed these results** ({acc['computed_utc']} UTC): {summary(acc)}. "
         f"Ipopt's CPU per worker: {cpu}. Beyond the floor: {parts} (conversion and solver creation and "
         f"model builds per worker); other (reading solutions, waiting for work, scheduling, statistics) "
         f"{acc['other_s']:.1f} s."]
    if not solved_now:
        L.append(f"This run solved nothing and took {this_run_s:.1f} s.")
    return L


def solved_rows(keys: list[str], cache: Path | None, rows: list[dict]) -> list[dict]:
    """The results of the solves with these cache keys: read from `cache` (every one the run
    solved, the scaling rule's references of other muscle sets too), else from `rows`."""
    known = {r.get("cache_key"): r for r in rows}
    out = []
    for key in keys:
        try:
            out.append(json.loads((cache / f"{key}.json").read_text()) if cache else known[key])
        except (OSError, ValueError, KeyError):
            if key in known:
                out.append(known[key])
    return out
