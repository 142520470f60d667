"""Fit the measured joint-angle shapes that the virtual lab moves with.

`python -m pipelines.refit.lab_kinematics [--recording DIR] [--out pipelines/virtual_lab/data/measured_kinematics.json]`

Reads the real seated recording (`reference_data/wilkinson-seated-sprint/`: OpenSim IK and pedal
loads), takes the crank angle from a circle fitted to the right pedal's point of application,
keeps the steady cycles (about 120 rpm), and fits knee flexion, ankle dorsiflexion and the thigh's
angle from vertical with a Fourier series of `measured.HARMONICS` harmonics in crank angle
(pipelines/virtual_lab/measured.py). Writes the coefficients with the fit's quality (rms error
against every sample, share of variance explained, and the same for fewer harmonics) and the
recording's ranges. The lab uses the shapes, not the ranges: this recording is a sprint.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from pipelines.runtime.atomic import write_text_atomic
from pipelines.recordings.reference_data import real_cyclist_dir
from pipelines.virtual_lab.measured import (DATA_FILE, HARMONICS, IK_FILE, LOADS_FILE,
                                            STEADY_CADENCE_TOLERANCE, COORDINATES, fit_fourier,
                                            steady_cycles)


def fit_quality(theta: np.ndarray, q: np.ndarray, harmonics: int) -> dict:
    series = fit_fourier(theta, q, harmonics)
    r = q - series(theta)
    return {"rms_error_deg": float(np.degrees(np.sqrt(np.mean(r**2)))),
            "variance_explained": float(1.0 - np.var(r) / np.var(q))}


def fit(folder: Path) -> dict:
    cycles = steady_cycles(folder)
    out = {
        "source": {"folder": folder.name, "inverse_kinematics": IK_FILE, "loads": LOADS_FILE,
                   "credit": "Ross D. Wilkinson, The University of Queensland "
                             "(ross-wilkinson/moco-cycling-standing), Apache License 2.0"},
        "crank": {"from": "circle fitted to the right pedal's point of application",
                  "radius_m": cycles.crank_radius_m,
                  "circle_rms_residual_m": cycles.circle_rms_residual_m},
        "steady_cycles": {"tolerance": STEADY_CADENCE_TOLERANCE,
                          "cadence_rpm": [round(float(v), 2) for v in cycles.cadence_rpm],
                          "rejected_rpm": [round(float(v), 2) for v in cycles.rejected_rpm],
                          "time_s": [float(cycles.time[0]), float(cycles.time[-1])]},
        "form": "q(theta) = a0 + sum_k (a_k cos k theta + b_k sin k theta); theta crank angle "
                "(rad, 0 at top dead centre, increasing with pedalling); coefficients in the "
                "order a0, a1, b1, a2, b2, ...",
        "harmonics": HARMONICS,
        "series": {},
    }
    for name, q in cycles.angles.items():
        series = fit_fourier(cycles.theta, q, HARMONICS)
        lo, hi = series.extremes()
        out["series"][name] = {
            "opensim_coordinates": list(COORDINATES[name]),
            "coefficients_rad": list(series.coefficients),
            "recorded_range_deg": [float(np.degrees(q.min())), float(np.degrees(q.max()))],
            "series_range_deg": [math.degrees(lo), math.degrees(hi)],
            "fit": {str(k): fit_quality(cycles.theta, q, k) for k in range(1, HARMONICS + 3)},
        }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.refit.lab_kinematics", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--recording", type=Path, default=real_cyclist_dir())
    ap.add_argument("--out", type=Path, default=DATA_FILE)
    args = ap.parse_args(argv)
    data = fit(args.recording)
    write_text_atomic(args.out, json.dumps(data, indent=1) + "\n")
    for name, d in data["series"].items():
        f = d["fit"][str(HARMONICS)]
        lo, hi = d["series_range_deg"]
        print(f"{name:>20s}: {lo:6.1f} to {hi:6.1f} deg, rms error {f['rms_error_deg']:.2f} deg, "
              f"variance explained {f['variance_explained']:.4f}")
    print(f"{len(data['steady_cycles']['cadence_rpm'])} steady cycles "
          f"({min(data['steady_cycles']['cadence_rpm']):.0f}-{max(data['steady_cycles']['cadence_rpm']):.0f} rpm); "
          f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
