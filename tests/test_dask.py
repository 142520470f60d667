"""The batch on Dask (pipelines.runtime.executor.DaskExecutor): the same results as the same jobs
solved in this process, on a LocalCluster and on an existing cluster reached with --scheduler;
dead workers retried or reported; errors with their tracebacks; and a cache that two runs can
write at once."""
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

import pipelines.study.batch as batch
from pipelines.study.batch import run_batch
from pipelines.runtime.executor import DaskExecutor
from pipelines.study.jobs import select, study_jobs

from dask_cluster import _free_port, cluster  # noqa: F401 - cluster is a fixture
from dask_tasks import RACE_WAIT_S

REPO = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
#: the reduced batch: one cyclist, one condition, one fibre combination, both costs
REDUCED = ["C01", "60rpm_13Nm", "slow-fast"]


@pytest.fixture(scope="module")
def lab(virtual_lab):
    return virtual_lab[0]


@pytest.fixture(scope="module")
def study_settings():
    """The study's constants (the defaults), so that the study run through --scheduler can be
    compared with the batches below."""
    from model.defaults import DEFAULT_SETTINGS
    return DEFAULT_SETTINGS


@pytest.fixture(scope="module")
def by_processes(lab, study_settings, tmp_path_factory):
    """The reduced batch solved in this process, one job after another (batch.run_job, as a
    worker runs it): the reference."""
    from pipelines.study.result_files import write_result
    out = tmp_path_factory.mktemp("in_this_process")
    jobs = select(study_jobs(lab / "processed", sensitivity=False, settings=study_settings), REDUCED)
    reference = {}
    for j in jobs:
        result, _ = batch.run_job(j, lab / "processed", j.sim_id)
        write_result(result, out, j.sim_id)
        reference[j.sim_id] = {"status": result.status, "objective": result.objective,
                               "series_file": str(out / f"{j.sim_id}.csv")}
    assert len(reference) == 2
    return reference


def _same_results(rows: dict, reference: dict) -> None:
    assert set(rows) == set(reference)
    for sim_id, r in rows.items():
        assert r["status"] == reference[sim_id]["status"] == "optimal", sim_id
        assert r["objective"] == pytest.approx(reference[sim_id]["objective"], rel=1e-9, abs=1e-12), sim_id
        a, b = pd.read_csv(r["series_file"]), pd.read_csv(reference[sim_id]["series_file"])
        assert list(a.columns) == list(b.columns)
        assert abs(a.to_numpy() - b.to_numpy()).max() < 1e-9, sim_id


@pytest.mark.slow
def test_a_local_cluster_gives_the_results_of_this_process(lab, study_settings, by_processes, tmp_path,
                                                          monkeypatch):
    # the workers import `pipelines` from this checkout
    from dask_tasks import run_job_noting_environment
    monkeypatch.setattr(batch, "run_job", run_job_noting_environment)
    jobs = select(study_jobs(lab / "processed", sensitivity=False, settings=study_settings), REDUCED)
    t0 = time.perf_counter()
    env_before = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")}
    rows, stats = run_batch(lab / "processed", tmp_path / "cache", jobs, workers=2, progress=False)
    print(f"dask: {time.perf_counter() - t0:.2f} s, cluster started in {stats['startup_s']:.2f} s")
    # Dask's nannies set nothing in this process's environment (later subprocesses inherit it)
    assert {k: os.environ.get(k) for k in env_before} == env_before
    assert stats["executor"] == "DaskExecutor" and stats["outcomes"] == {"solved": 2}
    by = {r["sim_id"]: r for r in rows}
    _same_results(by, by_processes)
    for r in rows:
        assert r["worker_pid"] != os.getpid()
        assert Path(r["worker_pipelines"]).resolve().is_relative_to(REPO)
        assert r["worker_attempts"] == 1


