"""Work done beside the reproduction's main line of stages, in one more process.

Drawing a figure and processing the real cyclist are independent of the cohort's processing and
of each other, and the main line uses one core outside the batch: `SideJobs` runs such work in
one forked process on the other core while the main line goes on, and gives back each job's
value and what it printed (printed by the main line when it collects the job, so the output
stays in stage order). With `enabled=False` (one core, or --jobs 1) a job runs at once, in this
process, with the same result. A job's exception comes back as `SideJobError` naming it
(`type: message`, as a stage in this process would report it).
"""
from __future__ import annotations

import contextlib
import gc
import io
import multiprocessing as mp
import os
import pickle
import sys
from concurrent.futures import BrokenExecutor, Future, ProcessPoolExecutor
from typing import Any, Callable


#: the side process's niceness (os.nice): its work (figures, mostly) is collected only at the end
#: of a stage, while the batch's workers, when they run beside it, are the reproduction's
#: critical path; so it takes the CPU they leave rather than a third of it
SIDE_NICENESS = 10


def _lower_priority() -> None:
    import os
    try:
        os.nice(SIDE_NICENESS)
    except OSError:  # not permitted here: the same work, at the same priority
        pass


class SideJobError(RuntimeError):
    """A side job raised; the message is "ExceptionType: message"."""


def _captured(fn: Callable, args: tuple) -> tuple[Any, str, str, str | None]:
    """Run fn(*args) with its output captured: (value, stdout, stderr, error or None)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            value, error = fn(*args), None
        except Exception as exc:  # noqa: BLE001 - reported by the main line, like a stage's
            value, error = None, f"{type(exc).__name__}: {exc}"
    return value, out.getvalue(), err.getvalue(), error


def in_two(first: Callable[[], Any], second: Callable[[], Any],
           if_first_failed: Callable[[str], Any]) -> tuple[Any, Any]:
    """(first(), second()): first() in a forked copy of this process while second() runs here,
    so a side job uses both cores once the main line waits for it. The copy starts with all
    this process has imported and warmed up (matplotlib, its fonts and mathtext: about 0.8 s
    of CPU that a process of its own would pay again). What first() printed is printed here.
    If first() raised or its copy died, its value is if_first_failed("Type: message", as
    SideJobs reports a job); second() raising propagates once the copy has ended. Only for a
    process without threads (the side process), and only where fork exists."""
    if not hasattr(os, "fork"):
        value, out, err, error = _captured(first, ())
        sys.stdout.write(out)
        sys.stderr.write(err)
        return (value if error is None else if_first_failed(error)), second()
    read_end, write_end = os.pipe()
    # the collector writes to every object it visits, which would copy most of both processes'
    # shared pages: what exists now is left out of collections until the copy has ended
    gc.freeze()
    pid = os.fork()
    if pid == 0:  # the copy: send (value, stdout, stderr, error) and end without cleanup
        code = 0
        try:
            os.close(read_end)
            with os.fdopen(write_end, "wb") as pipe:
                pipe.write(pickle.dumps(_captured(first, ())))
        except BaseException:  # noqa: BLE001 - interrupted, or a value that cannot be pickled
            code = 1
        finally:
            os._exit(code)
    os.close(write_end)
    try:
        mine = second()
    finally:  # read before waiting: the copy blocks on a full pipe until it is read
        with os.fdopen(read_end, "rb") as pipe:
            sent = pipe.read()
        _, status = os.waitpid(pid, 0)
        gc.unfreeze()
    if not sent:
        return if_first_failed(f"SideJobError: the forked copy of the side process died "
                               f"(wait status {status})"), mine
    value, out, err, error = pickle.loads(sent)
    sys.stdout.write(out)
    sys.stderr.write(err)
    return (value if error is None else if_first_failed(error)), mine


class SideJobs:
    """One extra process for independent work (module-level functions, picklable arguments)."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self._pool: ProcessPoolExecutor | None = None

    def submit(self, fn: Callable, *args: Any) -> Future:
        if not self.enabled:
            done: Future = Future()
            done.set_result(_captured(fn, args))
            return done
        for _ in range(2):
            if self._pool is None:
                # fork: the child starts with what this process has imported; it never needs
                # casadi (figures, the OpenSim route), so OpenSim's libcasadi (pipelines.study.batch)
                # is no matter
                self._pool = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("fork"),
                                                 initializer=_lower_priority)
            try:
                return self._pool.submit(_captured, fn, args)
            except BrokenExecutor:  # the process died (killed, out of memory): start another
                self._pool.shutdown(wait=False)
                self._pool = None
        raise SideJobError("the process beside the main line cannot be started")

    def result(self, future: Future) -> Any:
        """The job's value, after printing what it printed; raises SideJobError if it raised."""
        try:
            value, out, err, error = future.result()
        except BrokenExecutor as exc:
            raise SideJobError(f"the process beside the main line died ({type(exc).__name__})") from None
        sys.stdout.write(out)
        sys.stderr.write(err)
        if error is not None:
            raise SideJobError(error)
        return value

    def close(self, interrupted: bool = False) -> None:
        if self._pool is None:
            return
        if interrupted:  # Ctrl-C: the job is abandoned, its process ended
            for p in list(getattr(self._pool, "_processes", {}).values()):
                p.terminate()
        self._pool.shutdown(wait=not interrupted, cancel_futures=True)
        self._pool = None
