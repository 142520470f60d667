"""The OpenSim route: the shared real recording onto the project's leg, its inverse
dynamics against OpenSim's InverseDynamicsTool on the scaled model, bad input, and a --raw folder
holding only that cyclist through the whole reproduction."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.processing.opensim_route import (choose_steady_cycle, id_agreement,
                                                measured_condition, opensim_id_tool)
from pipelines.processing.trial import TrialError
from pipelines.recordings import RecordingError
from pipelines.recordings.opensim_files import read_storage, write_storage
from pipelines.recordings.subject import read_subject

# OpenSim runs in a process of its own (the in_opensim fixture): this one solves with casadi

from real_recording import IK, LOADS, MODEL, REAL, copy_real_recording as _folder, cut as _cut  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def process_first_trial(subject_file: Path):
    """The OpenSim route on the subject file's first trial (in the OpenSim process)."""
    from pipelines.processing.opensim_route import process_opensim_trial
    s = read_subject(subject_file)
    return process_opensim_trial(s, s.pedalling[0])


@pytest.fixture(scope="module")
def route(tmp_path_factory, in_opensim):
    d = _folder(tmp_path_factory.mktemp("route"))
    return read_subject(d / "W01_subject.json"), in_opensim(process_first_trial, d / "W01_subject.json")


def test_subject_file_in_the_issues_form():
    s = read_subject(REAL / "W01_subject.json")
    t = s.pedalling[0]
    assert s.opensim_only and (t.format, t.loads, t.model) == ("opensim", LOADS, MODEL)
    assert t.condition is None and not t.in_study and t.label == "s01c0101"


def test_route_onto_the_leg(route):
    s, r = route
    i, bounds = choose_steady_cycle(r, "test")
    m = measured_condition(r, bounds)
    print(r.info["crank_circle_rms_residual_m"], m)
    assert 100 < m["cadence_rpm"] < 140 and 20 < m["torque_nm"] < 120     # a seated sprint
    assert 0.15 < r.tk.circle.radius < 0.18                               # a crank
    assert r.info["crank_circle_rms_residual_m"] < 0.02
    assert r.model.mass == pytest.approx(81.5, abs=0.1)                   # the scaled model's
    # the femur's pose in ground becomes the 6-d.o.f. hip: the project's kinematics reproduce
    # OpenSim's tibia origin within the walker knee's translation (a hinge cannot follow it)
    assert r.info["knee_centre_spread_m"] < 0.012 and r.info["ankle_centre_spread_m"] < 0.012
    # knee and ankle as recorded
    ik = read_storage(s.folder / IK)
    np.testing.assert_allclose(np.degrees(r.tk.q[50:-50, 7]), ik.column("ankle_angle_r")[50:-50], atol=1.0)
    assert abs(r.info["path_rmse_vs_scaled_model_m"]["gasmed_r"]) < 0.005


def test_inverse_dynamics_against_opensims_tool(route, in_opensim):
    """Tolerance reached on the shared recording: the project's leg (hinge knee and ankle about
    the thigh's z, one rigid foot, the pedal force at one point of the foot) against the full
    scaled model (walker knee, oblique ankle axis, subtalar, the moving point of application):
    ankle RMSE about 5 N m of a 80 N m range (r^2 0.97), knee about 6 N m of 180 (r^2 0.996)."""
    s, r = route
    _, bounds = choose_steady_cycle(r, "test")
    a = id_agreement(r, in_opensim(opensim_id_tool, r, s, s.pedalling[0], bounds))
    print(a)
    assert a["ankle_dorsiflexion_rmse_nm"] < 8.0 and a["ankle_dorsiflexion_r2"] > 0.95
    assert a["knee_flexion_rmse_nm"] < 10.0 and a["knee_flexion_r2"] > 0.98


def _subject(d: Path, **trial) -> Path:
    t = {"type": "pedalling", "format": "opensim", "file": IK, "loads": LOADS, "model": MODEL} | trial
    p = d / "W01_subject.json"
    p.write_text(json.dumps({"id": "W01", "sex": "M", "trials": [t]}))
    return p


def _run(in_opensim, p: Path):
    return in_opensim(process_first_trial, p)


def test_missing_loads_file(tmp_path, in_opensim):
    d = _folder(tmp_path)
    (d / LOADS).unlink()
    with pytest.raises(RecordingError, match=rf"{LOADS}: file not found\. check 'loads'"):
        _run(in_opensim, d / "W01_subject.json")


def test_times_that_do_not_match(tmp_path, in_opensim):
    d = _folder(tmp_path)
    _cut(REAL / LOADS, d / LOADS, (3.5, 5.2))
    with pytest.raises(RecordingError, match=rf"{LOADS}: its times .* do not cover those of {IK}.*export "
                                             "the loads of the same trial"):
        _run(in_opensim, d / "W01_subject.json")


