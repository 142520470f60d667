"""The virtual lab's recordings: structure, physics, determinism."""
import hashlib

import numpy as np
import pandas as pd
import pytest

from pipelines.recordings.conditions import CONDITIONS
from pipelines.recordings.crank import fit_crank_circle, whole_cycles
from pipelines.recordings.markersets import load_marker_set
from pipelines.recordings import read_recording, validate
from pipelines.recordings.subject import read_subject
from pipelines.virtual_lab import world
from pipelines.virtual_lab.record import record_cohort

FORCES = ["R_PEDAL_NORMAL", "R_PEDAL_RADIAL"]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab")
    subjects = record_cohort(root / "raw", root / "truth", seed=0, verbose=False)
    return root, subjects


def _files(folder):
    return {p.relative_to(folder): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_cohort_has_the_study_mean_and_sd(lab):
    _, subjects = lab
    h = np.array([s.height for s in subjects]) * 100
    m = np.array([s.mass for s in subjects])
    assert len(subjects) == 3 and {s.sex for s in subjects} == {"F"}
    assert h.mean() == pytest.approx(169.2, abs=0.05) and h.std(ddof=1) == pytest.approx(4.2, abs=0.1)
    assert m.mean() == pytest.approx(66.3, abs=0.05) and m.std(ddof=1) == pytest.approx(2.0, abs=0.1)
    assert all(0.170 <= s.crank_length <= 0.175 for s in subjects)


def test_every_trial_has_the_structure_of_the_study(lab):
    root, subjects = lab
    ms = load_marker_set()
    for s in subjects:
        s = read_subject(root / "raw" / s.id / f"{s.id}_subject.json")
        assert [t.label for t in s.pedalling] == [c.label for c in CONDITIONS]
        static = validate(read_recording(s.trial_path(s.static)), ms.static_labels(), FORCES)
        assert static.marker_labels == ms.static_labels() and len(static.marker_labels) == 12
        # standing still: scatter of a marker is the camera noise (0.5 mm per axis)
        assert np.nanstd(static.marker("R_LFE"), axis=0) == pytest.approx([world.MARKER_NOISE_M] * 3, rel=0.2)
        for t in s.pedalling:
            rec = validate(read_recording(s.trial_path(t)), ms.labels, FORCES)
            assert rec.subject == s.id and len(rec.marker_labels) == 15
            assert rec.marker_rate == 100.0 and rec.analog_rate == 2000.0
            assert rec.analogs.shape == (20 * rec.n_frames, 2) and rec.analog_units == ["N", "N"]
            hip_height = np.nanmean(rec.marker("R_GTR")[:, 1]) - world.CRANK_CENTRE[1]
            assert 0.55 < hip_height < 0.85  # metres above the bottom bracket, not mm
            assert np.isnan(rec.markers).any(), "the lab should leave a few gaps to fill"
            spindle = np.mean([rec.marker(m) for m in ms.spindle], axis=0)
            ok = np.all(np.isfinite(spindle), axis=1)
            theta = fit_crank_circle(spindle).angle(spindle[ok])
            assert len(whole_cycles(theta)) - 1 >= 8


def _mean_torque_and_power(rec, ms, crank_length):
    """From the recorded forces and the marker-derived crank angle alone."""
    spindle = np.mean([rec.marker(m) for m in ms.spindle], axis=0)
    ok = np.all(np.isfinite(spindle), axis=1)
    circle = fit_crank_circle(spindle)
    theta = np.interp(rec.analog_time, rec.marker_time[ok], circle.angle(spindle[ok]))
    tdc = whole_cycles(theta)
    sl = slice(tdc[0], tdc[-1])
    torque_right = crank_length * rec.analog("R_PEDAL_NORMAL")[sl]
    omega = np.gradient(theta, 1.0 / rec.analog_rate)[sl]
    # both legs: the left leg repeats the right half a revolution later (docs/virtual-lab.md)
    return 2 * torque_right.mean(), 2 * np.mean(torque_right * omega)


def test_mean_crank_torque_and_power_meet_the_condition(lab):
    root, subjects = lab
    ms = load_marker_set()
    for s in subjects:
        for t in s.pedalling:
            c = t.condition
            torque, power = _mean_torque_and_power(read_recording(s.trial_path(t)), ms, s.crank_length)
            print(f"{s.id} {c.label}: {torque:.2f} N m, {power:.1f} W")
            assert power == pytest.approx(c.power_w, rel=0.02)
            assert torque == pytest.approx(c.target_torque_nm, rel=0.02)



def test_condition_labels_agree_with_their_powers_only_to_rounding():
    # the study's torque labels are rounded ('13-14 N m'): the power is the target, and the
    # torque it implies differs from the label by 5 % at most (140 rpm: 200 W is 13.6 N m)
    gaps = {c.label: c.target_torque_nm / c.torque_nm - 1 for c in CONDITIONS}
    assert max(abs(g) for g in gaps.values()) < 0.05
    assert gaps["140rpm_13Nm"] > 0.04 and abs(gaps["60rpm_44Nm"]) < 0.01


def test_the_leg_closes_the_loop_on_the_crank_circle(lab):
    root, subjects = lab
    for s in subjects:
        for t in s.pedalling:
            tr = pd.read_csv(root / "truth" / s.id / f"{s.id}_{t.condition.label}.csv")
            d = tr[["spindle_x_m", "spindle_y_m"]].to_numpy() - np.array(world.CRANK_CENTRE[:2])
            assert np.max(np.abs(np.hypot(*d.T) - s.crank_length)) < 1e-3
            assert np.max(np.abs(tr.spindle_z_m - world.CRANK_CENTRE[2] - world.PEDAL_LATERAL_M)) < 1e-3
            # and the crank angle of the truth is where the spindle is
            th = tr.crank_angle_rad.to_numpy()
            assert np.allclose(d[:, 0], s.crank_length * np.sin(th), atol=1e-9)
            knee = np.degrees(tr.knee_flexion_rad)
            # seated bike fit, and inside the range the muscle paths are fitted over (to 130)
            assert 25 < knee.min() < 50 and 100 < knee.max() < 130


@pytest.mark.slow
def test_same_seed_same_bytes_other_seed_other_noise(lab, tmp_path):
    root, _ = lab
    record_cohort(tmp_path / "raw", tmp_path / "truth", seed=0, verbose=False)
    assert _files(tmp_path / "raw") == _files(root / "raw")
    assert _files(tmp_path / "truth") == _files(root / "truth")
    record_cohort(tmp_path / "raw1", tmp_path / "truth1", seed=1, verbose=False)
    a = read_recording(root / "raw" / "C01" / "C01_60rpm_13Nm.c3d")
    b = read_recording(tmp_path / "raw1" / "C01" / "C01_60rpm_13Nm.c3d")
    assert not np.array_equal(a.analogs[:100], b.analogs[:100])


def test_virtual_lab_figure(lab, tmp_path):
    from pipelines.figures.virtual_lab import virtual_lab_figure
    root, _ = lab
    virtual_lab_figure(root / "raw", root / "truth", tmp_path)
    d = pd.read_csv(tmp_path / "virtual_lab.csv")
    assert d.condition.nunique() == 6 and len(d) == 6 * 72
    assert (tmp_path / "virtual_lab.png").stat().st_size > 50_000
    # the downstroke drives the crank: peak torque in the first half of the cycle
    for _, g in d.groupby("condition"):
        assert 45 < g.crank_angle_deg[g.right_crank_torque_Nm.idxmax()] < 135


# --- movement from measurement --------------------------------------------------------------

def test_committed_shapes_are_the_fit_of_the_real_recording():
    from pipelines.refit.lab_kinematics import fit
    from pipelines.recordings.reference_data import real_cyclist_dir
    from pipelines.virtual_lab.measured import DATA_FILE, load_measured
    refit = fit(real_cyclist_dir())
    committed = load_measured(DATA_FILE)
    assert set(refit["series"]) == set(committed) == {"knee_flexion", "ankle_dorsiflexion", "hip_flexion"}
    for name, d in refit["series"].items():
        assert np.allclose(d["coefficients_rad"], committed[name].coefficients, atol=1e-9)
        assert d["fit"]["4"]["variance_explained"] > 0.98  # the series follows the recording
    # the steady part of the sprint is at about 120 rpm, as the recording's README says
    assert all(115 < r < 125 for r in refit["steady_cycles"]["cadence_rpm"])
    assert len(refit["steady_cycles"]["cadence_rpm"]) >= 5


def test_lab_angles_have_the_real_recordings_shape(lab):
    from pipelines.virtual_lab.measured import (lab_curves, recording_curves, shape_correlation,
                                                steady_cycles)
    root, subjects = lab
    real = recording_curves(steady_cycles())
    worst = {}
    for s in subjects:
        for t in s.pedalling:
            tr = pd.read_csv(root / "truth" / s.id / f"{s.id}_{t.condition.label}.csv")
            for name, curve in lab_curves(tr).items():
                worst[name] = min(worst.get(name, 1.0), shape_correlation(curve, real[name]))
    print(worst)
    assert all(r >= 0.95 for r in worst.values()), worst
    # and the comparison can fail: the recording's knee against its own ankle is far from 1
    assert abs(shape_correlation(real["knee_flexion"], real["ankle_dorsiflexion"])) < 0.95


def _ranges(root, s, t):
    tr = pd.read_csv(root / "truth" / s.id / f"{s.id}_{t.condition.label}.csv")
    q = {n: np.degrees(tr[f"{n}_rad"].to_numpy()) for n in ("knee_flexion", "ankle_dorsiflexion")}
    return {n: (v.min(), v.max()) for n, v in q.items()}


def test_lab_ankle_moves_through_the_published_range(lab):
    root, subjects = lab
    lo, hi = world.ERICSON_1988_DEG["ankle_dorsiflexion"]
    for s in subjects:
        for t in s.pedalling:
            a_min, a_max = _ranges(root, s, t)["ankle_dorsiflexion"]
            # range between Ericson's 24 and Yum's 26.9 degrees (sampling at 100 Hz loses < 0.1)
            assert hi - lo - 0.2 <= a_max - a_min <= world.YUM_2021_RANGE_DEG["ankle_dorsiflexion"] + 0.01
            assert 0.5 * (a_min + a_max) == pytest.approx(0.5 * (lo + hi), abs=0.2)


def test_lab_knee_is_as_close_to_the_published_knee_as_the_leg_allows(lab):
    root, subjects = lab
    least, greatest = world.ERICSON_1988_DEG["knee_flexion"]
    for s in subjects:
        for t in s.pedalling:
            k_min, k_max = _ranges(root, s, t)["knee_flexion"]
            # the saddle is not lower than Ericson's (least flexion 46); the knee's range is then
            # above the published 66-75 degrees by the rigid leg's geometry (80-82 degrees at the
            # fit, docs/virtual-lab.md), and by up to 2 more in a trial from the hip's sway
            assert least - 3 < k_min < least + 1
            assert world.YUM_2021_RANGE_DEG["knee_flexion"] < k_max - k_min < 85
            assert greatest < k_max < 130


def test_the_saddle_fit_minimises_the_knee_misfit():
    from pipelines.virtual_lab.cohort import crank_length_for, female_leg, fit_saddle, knee_misfit, knee_over_cycle
    leg, _, _ = female_leg(1.69, 66.0)
    crank = crank_length_for(1.69)
    hip = fit_saddle(leg, crank, world.ANKLE_MID, world.ANKLE_RANGE[0])
    u = hip / np.linalg.norm(hip)
    cost = lambda d: knee_misfit(knee_over_cycle(d * u, leg, crank, world.ANKLE_MID, world.ANKLE_RANGE[0]))  # noqa: E731
    d0 = np.linalg.norm(hip)
    assert cost(d0) < cost(d0 - 0.005) and cost(d0) < cost(d0 + 0.005)
    # inside every published interval the misfit is zero, outside it grows quadratically
    inside = np.radians(np.linspace(46, 112, 50))  # least 46, greatest 112, range 66
    assert knee_misfit(inside) == 0.0
    assert knee_misfit(inside + np.radians(2.0)) == pytest.approx(2 * 2.0**2, rel=1e-9)


def test_lab_vs_real_figure(lab, tmp_path):
    from pipelines.figures.virtual_lab import lab_vs_real_figure
    root, _ = lab
    lab_vs_real_figure(root / "truth", tmp_path)
    d = pd.read_csv(tmp_path / "virtual_lab_vs_real.csv")
    assert set(d.source) == {"recording", "C01", "C02", "C03"} and len(d) == 4 * 72
    assert (tmp_path / "virtual_lab_vs_real.png").stat().st_size > 50_000
    real = d[d.source == "recording"]
    # the sprint's own ranges: knee about 36-118, ankle about -24 to +26 degrees
    assert 30 < real.knee_flexion_deg.min() < 42 and 110 < real.knee_flexion_deg.max() < 125
    assert real.ankle_dorsiflexion_deg.max() - real.ankle_dorsiflexion_deg.min() > 40


def test_the_ankles_range_decides_whether_gasmed_shortens_in_the_downstroke():
    # docs/virtual-lab.md: through the project's gasmed_r path at 120 rpm and 90 degrees of crank
    # angle, the recording's own (sprint) ranges shorten the muscle; the same shapes with the
    # published submaximal ankle range lengthen it, even with the knee's range cut to 70 degrees
    from pipelines.virtual_lab.measured import gasmed_lengthening_velocity, load_measured, unit_shape
    m = load_measured()
    theta = np.radians([90.0])
    ankle_lab = lambda t: world.ANKLE_MID + np.mean(world.ANKLE_RANGE) * unit_shape(m["ankle_dorsiflexion"])(t)  # noqa: E731
    knee_70 = lambda t: np.radians(81.0) + np.radians(70.0) * unit_shape(m["knee_flexion"])(t)  # noqa: E731
    v_real = gasmed_lengthening_velocity(m["knee_flexion"], m["ankle_dorsiflexion"], 120, theta)[0]
    v_lab_ankle = gasmed_lengthening_velocity(m["knee_flexion"], ankle_lab, 120, theta)[0]
    v_knee_70 = gasmed_lengthening_velocity(knee_70, ankle_lab, 120, theta)[0]
    print(v_real, v_lab_ankle, v_knee_70)
    assert v_real < -0.05 and v_lab_ankle > 0.02 and v_knee_70 > 0.0


def test_recordings_of_another_lab_version_or_seed_are_stale(tmp_path, monkeypatch):
    import json
    import pipelines.virtual_lab.record as lab_main
    raw = tmp_path / "raw"
    raw.mkdir()
    assert lab_main.stale_lab_recordings(raw, 0) is None            # a lab's own recordings: kept
    (raw / lab_main.STAMP).write_text(json.dumps({"seed": 0, "lab_version": lab_main.lab_version()}))
    assert lab_main.stale_lab_recordings(raw, 0) is None
    assert "seed 0" in lab_main.stale_lab_recordings(raw, 1)
    monkeypatch.setattr(lab_main, "lab_version", lambda *a: "changed")
    assert "another version" in lab_main.stale_lab_recordings(raw, 0)


def test_the_truth_is_written_as_pandas_writes_it(tmp_path):
    """The lab's truth CSVs, formatted a row at a time, are the bytes of pandas' to_csv with the
    same format (zeros, signs, tiny and huge values), and a NaN is still an empty field."""
    from pipelines.virtual_lab.session import TRUTH_FLOAT, _write_truth_csv
    rng = np.random.default_rng(3)
    df = pd.DataFrame({"time_s": np.arange(50) / 200.0, "a_rad": rng.normal(size=50) * 10.0 ** rng.integers(-12, 12, 50),
                       "b_N": np.r_[0.0, -0.0, 1e300, -1e-300, rng.normal(size=46)]})
    for frame in (df, df.assign(b_N=np.r_[np.nan, df.b_N[1:]])):
        _write_truth_csv(frame, tmp_path / "t.csv")
        assert (tmp_path / "t.csv").read_text() == frame.to_csv(index=False, float_format=TRUTH_FLOAT)
    assert (tmp_path / "t.csv").read_text().splitlines()[1].split(",")[-1] == ""
