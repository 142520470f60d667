"""The pipelines' processes run one BLAS and OpenMP thread each (their parallel work is processes),
and end without a last garbage collection."""
import os
import subprocess
import sys
from pathlib import Path

import pipelines

REPO = Path(__file__).resolve().parents[1]
SHOW = "import os, pipelines; print(os.environ['OPENBLAS_NUM_THREADS'], os.environ['OMP_NUM_THREADS'])"


def _threads_seen(env: dict) -> list[str]:
    return subprocess.run([sys.executable, "-c", SHOW], env=env, cwd=REPO, capture_output=True, text=True,
                          check=True).stdout.split()


def test_importing_the_pipelines_sets_one_thread_and_keeps_a_users_setting():
    """Set in os.environ when `pipelines` is imported (before NumPy is, under `python -m
    pipelines.<stage>`), so the processes started later inherit it; a value already set stays."""
    env = {k: v for k, v in os.environ.items() if k not in pipelines.THREADS_PER_PROCESS}
    assert _threads_seen(env) == ["1", "1"]
    assert _threads_seen(env | {"OPENBLAS_NUM_THREADS": "4"}) == ["4", "1"]


#: a reference cycle left for the interpreter's last collection, whose finaliser says so
CYCLE = ("import {module}\nclass Cycle:\n    def __del__(self):\n        print('collected')\n"
         "c = Cycle()\nc.me = c\ndel c\n")


def test_a_process_that_imports_the_pipelines_ends_without_a_last_collection():
    """The cycles a process holds when it ends are left to the operating system (atexit runs
    gc.freeze): collecting a worker's models and figures took a second of its exit. The same
    process without the pipelines collects its cycle, so the check can tell."""
    def printed(module: str) -> str:
        return subprocess.run([sys.executable, "-c", CYCLE.format(module=module)], cwd=REPO,
                              capture_output=True, text=True, check=True).stdout
    assert printed("os") == "collected\n"
    assert printed("pipelines") == ""