def _children(pid: int) -> set[int]:
    """Process ids of the descendants of `pid` (from /proc)."""
    kids = set()
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            ppid = int(next(line for line in status.read_text().splitlines() if line.startswith("PPid:")).split()[1])
        except (OSError, StopIteration, ValueError):
            continue
        if ppid == pid:
            kids.add(int(status.parent.name))
    return kids | {g for k in kids for g in _children(k)}


@pytest.mark.slow
def test_the_same_batch_on_an_existing_cluster_through_scheduler(lab, by_processes, cluster, tmp_path,
                                                                 monkeypatch):
    from dask_tasks import run_job_noting_environment
    from pipelines.study.run import main
    address, worker = cluster
    monkeypatch.setattr(batch, "run_job", run_job_noting_environment)
    cache = tmp_path / "cache"
    rc = main(["--processed", str(lab / "processed"), "--out", str(tmp_path / "paper"), "--cache", str(cache),
               "--scheduler", address, "--only", *REDUCED, "--no-sensitivity"])
    assert rc in (0, 1)  # 1 only if a figure needs conditions the reduced batch lacks
    sims = pd.read_csv(tmp_path / "paper" / "results" / "simulations.csv")
    assert len(sims) == 2 and (sims.status == "optimal").all()
    rows = {}
    for f in cache.glob("*.json"):
        r = json.loads(f.read_text())
        # the rule's reference is the study's own min-activation job of its trial (one cache key)
        sim_id = r["sim_id"].removesuffix("_scaling-reference")
        if sim_id in set(sims.sim_id):
            rows[sim_id] = r | {"sim_id": sim_id, "series_file": str(f.with_suffix(".csv"))}
    _same_results(rows, by_processes)
    # solved by the worker the test started, which is still up: the cluster is not ours to close
    assert {r["worker_pid"] for r in rows.values()} <= _children(worker.pid)
    assert worker.poll() is None
    from distributed import Client
    with Client(address, timeout=120, set_as_default=False) as c:  # a bound against a hang only
        assert len(c.nthreads()) == 1


def test_a_worker_takes_the_next_task_of_a_group_it_has_run_else_the_first_in_line():
    from collections import deque
    from pipelines.runtime.executor import next_in_line
    queue = deque(["a1", "b1", "a2", "c1", "b2"])
    groups = {"a1": "A", "a2": "A", "b1": "B", "b2": "B", "c1": "C"}
    assert next_in_line(queue, groups, set()) == "a1"          # a new worker: the first in line
    assert next_in_line(queue, groups, {"B"}) == "b1"
    assert next_in_line(queue, groups, {"C", "B"}) == "b1"     # the first in line of its groups
    assert next_in_line(queue, groups, {"D"}) == "a1"          # none of its groups left


@pytest.mark.slow
@pytest.mark.parametrize("grouped", [False, True], ids=["in-line", "by-group"])
def test_dead_workers_and_errors_on_a_local_cluster(tmp_path, grouped):
    from dask_tasks import square_or_die
    tasks = {f"t{x}": (x, str(tmp_path)) for x in (1, 13, 2, -1, 3, 7, 4)}
    # by group: each task sent to a worker of its own choosing (a dead one's task to a live one)
    groups = {k: int(k[1:]) % 2 for k in tasks} if grouped else None
    with DaskExecutor(workers=2) as ex:
        assert ex.local_workers == 0  # nothing running yet: the figures are drawn in the caller
        out = {}
        for o in ex.run(square_or_die, tasks, groups):
            assert o.key not in out  # one outcome per task
            out[o.key] = o
        assert isinstance(ex.startup_s, float)  # how long it took is the benchmark's business, not a test's
        assert ex.local_workers == 2   # up, on this machine: the batch's workers can draw the figures
    assert set(out) == set(tasks)
    for x in (1, 2, 3, 4):
        # by group, the next task may go to the worker that has just finished one and kill it
        # before that result is fetched: the result is lost, and the task is run again
        assert out[f"t{x}"].value == x * x and out[f"t{x}"].returned
        assert out[f"t{x}"].attempts == 1 or (grouped and out[f"t{x}"].attempts == 2)
    assert out["t13"].value == 169 and out["t13"].attempts == 2            # killed once, retried
    assert out["t-1"].crashed and out["t-1"].attempts == 2                 # killed every time
    assert "tried 2 times" in out["t-1"].crashed and not out["t-1"].returned
    err = out["t7"].error    # raised: not retried (by group: run again if its error was lost, as above)
    assert err.startswith("RuntimeError: seven is not allowed")
    assert out["t7"].attempts == 1 or (grouped and out["t7"].attempts == 2)
    assert "Traceback (most recent call last)" in err and "in square_or_die" in err


