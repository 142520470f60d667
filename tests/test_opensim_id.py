"""The pipeline's inverse dynamics against OpenSim's, on one trial and the same model."""
import numpy as np
import pytest

from model.leg import forward_kinematics
from opensim_leg import opensim_inverse_dynamics, opensim_spindle
from pipelines.processing.calibration import calibrate
from pipelines.processing.trial import FORCE_CHANNELS, clean_markers, process_recording
from pipelines.recordings import read_recording, validate
from pipelines.recordings.markersets import load_marker_set
from pipelines.recordings.subject import read_subject
from pipelines.virtual_lab.record import record_cohort


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    root = tmp_path_factory.mktemp("osim")
    record_cohort(root / "raw", root / "truth", seed=4, verbose=False)
    ms = load_marker_set()
    s = read_subject(root / "raw" / "C01" / "C01_subject.json")
    static = validate(read_recording(s.trial_path(s.static)), ms.static_labels())
    recs = [validate(read_recording(s.trial_path(t)), ms.labels, FORCE_CHANNELS) for t in s.pedalling]
    model = calibrate(s, clean_markers(static), [clean_markers(r) for r in recs], ms)
    rec = recs[3]  # 100 rpm
    return model, process_recording(rec, model, ms, rec.path)


@pytest.mark.slow
def test_same_kinematics_in_opensim(trial, in_opensim):
    model, tk = trial
    k = slice(0, 200, 20)
    np.testing.assert_allclose(in_opensim(opensim_spindle, model.leg, tk.q[k]),
                               forward_kinematics(tk.q[k], model.leg).spindle, atol=1e-9)


def test_knee_and_ankle_torques_match_opensim(trial, in_opensim):
    model, tk = trial
    k = slice(20, 120)  # a second of pedalling
    ref = in_opensim(opensim_inverse_dynamics, model.leg, tk.time, tk.q, tk.qd, tk.qdd, tk.force_on_foot)
    for j, name in ((6, "knee_flexion"), (7, "ankle_dorsiflexion")):
        ours, theirs = tk.Q[k, j], ref[name][k]
        err = np.max(np.abs(ours - theirs))
        print(f"{name}: largest difference from OpenSim {err:.2e} N m "
              f"(range {theirs.min():.1f} to {theirs.max():.1f} N m)")
        assert err < 1e-6 * max(1.0, np.abs(theirs).max())
