"""The biomechanics pipeline against the virtual lab's truth, and its handling of bad input."""
import json
import math

import numpy as np
import pandas as pd
import pytest

from model.leg import COORDINATES
from pipelines.processing.process import process_all
from pipelines.processing.processed import load_processed
from pipelines.recordings import read_recording, write_recording
from pipelines.virtual_lab.record import record_cohort


@pytest.fixture(scope="module")
def lab(virtual_lab):
    return virtual_lab


def test_every_trial_processes_and_recovers_the_truth(lab):
    _, report = lab
    assert report.failed == {}
    assert len(report.processed) == 3 * 6 + 1  # and the isometric task
    v = pd.DataFrame(report.validation)
    print(v.round(3).to_string())
    assert len(v) == 18
    assert (v.knee_angle_rmse_deg < 1.0).all() and (v.ankle_angle_rmse_deg < 1.0).all()
    assert (v.ankle_torque_rmse_nm < 2.0).all() and (v.ankle_torque_r2 > 0.95).all()
    assert (v.knee_torque_rmse_nm < 5.0).all()


def test_processed_trials_hold_one_cycle_on_the_collocation_grid(lab):
    root, _ = lab
    trials = load_processed(root / "processed")
    pedalling = [t for t in trials if t.is_pedalling]
    assert len(pedalling) == 18
    for t in pedalling:
        g, m = t.grid, t.meta
        assert len(g) == 51 and g.time_s.iloc[0] == 0.0
        assert g.time_s.iloc[-1] == pytest.approx(m["duration_s"])
        assert m["duration_s"] == pytest.approx(60 / m["cadence_rpm"], rel=0.03)
        th = g.crank_angle_rad.to_numpy()
        assert abs(th[0]) < 1e-6 and th[-1] == pytest.approx(2 * math.pi, abs=1e-6)
        assert np.all(np.diff(th) > 0)
        for c in ("knee_flexion_rad", "ankle_dorsiflexion_dot_rad_s", "hip_tx_ddot_m_s2",
                  "pedal_force_on_foot_y_N", "spindle_x_m", "load_ankle_dorsiflexion_Nm",
                  "gasmed_r_length_m", "gasmed_r_moment_arm_knee_flexion_m", "tibant_r_velocity_m_s"):
            assert c in g and np.isfinite(g[c]).all()
        assert m["pedal_distance_m"] == pytest.approx(2 * math.pi * 0.1725, rel=0.02)
        # the downstroke: the pedal pushes the foot up, the ankle needs a plantarflexor torque
        assert g.load_ankle_dorsiflexion_Nm.min() < -5


def test_cadence_torque_measured_and_ankle_demand_checked(lab):
    """Every trial's cadence and torque are measured (and agree with the lab's labels
    within 10 %, so no warning), its ankle demand is checked against the muscles' capacity, and
    the study's trials run without ankle support."""
    root, report = lab
    assert report.warnings == []
    for t in load_processed(root / "processed"):
        if not t.is_pedalling:
            continue
        m = t.meta
        assert m["measured_cadence_rpm"] == pytest.approx(m["cadence_rpm"], rel=0.03)
        assert m["measured_torque_nm"] == pytest.approx(m["torque_nm"], rel=0.10)
        assert m["study_condition"] and m["ankle_support"] == "none"
        assert set(m["ankle_capacity"]) == {"slow-fast", "mixed-mixed"}


