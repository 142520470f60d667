"""What the workers of a LocalCluster that pipelines.runtime.executor starts run at start-up (a module
of its own because it imports distributed, which ProcessExecutor's users need not load)."""
from __future__ import annotations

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