def test_model_without_gasmed(tmp_path, in_opensim):
    d = _folder(tmp_path)
    text = (d / MODEL).read_text().replace('name="gasmed_r"', 'name="gasmed_renamed"')
    (d / "other.osim").write_text(text)
    with pytest.raises(RecordingError, match=r"other\.osim: the model has no muscle gasmed_r.*scale a model"):
        _run(in_opensim, _subject(d, model="other.osim"))


def test_mot_in_radians(tmp_path, in_opensim):
    d = _folder(tmp_path)
    p = d / IK
    p.write_text(p.read_text().replace("inDegrees=yes", "inDegrees=no"))
    with pytest.raises(RecordingError, match=rf"{IK}: the header says inDegrees=no.*in degrees \(inDegrees=yes\)"):
        _run(in_opensim, d / "W01_subject.json")


def test_crank_that_does_not_turn(tmp_path, in_opensim):
    d = _folder(tmp_path, window=(0.005, 1.0))   # the sprint's start: the cyclist still at rest
    with pytest.raises(TrialError, match=rf"{LOADS}: .*the crank does not turn"):
        _run(in_opensim, d / "W01_subject.json")


def test_write_storage_round_trip(tmp_path):
    t = np.arange(5) / 100 + 0.005
    write_storage(tmp_path / "x.mot", ["a", "b"], t, np.ones((5, 2)), in_degrees=True)
    st = read_storage(tmp_path / "x.mot")
    assert st.in_degrees and st.labels == ["a", "b"] and np.allclose(st.time, t)


@pytest.mark.slow
def test_reproduce_with_only_the_real_cyclist(tmp_path, in_opensim):
    """`python -m pipelines.reproduce --raw DIR --out OUT` on a folder holding only the shared
    cyclist: exit 0, four simulations with each named muscle set (the study's, the whole
    triceps surae) with measured cadence and torque, the ankle support and the reserve share,
    ankle-angle RMSE under 1.5 degrees and the muscles' ankle torque r^2 above 0.95 with the
    triceps surae; the report's section on both sets and their figures."""
    raw = tmp_path / "raw"
    _folder(raw, window=(0.0, 10.0))  # the whole recording (its steady part is 3.2-8.2 s)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "pipelines.reproduce", "--raw", str(raw), "--out", str(out),
                        "--jobs", "1", "--cache", str(tmp_path / "cache"), "--truth", str(tmp_path / "none")],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    sims = pd.read_csv(out / "results" / "simulations.csv")
    assert len(sims) == 8 and set(sims.cyclist) == {"W01"} and (sims.status == "optimal").all()
    assert sims.muscles.value_counts().to_dict() == {"study": 4, "triceps-surae": 4}
    meta = json.loads((out / "processed" / "W01" / "W01_s01c0101.json").read_text())
    assert np.allclose(sims.cadence_rpm, meta["cadence_rpm"]) and np.allclose(sims.torque_nm, meta["torque_nm"])
    study, triceps = sims[sims.muscles == "study"], sims[sims.muscles == "triceps-surae"]
    assert set(study.ankle_support) <= {"reserve", "strength"} and study.reserve_share.notna().all()
    # with the whole triceps surae: no reserve wherever the capacity check allows it
    capacity = meta["ankle_capacity_by_muscle_set"]["triceps-surae"]
    for r in triceps.itertuples():
        assert r.ankle_support == ("reserve" if capacity[r.fibres]["exceeded"] else "none"), r.sim_id
        assert (r.reserve_share if r.ankle_support == "reserve" else 0.0) < study.reserve_share.min()
    assert (triceps.ankle_torque_r2 > 0.95).all(), triceps.ankle_torque_r2
    assert not sims.study_condition.any()
    assert (sims.ankle_angle_rmse_deg < 1.5).all(), sims.ankle_angle_rmse_deg
    report = (out / "REPORT.md").read_text()
    assert "## A real cyclist" in report and "### The triceps-surae muscle set" in report
    assert (out / "figures" / "real_cyclist.png").is_file()
    assert (out / "figures" / "real_cyclist_triceps-surae.png").is_file()


@pytest.fixture(scope="module")
def processed(tmp_path_factory, in_opensim):
    from pipelines.processing.process import process_cyclist_folder
    root = tmp_path_factory.mktemp("processed")
    d = _folder(root / "raw")
    report = in_opensim(process_cyclist_folder, d, root / "processed")
    assert report.processed == ["W01_s01c0101"], report.failed
    return root / "processed"


