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


def touch(path: str) -> str:
    """Makes the file `path`; returns it."""
    Path(path).touch()
    return path


def run_job_noting_environment(job, processed, key):
    """pipelines.study.batch.run_job, with what the worker process saw recorded in the result's
    metadata: its process id and where `pipelines` was imported from."""
    import pipelines
    from pipelines.study.batch import run_job
    result, extra = run_job(job, processed, key)
    return result, extra | {"worker_pid": os.getpid(), "worker_pipelines": pipelines.__file__}


# --- two runs racing to write one key (test_two_runs_writing_one_key_leave_a_whole_pair) ---------
# The runs follow each other by files, not by time: the second starts once the first has a
# temporary file in the cache (it is writing, under the write lock), and the first keeps its files
# temporary until the second's job has started ($RACE_SECOND_SOLVING), i.e. until the second has
# looked for stale files and found the key missing. With a fixed hold instead, a second run slower
# to start than the hold (a busy machine) found the first's result already there and solved nothing.

#: seconds either run waits for the other at most (a bound against a hang only: the other run
#: may be slow to start on a busy machine; if it never comes, the test fails on what it finds)
RACE_WAIT_S = 120


def _wait_for(done, what: str) -> None:
    deadline = time.monotonic() + RACE_WAIT_S
    while not done():
        if time.monotonic() > deadline:
            print(f"waited {RACE_WAIT_S} s for {what}", file=sys.stderr, flush=True)
            return
        time.sleep(0.005)


def constructed_job(job, processed, key):
    """A stand-in for run_job: a constructed 'optimal' result whose series and metadata both
    name the run that made it ($RACE_WRITER), so that a JSON from one run beside the CSV of
    another shows. No solve: the race is about writing. In the second run, it first says that
    run is solving the key ($RACE_SECOND_SOLVING)."""
    import pandas as pd

    from solving.result import Result
    writer = os.environ["RACE_WRITER"]
    if writer == "second":
        Path(os.environ["RACE_SECOND_SOLVING"]).touch()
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

    def run(self, fn, tasks, groups=None):
        from pipelines.runtime.executor import Outcome
        for key, args in tasks.items():
            yield Outcome(key, value=fn(*args))


def _write_atomic_once_the_second_solves(target, write):
    """pipelines.runtime.atomic.write_atomic, keeping its temporary file until the second run is
    solving the key (the first run's writes; the second's go straight through)."""
    from pipelines.runtime.atomic import write_atomic
    gate = Path(os.environ["RACE_SECOND_SOLVING"])

    def held(p):
        write(p)
        _wait_for(gate.exists, "the second run to solve the key")
    return write_atomic(target, held)


def race_main(processed: str, cache: str, second: bool) -> None:
    """One run of run_batch on `cache` with one constructed job; prints its rows as JSON. The
    `second` run starts once the other run is writing (a temporary file is in the cache)."""
    import pipelines.study.batch as batch
    import pipelines.study.result_files as result_files
    from pipelines.study.batch import run_batch
    from pipelines.study.jobs import Job
    cache = Path(cache)
    if second:
        _wait_for(lambda: list(cache.glob(".*.tmp*")), "the first run to write")
    batch.run_job = constructed_job
    result_files.write_atomic = _write_atomic_once_the_second_solves
    job = Job("race", "isometric", "C01_isometric", "slow-fast", "act")
    rows, stats = run_batch(Path(processed), cache, [job], workers=1, progress=False,
                            executor=InlineExecutor())
    print(json.dumps({"rows": rows, "solved": stats["solved"]}, default=str), flush=True)


if __name__ == "__main__":
    race_main(sys.argv[1], sys.argv[2], sys.argv[3] == "second")
