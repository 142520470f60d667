"""Task functions for tests/test_dask.py and tests/test_batch.py, in a module of their own: Dask workers receive
functions by reference and must be able to import them,
which a function defined inside a test is not."""
from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path


def square_or_die(x: int, flag_dir: str) -> int:
    """Kills its own worker process: always for x < 0, on its first try for x == 13; raises for
    x == 7; else x squared."""
    flag = Path(flag_dir) / f"{x}.tried"
    if x < 0 or (x == 13 and not flag.exists()):
        flag.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    if x == 7:
        raise RuntimeError("seven is not allowed")
    return x * x


def run_job_noting_environment(job, processed, key):
    """pipelines.study.batch.run_job, with what the worker process saw recorded in the result's
    metadata: its process id and where `pipelines` was imported from."""
    import pipelines
    from pipelines.study.batch import run_job
    result, extra = run_job(job, processed, key)
    return result, extra | {"worker_pid": os.getpid(), "worker_pipelines": pipelines.__file__}


# --- two runs racing to write one key (test_two_runs_writing_one_key_leave_a_whole_pair) ---------

def constructed_job(job, processed, key):
    """A stand-in for run_job: a constructed 'optimal' result whose series and metadata both
    name the run that made it ($RACE_WRITER), so that a JSON from one run beside the CSV of
    another shows. No solve: the race is about writing."""
    import pandas as pd

    from model.results import Result
    writer = os.environ["RACE_WRITER"]
    series = pd.DataFrame({"time_s": [0.0, 0.5, 1.0], "writer": [writer] * 3})
    result = Result(status="optimal", message="constructed", iterations=1, seed=job.seed, objective=1.0,
                    terms={}, shares={}, timings={}, series=series)
    return result, {"sim_id": job.sim_id, "writer": writer}


class InlineExecutor:
    """Runs each task in this process (the race test needs no workers: only the parent writes)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    def run(self, fn, tasks):
        from pipelines.runtime.executor import Outcome
        for key, args in tasks.items():
            yield Outcome(key, value=fn(*args))


def _slow_write_atomic(target, write):
    """pipelines.runtime.atomic.write_atomic, holding its temporary file for RACE_HOLD_S seconds: long
    enough for the other run to start, look for stale files and try to write the same key."""
    from pipelines.runtime.atomic import write_atomic

    def slow(p):
        write(p)
        time.sleep(float(os.environ.get("RACE_HOLD_S", "0.5")))
    return write_atomic(target, slow)


def race_main(processed: str, cache: str, wait_for_tmp: bool) -> None:
    """One run of run_batch on `cache` with one constructed job; prints its rows as JSON. With
    `wait_for_tmp`, starts once the other run is writing (a temporary file is in the cache)."""
    import pipelines.study.batch as batch
    import pipelines.study.simulate as simulate
    from pipelines.study.batch import Job, run_batch
    cache = Path(cache)
    if wait_for_tmp:
        deadline = time.monotonic() + 60
        while not list(cache.glob(".*.tmp*")) and time.monotonic() < deadline:
            time.sleep(0.005)
    batch.run_job = constructed_job
    simulate.write_atomic = _slow_write_atomic
    job = Job("race", "isometric", "C01_isometric", "slow-fast", "act")
    rows, stats = run_batch(Path(processed), cache, [job], workers=1, progress=False,
                            executor=InlineExecutor())
    print(json.dumps({"rows": rows, "solved": stats["solved"]}, default=str), flush=True)


if __name__ == "__main__":
    race_main(sys.argv[1], sys.argv[2], sys.argv[3] == "second")