def test_ankle_demand_is_checked_before_solving(processed):
    meta = json.loads((processed / "W01" / "W01_s01c0101.json").read_text())
    for fibres, c in meta["ankle_capacity"].items():
        assert c["exceeded"] and c["fraction_of_cycle"] > 0.1 and c["max_excess_nm"] > 20, c
        lo, hi = c["crank_angle_ranges_deg"][0]
        assert 60 < lo < hi < 240  # the downstroke, where the pedal force peaks
    assert not any(c["exceeded"] for c in meta["ankle_capacity_strength_setting"].values())
    assert meta["ankle_support"] == "reserve" and meta["study_condition"] is False


def test_reserve_acts_where_the_muscles_cannot(processed):
    """The reserve gives at least the capacity check's excess and stays mostly where it is."""
    import pyomo.environ as pyo

    from model.ocp import build_problem
    from solving.solution import solve
    from pipelines.study.one_simulation import add_ankle_support, load_inputs
    trial, model = load_inputs(processed, "W01_s01c0101")
    for seed in (0, 101, 202):
        m = build_problem(trial, model, "mixed-mixed", "act", seed=seed, ankle_support="reserve")
        r = solve(m)
        if r.ok:
            break
    assert r.ok, r.message
    add_ankle_support(r, m)
    c = trial.meta["ankle_capacity"]["mixed-mixed"]
    tau = r.series["ankle_reserve_torque_nm"].to_numpy()
    crank = np.degrees(trial.grid.crank_angle_rad.to_numpy())
    lo, hi = c["crank_angle_ranges_deg"][0]
    inside = (crank >= lo - 15) & (crank <= hi + 15)
    t = r.series.time_s.to_numpy()
    outside_share = np.trapezoid(np.abs(tau) * ~inside, t) / np.trapezoid(np.abs(tau), t)
    print(f"reserve share {r.terms['reserve_share']:.3f} (least {c['excess_share_of_demand']:.3f}), "
          f"{100 * outside_share:.0f} % of it outside the exceeded crank angles")
    assert r.terms["reserve_share"] >= 0.8 * c["excess_share_of_demand"]
    assert r.terms["reserve_share"] < 0.7
    assert outside_share < 0.3


def test_strength_setting_and_study_trials_without_support(processed):
    import pyomo.environ as pyo

    from model.defaults import GASMED, TRICEPS_SURAE_F0
    from model.ocp import build_problem
    from pipelines.study.one_simulation import load_inputs
    trial, model = load_inputs(processed, "W01_s01c0101")
    m = build_problem(trial, model, "slow-fast", "act", ankle_support="strength")
    assert sum(u.mtu.F0 for u in m.units if u.name.startswith("pf")) == pytest.approx(TRICEPS_SURAE_F0)
    assert all(v.fixed and v.value == 0.0 for v in m.tau_res.values())
    m = build_problem(trial, model, "slow-fast", "act")  # the default: as the study
    assert sum(u.mtu.F0 for u in m.units if u.name.startswith("pf")) == pytest.approx(GASMED.F0)
    assert all(v.fixed and v.value == 0.0 for v in m.tau_res.values()) and m.ankle_support == "none"
    assert pyo.value(m.J_reserve) == 0.0
    with pytest.raises(ValueError, match="ankle_support 'more' is not one of none, reserve, strength"):
        build_problem(trial, model, "slow-fast", "act", ankle_support="more")


def test_label_that_disagrees_gives_a_warning(tmp_path):
    from pipelines.processing.opensim_route import label_warnings
    d = _folder(tmp_path)
    s = read_subject(_subject(d, cadence_rpm=90, torque_nm=86))
    t = s.pedalling[0]
    w = label_warnings(t, {"cadence_rpm": 121.7, "torque_nm": 85.9}, "W01_s01c0101")
    assert len(w) == 1 and "measured cadence_rpm 121.7 disagrees with the subject file's label 90 by 35 %" in w[0]
    assert not t.in_study  # an OpenSim trial never enters Table 1


def test_table1_only_from_the_study_conditions():
    from pipelines.study.statistics import ratio_table
    base = {"task": "pedalling", "fibres": "slow-fast", "status": "optimal", "cost": "act",
            "mean_act_pf1": 0.2, "mean_act_pf2": 0.1, "pf1_type": "slow", "pf2_type": "fast",
            "cadence_rpm": 60, "torque_nm": 13}
    sims = pd.DataFrame([base | {"cyclist": "C01", "condition": "60rpm_13Nm", "study_condition": True},
                         base | {"cyclist": "W01", "condition": "118.6rpm_44.3Nm", "study_condition": False}])
    assert list(ratio_table(sims).cyclist) == ["C01"]
