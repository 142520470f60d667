"""The fitted muscle-tendon paths: errors against OpenSim, moment arms = -dL/dq."""
import json

import numpy as np
import pytest

from conftest import nl_value_and_derivatives
from model.muscle_paths import DATA_FILE, load_paths

PATHS = load_paths()
RNG = np.random.default_rng(11)
Q = {"knee_flexion": RNG.uniform(np.radians(5), np.radians(128), 40),
     "ankle_dorsiflexion": RNG.uniform(np.radians(-38), np.radians(33), 40),
     "hip_joint_flexion": RNG.uniform(np.radians(-12), np.radians(112), 40)}
KNEE_EXTENSORS = ("vasmed_r", "vasint_r", "vaslat_r", "recfem_r")
KNEE_FLEXORS = ("bflh_r", "bfsh_r", "semimem_r", "semiten_r")


@pytest.mark.parametrize("name", sorted(PATHS))
def test_moment_arm_is_minus_the_derivative_of_length(name):
    p, h = PATHS[name], 1e-6
    for c in p.coordinates:
        up, down = dict(Q), dict(Q)
        up[c], down[c] = Q[c] + h, Q[c] - h
        np.testing.assert_allclose(p.moment_arm(c, Q), -(p.length(up) - p.length(down)) / (2 * h),
                                   rtol=1e-6, atol=1e-9)
    if "knee_flexion" not in p.coordinates:
        assert p.moment_arm("knee_flexion", Q) == 0.0


def test_path_signs_are_anatomical():
    g, t = PATHS["gasmed_r"], PATHS["tibant_r"]
    assert np.all(g.moment_arm("ankle_dorsiflexion", Q) < 0)   # plantarflexor
    assert np.all(g.moment_arm("knee_flexion", Q) > 0)         # knee flexor
    assert np.all(t.moment_arm("ankle_dorsiflexion", Q) > 0)   # dorsiflexor
    assert 0.35 < float(g.length({"knee_flexion": 0.0, "ankle_dorsiflexion": 0.0})) < 0.50
    lat, sol = PATHS["gaslat_r"], PATHS["soleus_r"]
    assert np.all(lat.moment_arm("ankle_dorsiflexion", Q) < 0) and np.all(lat.moment_arm("knee_flexion", Q) > 0)
    assert np.all(sol.moment_arm("ankle_dorsiflexion", Q) < 0) and sol.moment_arm("knee_flexion", Q) == 0.0


def test_the_knee_muscles_paths_act_as_anatomy_says():
    """The vasti and rectus femoris extend the knee, the hamstrings flex it (OpenSim's sign:
    r = -dL/dq, knee flexion positive); rectus femoris flexes the hip and the three long
    hamstrings extend it; the vasti and biceps femoris's short head do not cross the hip."""
    for name in KNEE_EXTENSORS:
        assert np.all(PATHS[name].moment_arm("knee_flexion", Q) < 0), name
    for name in KNEE_FLEXORS:
        assert np.all(PATHS[name].moment_arm("knee_flexion", Q) > 0), name
    assert np.all(PATHS["recfem_r"].moment_arm("hip_joint_flexion", Q) > 0)
    for name in ("bflh_r", "semimem_r", "semiten_r"):
        assert np.all(PATHS[name].moment_arm("hip_joint_flexion", Q) < 0), name
    for name in ("vasmed_r", "vasint_r", "vaslat_r", "bfsh_r"):
        assert PATHS[name].moment_arm("hip_joint_flexion", Q) == 0.0, name


def test_what_ipopt_sees_equals_the_numpy_path():
    g = PATHS["gasmed_r"]
    f = lambda x: g.length({"knee_flexion": 1.2, "ankle_dorsiflexion": x})  # noqa: E731
    value, d1, _ = nl_value_and_derivatives(f, 0.1)
    assert value == pytest.approx(f(0.1), rel=1e-12)
    assert -d1 == pytest.approx(g.moment_arm("ankle_dorsiflexion", {"knee_flexion": 1.2, "ankle_dorsiflexion": 0.1}), rel=1e-9)


def _with_perturbations(values: list[float], h: float) -> list[list[float]]:
    """The point, then for each coordinate the point moved by +h and by -h."""
    points = [list(values)]
    for j in range(len(values)):
        up, down = list(values), list(values)
        up[j] += h
        down[j] -= h
        points += [up, down]
    return points


def _opensim_errors(in_opensim, muscle, coords, names, samples, h):
    """(largest |length error|, largest |moment-arm error|) of the fitted path against OpenSim
    at the sample points (moment arm -dL/dq by central differences of h in OpenSim)."""
    from opensim_leg import opensim_muscle_lengths
    from pipelines.refit.path_coefficients import REFERENCE_MODEL
    points = [pt for values in samples for pt in _with_perturbations(values, h)]
    lengths = in_opensim(opensim_muscle_lengths, str(REFERENCE_MODEL), muscle, list(coords), points)
    per = 1 + 2 * len(names)
    p = PATHS[muscle]
    e_len = e_arm = 0.0
    for k, values in enumerate(samples):
        L = lengths[k * per:(k + 1) * per]
        q = dict(zip(names, values))
        e_len = max(e_len, abs(float(p.length(q)) - L[0]))
        for j, n in enumerate(names):
            r = -(L[1 + 2 * j] - L[2 + 2 * j]) / (2 * h)
            e_arm = max(e_arm, abs(float(p.moment_arm(n, q)) - r))
    return e_len, e_arm


