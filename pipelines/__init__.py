"""Data in, numbers out: each stage is runnable alone (`python -m pipelines.<stage> --help`).

The folders are the architecture, lowest layer first (the import contract in pyproject.toml
checks it): `runtime` (how work runs), `recordings` (formats, marker sets, the protocol),
`processing` and `virtual_lab` (independent of each other), `study`, `figures`, `report`, and the
stages that run them: `reproduce`, `simulate`, `robustness`. `refit` holds the tools that refit
committed coefficients.
"""
import atexit
import gc
import os
from pathlib import Path

#: the repository's root (code, reference data, bench)
REPOSITORY = Path(__file__).resolve().parents[1]

#: one BLAS and OpenMP thread in every process the pipelines run. Their parallel work is processes
#: (the batch's workers, one per core; the real cyclists beside the virtual lab), and a numerical
#: library's own pool of a thread per core in each of them (NumPy's OpenBLAS, the OpenBLAS under
#: CasADi's MUMPS) only contends for the same cores: OpenBLAS's idle threads spin. From scratch on
#: a 2-core machine, 0.95 times the time and 5 s less CPU than with two threads each, the results
#: the same to the bit (docs/running.md); nor do they depend on a machine's cores. Set here,
#: before NumPy or CasADi load a BLAS, so the processes started later (spawned: they inherit the
#: environment) have it too; a value already set is kept.
THREADS_PER_PROCESS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
for _name, _value in THREADS_PER_PROCESS.items():
    os.environ.setdefault(_name, _value)

#: every process that imports the pipelines ends without collecting the reference cycles it still
#: holds (the Pyomo models, CasADi graphs and figures of a batch's worker; the tables of the main
#: process): the operating system takes a process's memory back at once, and that last collection
#: took a second or more of each process's exit after a run from scratch (docs/running.md).
#: atexit runs gc.freeze before the interpreter's own last collections, which then pass over
#: everything that was alive; what reference counting frees (a file closed by its owner) still is.
atexit.register(gc.freeze)