#: seconds the scheduler holds each heartbeat's reply after that beat's worker has begun to close
#: (test_a_closing_worker_waits_for_its_heartbeat): its close reaches the step that closes its
#: connections within milliseconds, so without the wait the beat is cut off
HELD_REPLY_S = 0.3


@pytest.mark.slow
def test_a_closing_worker_waits_for_its_heartbeat(tmp_path, capfd):
    """The LocalCluster closes while every worker has a heartbeat in flight: the scheduler
    answers each beat only once its worker has begun to close (HELD_REPLY_S after), as a busy
    worker reads its reply late. No worker reports a failure (pipelines.runtime.dask_worker.
    HeartbeatEndsFirst: a worker waits for that reply before it closes its connections; without
    it each worker logs "Failed to communicate with scheduler during heartbeat" and a traceback).
    The workers' output is this process's (they inherit its stderr)."""
    import asyncio

    from dask_tasks import square_or_die
    from distributed.core import Status
    ex = DaskExecutor(workers=2)
    held = set()   # workers whose beat the scheduler holds
    try:
        out = {o.key: o.value for o in ex.run(square_or_die, {"t1": (1, str(tmp_path)), "t2": (2, str(tmp_path))})}
        scheduler = ex._cluster.scheduler
        reply = scheduler.handlers["heartbeat_worker"]

        async def reply_once_closing(**msg):
            held.add(msg["address"])
            deadline = time.monotonic() + 60  # a bound against a hang only
            while time.monotonic() < deadline:
                ws = scheduler.workers.get(msg["address"])
                if ws is None or ws.status != Status.running:
                    break
                await asyncio.sleep(0.01)
            await asyncio.sleep(HELD_REPLY_S)
            return reply(**msg)

        scheduler.handlers["heartbeat_worker"] = reply_once_closing
        deadline = time.monotonic() + 60  # a bound against a hang only
        while len(held) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(held) == 2, "the workers sent no heartbeat"
    finally:
        ex.close()
    assert out == {"t1": 1, "t2": 4}
    err = capfd.readouterr().err
    assert "heartbeat" not in err and "Traceback" not in err and "ERROR" not in err, err

@pytest.mark.slow
def test_the_next_task_runs_while_the_caller_records_an_outcome(tmp_path):
    """A worker does not wait for this process: the next task is sent before the caller gets
    the last one's outcome, so it runs while the caller records it (writes a result's files)."""
    from dask_tasks import touch
    first, second = tmp_path / "first", tmp_path / "second"
    with DaskExecutor(workers=1) as ex:
        outcomes = ex.run(touch, {"first": (str(first),), "second": (str(second),)})
        assert next(outcomes).key == "first"
        deadline = time.monotonic() + 60  # a bound against a hang only
        while not second.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert second.exists()  # made while this caller still held the first outcome
        assert [o.key for o in outcomes] == ["second"]


@pytest.mark.slow
def test_an_existing_cluster_retries_a_dead_worker_and_stays_up(cluster, tmp_path):
    from dask_tasks import square_or_die
    address, worker = cluster
    tasks = {f"t{x}": (x, str(tmp_path)) for x in (13, 5)}
    with DaskExecutor(scheduler=address) as ex:
        out = {o.key: o for o in ex.run(square_or_die, tasks)}
        assert ex.local_workers == 0   # its workers may be on other machines: nothing is drawn there
    assert out["t13"].value == 169 and out["t13"].attempts == 2
    assert out["t5"].value == 25
    assert worker.poll() is None  # its nanny restarted the worker; nobody shut the cluster down