#: m, the largest moment-arm error a path may have against OpenSim: the millimetre the pipeline
#: needs, but for rectus femoris, whose wrap over the femur (KnExt_at_fem_r) turns its knee moment
#: arm's slope at about 100 and 120 deg of knee flexion, kinks its degree-10 fit follows within
#: 0.98 mm on the refit's check grid and 1.24 mm at worst on a 27-point grid over the fitted range
MOMENT_ARM_TOLERANCE = {"recfem_r": 1.3e-3}


def _arm_tolerance(muscle: str) -> float:
    return MOMENT_ARM_TOLERANCE.get(muscle, 1e-3)


#: rad: no point this close to a path's lift-off from its wrap (a hinge's angle) is checked:
#: there OpenSim's moment arm jumps, so any smooth path is half the jump off on one side of it
NEAR_LIFT_OFF = np.radians(1.0)


def _away_from_lift_off(muscle, coords, names, point) -> bool:
    p = PATHS[muscle]
    if p.hinge_coordinate is None:
        return True
    return abs(point[names.index(p.hinge_coordinate)] - p.hinge_at) > NEAR_LIFT_OFF


@pytest.mark.slow
def test_fit_errors_measured_afresh_against_opensim(in_opensim):
    """The fitted paths against OpenSim's own lengths at 60 fresh random points of the fitted
    range (not the fit's grids; more than a degree from a wrap's lift-off): largest length and
    moment-arm (-dL/dq, central differences of the refit's step for the muscle, 1e-3 rad unless
    OpenSim's wrapping jitters more) errors below the millimetre the pipeline needs, and the
    errors the fit recorded in muscle_paths.json are of the same size (not optimistic)."""
    from pipelines.refit.path_coefficients import MUSCLES, diff_step
    recorded = json.loads(DATA_FILE.read_text())
    lo_hi = recorded["range_rad"]
    rng = np.random.default_rng(2024)
    for muscle, (coords, names) in MUSCLES.items():
        h = diff_step(muscle)
        samples = []
        while len(samples) < 60:
            point = [rng.uniform(lo_hi[c][0] + h, lo_hi[c][1] - h) for c in coords]
            if _away_from_lift_off(muscle, coords, names, point):
                samples.append(point)
        e_len, e_arm = _opensim_errors(in_opensim, muscle, coords, names, samples, h)
        rec = recorded["paths"][muscle]
        print(f"{muscle}: measured max error length {e_len * 1e3:.3f} mm, moment arm {e_arm * 1e3:.3f} mm; "
              f"recorded {rec['max_length_error_m'] * 1e3:.3f}, {rec['max_moment_arm_error_m'] * 1e3:.3f} mm")
        assert e_len < 1e-3 and e_arm < _arm_tolerance(muscle), muscle
        assert e_len < 2 * rec["max_length_error_m"] + 1e-5 and e_arm < 2 * rec["max_moment_arm_error_m"] + 1e-5


@pytest.mark.slow
def test_against_opensim_directly(in_opensim):
    from pipelines.refit.path_coefficients import MUSCLES, diff_step
    for muscle, (coords, names) in MUSCLES.items():
        samples = [p for p in ([Q[n][k] for n in names] for k in range(40))
                   if _away_from_lift_off(muscle, coords, names, p)][:12]
        e_len, e_arm = _opensim_errors(in_opensim, muscle, coords, names, samples, diff_step(muscle))
        assert e_len < 1e-3 and e_arm < _arm_tolerance(muscle), muscle


def test_the_hinge_follows_the_jump_where_the_path_leaves_its_wrap(in_opensim):
    """gaslat_r's knee moment arm jumps where the path leaves its condyle cylinder; the fitted
    path's jumps by as much (within 1 mm) between points a degree either side, at three ankle
    angles (over those two degrees the moment arm changes by about 8 mm, of which the smooth part
    is under 1 mm)."""
    from pipelines.refit.path_coefficients import REFERENCE_MODEL
    p = PATHS["gaslat_r"]
    assert p.hinge_coordinate == "knee_flexion"
    d = np.radians(1.0)
    samples = [[p.hinge_at + s * d, np.radians(a)] for a in (-30.0, 0.0, 25.0) for s in (-1, 1)]
    names, coords = ("knee_flexion", "ankle_dorsiflexion"), ("knee_angle_r", "ankle_angle_r")
    from opensim_leg import opensim_muscle_lengths
    h = 2e-3  # rad: the wrapped side's jitter (0.3 micrometres rms) stays under 0.1 mm rms
    points = [pt for values in samples for pt in _with_perturbations(values, h)]
    L = np.array(in_opensim(opensim_muscle_lengths, str(REFERENCE_MODEL), "gaslat_r", list(coords), points))
    per = 1 + 2 * len(names)
    r_osim = np.array([-(L[k * per + 1] - L[k * per + 2]) / (2 * h) for k in range(len(samples))])
    r_fit = np.array([float(p.moment_arm("knee_flexion", dict(zip(names, v)))) for v in samples])
    jump_osim, jump_fit = r_osim[1::2] - r_osim[0::2], r_fit[1::2] - r_fit[0::2]
    print("knee moment-arm jump (mm): OpenSim", 1e3 * jump_osim, "fit", 1e3 * jump_fit)
    assert np.all(jump_osim > 5e-3)
    np.testing.assert_allclose(jump_fit, jump_osim, atol=1e-3)
