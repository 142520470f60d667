"""Processed trials on disk (written by `pipelines.processing.process`): the collocation grid and its metadata."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from model.defaults import GASMED
from model.muscle_tendon_unit import fibre_length, fibre_velocity


@dataclass(frozen=True)
class ProcessedTrial:
    meta: dict
    grid: pd.DataFrame
    path: Path

    @property
    def name(self) -> str:
        return self.path.stem

    @property
    def is_pedalling(self) -> bool:
        return self.meta["task"] == "pedalling"

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) (nodes, 8) in model.leg's coordinate order, and the pedal's force on the
        foot (nodes, 3), from the grid's columns."""
        from model.leg import COORDINATES
        g = self.grid

        def col(name: str, suffix: str, tail: str) -> np.ndarray:
            unit = "m" if name.startswith("hip_t") else "rad"
            return g[f"{name}{suffix}_{unit}{tail}"].to_numpy()

        q = np.stack([col(c, "", "") for c in COORDINATES], 1)
        qd = np.stack([col(c, "_dot", "_s") for c in COORDINATES], 1)
        qdd = np.stack([col(c, "_ddot", "_s2") for c in COORDINATES], 1)
        F = np.stack([g[f"pedal_force_on_foot_{a}_N"].to_numpy() for a in "xyz"], 1)
        return q, qd, qdd, F

    def plantarflexor_fibre(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(fibre length m, fibre lengthening velocity m/s, l0 m) of the plantarflexor fibres
        (rigid tendon: both fibre populations share them), with the cyclist's scaled l0."""
        mtu = GASMED.scaled(self.meta["mtu_scale"])
        l_mt = self.grid["gasmed_r_length_m"].to_numpy()
        v_mt = self.grid["gasmed_r_velocity_m_s"].to_numpy()
        return fibre_length(l_mt, mtu), fibre_velocity(l_mt, v_mt, mtu), mtu.l0


def read_meta(csv: Path) -> dict:
    """The metadata of the processed trial whose grid is `csv` (its .json beside it)."""
    meta_file = Path(csv).with_suffix(".json")
    try:
        return json.loads(meta_file.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{meta_file}: processed trial's metadata not found; run "
                                "python -m pipelines.processing") from None
    except ValueError as exc:
        raise ValueError(f"{meta_file}: damaged metadata ({exc}); run python -m pipelines.processing again") from None


def trial_csv(processed: Path, trial: str) -> Path:
    """Where a trial ("C01_60rpm_13Nm") is: one folder per cyclist."""
    return Path(processed) / trial.split("_")[0] / f"{trial}.csv"


def trial_meta(processed: Path, trial: str) -> dict:
    """A trial's metadata by name, without reading its grid."""
    return read_meta(trial_csv(processed, trial))


def trial_metas(processed: Path) -> list[tuple[Path, dict]]:
    """(grid file, metadata) of every processed trial under `processed`, by path, without
    reading their grids."""
    return [(csv, read_meta(csv)) for csv in sorted(Path(processed).glob("*/*.csv"))
            if csv.with_suffix(".json").is_file()]


def load_trial(csv: Path) -> ProcessedTrial:
    csv = Path(csv)
    meta_file = csv.with_suffix(".json")
    if not csv.is_file() or not meta_file.is_file():
        raise FileNotFoundError(f"{csv}: processed trial (csv + json) not found; run "
                                "python -m pipelines.processing")
    grid = pd.read_csv(csv)
    numbers = grid.select_dtypes("number")
    finite = np.isfinite(numbers.to_numpy())
    if not finite.all():  # no solver can use it: say so here, not as a failure to converge
        cols = numbers.columns[~finite.all(axis=0)].tolist()
        raise ValueError(f"{csv}: non-finite values in {', '.join(cols)}; the processed trial is "
                         "damaged: run python -m pipelines.processing again")
    return ProcessedTrial(meta=read_meta(csv), grid=grid, path=csv)


def load_processed(folder: Path) -> list[ProcessedTrial]:
    """Every processed trial under folder (one sub-folder per cyclist)."""
    trials = [load_trial(p) for p in sorted(Path(folder).glob("*/*.csv"))]
    if not trials:
        raise FileNotFoundError(f"{folder}: no processed trials; run python -m pipelines.processing")
    return trials
