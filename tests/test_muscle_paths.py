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


def test_fit_errors_measured_afresh_against_opensim():
    """The fitted paths against OpenSim's own lengths at 60 fresh random points of the fitted
    range (not the fit's grids): largest length and moment-arm (-dL/dq, central differences of
    1e-3 rad, as OpenSim's path wrapping allows) errors below the millimetre the pipeline needs,
    and the errors the fit recorded in muscle_paths.json are of the same size (not optimistic)."""
    osim = pytest.importorskip("opensim", reason="the opensim extra is not installed here")
    from pipelines.refit.muscle_paths import MUSCLES, REFERENCE_MODEL
    model = osim.Model(str(REFERENCE_MODEL))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    recorded = json.loads(DATA_FILE.read_text())
    lo_hi = recorded["range_rad"]
    rng = np.random.default_rng(2024)
    h = 1e-3

    def length(muscle, coords, values):
        for i, (c, v) in enumerate(zip(coords, values)):
            cs.get(c).setValue(state, float(v), i == len(coords) - 1)  # the knee's patella follows
        model.realizePosition(state)
        return model.getMuscles().get(muscle).getLength(state)

    for muscle, (coords, names) in MUSCLES.items():
        p = PATHS[muscle]
        e_len = e_arm = 0.0
        for _ in range(60):
            values = [rng.uniform(lo_hi[c][0] + h, lo_hi[c][1] - h) for c in coords]
            q = dict(zip(names, values))
            e_len = max(e_len, abs(float(p.length(q)) - length(muscle, coords, values)))
            for j, n in enumerate(names):
                up, down = list(values), list(values)
                up[j] += h
                down[j] -= h
                r = -(length(muscle, coords, up) - length(muscle, coords, down)) / (2 * h)
                e_arm = max(e_arm, abs(float(p.moment_arm(n, q)) - r))
        rec = recorded["paths"][muscle]
        print(f"{muscle}: measured max error length {e_len * 1e3:.3f} mm, moment arm {e_arm * 1e3:.3f} mm; "
              f"recorded {rec['max_length_error_m'] * 1e3:.3f}, {rec['max_moment_arm_error_m'] * 1e3:.3f} mm")
        assert e_len < 1e-3 and e_arm < 1e-3
        assert e_len < 2 * rec["max_length_error_m"] + 1e-5 and e_arm < 2 * rec["max_moment_arm_error_m"] + 1e-5


def test_against_opensim_directly():
    osim = pytest.importorskip("opensim", reason="the opensim extra is not installed here")
    from pipelines.refit.muscle_paths import MUSCLES, REFERENCE_MODEL
    model = osim.Model(str(REFERENCE_MODEL))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    h = 1e-3

    def length(muscle, coords, values):
        for i, (c, v) in enumerate(zip(coords, values)):
            cs.get(c).setValue(state, float(v), i == len(coords) - 1)
        model.realizePosition(state)
        return model.getMuscles().get(muscle).getLength(state)

    for muscle, (coords, names) in MUSCLES.items():
        p = PATHS[muscle]
        for k in range(12):
            values = [Q[n][k] for n in names]
            q = dict(zip(names, values))
            assert float(p.length(q)) == pytest.approx(length(muscle, coords, values), abs=1e-3)
            for j, n in enumerate(names):
                up, down = list(values), list(values)
                up[j] += h
                down[j] -= h
                r = -(length(muscle, coords, up) - length(muscle, coords, down)) / (2 * h)
                assert float(p.moment_arm(n, q)) == pytest.approx(r, abs=1e-3)
