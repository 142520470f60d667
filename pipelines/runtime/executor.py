"""How the batch's jobs execute: one small interface, on Dask.

    with make_executor(workers=2) as ex:
        for outcome in ex.run(fn, {"job-a": (arg1, arg2), ...}):
            ...   # one Outcome per task, in the order they finish

An executor runs `fn(*args)` for each task and yields an `Outcome` per task: its value if `fn`
returned, its error if `fn` raised, or how its worker died. It owns everything about execution
and nothing about what the jobs mean: the batch (pipelines/study/batch.py) decides what an
outcome is (solved, failed, an error) and what is cached. `DaskExecutor` runs the tasks on
dask.distributed: a LocalCluster of this machine's cores by default, or an existing cluster by
its address (`make_executor`). Ctrl-C stops it at once (the workers of a LocalCluster never see
it: pipelines.runtime.dask_worker), and a task whose worker died is retried once, then reported
as crashed; the workers stay up between tasks, so a task function may keep per-process state
(e.g. built models) across the tasks it runs.
"""
from __future__ import annotations

import logging
import os
import signal
import threading
import time
import traceback
import uuid
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol

#: a task whose worker died is tried this many more times (a one-off kill or OOM should not cost
#: a result; a task that kills its worker every time is reported after the second death)
CRASH_RETRIES = 1


@dataclass(frozen=True)
class Outcome:
    """What became of one task."""

    key: str
    value: Any = None      # fn's return value, if it returned
    error: str = ""        # "Type: message" and traceback, if fn raised
    crashed: str = ""      # how the worker died, if it did (after the retries)
    attempts: int = 1      # times the task was started

    @property
    def returned(self) -> bool:
        return not self.error and not self.crashed


class Executor(Protocol):
    def run(self, fn: Callable[..., Any], tasks: dict[str, tuple],
            groups: dict[str, Any] | None = None) -> Iterator[Outcome]: ...


# --- Dask ----------------------------------------------------------------------------------------

#: Dask settings of a LocalCluster this module starts:
#: - allowed-failures 0: the scheduler gives up on a task after its first worker death and
#:   DaskExecutor resubmits it itself (CRASH_RETRIES), so it counts the attempts;
#: - worker-saturation 1.0: a worker gets no more tasks than it has threads (a task queued on a
#:   worker that dies would be blamed for that death too);
#: - the workers' statistical profiler off: it samples the task's stack every 10 ms (eight warm
#:   solves of C01 took 1.9-2.1 s of CPU with it, 1.5-1.7 s without, one worker, here);
#: - no pre-spawn environment: Dask's default sets OMP_NUM_THREADS=1 and a malloc trim threshold,
#:   also in the parent's own os.environ, where later subprocesses (the benchmark) would inherit
#:   them.
#: The nannies keep these for the workers they restart. The workers are spawned (Dask's default):
#: fresh interpreters, which import distributed and the parent's main module (multiprocessing
#: does that for its children) before they join. The memory monitor stays Dask's default.
LOCAL_CLUSTER_CONFIG = {"distributed.scheduler.allowed-failures": 0,
                        "distributed.scheduler.worker-saturation": 1.0,
                        "distributed.worker.profile.enabled": False,
                        "distributed.nanny.pre-spawn-environ": {},
                        "distributed.worker.daemon": True}
#: Dask's own log messages shown on a normal run (its INFO lines and the warnings of a busy worker
#: would interleave with the progress bar); errors still show
DASK_LOG_LEVEL = logging.ERROR
#: seconds to wait for an existing scheduler to answer
CONNECT_TIMEOUT_S = 30
#: seconds between looks at the cluster's size while waiting for a task (a cluster that grows
#: gets more tasks at once)
POLL_S = 1.0
#: seconds a LocalCluster's workers get to stop (beyond that their processes are killed)
CLOSE_TIMEOUT_S = 2.0
#: seconds the nannies of a LocalCluster, and then the rest of it (its scheduler, in this
#: process), get to close: a bound against a hang only
CLOSE_CLUSTER_TIMEOUT_S = 30.0


def _call(fn: Callable[..., Any], args: tuple) -> tuple[bool, Any]:
    """On a Dask worker: (True, fn(*args)), or (False, "Type: message" and traceback) if fn
    raised."""
    try:
        return True, fn(*args)
    except Exception as exc:  # noqa: BLE001 - reported to the caller, which classifies it
        return False, f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"


