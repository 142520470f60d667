"""How the batch's jobs execute: one small interface, and worker processes behind it.

    with ProcessExecutor(workers=2) as ex:
        for outcome in ex.run(fn, {"job-a": (arg1, arg2), ...}):
            ...   # one Outcome per task, in the order they finish

An executor runs `fn(*args)` for each task and yields an `Outcome` per task: its value if `fn`
returned, its error if `fn` raised, or how its worker died. It owns everything about execution
and nothing about what the jobs mean: the batch (pipelines/batch.py) decides what an outcome is
(solved, failed, an error) and what is cached. Another executor (e.g. Dask) implements the same
`run`.

`ProcessExecutor` keeps `workers` processes, each in its own process group with SIGINT ignored,
so Ctrl-C reaches only the parent: it stops waiting, terminates the workers (the solves in
progress die with them, so nothing of theirs is ever returned) and re-raises KeyboardInterrupt;
queued tasks never start. A worker that dies (killed, out of memory, a crash in compiled code)
fails only the task it was running; that task is retried on a fresh worker up to
`crash_retries` times, then reported as crashed. The worker processes stay up between tasks, so
a task function may keep per-process state (e.g. built models) across the tasks it runs.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import traceback
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any, Callable, Iterator, Protocol

#: a task whose worker died is tried this many more times (a one-off kill or OOM should not cost
#: a result; a task that kills its worker every time is reported after the second death)
CRASH_RETRIES = 1
#: seconds a terminated worker gets to exit before it is killed
TERMINATE_GRACE_S = 0.5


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
    def run(self, fn: Callable[..., Any], tasks: dict[str, tuple]) -> Iterator[Outcome]: ...


def _worker_main(conn) -> None:
    """A worker: run tasks from the pipe until told to stop (None) or the parent is gone."""
    os.setpgrp()                                   # the terminal's Ctrl-C goes to the parent only
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # terminate() ends a solve at once
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        key, fn, args = msg
        try:
            reply = (key, fn(*args), "")
        except BaseException as exc:  # noqa: BLE001 - reported to the parent, which classifies it
            reply = (key, None, f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}")
        try:
            conn.send(reply)
        except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable value
            conn.send((key, None, f"{type(exc).__name__} sending the result: {exc}"))


class _Worker:
    def __init__(self, ctx):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child,), daemon=True)
        self.proc.start()
        child.close()
        self.task: str | None = None

    def stop(self, grace: float = TERMINATE_GRACE_S) -> None:
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(grace)
            if self.proc.is_alive():
                self.proc.kill()
                self.proc.join(grace)
        self.conn.close()


def _death(proc) -> str:
    code = proc.exitcode
    if code is not None and code < 0:
        try:
            return f"worker process killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"worker process killed by signal {-code}"
    return f"worker process exited with status {code} without a result"


class ProcessExecutor:
    """Tasks in `workers` persistent processes (see the module's docstring)."""

    def __init__(self, workers: int, crash_retries: int = CRASH_RETRIES, context: str | None = None):
        self.workers = max(1, int(workers))
        self.crash_retries = crash_retries
        self.ctx = mp.get_context(context)
        self._pool: list[_Worker] = []

    def __enter__(self) -> "ProcessExecutor":
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()

    def shutdown(self) -> None:
        """Stop every worker (terminating tasks in progress)."""
        for w in self._pool:
            if w.task is None and w.proc.is_alive():
                try:
                    w.conn.send(None)
                except OSError:
                    pass
        for w in self._pool:
            w.stop(0.2 if w.task is None else TERMINATE_GRACE_S)
        self._pool = []

    def run(self, fn: Callable[..., Any], tasks: dict[str, tuple]) -> Iterator[Outcome]:
        queue = deque(tasks)
        attempts = {k: 0 for k in tasks}
        try:
            while queue or any(w.task for w in self._pool):
                self._pool = [w for w in self._pool if w.proc.is_alive() or w.task]
                while queue and len([w for w in self._pool if w.task]) < self.workers:
                    w = next((w for w in self._pool if w.task is None), None)
                    if w is None:
                        w = _Worker(self.ctx)
                        self._pool.append(w)
                    key = queue.popleft()
                    attempts[key] += 1
                    w.task = key
                    try:
                        w.conn.send((key, fn, tasks[key]))
                    except OSError:      # the idle worker died meanwhile: its sentinel tells
                        pass
                busy = [w for w in self._pool if w.task]
                ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy])
                for w in busy:
                    if w.conn in ready or w.proc.sentinel in ready:
                        outcome = self._collect(w, attempts)
                        if outcome is None:       # died: retry on a fresh worker
                            queue.appendleft(w.task)
                            w.task = None
                        else:
                            w.task = None
                            yield outcome
        finally:
            self.shutdown()

    def _collect(self, w: _Worker, attempts: dict[str, int]) -> Outcome | None:
        key = w.task
        if w.conn.poll():
            try:
                k, value, error = w.conn.recv()
                return Outcome(k, value=value, error=error, attempts=attempts[k])
            except (EOFError, OSError):
                pass
        w.proc.join(TERMINATE_GRACE_S)
        why = _death(w.proc)
        w.stop()
        self._pool.remove(w)
        if attempts[key] <= self.crash_retries:
            return None
        return Outcome(key, crashed=f"{why} (tried {attempts[key]} times)", attempts=attempts[key])


def make_executor(workers: int | None = None, scheduler: str | None = None) -> ProcessExecutor:
    """The executor for `workers` workers (default: all cores) and a scheduler: None or
    "processes" -> worker processes (`ProcessExecutor`, started from a forkserver as the batch's).

    Minimal version for the robustness pipeline's branch: the Dask executor (a LocalCluster for
    None, an address for an existing cluster) is issue 13 part 4's, with this same signature."""
    if scheduler not in (None, "processes"):
        raise ValueError(f"scheduler {scheduler!r}: this version runs local worker processes only "
                         "(scheduler None or 'processes')")
    from pipelines.batch import WORKER_START_METHOD
    return ProcessExecutor(workers or os.cpu_count() or 1, context=WORKER_START_METHOD)
