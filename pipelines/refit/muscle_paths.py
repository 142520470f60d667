"""Fit the plantarflexor and dorsiflexor paths of the reference model with polynomials.

`python -m pipelines.refit.muscle_paths [--model ...osim] [--out model/data/muscle_paths.json]`
needs OpenSim (`pip install -e .[opensim]`). It samples each muscle's length with OpenSim over
a grid of knee and ankle angles, and its moment arms as -d length / d angle by central differences
of OpenSim's lengths; fits a polynomial to lengths and moment arms together; takes the lowest total
degree whose largest error on a finer check grid is below `TARGET_ERROR_M`; and writes the
coefficients with the errors.

Why not OpenSim's `computeMomentArm`: for gasmed_r about the knee it disagrees with -dL/dq of
OpenSim's own lengths by up to 14 mm below 70 degrees of flexion (the walker knee moves the tibia
with the knee angle); in a model with a rigid tendon and a hinge knee only -dL/dq is consistent
with the work the muscle does. The disagreement is measured and recorded in the output.
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np

from model.muscle_paths import DATA_FILE, fit_design
from pipelines.runtime.atomic import write_text_atomic
from pipelines.recordings.reference_data import reference_model

REFERENCE_MODEL = reference_model()
#: muscle -> (OpenSim coordinates it crosses, our coordinate names)
MUSCLES = {
    "gasmed_r": (("knee_angle_r", "ankle_angle_r"), ("knee_flexion", "ankle_dorsiflexion")),
    "tibant_r": (("ankle_angle_r",), ("ankle_dorsiflexion",)),
}
#: fitted range, rad: covers seated pedalling (knee 25-125 deg, ankle -25..+30 deg) and the
#: isometric posture (0, 0) but for 2 degrees of knee extension: OpenSim cannot assemble the
#: knee's coupled translations at 0 (its lengths there jump by millimetres)
RANGE = {"knee_angle_r": (np.radians(2.0), np.radians(130.0)),
         "ankle_angle_r": (np.radians(-40.0), np.radians(35.0))}
FIT_POINTS, CHECK_POINTS = 31, 44  # the check grid falls between the fit grid's points
MAX_DEGREE = 10
TARGET_ERROR_M = 8e-4  # inside the 1 mm the pipeline needs; the gastrocnemius wraps over the
                       # condyles, and no low-degree polynomial follows its wrap transitions closer
DIFF_STEP = 1e-3        # rad, central differences of OpenSim's lengths (finer steps amplify the
                        # wrap solver's tolerance-level jumps in length)


def sample(model_path: Path, muscle: str, coords: tuple[str, ...], n: int):
    import opensim as osim
    model = osim.Model(str(model_path))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    mus = model.getMuscles().get(muscle)
    grids = [np.linspace(*RANGE[c], n) for c in coords]
    def length(values):
        for i, (c, v) in enumerate(zip(coords, values)):
            # the knee's coupled patella follows on the last set
            cs.get(c).setValue(state, float(v), i == len(coords) - 1)
        model.realizePosition(state)
        return mus.getLength(state)

    X, L, R, R_osim = [], [], [], []
    for values in itertools.product(*grids):
        X.append(values)
        r = []
        for j in range(len(coords)):
            up, down = list(values), list(values)
            up[j] += DIFF_STEP
            down[j] -= DIFF_STEP
            r.append(-(length(up) - length(down)) / (2 * DIFF_STEP))
        R.append(r)
        L.append(length(values))
        R_osim.append([mus.computeMomentArm(state, cs.get(c)) for c in coords])
    return np.array(X), np.array(L), np.array(R), np.array(R_osim), osim.GetVersion()


def exponents_of(n_coords: int, degree: int):
    return [e for e in itertools.product(range(degree + 1), repeat=n_coords) if sum(e) <= degree]


def fit(X, L, R, degree: int):
    """Least squares on [lengths; moment arms] (both in m) for the polynomial of that degree."""
    exps = exponents_of(X.shape[1], degree)
    rows, rhs = [fit_design(X, exps)], [L]
    for j in range(X.shape[1]):
        d = []
        for e in exps:
            if e[j] == 0:
                d.append(np.zeros(len(X)))
            else:
                e2 = list(e)
                e2[j] -= 1
                d.append(-e[j] * np.prod(X ** np.asarray(e2), axis=1))
        rows.append(np.stack(d, 1))
        rhs.append(R[:, j])
    coef = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    return exps, coef


def errors(path, X, L, R, names):
    from model.muscle_paths import MusclePath  # noqa: F401
    q = {n: X[:, j] for j, n in enumerate(names)}
    e_len = float(np.max(np.abs(path.length(q) - L)))
    e_arm = float(max(np.max(np.abs(path.moment_arm(n, q) - R[:, j])) for j, n in enumerate(names)))
    return e_len, e_arm


def main(argv=None) -> int:
    from model.muscle_paths import MusclePath
    ap = argparse.ArgumentParser(prog="python -m pipelines.refit.muscle_paths", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=Path, default=REFERENCE_MODEL)
    ap.add_argument("--out", type=Path, default=DATA_FILE)
    args = ap.parse_args(argv)
    out = {"source": args.model.name, "range_rad": {k: list(v) for k, v in RANGE.items()},
           "paths": {}}
    for muscle, (coords, names) in MUSCLES.items():
        X, L, R, _, version = sample(args.model, muscle, coords, FIT_POINTS)
        Xc, Lc, Rc, Rc_osim, _ = sample(args.model, muscle, coords, CHECK_POINTS)
        for degree in range(1, MAX_DEGREE + 1):
            exps, coef = fit(X, L, R, degree)
            path = MusclePath(muscle, names, tuple(map(tuple, exps)), tuple(coef))
            e_len, e_arm = errors(path, Xc, Lc, Rc, names)
            if max(e_len, e_arm) < TARGET_ERROR_M:
                break
        print(f"{muscle}: degree {degree}, {len(exps)} terms, largest error on the check grid: "
              f"length {e_len * 1000:.3f} mm, moment arm {e_arm * 1000:.3f} mm")
        out["opensim_version"] = version
        out["paths"][muscle] = {"coordinates": list(names), "opensim_coordinates": list(coords),
                                "degree": degree, "exponents": [list(e) for e in exps],
                                "coefficients": [float(c) for c in coef],
                                "max_length_error_m": e_len, "max_moment_arm_error_m": e_arm,
                                "max_opensim_computeMomentArm_minus_dLdq_m":
                                    float(np.max(np.abs(Rc_osim - Rc))),
                                "check_grid_points": CHECK_POINTS ** len(coords)}
    write_text_atomic(args.out, json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
