"""Fit the paths of the reference model's leg muscles with polynomials.

`python -m pipelines.refit.path_coefficients [--model ...osim] [--out model/data/muscle_paths.json]`
needs OpenSim (`pip install -e .[opensim]`). It samples each muscle's length with OpenSim over
a grid of the angles each crosses (hip flexion, knee, ankle), and its moment arms as -d length / d angle by central differences
of OpenSim's lengths; fits a polynomial to lengths and moment arms together (with one hinge term
at the angle where a path leaves a wrap object: `HINGES`); takes the lowest total degree whose
largest error on a finer check grid is below `TARGET_ERROR_M`; and writes the coefficients with
the errors. `--muscles` refits only those, keeping the others as committed.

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
KNEE_ANKLE = (("knee_angle_r", "ankle_angle_r"), ("knee_flexion", "ankle_dorsiflexion"))
ANKLE = (("ankle_angle_r",), ("ankle_dorsiflexion",))
KNEE = (("knee_angle_r",), ("knee_flexion",))
#: the hip first: the knee, whose coupled patella follows on the last coordinate set, comes last.
#: Hip adduction and rotation are held at zero (the model prescribes only the hip's flexion to
#: the paths: model.muscle_paths)
HIP_KNEE = (("hip_flexion_r", "knee_angle_r"), ("hip_joint_flexion", "knee_flexion"))
#: every muscle of the named muscle sets (model.defaults.MUSCLE_SETS): the triceps surae and
#: tibialis anterior, and the knee's extensors (vasti, rectus femoris) and flexors (the
#: hamstrings' four heads); of the muscles that cross the knee, gracilis, sartorius and tensor
#: fasciae latae are left out: together 4 % of the knee muscles' F0 in the reference model
MUSCLES = {"gasmed_r": KNEE_ANKLE, "gaslat_r": KNEE_ANKLE, "soleus_r": ANKLE, "tibant_r": ANKLE,
           "vasmed_r": KNEE, "vasint_r": KNEE, "vaslat_r": KNEE, "recfem_r": HIP_KNEE,
           "bflh_r": HIP_KNEE, "bfsh_r": KNEE, "semimem_r": HIP_KNEE, "semiten_r": HIP_KNEE}
#: fitted range, rad: covers seated pedalling (knee 25-125 deg, ankle -25..+30 deg) and the
#: isometric posture (0, 0) but for 2 degrees of knee extension: OpenSim cannot assemble the
#: knee's coupled translations at 0 (its lengths there jump by millimetres); the hip's covers
#: pedalling's hip flexion (the measured seated sprint: 34-86 deg) and stops short of the
#: reference model's clamp at 120 deg, past which OpenSim holds the coordinate (moment arms 0)
RANGE = {"hip_flexion_r": (np.radians(-15.0), np.radians(115.0)),
         "knee_angle_r": (np.radians(2.0), np.radians(130.0)),
         "ankle_angle_r": (np.radians(-40.0), np.radians(35.0))}
FIT_POINTS, CHECK_POINTS = 31, 44  # the check grid falls between the fit grid's points
MAX_DEGREE = 10
TARGET_ERROR_M = 8e-4  # inside the 1 mm the pipeline needs; the gastrocnemius wraps over the
                       # condyles, and no low-degree polynomial follows its wrap transitions closer
DIFF_STEP = 1e-3        # rad, central differences of OpenSim's lengths (finer steps amplify the
                        # wrap solver's tolerance-level jumps in length)
#: paths that come off a wrap object inside the fitted range, fitted with a hinge term
#: (model.muscle_paths) at the lift-off angle: muscle -> (OpenSim coordinate, the wrap object).
#: gaslat_r leaves GasLat_at_condyles_r at 36.9-37.2 degrees of knee flexion (over the ankle's
#: range); its knee moment arm jumps there by 7.4-8.0 mm while its length stays continuous (to
#: the wrap solver's 2-4 micrometres): a kink no polynomial follows (degrees 3-10 stay 3.6-4.4 mm
#: off, half the jump). gasmed_r leaves its condyle cylinder at 62.7-62.8 degrees with a 0.7 mm
#: jump, which its committed degree-9 polynomial follows within 0.68 mm.
HINGES = {"gaslat_r": ("knee_angle_r", "GasLat_at_condyles_r")}
#: rad, the hinge's rounding: 0.25 degrees, below the 0.7 degrees from the lift-off to the check
#: grid's nearest point (a width of 0.5-1 degree costs 0.7-2 mm there)
HINGE_WIDTH_RAD = np.radians(0.25)
#: rad, per muscle where DIFF_STEP does not do: while both its wraps are active (knee below 37
#: degrees) OpenSim's gaslat_r lengths jitter by up to 3.7 micrometres, which 1e-3 rad central
#: differences turn into moment-arm noise of up to 3 mm; 1e-2 rad leaves 0.3 mm, and its
#: truncation error is 0.0005 mm (median against 1e-3)
DIFF_STEPS = {"gaslat_r": 1e-2}


def diff_step(muscle: str) -> float:
    return DIFF_STEPS.get(muscle, DIFF_STEP)


def sample(model_path: Path, muscle: str, coords: tuple[str, ...], n: int):
    import opensim as osim
    model = osim.Model(str(model_path))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    mus = model.getMuscles().get(muscle)
    grids = [np.linspace(*RANGE[c], n) for c in coords]
    h = diff_step(muscle)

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
            up[j] += h
            down[j] -= h
            r.append(-(length(up) - length(down)) / (2 * h))
        R.append(r)
        L.append(length(values))
        R_osim.append([mus.computeMomentArm(state, cs.get(c)) for c in coords])
    return np.array(X), np.array(L), np.array(R), np.array(R_osim), osim.GetVersion()


def lift_off_angle(model_path: Path, muscle: str, coords: tuple[str, ...]) -> tuple[float, list[float]]:
    """Where the muscle's path leaves its wrap object (HINGES), rad of the hinge coordinate:
    bisection on whether the wrap is in OpenSim's current path, at every 5 degrees of the other
    coordinate's range; their mean and the angles found."""
    import opensim as osim
    coordinate, wrap = HINGES[muscle]
    other = next(c for c in coords if c != coordinate)
    model = osim.Model(str(model_path))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    path = model.getMuscles().get(muscle).getGeometryPath()

    def wrapped(q, q_other) -> bool:
        cs.get(other).setValue(state, float(q_other), False)
        cs.get(coordinate).setValue(state, float(q), True)
        model.realizePosition(state)
        points = path.getCurrentPath(state)
        return any(w is not None and w.getWrapObject().getName() == wrap
                   for w in (osim.PathWrapPoint.safeDownCast(points.get(i)) for i in range(points.getSize())))

    scan = np.linspace(*RANGE[coordinate], 257)
    found = []
    for q_other in np.arange(RANGE[other][0], RANGE[other][1] + 1e-9, np.radians(5.0)):
        on = [wrapped(q, q_other) for q in scan]
        k = next(i for i in range(len(on) - 1) if on[i] != on[i + 1])
        lo, hi = scan[k], scan[k + 1]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if wrapped(mid, q_other) == on[k] else (lo, mid)
        found.append(0.5 * (lo + hi))
    return float(np.mean(found)), found