def test_isometric_task_needs_80_percent_of_F0(lab):
    root, _ = lab
    iso = [t for t in load_processed(root / "processed") if not t.is_pedalling]
    assert len(iso) == 1 and iso[0].meta["subject"] == "C01"
    g = iso[0].grid
    assert g.time_s.iloc[-1] == pytest.approx(1.5) and len(g) == 51
    assert np.allclose(g[[f"{c}_dot_{'m' if c.startswith('hip_t') else 'rad'}_s" for c in COORDINATES]], 0)
    assert np.allclose(g.knee_flexion_rad, 0) and np.allclose(g.ankle_dorsiflexion_rad, 0)
    # statics of the posture, from the grid's own columns: the moment of the applied force
    # about the ankle's hinge axis, (spindle - ankle) x F . z, over the plantarflexor's moment
    # arm there, is the tendon force that holds the foot without gravity: 0.8 of the two
    # fibres' combined F0 (study 2.5)
    from model.leg import forward_kinematics
    from pipelines.processing.calibration import SubjectModel
    leg = SubjectModel.from_json((root / "processed" / "C01" / iso[0].meta["model_file"]).read_text()).leg
    q, _, _, F = iso[0].arrays()
    poses = forward_kinematics(q, leg)
    lever = g[["spindle_x_m", "spindle_y_m", "spindle_z_m"]].to_numpy() - poses.origin["foot"]
    axis = poses.R["thigh"][:, :, 2]  # both hinges are along the thigh's z axis (model.leg)
    moment = np.einsum("ni,ni->n", np.cross(lever, F), axis)
    k = int(np.argmax(F[:, 1]))
    r = abs(g.gasmed_r_moment_arm_ankle_dorsiflexion_m.iloc[k])
    print("peak force", F[k], "moment about the ankle", moment[k], "moment arm", r)
    # (rel 1e-7: the grid is written with 10 significant digits)
    assert moment[k] / r == pytest.approx(0.8 * 3115.5147540983598, rel=1e-7)  # gasmed_r F0, LaiUhlrich2022
    # which the inverse dynamics see too: the ankle torque's change from rest (the foot's weight
    # is there all along) balances that moment, as a plantarflexor (negative) torque
    peak = g.load_ankle_dorsiflexion_Nm.iloc[k] - g.load_ankle_dorsiflexion_Nm.iloc[0]
    assert peak == pytest.approx(-moment[k], rel=1e-7)
    assert g.time_s.iloc[k] == pytest.approx(0.75)  # the ramp peaks mid-task
    assert g.pedal_force_on_foot_y_N.iloc[0] == 0 and g.pedal_force_on_foot_y_N.iloc[25] > 500


@pytest.mark.slow
def test_bad_trials_fail_with_their_reason_and_the_rest_goes_on(tmp_path):
    raw = tmp_path / "raw"
    record_cohort(raw, tmp_path / "truth", seed=2, verbose=False)
    # C02: one trial too short for a whole cycle, one with a marker lost, one with dead forces
    short = read_recording(raw / "C02" / "C02_60rpm_13Nm.c3d")
    short.markers, short.analogs = short.markers[:60], short.analogs[:60 * 20]
    write_recording(short, raw / "C02" / "C02_60rpm_13Nm.c3d")
    lost = read_recording(raw / "C02" / "C02_80rpm_14Nm.c3d")
    lost.markers[:, lost.marker_labels.index("R_SHK1")] = np.nan
    write_recording(lost, raw / "C02" / "C02_80rpm_14Nm.c3d")
    dead = read_recording(raw / "C02" / "C02_100rpm_13Nm.c3d")
    dead.analogs[:] = 0.0
    write_recording(dead, raw / "C02" / "C02_100rpm_13Nm.c3d")
    # C03: no static trial in its subject file
    sf = raw / "C03" / "C03_subject.json"
    d = json.loads(sf.read_text())
    d["trials"] = [t for t in d["trials"] if t["type"] != "static"]
    sf.write_text(json.dumps(d))
    report = process_all(raw, tmp_path / "processed")
    failed = report.failed
    print(json.dumps(failed, indent=1))
    assert "at least 1 forward revolution" in failed["C02_60rpm_13Nm"]
    assert "C02_60rpm_13Nm.c3d" in failed["C02_60rpm_13Nm"]
    assert "marker R_SHK1 is missing for the whole trial" in failed["C02_80rpm_14Nm"]
    assert "force channel R_PEDAL_NORMAL is constant" in failed["C02_100rpm_13Nm"]
    assert "no static calibration trial" in failed["C03 (all trials)"]
    assert sum(n.startswith("C01") for n in report.processed) == 7
    assert sum(n.startswith("C02") for n in report.processed) == 3
    assert not any(n.startswith("C03") for n in report.processed)
    assert not list((tmp_path / "processed").rglob(".*tmp*"))
