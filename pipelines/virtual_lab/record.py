"""python -m pipelines.virtual_lab --out data/raw [--truth data/truth] [--seed 0]"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from collections.abc import Collection
from pathlib import Path

import numpy as np

from solving.provenance import code_digest, file_digests
from pipelines.recordings.markersets import load_marker_set
from pipelines.virtual_lab.cohort import LabOverrides, fitted_knee_deg, make_cohort
from pipelines.virtual_lab.pedal_forces import KAUTZ_DIR, load_kautz
from pipelines.virtual_lab.session import record_session


#: written beside the recordings: which lab and seed made them, so that a changed lab re-records
STAMP = "virtual_lab.json"


def lab_version(kautz_dir: Path = KAUTZ_DIR) -> str:
    """SHA-256 (16 hex digits) of the code that records a session (this module and all it
    imports, with the data they read: solving.provenance.code_digest) and of the pedal profiles it
    reads."""
    blob = json.dumps({"code": code_digest(("pipelines.virtual_lab.record",)),
                       "profiles": sorted(file_digests(sorted(Path(kautz_dir).glob("*.csv"))).values())})
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def stale_lab_recordings(out: Path, seed: int, overrides: LabOverrides = LabOverrides(),
                         cyclists: Collection[str] | None = None) -> str | None:
    """Why the virtual lab's recordings in `out` are stale (another lab version, seed,
    overrides or choice of cyclists), or None if they are current or were not made by the virtual lab (a lab's own
    recordings)."""
    stamp = Path(out) / STAMP
    if not stamp.is_file():
        return None
    d = json.loads(stamp.read_text())
    if d.get("lab_version") != lab_version():
        return f"recorded by another version of the virtual lab ({d.get('lab_version')})"
    if d.get("seed") != seed:
        return f"recorded with seed {d.get('seed')}, not {seed}"
    if d.get("overrides", {}) != overrides.to_json():
        return (f"recorded with the overrides {d.get('overrides', {})}, not "
                f"{overrides.to_json() or 'the default settings'}")
    want = sorted(cyclists) if cyclists is not None else None
    if d.get("cyclists") != want:
        return f"recorded for the cyclists {d.get('cyclists') or 'all'}, not {want or 'all'}"
    return None


def record_cohort(out: Path, truth: Path, seed: int, kautz_dir: Path = KAUTZ_DIR,
                  marker_set_path: Path | None = None, verbose: bool = True,
                  overrides: LabOverrides = LabOverrides(),
                  cyclists: Collection[str] | None = None) -> list:
    """Record the cohort's sessions into `out` (truth into `truth`) and stamp them (STAMP: seed,
    lab version; with `overrides`, those and each cyclist's fitted knee angles). `cyclists`
    (ids) records only those of the cohort, each exactly as in the whole cohort (tests)."""
    marker_set = load_marker_set(marker_set_path) if marker_set_path else load_marker_set()
    kautz = load_kautz(kautz_dir)
    cohort = make_cohort(np.random.default_rng(np.random.SeedSequence([seed])), overrides)
    if cyclists is not None and not set(cyclists) <= {c.id for c in cohort}:
        raise ValueError(f"record_cohort: no cyclists {sorted(set(cyclists) - {c.id for c in cohort})} "
                         f"in the cohort ({', '.join(c.id for c in cohort)})")
    subjects, fits = [], {}
    for i, c in enumerate(cohort):
        if cyclists is not None and c.id not in cyclists:
            continue
        fits[c.id] = {"ankle_range_deg": math.degrees(c.ankle_range),
                      **{f"knee_{k}_deg": v for k, v in fitted_knee_deg(c).items()}}
        t0 = time.perf_counter()
        subjects.append(record_session(i, c, marker_set, kautz, seed, out, truth))
        if verbose:
            print(f"  {c.id}: {c.height * 100:.1f} cm, {c.mass:.1f} kg, crank "
                  f"{c.crank_length * 1000:.1f} mm, {len(subjects[-1].trials)} trials "
                  f"({time.perf_counter() - t0:.1f} s)")
    from pipelines.runtime.atomic import write_text_atomic
    stamp = {"seed": seed, "lab_version": lab_version(kautz_dir)}
    if not overrides.is_default:    # the default lab's stamp stays as it was
        stamp |= {"overrides": overrides.to_json(), "bike_fit": fits}
    if cyclists is not None:
        stamp |= {"cyclists": sorted(fits)}
    write_text_atomic(Path(out) / STAMP, json.dumps(stamp) + "\n")
    return subjects


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.virtual_lab",
                                 description="Record the virtual cohort's sessions (C3D + subject files).")
    ap.add_argument("--out", type=Path, default=Path("data/raw"), help="raw recordings folder")
    ap.add_argument("--truth", type=Path, default=None,
                    help="ground-truth folder (default: 'truth' beside --out)")
    ap.add_argument("--seed", type=int, default=0, help="seed of every random choice (recorded)")
    ap.add_argument("--reference-data", type=Path, default=KAUTZ_DIR,
                    help="folder with Kautz1991a.csv and Kautz1991b.csv")
    ap.add_argument("--ankle-range-deg", type=float, default=None,
                    help="every cyclist's ankle range, deg (default: drawn, settings.ANKLE_RANGE)")
    ap.add_argument("--knee-range-deg", type=float, default=None,
                    help="the knee range the saddle fit aims at, deg (default: settings.KNEE_TARGETS_DEG)")
    ap.add_argument("--ankle-phase-deg", type=float, default=None,
                    help="shift of the ankle pattern in crank angle, deg, later positive (default 0)")
    ap.add_argument("--ankle-range-slope-deg", type=float, default=None,
                    help="change of the ankle range per 20 rpm above 60 rpm, deg (default 0)")
    ap.add_argument("--ankle-mid-slope-deg", type=float, default=None,
                    help="change of the ankle's mid-range per 20 rpm above 60 rpm, deg (default 0)")
    args = ap.parse_args(argv)
    truth = args.truth or args.out.parent / "truth"
    overrides = LabOverrides(*(None if v is None else math.radians(v)
                               for v in (args.ankle_range_deg, args.knee_range_deg, args.ankle_phase_deg,
                                         args.ankle_range_slope_deg, args.ankle_mid_slope_deg)))
    print(f"virtual lab: seed {args.seed} -> {args.out} (truth: {truth})"
          + (f", overrides {overrides.to_json()}" if not overrides.is_default else ""))
    record_cohort(args.out, truth, args.seed, args.reference_data, overrides=overrides)
    return 0


if __name__ == "__main__":
    sys.exit(main())