def exponents_of(n_coords: int, degree: int):
    return [e for e in itertools.product(range(degree + 1), repeat=n_coords) if sum(e) <= degree]


def fit(X, L, R, degree: int, names: tuple[str, ...] = (), hinge: tuple[str, float] | None = None):
    """Least squares on [lengths; moment arms] (both in m) for the polynomial of that degree and,
    with `hinge` (our coordinate name, lift-off angle rad), one hinge column (model.muscle_paths);
    the polynomial's coefficients and the hinge's (0 without one)."""
    from model.muscle_paths import hinge as hinge_term, hinge_slope
    exps = exponents_of(X.shape[1], degree)
    rows, rhs = [fit_design(X, exps)], [L]
    j_h = names.index(hinge[0]) if hinge else None
    x_h = X[:, j_h] - hinge[1] if hinge else None
    if hinge:
        rows[0] = np.column_stack([rows[0], hinge_term(x_h, HINGE_WIDTH_RAD)])
    for j in range(X.shape[1]):
        d = []
        for e in exps:
            if e[j] == 0:
                d.append(np.zeros(len(X)))
            else:
                e2 = list(e)
                e2[j] -= 1
                d.append(-e[j] * np.prod(X ** np.asarray(e2), axis=1))
        if hinge:
            d.append(-hinge_slope(x_h, HINGE_WIDTH_RAD) if j == j_h else np.zeros(len(X)))
        rows.append(np.stack(d, 1))
        rhs.append(R[:, j])
    coef = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    return exps, (coef[:-1], float(coef[-1])) if hinge else (coef, 0.0)


