"""The plugins the workers of a LocalCluster that pipelines.runtime.executor starts run (a module
of its own: the workers import it, and the parent only when it starts such a cluster)."""
from __future__ import annotations

import asyncio
import os
import signal
import threading

from distributed.diagnostics.plugin import WorkerPlugin


class DetachFromTerminal(WorkerPlugin):
    """Each worker process leaves the terminal's process group and ignores SIGINT, so Ctrl-C
    reaches only the parent (which cancels the tasks and closes the cluster), not every worker,
    each with a traceback. Only for the LocalCluster's own workers: on an existing cluster,
    Ctrl-C in a worker's terminal must still stop that worker."""

    name = "detach-from-terminal"
    idempotent = True

    def setup(self, worker) -> None:
        # the worker's event loop runs in its process's main thread, where signals are handled
        if threading.current_thread() is threading.main_thread():
            os.setpgrp()
            signal.signal(signal.SIGINT, signal.SIG_IGN)


#: seconds a closing worker waits for the reply to its heartbeat in flight: milliseconds as a
#: rule; a bound only against a beat that is itself closing the worker (the scheduler answered
#: that it no longer knows it) and so waits for the close that waits for it
HEARTBEAT_REPLY_WAIT_S = 1.0


class HeartbeatEndsFirst(WorkerPlugin):
    """A closing worker stops its heartbeat, and waits for the reply to a beat in flight, before
    it closes its connections to the scheduler.

    Worker.close (distributed/worker.py) stops the worker's periodic heartbeat late, after its
    plugins, extensions and services, and then at once closes its connections to the scheduler
    (`self.rpc.close()`). A beat sent before that stop and still awaiting the scheduler's reply has
    its connection closed under it, and Worker.heartbeat logs "Failed to communicate with
    scheduler during heartbeat" with a traceback, although the scheduler is up (it closes after
    the workers: pipelines.runtime.executor). A worker whose interpreter is busy in another thread
    reads the reply late, so this happens more often then. Here each beat holds a lock while it
    runs, and `teardown`, which Worker.close runs before those steps, stops the periodic beat and
    then takes the lock: once it has it, the beat in flight has had its reply, and no beat starts
    again. (Removing the plugin from a running worker would stop its heartbeat: it is never
    removed but by the worker's close.)"""

    name = "heartbeat-ends-first"
    idempotent = True

    def setup(self, worker) -> None:
        self._closing = False
        self._lock = asyncio.Lock()
        self._periodic = worker.periodic_callbacks["heartbeat"]
        beat = self._periodic.callback

        async def heartbeat() -> None:
            async with self._lock:
                if not self._closing:
                    await beat()

        self._periodic.callback = heartbeat

    async def teardown(self, worker) -> None:
        self._closing = True
        self._periodic.stop()
        try:
            await asyncio.wait_for(self._lock.acquire(), HEARTBEAT_REPLY_WAIT_S)
        except asyncio.TimeoutError:
            return
        self._lock.release()
