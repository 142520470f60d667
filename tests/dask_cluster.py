"""A Dask cluster started by a test as an external one would be (README, "Running on a cluster"):
the `cluster` fixture, shared by tests/test_dask.py and tests/test_robustness.py."""
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """End a process we started, and its children (its own session)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(5)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(120)  # killed: a bound against a hang only


@pytest.fixture
def cluster(tmp_path):
    """A Dask scheduler and one worker (one process, one thread), started here as an external
    cluster would be (README, "Running on a cluster"); ended at the end, even after a failure.
    Yields (address, the worker command's process)."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    # the scheduler gives up on a task after its first worker death: DaskExecutor retries
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0",
               PYTHONPATH=os.pathsep.join([str(REPO), str(TESTS)]))
    log = open(tmp_path / "cluster.log", "w")
    procs = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
             "--no-dashboard"], env=env, cwd=REPO, stdout=log, stderr=log, start_new_session=True))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1",
             "--no-dashboard", "--local-directory", str(tmp_path / "worker")],
            env=env, cwd=REPO, stdout=log, stderr=log, start_new_session=True))
        from distributed import Client
        # bounds against a hang only: two fresh interpreters importing distributed start slowly
        # on a busy machine
        with Client(address, timeout=120, set_as_default=False) as c:
            c.wait_for_workers(1, timeout=120)
        yield address, procs[1]
    finally:
        for p in reversed(procs):
            _stop(p)
        log.close()