def errors(path, X, L, R, names):
    q = {n: X[:, j] for j, n in enumerate(names)}
    e_len = float(np.max(np.abs(path.length(q) - L)))
    e_arm = float(max(np.max(np.abs(path.moment_arm(n, q) - R[:, j])) for j, n in enumerate(names)))
    return e_len, e_arm


def main(argv=None) -> int:
    from model.muscle_paths import MusclePath
    ap = argparse.ArgumentParser(prog="python -m pipelines.refit.path_coefficients", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=Path, default=REFERENCE_MODEL)
    ap.add_argument("--out", type=Path, default=DATA_FILE)
    ap.add_argument("--muscles", nargs="*", default=None, choices=sorted(MUSCLES),
                    help="refit only these, keeping the other paths of --out as they are")
    args = ap.parse_args(argv)
    out = {"source": args.model.name, "range_rad": {k: list(v) for k, v in RANGE.items()},
           "paths": {}}
    if args.muscles is not None and args.out.is_file():
        out = json.loads(args.out.read_text()) | {"range_rad": out["range_rad"]}
    for muscle, (coords, names) in MUSCLES.items():
        if args.muscles is not None and muscle not in args.muscles:
            continue
        X, L, R, _, version = sample(args.model, muscle, coords, FIT_POINTS)
        Xc, Lc, Rc, Rc_osim, _ = sample(args.model, muscle, coords, CHECK_POINTS)
        hinge, lift_offs = None, []
        if muscle in HINGES:
            at, lift_offs = lift_off_angle(args.model, muscle, coords)
            hinge = (names[coords.index(HINGES[muscle][0])], at)
        for degree in range(1, MAX_DEGREE + 1):
            exps, (coef, d) = fit(X, L, R, degree, names, hinge)
            path = MusclePath(muscle, names, tuple(map(tuple, exps)), tuple(coef),
                              **({"hinge_coordinate": hinge[0], "hinge_at": hinge[1], "hinge_width": HINGE_WIDTH_RAD,
                                  "hinge_coefficient": d} if hinge else {}))
            e_len, e_arm = errors(path, Xc, Lc, Rc, names)
            if max(e_len, e_arm) < TARGET_ERROR_M:
                break
        print(f"{muscle}: degree {degree}, {len(exps) + bool(hinge)} terms"
              + (f" (a hinge at {np.degrees(hinge[1]):.2f} deg of {hinge[0]}, {1000 * d:.3f} mm/rad)" if hinge else "")
              + f", largest error on the check grid: length {e_len * 1000:.3f} mm, moment arm {e_arm * 1000:.3f} mm")
        out["opensim_version"] = version
        out["paths"][muscle] = {"coordinates": list(names), "opensim_coordinates": list(coords),
                                "degree": degree, "exponents": [list(e) for e in exps],
                                "coefficients": [float(c) for c in coef],
                                **({"hinge": {"coordinate": hinge[0], "at_rad": hinge[1], "width_rad": HINGE_WIDTH_RAD,
                                              "coefficient_m_per_rad": d, "wrap_object": HINGES[muscle][1],
                                              "lift_off_rad_over_the_other_coordinate": lift_offs}} if hinge else {}),
                                "diff_step_rad": diff_step(muscle),
                                "max_length_error_m": e_len, "max_moment_arm_error_m": e_arm,
                                "max_opensim_computeMomentArm_minus_dLdq_m":
                                    float(np.max(np.abs(Rc_osim - Rc))),
                                "check_grid_points": CHECK_POINTS ** len(coords)}
    out["paths"] = {m: out["paths"][m] for m in MUSCLES if m in out["paths"]}
    write_text_atomic(args.out, json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
