"""The fitted muscle-tendon paths: errors against OpenSim, moment arms = -dL/dq."""
import json

import numpy as np
import pytest

from conftest import nl_value_and_derivatives
from model.muscle_paths import DATA_FILE, load_paths

PATHS = load_paths()
RNG = np.random.default_rng(11)
Q = {"knee_flexion": RNG.uniform(np.radians(5), np.radians(128), 40),
     "ankle_dorsiflexion": RNG.uniform(np.radians(-38), np.radians(33), 40)}


@pytest.mark.parametrize("name", ["gasmed_r", "tibant_r"])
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
    from pipelines.refit.muscle_paths import REFERENCE_MODEL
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


def test_fit_errors_measured_afresh_against_opensim(in_opensim):
    """The fitted paths against OpenSim's own lengths at 60 fresh random points of the fitted
    range (not the fit's grids): largest length and moment-arm (-dL/dq, central differences of
    1e-3 rad, as OpenSim's path wrapping allows) errors below the millimetre the pipeline needs,
    and the errors the fit recorded in muscle_paths.json are of the same size (not optimistic)."""
    from pipelines.refit.muscle_paths import MUSCLES
    recorded = json.loads(DATA_FILE.read_text())
    lo_hi = recorded["range_rad"]
    rng = np.random.default_rng(2024)
    h = 1e-3
    for muscle, (coords, names) in MUSCLES.items():
        samples = [[rng.uniform(lo_hi[c][0] + h, lo_hi[c][1] - h) for c in coords] for _ in range(60)]
        e_len, e_arm = _opensim_errors(in_opensim, muscle, coords, names, samples, h)
        rec = recorded["paths"][muscle]
        print(f"{muscle}: measured max error length {e_len * 1e3:.3f} mm, moment arm {e_arm * 1e3:.3f} mm; "
              f"recorded {rec['max_length_error_m'] * 1e3:.3f}, {rec['max_moment_arm_error_m'] * 1e3:.3f} mm")
        assert e_len < 1e-3 and e_arm < 1e-3
        assert e_len < 2 * rec["max_length_error_m"] + 1e-5 and e_arm < 2 * rec["max_moment_arm_error_m"] + 1e-5


def test_against_opensim_directly(in_opensim):
    from pipelines.refit.muscle_paths import MUSCLES
    for muscle, (coords, names) in MUSCLES.items():
        samples = [[Q[n][k] for n in names] for k in range(12)]
        e_len, e_arm = _opensim_errors(in_opensim, muscle, coords, names, samples, 1e-3)
        assert e_len < 1e-3 and e_arm < 1e-3, muscle