def next_in_line(queue: deque, groups: dict[str, Any], seen: set) -> str:
    """The task a worker that has run tasks of the groups `seen` takes next: the first in line of
    one of those groups, else the first in line."""
    return next((k for k in queue if groups.get(k) in seen), queue[0])


class SchedulerUnreachable(ConnectionError):
    """--scheduler names an address where no Dask scheduler answers."""


class DaskExecutor:
    """Tasks on dask.distributed (the module's docstring).

    `scheduler=None` starts a LocalCluster when `run` first has tasks: `workers` processes
    (default: the machine's cores, and never more than the tasks) of one thread each (Pyomo models
    and pipelines.study.one_simulation's per-process models are not thread-safe), without the dashboard, on
    127.0.0.1, closed on exit. The workers are spawned: fresh interpreters with the parent's
    environment, its working directory and sys.path (so `model` and `pipelines` import from the
    same checkout). `scheduler="tcp://host:8786"` sends the tasks to that cluster
    instead and never shuts it down; its workers need the same repository and environment.

    Tasks are submitted no faster than the cluster has threads (so a task never waits in the
    queue of a worker that another task kills) in the order given, the next as soon as one ends,
    before its outcome is fetched and handed to the caller. With `groups` (each task's group: for
    the batch, the model structure its job builds and compiles, seconds of a worker's CPU that the
    worker keeps for the group's next jobs), each task goes to a worker with a free thread, the
    first in line of a group that worker has run before if there is one, else the first in line:
    so a structure is made on as few workers as keeping them all busy allows. A task whose worker
    dies is resubmitted up to `crash_retries` times, then reported as crashed; an exception in fn
    is an error, not retried; Ctrl-C cancels the tasks, closes a LocalCluster started here and
    re-raises. `startup_s` is the time the cluster took to start (or to connect to).
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 crash_retries: int = CRASH_RETRIES):
        self.workers = workers
        self.scheduler = scheduler
        self.crash_retries = crash_retries
        self.startup_s: float | None = None
        #: tasks the caller will send over this executor's runs (`expect`): a LocalCluster
        #: started by a small first run is sized for them, not for that run alone
        self.expected_tasks = 0
        self._cluster = None
        self._client = None
        self._groups_of: dict[str, set] = {}   # worker address -> the groups it has run (`run`)

    @property
    def local_workers(self) -> int:
        """Workers of the LocalCluster this executor has running (an earlier run started it),
        which share this machine's files and working directory; 0 before any run, and on an
        existing cluster, whose workers may be elsewhere."""
        return len(self._cluster.workers) if self._cluster is not None else 0

    def expect(self, n_tasks: int) -> None:
        """Size a LocalCluster started later for `n_tasks` (e.g. the study's batch, whose first
        run is its one reference simulation)."""
        self.expected_tasks = max(self.expected_tasks, int(n_tasks))

    def __enter__(self) -> "DaskExecutor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _start(self, n_tasks: int) -> None:
        if self._client is not None:
            # a later run with more tasks (the study's batch after its one reference simulation)
            # grows a LocalCluster of ours up to `workers`; run() hands out tasks as they join
            n = min(self.workers or os.cpu_count() or 1, max(n_tasks, self.expected_tasks))
            if self._cluster is not None and len(self._cluster.workers) < n:
                self._cluster.scale(n)
            return
        import dask
        from distributed import Client, LocalCluster
        t0 = time.perf_counter()
        if self.scheduler:
            try:
                self._client = Client(self.scheduler, set_as_default=False, timeout=CONNECT_TIMEOUT_S)
            except OSError as exc:
                raise SchedulerUnreachable(
                    f"no Dask scheduler answered at {self.scheduler} ({exc}): start one (README, "
                    "'Running on a cluster'), check the address, or leave out --scheduler to run "
                    "on this machine") from exc
        else:
            n = max(1, min(self.workers or os.cpu_count() or 1, max(n_tasks, self.expected_tasks)))
            with dask.config.set(LOCAL_CLUSTER_CONFIG):
                # no dashboard; the scheduler's HTTP server (health checks) on a free port, not on
                # 8787, which another cluster on this machine may hold (Dask warns then)
                self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                             host="127.0.0.1", dashboard_address=":0",
                                             scheduler_kwargs={"dashboard": False},
                                             silence_logs=DASK_LOG_LEVEL)
                self._client = Client(self._cluster, set_as_default=False)
            from pipelines.runtime.dask_worker import DetachFromTerminal, HeartbeatEndsFirst
            self._client.register_plugin(DetachFromTerminal())
            self._client.register_plugin(HeartbeatEndsFirst())
        self.startup_s = time.perf_counter() - t0

    def close(self) -> None:
        """Disconnect; shut down the LocalCluster if this executor started it (an existing
        cluster keeps running)."""
        client, cluster = self._client, self._cluster
        self._client = self._cluster = None
        self._groups_of = {}
        if client is not None:
            try:
                client.close(timeout=CLOSE_TIMEOUT_S)
            except Exception:  # noqa: BLE001 - closing anyway; the cluster below ends the workers
                pass
        if cluster is not None:
            _close_local_cluster(cluster)

    def _free_threads(self, busy) -> dict[str, int]:
        """Free threads per worker of the cluster now, given the workers of the tasks running
        (`busy`, one entry a task); the workers in their order of joining."""
        nthreads = self._client.nthreads()
        taken: dict[str, int] = {}
        for worker in busy:
            taken[worker] = taken.get(worker, 0) + 1
        return {w: n - taken.get(w, 0) for w, n in nthreads.items() if n > taken.get(w, 0)}

    def _capacity(self) -> int:
        """How many tasks the cluster can run at once now (its threads; at least one, so that
        the work waits on a cluster whose workers have not joined yet)."""
        return max(1, sum(self._client.nthreads().values()))

    def run(self, fn: Callable[..., Any], tasks: dict[str, tuple],
            groups: dict[str, Any] | None = None) -> Iterator[Outcome]:
        if not tasks:
            return
        self._start(len(tasks))
        finished = threading.Event()   # set whenever a task finishes
        # Dask keys of this run's tasks: another run sending the same task to the same cluster
        # must get a task of its own (a key is one task there, which either run could cancel)
        run_id = uuid.uuid4().hex[:8]
        queue = deque(tasks)
        attempts = {k: 0 for k in tasks}
        running: dict = {}   # future -> task key
        placed: dict = {}    # future -> the worker it was sent to (with `groups`)

        def send(key: str, worker: str | None) -> None:
            attempts[key] += 1
            # loose: a worker that left meanwhile does not hold the task
            where = {"workers": [worker], "allow_other_workers": True} if worker else {}
            fut = self._client.submit(_call, fn, tasks[key], pure=False,
                                      key=f"{key}-{run_id}-try{attempts[key]}", **where)
            running[fut] = key
            if worker:
                placed[fut] = worker
                self._groups_of.setdefault(worker, set()).add(groups.get(key))
            fut.add_done_callback(lambda _: finished.set())

        def submit() -> None:
            if not queue:
                return
            if groups is None:
                capacity = self._capacity()
                while queue and len(running) < capacity:
                    send(queue.popleft(), None)
                return
            for worker, free in self._free_threads(placed.values()).items():
                for _ in range(free):
                    if not queue:
                        return
                    key = next_in_line(queue, groups, self._groups_of.get(worker, set()))
                    queue.remove(key)
                    send(key, worker)

        try:
            while queue or running:
                submit()
                finished.wait(POLL_S)
                finished.clear()
                done = {f: running.pop(f) for f in [f for f in running if f.done()]}
                pinned = {f for f in done if placed.pop(f, None) is not None}
                # the next tasks go out before the results are fetched and handed to the caller,
                # who records them: a worker waits for neither (a median of 36 ms a task here
                # when it did, a seventh of a warm solve beside another)
                submit()
                for fut, key in done.items():
                    outcome = self._collect(fut, key, attempts[key], fut in pinned)
                    fut.release()
                    if outcome is None:          # its worker died: resubmit, first in line
                        queue.appendleft(key)
                    else:
                        yield outcome
        except BaseException:   # Ctrl-C, or the caller stopped iterating: nothing more will run
            if running and self._client is not None:
                try:
                    self._client.cancel(list(running), force=True)
                except Exception:  # noqa: BLE001 - the cluster may be gone already
                    pass
            if self._cluster is not None:
                self.close()
            raise

    def _collect(self, fut, key: str, attempts: int, pinned: bool = False) -> Outcome | None:
        """The task's outcome, or None to run it again: its worker died while running it (up to
        `crash_retries` times), or after it finished and before its result was fetched (the
        next task goes out first: one that kills its worker at once loses the result held there).
        Dask then marks such a future lost and never computes it again; or, for a task `pinned`
        to its worker (`groups`), sends it back to pending, to be computed on that worker again,
        which is gone: the scheduler holds it as "no-worker" until a worker of the same address
        joins, i.e. for good (distributed's own, open behaviour, loose restrictions or not).
        Either way this run sends it again. A task placed anywhere that went back to pending is
        Dask's to compute again, and waited for."""
        from concurrent.futures import CancelledError

        from distributed import KilledWorker
        try:
            while True:
                try:
                    returned, value = fut.result(timeout=POLL_S)
                    break
                except TimeoutError:
                    if fut.status == "lost" or (pinned and fut.status == "pending"):
                        return None
        except KilledWorker as exc:
            if attempts <= self.crash_retries:
                return None
            return Outcome(key, crashed=f"the Dask worker running it died ({exc}) (tried {attempts} times)",
                           attempts=attempts)
        except CancelledError as exc:  # not by this run (it stops waiting first): the cluster's doing
            return Outcome(key, crashed=f"cancelled on the Dask cluster ({type(exc).__name__}: {exc})",
                           attempts=attempts)
        except Exception as exc:  # noqa: BLE001 - e.g. fn or its value could not be (un)pickled
            tb = "".join(traceback.format_tb(fut.traceback())) if fut.traceback() else ""
            return Outcome(key, error=f"{type(exc).__name__}: {exc}\n{tb}", attempts=attempts)
        if returned:
            return Outcome(key, value=value, attempts=attempts)
        return Outcome(key, error=value, attempts=attempts)


def _close_local_cluster(cluster) -> None:
    """Close a LocalCluster: its workers are asked to stop, and those still running a task after
    CLOSE_TIMEOUT_S (a solve cannot be interrupted in its thread) are killed.

    The nannies are closed first, each killing its worker after CLOSE_TIMEOUT_S, and only then
    the cluster, which has nothing left to wait for. A cluster's own close cut short by a timeout
    (a worker still busy) would stay "closing", and distributed's exit hook then waits 10 s for it
    before the process can end.

    No worker logs an error on the way: each closing worker first waits for the reply to its
    heartbeat in flight (pipelines.runtime.dask_worker.HeartbeatEndsFirst), and the scheduler
    closes only after the workers."""
    import asyncio

    async def close_nannies(nannies):
        # Nanny.close kills its worker after 0.8 of its timeout
        await asyncio.gather(*(n.close(timeout=CLOSE_TIMEOUT_S / 0.8) for n in nannies),
                             return_exceptions=True)

    try:
        cluster.sync(close_nannies, list(getattr(cluster, "workers", {}).values()),
                     callback_timeout=CLOSE_CLUSTER_TIMEOUT_S)
        cluster.close(timeout=CLOSE_CLUSTER_TIMEOUT_S)
    except Exception:  # noqa: BLE001 - e.g. a timeout: kill what is left below
        pass
    for nanny in list(getattr(cluster, "workers", {}).values()):
        proc = getattr(getattr(nanny, "process", None), "process", None)
        pid = getattr(proc, "pid", None)
        if pid:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def add_scheduler_option(parser) -> None:
    """The `--scheduler` option of the pipelines that run a batch (an argparse parser)."""
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="where the simulations run: a Dask scheduler's address (e.g. "
                        "tcp://host:8786; README 'Running on a cluster'; default: a Dask cluster on "
                        "this machine, --jobs workers)")


def executor_note(stats: dict) -> str:
    """How a batch ran, for its summary line: e.g. "; on DaskExecutor, up in 1.2 s" (run_batch's
    stats; nothing if everything came from the cache)."""
    if not stats.get("executor"):
        return ""
    up = stats.get("startup_s")
    return f"; on {stats['executor']}" + (f", up in {up:.1f} s" if up is not None else "")


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The executor for a batch: a Dask LocalCluster of `workers` processes (default: the
    machine's cores) started when there is work (`scheduler=None`), or an existing Dask cluster
    (`scheduler="tcp://host:8786"`)."""
    return DaskExecutor(workers, scheduler)
