"""The input variants of the robustness study: the virtual lab's movement and the mesh.

`INPUT_FACTORS` holds the sweep values of each input factor (every value's source:
docs/modelling-choices.md, "Robustness sweeps: input values"), and `prepare_inputs(factor, value,
root)` makes one variant's processed trials, one factor away from the defaults:

- "ankle_range_deg": the virtual cohort recorded with every cyclist's ankle range of motion set
  to the value (about the same mid-range), then processed;
- "knee_range_deg": recorded with the saddle fitted to that knee range (the closest the rigid leg
  reaches), then processed;
- "nodes": the default recording processed on a grid of that many intervals (the recording in
  data/raw when it is the virtual lab's current one at this seed, else one recorded once under
  `root/default_recording/` and shared by every nodes variant).

Each variant lives in `root/<factor>=<value>/` (raw/, truth/, processed/ - one folder per cyclist,
as data/processed - achieved.json and the stamp inputs.json). The stamp names the lab version,
the code that records and processes, the factor, value, seed and cyclists; it is written last and
atomically, so a variant interrupted midway has none and is made again from scratch, and a rerun
with a matching stamp returns at once. A lock per variant lets parallel workers (or two runs) ask
for the same variant: one makes it, the others wait and reuse it. Only the virtual cohort is
processed (the real cyclist of reference_data/ is not a variant of anything).

`python -m pipelines.study.robustness_inputs [--root DIR] [--factors ...]` prepares every variant and
prints the ranges the processed trials really have, and the time each variant took.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from collections.abc import Collection
from pathlib import Path

import numpy as np
import pandas as pd

from solving.provenance import code_digest, file_lock
from pipelines.runtime.atomic import write_text_atomic

#: the sweep values, deg for the ranges and grid intervals for the mesh; each is named with its
#: source in docs/modelling-choices.md ("Robustness sweeps: input values")
INPUT_FACTORS: dict[str, tuple[float, ...]] = {
    # 20: the low end of the measured ranges; 24 and 26.9: submaximal seated cycling (Ericson et al. 1988;
    # Yum et al. 2021: the lab's default draw lies between them); 33: half-way to the sprint;
    # 40, 45, 50: the real seated sprint's 40-50 (reference_data/wilkinson-seated-sprint: 50)
    "ankle_range_deg": (20.0, 24.0, 26.9, 33.0, 40.0, 45.0, 50.0),
    # 66: Ericson et al. (1988) 46-112; 75.2: Yum et al. (2021); 70.6: half-way between them;
    # 81: what the lab's default bike fit reaches (80.1-81.9 at seed 0, docs/virtual-lab.md)
    "knee_range_deg": (66.0, 70.6, 75.2, 81.0),
    # forward-difference intervals: the study's 50 (study 2.7), then twice and four times as fine
    "nodes": (50, 100, 200),
}
#: the stamp of a finished variant (written last)
STAMP = "inputs.json"
#: the measured ranges of a variant's processed trials
ACHIEVED = "achieved.json"
#: the recording every nodes variant processes, when data/raw is not the lab's current one
DEFAULT_RECORDING = "default_recording"
#: where the sweeps' code starts: recording, processing, and this module
_ENTRY_MODULES = ("pipelines.virtual_lab.record", "pipelines.processing.process", "pipelines.study.robustness_inputs")


def variant_name(factor: str, value: float) -> str:
    """The folder name of a variant: `<factor>=<value>` (value as written, 26.9, 100)."""
    return lab_variant_name({factor: value})


def lab_variant_name(settings: dict[str, float]) -> str:
    """The folder name of a variant of several settings: `<name>=<value>` joined by commas,
    in name order."""
    return ",".join(f"{k}={float(v):g}" for k, v in sorted(settings.items()))


def _check(factor: str, value: float) -> None:
    if factor not in INPUT_FACTORS:
        raise ValueError(f"prepare_inputs: unknown input factor {factor!r}; the factors are "
                         f"{', '.join(INPUT_FACTORS)}")
    if factor == "nodes":
        if value != int(value) or value < 2:
            raise ValueError(f"prepare_inputs: nodes = {value!r}: give a whole number of grid "
                             "intervals, at least 2")
    elif not 0.0 < value < 180.0:
        raise ValueError(f"prepare_inputs: {factor} = {value!r}: give a range of motion in "
                         "degrees, between 0 and 180")


# --- What the variant depends on ------------------------------------------------------------------

def code_version() -> str:
    """SHA-256 (16 hex digits) of the code that records and processes a variant: the modules
    _ENTRY_MODULES import and the data they read (solving.provenance.code_digest: the answer does
    not depend on what a worker happens to have imported)."""
    return code_digest(_ENTRY_MODULES)[:16]


def _key(settings: dict[str, float], seed: int, cyclists: list[str] | None) -> dict:
    from pipelines.virtual_lab.record import lab_version
    return {"settings": {k: float(v) for k, v in sorted(settings.items())}, "seed": int(seed),
            "cyclists": cyclists, "lab_version": lab_version(), "code_version": code_version()}


def _stamped(folder: Path, key: dict) -> bool:
    stamp = folder / STAMP
    try:
        d = json.loads(stamp.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return False
    return d.get("key") == key and (folder / "processed").is_dir()


# --- Making a variant -----------------------------------------------------------------------------

def _default_recording(root: Path, seed: int, cyclists: list[str] | None,
                       default_raw: Path | None) -> tuple[Path, float]:
    """The virtual lab's default recording at this seed: `default_raw` (data/raw) when the lab
    made it at this version and seed without overrides, else one under root/default_recording/
    (recorded once, under a lock, for every nodes variant). Returns (raw folder, seconds spent)."""
    from pipelines.virtual_lab.record import STAMP as LAB_STAMP
    from pipelines.virtual_lab.record import record_cohort, stale_lab_recordings
    if default_raw is not None and (Path(default_raw) / LAB_STAMP).is_file() \
            and stale_lab_recordings(Path(default_raw), seed) is None:
        return Path(default_raw), 0.0
    folder = root / DEFAULT_RECORDING / f"seed={seed}" / ("all" if cyclists is None else "-".join(cyclists))
    raw = folder / "raw"
    t0 = time.perf_counter()
    with file_lock(folder.with_name(f".{folder.name}.lock")):
        if (raw / LAB_STAMP).is_file() and stale_lab_recordings(raw, seed, cyclists=cyclists) is None:
            return raw, 0.0
        if folder.exists():
            shutil.rmtree(folder)
        record_cohort(raw, folder / "truth", seed, verbose=False, cyclists=cyclists)  # stamps last
    return raw, time.perf_counter() - t0


#: the lab's movement settings a variant may set (deg, or deg per 20 rpm for the slopes), and the
#: LabOverrides field each sets (in rad)
LAB_SETTINGS = {"ankle_range_deg": "ankle_range", "knee_range_deg": "knee_range",
                "ankle_phase_deg": "ankle_phase", "ankle_range_slope_deg": "ankle_range_slope",
                "ankle_mid_slope_deg": "ankle_mid_slope"}


def _overrides(settings: dict[str, float]):
    from pipelines.virtual_lab.cohort import LabOverrides
    unknown = set(settings) - set(LAB_SETTINGS)
    if unknown:
        raise ValueError(f"lab variant: unknown setting(s) {', '.join(sorted(unknown))}; the lab's "
                         f"movement settings are {', '.join(LAB_SETTINGS)}")
    return LabOverrides(**{LAB_SETTINGS[k]: math.radians(v) for k, v in settings.items()})


def measure_achieved(processed: Path) -> dict[str, dict[str, float]]:
    """The knee and ankle angles the processed pedalling trials really have, deg, per trial:
    least, greatest and range over the cycle (from the grid's knee_flexion_rad and
    ankle_dorsiflexion_rad)."""
    out = {}
    for meta_path in sorted(Path(processed).glob("*/*.json")):
        if meta_path.name.endswith("_model.json"):
            continue
        if json.loads(meta_path.read_text()).get("task") != "pedalling":
            continue
        grid = pd.read_csv(meta_path.with_suffix(".csv"),
                           usecols=["knee_flexion_rad", "ankle_dorsiflexion_rad"])
        row = {}
        for joint, col in (("knee", "knee_flexion_rad"), ("ankle", "ankle_dorsiflexion_rad")):
            q = np.degrees(grid[col].to_numpy())
            row |= {f"{joint}_least_deg": float(q.min()), f"{joint}_greatest_deg": float(q.max()),
                    f"{joint}_range_deg": float(np.ptp(q))}
        out[meta_path.stem] = row
    return out


def _summary(trials: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    out = {}
    for k in ("ankle_range_deg", "knee_range_deg"):
        v = np.array([t[k] for t in trials.values()])
        out[k] = ({"min": float(v.min()), "mean": float(v.mean()), "max": float(v.max())}
                  if v.size else {})
    return out


def _make_variant(settings: dict[str, float], folder: Path, root: Path, seed: int,
                  cyclists: list[str] | None, default_raw: Path | None) -> dict:
    """Record (or find) and process one variant into `folder`; everything but the stamp.
    `settings`: the lab's movement settings (LAB_SETTINGS), or {"nodes": n} alone: the default
    recording on another grid."""
    from pipelines.processing.process import process_all
    from pipelines.processing.pipeline_settings import NODES
    from pipelines.virtual_lab.record import STAMP as LAB_STAMP
    from pipelines.virtual_lab.record import record_cohort
    from pipelines.virtual_lab.cohort import cohort_ids
    seconds = {}
    t0 = time.perf_counter()
    if "nodes" in settings:
        raw, seconds["record"] = _default_recording(root, seed, cyclists, default_raw)
        nodes = int(settings["nodes"])
    else:
        raw = folder / "raw"
        record_cohort(raw, folder / "truth", seed, verbose=False, overrides=_overrides(settings),
                      cyclists=cyclists)
        seconds["record"] = time.perf_counter() - t0
        nodes = NODES
    t1 = time.perf_counter()
    ids = cyclists if cyclists is not None else cohort_ids()     # never the real cyclist
    report = process_all(raw, folder / "processed", nodes=nodes, cyclists=ids)
    seconds["process"] = time.perf_counter() - t1
    trials = measure_achieved(folder / "processed")
    lab = json.loads((raw / LAB_STAMP).read_text())
    result = {"settings": settings, "seed": seed, "raw": str(raw),
              "nodes": nodes, "summary": _summary(trials), "trials": trials,
              "lab_bike_fit": lab.get("bike_fit", {}), "failed": report.failed}
    if len(settings) == 1:  # one factor's variant (the sweeps read these)
        (factor, value), = settings.items()
        result |= {"factor": factor, "value": float(value)}
    write_text_atomic(folder / ACHIEVED, json.dumps(result, indent=1, sort_keys=True) + "\n")
    return {"seconds": seconds, "processed": report.processed, "failed": report.failed}


def prepare_inputs(factor: str, value: float, root: Path, seed: int = 0, *,
                   cyclists: Collection[str] | None = None,
                   default_raw: Path | None = Path("data/raw")) -> Path:
    """The processed trials of one input variant (root/<factor>=<value>/processed, one folder
    per cyclist as data/processed), made unless its stamp matches (see the module's docstring).

    factor: a key of INPUT_FACTORS; value in its unit (deg, or grid intervals for "nodes"; any
    value, not only the sweep's); seed: the virtual lab's; cyclists: ids of the cohort to record
    and process (default all; tests use one); default_raw: the recording a nodes variant reuses
    when the virtual lab made it at this version and seed (None: always record under root).
    Trials that processing refuses are listed in achieved.json ("failed") and left out."""
    _check(factor, value)
    return prepare_variant({factor: value}, root, seed, cyclists=cyclists, default_raw=default_raw)


def prepare_variant(settings: dict[str, float], root: Path, seed: int = 0, *,
                    cyclists: Collection[str] | None = None,
                    default_raw: Path | None = Path("data/raw")) -> Path:
    """The processed trials of a variant of the lab's movement settings (LAB_SETTINGS, any
    number of them: root/<name>=<value>,.../processed), or of the mesh ({"nodes": n}), made
    unless its stamp matches; safe to call from parallel workers (a lock per variant)."""
    root = Path(root)
    ids = sorted(cyclists) if cyclists is not None else None
    folder = root / lab_variant_name(settings)
    key = _key(settings, seed, ids)
    if _stamped(folder, key):
        return folder / "processed"
    with file_lock(root / f".{folder.name}.lock"):
        if not _stamped(folder, key):          # another worker may have made it meanwhile
            t0 = time.perf_counter()
            if folder.exists():                # a stale or half-made variant: from scratch
                shutil.rmtree(folder)
            folder.mkdir(parents=True)
            info = _make_variant(dict(settings), folder, root, seed, ids, default_raw)
            info["seconds"]["total"] = time.perf_counter() - t0
            write_text_atomic(folder / STAMP, json.dumps({"key": key, **info}, indent=1) + "\n")
    return folder / "processed"


def achieved(factor: str, value: float, root: Path) -> dict:
    """The variant's achieved.json (after prepare_inputs)."""
    return json.loads((Path(root) / variant_name(factor, value) / ACHIEVED).read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.study.robustness_inputs",
                                 description="Prepare every input variant of the robustness sweeps.")
    ap.add_argument("--root", type=Path, default=Path("data/robustness_inputs"))
    ap.add_argument("--factors", nargs="+", default=list(INPUT_FACTORS), choices=list(INPUT_FACTORS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--raw", type=Path, default=Path("data/raw"),
                    help="the default recording the nodes variants reuse when it is the lab's")
    args = ap.parse_args(argv)
    print(f"{'variant':<22s} {'ankle range (deg)':>18s} {'knee range (deg)':>18s} "
          f"{'trials':>6s} {'failed':>6s} {'this run':>9s} {'made in':>8s}")
    for factor in args.factors:
        for value in INPUT_FACTORS[factor]:
            t0 = time.perf_counter()
            prepare_inputs(factor, value, args.root, args.seed, default_raw=args.raw)
            dt = time.perf_counter() - t0
            a = achieved(factor, value, args.root)
            made = json.loads((args.root / variant_name(factor, value) / STAMP).read_text())["seconds"]
            s = a["summary"]
            fmt = lambda d: f"{d['min']:.1f}-{d['max']:.1f}" if d else "-"  # noqa: E731
            print(f"{variant_name(factor, value):<22s} {fmt(s['ankle_range_deg']):>18s} "
                  f"{fmt(s['knee_range_deg']):>18s} {len(a['trials']):>6d} {len(a['failed']):>6d} "
                  f"{dt:>8.2f}s {made['total']:>7.1f}s")
            for name, why in a["failed"].items():
                print(f"    FAILED {name}: {why}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
