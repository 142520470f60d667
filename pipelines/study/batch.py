"""A batch of simulations (jobs: pipelines.study.jobs), in parallel and cached.

Each result is cached under a SHA-256 of everything it depends on: the processed trial and the
cyclist's model (file contents), the fibre types, the cost, the model settings (cost constants,
curve parameters, peak efficiencies, muscle set: `Job.settings`), the seeds, and the code a job
runs: every project module that `JOB_CODE` imports and the data they read, found from the
imports (solving.provenance.code_digest), so a rerun with nothing changed solves nothing and an
edit redoes exactly what it can change. A failed solve is
retried from other seeds (`RETRY_SEEDS`), then reported as failed. An exception (a bug, or a
trial the problem cannot be built from) is an error: reported with its traceback, not retried.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import time
from dataclasses import asdict
from pathlib import Path
from typing import Iterable


from solving.provenance import code_digest, file_lock, sha256_file
from pipelines.runtime.atomic import write_text_atomic
from pipelines.runtime.executor import Executor, Outcome, make_executor
from pipelines.runtime.machine import machine_description
from pipelines.processing.processed import trial_meta
from pipelines.study.jobs import Job

#: the module whose `simulate` a job runs (it builds the problem, from the trial on, and solves
#: it) and the one that writes its result's files: what they import, at any depth, is the code a
#: cached result depends on
JOB_CODE = ("pipelines.study.one_simulation", "pipelines.study.result_files")
#: lock files in the cache folder (no leading dot: that marks temporary files). Every run holds
#: RUN_LOCK shared; a run that can take it exclusively at its start is alone and may remove
#: temporary files. WRITE_LOCK is held while one result is written.
RUN_LOCK, WRITE_LOCK = "runs.lock", "write.lock"
#: seeds tried after a failure, in order (the first attempt uses the job's own seed)
RETRY_SEEDS = (101, 202)


def code_version() -> str:
    """SHA-256 of the code a job runs (JOB_CODE and all it imports, with the data they read)."""
    return code_digest(JOB_CODE)


def cache_key(job: Job, processed: Path, version: str) -> str:
    """The job's result's key: the bytes of its processed trial, the trial's metadata and the
    cyclist's model, its fibre types, cost, settings and seeds (its own and RETRY_SEEDS), and
    `version` (code_version)."""
    folder = processed / job.trial.split("_")[0]
    meta = trial_meta(processed, job.trial)
    inputs = [sha256_file(folder / name) for name in (f"{job.trial}.csv", f"{job.trial}.json", meta["model_file"])]
    blob = json.dumps({"inputs": inputs, "fibres": [asdict(f) for f in job.fibre_types], "cost": job.cost,
                       "settings": asdict(job.settings), "seed": job.seed, "retry_seeds": RETRY_SEEDS,
                       "code": version}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def run_job(job: Job, processed: Path, key: str) -> tuple:
    """In a worker: solve (retrying from other seeds after a solver failure, not after an error);
    returns the result and its metadata. Writes nothing: the parent caches a result once it has
    it whole."""
    from solving.result import error_result
    from pipelines.study.one_simulation import simulate
    t0 = time.perf_counter()
    attempts = []
    for seed in (job.seed, *RETRY_SEEDS):
        try:
            result = simulate(processed, job.trial, job.fibre_types if job.task == "sensitivity" else job.fibres,
                              job.cost, seed, settings=job.settings)
        except Exception as exc:  # building the problem raised: an error, not a solver failure
            result = error_result(exc, seed)
        attempts.append({"seed": seed, "status": result.status, "message": result.message})
        if result.status != "failed":  # solved, or an error that another seed would not cure
            break
    extra = {**asdict(job), "seed": result.seed, "attempts": attempts, "cache_key": key,
             "pf1_type": job.fibre_types[0].name, "pf2_type": job.fibre_types[1].name,
             "muscles": job.muscles, "muscle_units": muscle_units(job),
             "wall_s": time.perf_counter() - t0, "computed_on": machine_description(),
             "worker": f"{platform.node()}:{os.getpid()}",  # the run's accounting sums per worker
             "computed_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}
    return result, extra


def muscle_units(job: Job) -> list[dict]:
    """The job's units: name, muscle (reference-model name), fibre slot (None: not split), fibre
    type and F0 (N, the reference model's, unscaled: scaling leaves F0 alone)."""
    from model.units import problem_units
    return [{"unit": u.name, "muscle": u.path, "slot": u.slot, "fibre": u.fibre.name, "F0_n": u.mtu.F0}
            for u in problem_units(job.fibre_types, 1.0, None, job.settings.muscles)]


def classify(outcome: Outcome) -> str:
    """What one job's outcome is, the one place that decides it:
    "solved" (Ipopt's optimum), "failed" (the solver did not converge from any seed: a result
    too, cached as failed), "error" (the job raised: nothing cached, reported), "crashed" (its
    worker died on every try: nothing cached, reported)."""
    if outcome.crashed:
        return "crashed"
    if outcome.error:
        return "error"
    result, _ = outcome.value
    if result.status == "error":  # an exception inside the solve: a bug to report, not a result
        return "error"
    return "solved" if result.ok else "failed"


def _crash_file(cache: Path, key: str) -> Path:
    return cache / f"{key}.crash.txt"


def record_outcome(outcome: Outcome, cache: Path) -> str:
    """Cache a job's result (written atomically, series first, JSON last: the JSON's presence
    means a whole result) or write its crash file; returns the classification. A result is
    written once: under WRITE_LOCK, and not if another run has written that key meanwhile
    (its pair stays whole; a reader that has its JSON never gets another run's series)."""
    from pipelines.study.result_files import write_result
    kind = classify(outcome)
    key = outcome.key
    with file_lock(cache / WRITE_LOCK):
        if kind in ("solved", "failed"):
            result, extra = outcome.value
            if not (cache / f"{key}.json").is_file():
                write_result(result, cache, key, extra | {"worker_attempts": outcome.attempts})
            _crash_file(cache, key).unlink(missing_ok=True)
        elif kind == "error" and outcome.value is not None:
            result, _ = outcome.value
            write_text_atomic(_crash_file(cache, key), result.traceback or result.message)
        else:
            write_text_atomic(_crash_file(cache, key), outcome.crashed or outcome.error)
    return kind


def clean_cache(cache: Path, keys: Iterable[str], temporary: bool = True) -> list[Path]:
    """Remove what an earlier, interrupted or crashed run left: crash files of the jobs about
    to run or already cached (they are stale either way) and, if `temporary` (no other run is
    using the cache: its files being written are temporary files too), half-written temporary
    files."""
    stale = [_crash_file(cache, k) for k in keys if _crash_file(cache, k).is_file()]
    stale += [p for p in cache.glob(".*.tmp*") if p.is_file()] if temporary else []
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def structure_of(job: Job) -> tuple:
    """What of a job's model structure the job itself says (a trial's nodes and ankle support
    are the trial's): its number of fibre types and the settings as
    model.declaration.structure_key_settings keeps them (the two costs are one structure:
    model.ocp.cost_act)."""
    from model.declaration import structure_key_settings
    return len(job.fibre_types), structure_key_settings(job.settings, True)[0]


def order_by_structure(jobs: list[Job], nodes: list | None = None) -> list[Job]:
    """The jobs in the order the workers take them: the first job of each model structure, the
    structures with the most muscle units (then the most nodes, `nodes`: each job's trial's, for a
    batch over trials of several grids) first, then the rest structure by structure, those
    with the fewest first. A structure's compiled solver costs seconds to make (about 4 s
    for the triceps surae's 7 units, 2 s for the study's 3, saving included; about linear in the
    nodes; loading the conversion another process saved spares the conversion, not the
    solver's creation: solving.compiled_route), and each worker keeps one built model per
    structure (pipelines.study.one_simulation.model_for): so the workers make different
    structures at the start, the slowest at once, and no make lands at the batch's tail; the
    executor then gives a worker the next job of a structure it has (`run_batch`'s groups), so a
    structure is made on a second worker only where the first has no other work left."""
    return [jobs[i] for i in _structure_order(jobs, nodes)]


def _structure_order(jobs: list[Job], nodes: list | None = None) -> list[int]:
    """order_by_structure's order, as positions in `jobs`."""
    nodes = list(nodes) if nodes is not None else [None] * len(jobs)
    groups: dict[tuple, list[int]] = {}
    for i, (j, n) in enumerate(zip(jobs, nodes)):
        groups.setdefault((structure_of(j), n), []).append(i)
    slowest_first = sorted(groups.values(), key=lambda g: (-len(muscle_units(jobs[g[0]])), -(nodes[g[0]] or 0)))
    return [g[0] for g in slowest_first] + [i for g in reversed(slowest_first) for i in g[1:]]


def run_batch(processed: Path | list[Path], cache: Path, jobs: list[Job], workers: int | None = None,
              progress: bool = True, executor: Executor | None = None,
              scheduler: str | None = None) -> tuple[list[dict], dict]:
    """Run what the cache lacks on `executor`, or on make_executor(workers, scheduler): a Dask
    LocalCluster of `workers` processes by default, or the Dask cluster at `scheduler`
    ("tcp://host:8786"). `processed`: the folder of the jobs' processed trials, or a list of one
    folder per job (a sweep's input variants in one batch, so that no worker waits for the
    last job of one variant before the next variant's start). Only this
    process writes the cache. Returns (scalars per job, stats). Ctrl-C stops it at once
    (KeyboardInterrupt propagates; finished results stay cached, nothing of an interrupted solve
    is). Two runs may share a cache folder (on one machine or on several): each result is
    written whole, once (record_outcome)."""
    folders = ([Path(processed)] * len(jobs) if isinstance(processed, (str, os.PathLike))
               else [Path(p) for p in processed])
    if len(folders) != len(jobs):
        raise ValueError(f"run_batch: {len(folders)} processed folders for {len(jobs)} jobs")
    cache.mkdir(parents=True, exist_ok=True)
    with file_lock(cache / RUN_LOCK, shared=True) as alone:  # alone: temporary files are stale
        return _run_missing(folders, cache, jobs, workers, progress, executor, scheduler, alone)


def _run_missing(folders: list[Path], cache: Path, jobs: list[Job], workers: int | None, progress: bool,
                 executor: Executor | None, scheduler: str | None, alone: bool) -> tuple[list[dict], dict]:
    version = code_version()
    keys = [cache_key(job, folder, version) for job, folder in zip(jobs, folders)]
    clean_cache(cache, dict.fromkeys(keys), temporary=alone)
    # one solve per cache key: two jobs of one key (the scaling rule's reference and the study's
    # own job of that trial) are one simulation
    missing: dict[str, int] = {}
    for i, key in enumerate(keys):
        if not (cache / f"{key}.json").is_file():
            missing[key] = i
    todo = list(missing.values())
    # several folders may hold several grids, each its own structure
    grids = [trial_meta(folders[i], jobs[i].trial).get("nodes") for i in todo] if len(set(folders)) > 1 else None
    grid_of = dict(zip(todo, grids or ()))
    todo = [todo[k] for k in _structure_order([jobs[i] for i in todo], grids)]
    groups = {keys[i]: (structure_of(jobs[i]), grid_of.get(i)) for i in todo}
    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    kinds: dict[str, int] = {}
    errors: dict[str, dict] = {}  # this run's errors: what the job tried (not cached)
    run_on: dict = {}             # which executor ran them, and its start-up time
    if todo:
        # described here first, where the set-up check has usually imported cyipopt already:
        # workers on this machine then read its stamp instead of each importing cyipopt and
        # SciPy (0.8 s of CPU) to ask its Ipopt version
        machine_description()
        from tqdm import tqdm
        bar = tqdm(total=len(todo), desc="simulations", unit="sim", disable=not progress)
        tasks = {keys[i]: (jobs[i], folders[i], keys[i]) for i in todo}
        ex = executor or make_executor(min(workers, len(tasks)), scheduler)
        try:
            for outcome in ex.run(run_job, tasks, groups):  # a structure on as few workers as may be
                kind = record_outcome(outcome, cache)  # one job's fault does not stop the batch
                kinds[kind] = kinds.get(kind, 0) + 1
                if kind == "error" and outcome.value is not None:
                    errors[outcome.key] = outcome.value[1]
                bar.update()
        finally:
            bar.close()
            run_on = {"executor": type(ex).__name__, "startup_s": getattr(ex, "startup_s", None)}
            if executor is None:   # ours: close it (a LocalCluster's workers end here)
                ex.__exit__(None, None, None)
    rows = []
    for j, key in zip(jobs, keys):
        path = cache / f"{key}.json"
        if path.is_file():
            # the row is this job's, also when another job of the same key (same simulation) wrote it
            rows.append(json.loads(path.read_text()) | {"sim_id": j.sim_id, "task": j.task,
                                                        "series_file": str(cache / f"{key}.csv")})
        else:
            crash = _crash_file(cache, key)
            trace = crash.read_text() if crash.is_file() else ""
            rows.append({**asdict(j), **errors.get(key, {}), "status": "error", "traceback": trace,
                         "message": trace.strip().splitlines()[-1] if trace else "no result"})
    # counted by key: two jobs of one key are one simulation
    return rows, {"solved": len(todo), "cached": len(set(keys) - set(missing)),
                  "wall_s": time.perf_counter() - t0,
                  "workers": workers, "outcomes": kinds, **run_on,
                  "solved_keys": sorted(missing), "job_keys": keys}


def merge_batch_stats(first: dict, second: dict) -> dict:
    """The stats of two run_batch calls, the second after the first, as those of one batch of
    the second's jobs: a job the first solved counts as solved, not as taken from the cache."""
    solved = set(first["solved_keys"]) | set(second["solved_keys"])
    outcomes = {k: first["outcomes"].get(k, 0) + second["outcomes"].get(k, 0)
                for k in {*first["outcomes"], *second["outcomes"]}}
    run_on = {k: first.get(k) if second.get(k) is None else second[k] for k in ("executor", "startup_s")}
    return {**second, **run_on, "solved": len(solved), "outcomes": outcomes,
            "cached": len(set(second["job_keys"]) - solved),
            "wall_s": first["wall_s"] + second["wall_s"], "solved_keys": sorted(solved)}
