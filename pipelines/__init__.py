"""Data in, numbers out: each stage is runnable alone (`python -m pipelines.<stage> --help`).

The folders are the architecture, lowest layer first (the import contract in pyproject.toml
checks it): `runtime` (how work runs), `recordings` (formats, marker sets, the protocol),
`processing` and `virtual_lab` (independent of each other), `study`, `figures`, `report`, and the
stages that run them: `reproduce`, `simulate`, `robustness`. `refit` holds the tools that refit
committed coefficients.
"""
from pathlib import Path

#: the repository's root (code, reference data, bench)
REPOSITORY = Path(__file__).resolve().parents[1]
