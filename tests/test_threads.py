"""The pipelines' processes run one BLAS and OpenMP thread each: their parallel work is processes."""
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
