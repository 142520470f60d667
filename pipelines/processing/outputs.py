"""What processing writes and records: a processed trial's files, the ankle's capacity checks
in its metadata, and the Report of a run (trials processed, failed, warnings, timings)."""
from __future__ import annotations

import json
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from model.defaults import MUSCLE_SETS, STUDY_MUSCLES, TRICEPS_SURAE_F0
from pipelines.runtime.atomic import write_atomic, write_text_atomic


@dataclass
class Report:
    processed: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    validation: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)     # overridden checks, rotations, ...
    findings: list[str] = field(default_factory=list)     # what the data decided, asking nothing of the user
    removed: list[str] = field(default_factory=list)      # stale outputs of earlier runs

    def timed(self, stage: str, t0: float) -> float:
        t = time.perf_counter()
        self.seconds[stage] += t - t0
        return t

    def merge(self, other: "Report") -> None:
        """Add what another Report (e.g. one made in a process of its own) recorded."""
        self.processed += other.processed
        self.failed |= other.failed
        for k, v in other.seconds.items():
            self.seconds[k] += v
        self.validation += other.validation
        self.warnings += other.warnings
        self.findings += other.findings
        self.removed += other.removed

    def to_json(self) -> str:
        return json.dumps({"processed": self.processed, "failed": self.failed, "warnings": self.warnings,
                           "findings": self.findings, "removed": self.removed}, indent=1) + "\n"


def write_trial(out: Path, name: str, grid: pd.DataFrame, meta: dict) -> None:
    """A processed trial's grid (CSV, SI units) and metadata (JSON), each written whole."""
    write_atomic(out / f"{name}.csv", lambda p: grid.to_csv(p, index=False, float_format="%.10g"))
    write_text_atomic(out / f"{name}.json", json.dumps(meta, indent=1, sort_keys=True) + "\n")


def add_ankle_checks(meta: dict, grid: pd.DataFrame, csv: Path, support_if_exceeded: str = "none") -> dict:
    """The trial's ankle demand against the muscles' capacity (pipelines.processing.
    ankle_capacity), before any simulation, with the study's muscles and every named set
    (model.defaults.MUSCLE_SETS), and the ankle support its simulations with the study's muscles
    use: "none" for the study's trials, `support_if_exceeded` for others whose demand exceeds
    the capacity. Simulations decide it again for their own fibres and muscles
    (pipelines.study.one_simulation.ankle_support_for), from `ankle_support_if_exceeded`."""
    from pipelines.processing.processed import ProcessedTrial
    from pipelines.processing.ankle_capacity import capacity_check, check_all
    trial = ProcessedTrial(meta=meta, grid=grid, path=csv)
    checks = check_all(trial)
    exceeded = [c for c in checks.values() if c["exceeded"]]
    study = meta.get("study_condition", False)
    strength = {f: capacity_check(trial, f, TRICEPS_SURAE_F0) for f in checks}
    if support_if_exceeded == "auto":
        support_if_exceeded = "reserve" if any(c["exceeded"] for c in strength.values()) else "strength"
    for c in exceeded:
        print(f"  {csv.stem} ({c['fibres']}): ankle demand beyond the muscles' capacity over "
              f"{100 * c['fraction_of_cycle']:.0f} % of the cycle (crank angles "
              f"{', '.join(f'{a:g}-{b:g}' for a, b in c['crank_angle_ranges_deg'])} deg), by up to "
              f"{c['max_excess_nm']:.1f} N m" + ("" if study else f"; simulated with ankle support "
                                                  f"'{support_if_exceeded}'"))
    by_set = {name: check_all(trial, s) for name, s in MUSCLE_SETS.items() if s != STUDY_MUSCLES}
    return meta | {"ankle_capacity": checks, "ankle_capacity_strength_setting": strength,
                   "ankle_capacity_by_muscle_set": by_set,
                   "ankle_support_if_exceeded": support_if_exceeded,
                   "ankle_support": "none" if study or not exceeded else support_if_exceeded}