def test_two_runs_writing_one_key_leave_a_whole_pair(lab, tmp_path):
    """Two processes run the same (constructed) job on one cache folder at once; the second
    starts while the first is writing. Neither fails, neither removes the other's files, the
    key is written once, and a reader never sees one run's JSON beside the other's series.

    The runs follow each other by files, not by time (tests/dask_tasks.py): the second starts
    once the first's temporary file is in the cache, and the first keeps its files temporary
    until the second has looked at the cache and decided to solve the key (its job has started),
    so the second always finds the key missing and always sees the first run's temporary file,
    however slow the machine."""
    cache = tmp_path / "cache"
    cache.mkdir()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(TESTS)]),
               RACE_SECOND_SOLVING=str(tmp_path / "second-is-solving"))
    cmd = [sys.executable, str(TESTS / "dask_tasks.py"), str(lab / "processed"), str(cache)]
    seen, torn, stop = [], [], threading.Event()

    failures = []

    def read():
        try:
            while True:
                last = stop.is_set()   # one more look once both runs have ended: the result is there
                for f in cache.glob("*.json"):
                    if f.name.startswith("."):  # a writer's temporary file (pathlib's * matches it)
                        continue
                    meta = json.loads(f.read_text())          # whole JSON, or this raises
                    series = pd.read_csv(f.with_suffix(".csv"))
                    seen.append(meta["writer"])
                    if set(series.writer) != {meta["writer"]}:
                        torn.append((meta["writer"], set(series.writer)))
                if last:
                    break
                time.sleep(0.002)
        except Exception as exc:  # noqa: BLE001 - a half-read file: what this test is for
            failures.append(f"{type(exc).__name__}: {exc}")

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    first = subprocess.Popen(cmd + ["first"], env=dict(env, RACE_WRITER="first"), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    second = subprocess.Popen(cmd + ["second"], env=dict(env, RACE_WRITER="second"), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        # bounds against a hang only: each run waits for the other at most dask_tasks.RACE_WAIT_S
        out1, err1 = first.communicate(timeout=3 * RACE_WAIT_S)
        out2, err2 = second.communicate(timeout=3 * RACE_WAIT_S)
    finally:
        stop.set()
        reader.join(RACE_WAIT_S)
        for p in (first, second):
            if p.poll() is None:
                p.kill()
    assert first.returncode == 0, err1
    assert second.returncode == 0, err2
    r1, r2 = json.loads(out1.splitlines()[-1]), json.loads(out2.splitlines()[-1])
    assert r1["solved"] == r2["solved"] == 1      # both computed it: the second started before it was cached
    # one result, written by the first run; the second run reports that one
    assert r1["rows"][0]["writer"] == r2["rows"][0]["writer"] == "first"
    (json_file,) = cache.glob("*.json")
    assert set(pd.read_csv(json_file.with_suffix(".csv")).writer) == {"first"}
    assert not reader.is_alive() and not failures, failures
    assert seen and not torn, torn
    assert not list(cache.glob(".*"))             # no temporary file left behind


def test_an_unreachable_scheduler_is_a_clear_error(lab, tmp_path, monkeypatch, capsys):
    import pipelines.runtime.executor as executor
    from pipelines.study.run import main
    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 1)
    address = f"tcp://127.0.0.1:{_free_port()}"   # nothing listens there
    rc = main(["--processed", str(lab / "processed"), "--out", str(tmp_path / "paper"), "--cache",
               str(tmp_path / "cache"), "--scheduler", address, "--only", *REDUCED, "--no-sensitivity"])
    err = capsys.readouterr().err
    assert rc == 2 and f"no Dask scheduler answered at {address}" in err and "Running on a cluster" in err
    assert not list((tmp_path / "cache").glob("*.json"))
