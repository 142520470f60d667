"""Work that must run in a process of its own: OpenSim's.

OpenSim 4.6 bundles a libcasadi with the same soname as the casadi package's, and `import
opensim` also puts its folder on LD_LIBRARY_PATH; a process that loaded one cannot load the
other. So nothing here imports OpenSim in the process that solves (or starts the batch's
workers): what needs OpenSim runs in a fresh interpreter (multiprocessing's spawn, with this
process's environment), and returns its value by pickle. A process started here runs such work
inline, so a call inside one does not start another.
"""
from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import Future, ProcessPoolExecutor
from importlib import import_module
from typing import Any, Callable

#: set in a process this module started
_INSIDE = "PIPELINES_OWN_PROCESS"


def _mark() -> None:
    os.environ[_INSIDE] = "1"


def call(target: str, *args: Any) -> Any:
    """`target` ("package.module:function") called with args, imported where it runs: a process
    that hands work to another by name need not import what the work needs (matplotlib, ...)."""
    module, name = target.split(":")
    return getattr(import_module(module), name)(*args)


class OwnProcess:
    """A fresh interpreter (multiprocessing's spawn, this process's environment) that runs the
    calls given to it one after another: `submit(fn, *args)` -> its Future. A run keeps one open
    for the work that may go beside it (the real cyclists, then figures that need neither
    OpenSim nor CasADi), so that work costs no second process; `close()` lets it end once its
    calls have."""

    def __init__(self):
        self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=_mark)
        self.open = True

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        return self._pool.submit(fn, *args)

    def close(self, cancel: bool = False) -> None:
        """No more calls; the process ends once those given have (`cancel`: those not started
        are dropped, e.g. after Ctrl-C)."""
        self.open = False
        self._pool.shutdown(wait=False, cancel_futures=cancel)


def start_in_own_process(fn: Callable[..., Any], *args: Any) -> Future:
    """fn(*args) started in a fresh interpreter; its Future (the value, or fn's exception).
    Inside such a process: run at once, here."""
    if os.environ.get(_INSIDE):
        done: Future = Future()
        try:
            done.set_result(fn(*args))
        except Exception as exc:  # noqa: BLE001 - handed back as the Future's, like the pool's
            done.set_exception(exc)
        return done
    process = OwnProcess()
    future = process.submit(fn, *args)
    process.close()  # the process ends once its one task has
    return future


def in_own_process(fn: Callable[..., Any], *args: Any) -> Any:
    """fn(*args) in a fresh interpreter; its value (or its exception, raised here)."""
    return start_in_own_process(fn, *args).result()
