"""The catalogue of bad input (docs/bad-input.md): one test per row, each building its faulty
input from a virtual-lab recording and checking what the user sees (the file named, the
measured value and the fix), that nothing passes silently and that the rest goes on."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipelines.processing.process import Options, process_all
from pipelines.recordings import read_recording, write_recording
from pipelines.virtual_lab.record import record_cohort

CYCLIST = "C01"
#: three conditions keep each test's processing short; the faults need no more
KEEP = ("60rpm_13Nm", "100rpm_13Nm", "140rpm_13Nm")


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """The virtual lab, recorded once for the module."""
    root = tmp_path_factory.mktemp("bad_input")
    record_cohort(root / "raw", root / "truth", seed=0, verbose=False)
    return root


@pytest.fixture
def raw(lab, tmp_path):
    """A fresh copy of one cyclist with three pedalling trials, to spoil."""
    dst = tmp_path / "raw" / CYCLIST
    shutil.copytree(lab / "raw" / CYCLIST, dst)
    sf = dst / f"{CYCLIST}_subject.json"
    d = json.loads(sf.read_text())
    d["trials"] = [t for t in d["trials"] if t["type"] == "static"
                   or f"{t['cadence_rpm']}rpm_{t['torque_nm']}Nm" in KEEP]
    sf.write_text(json.dumps(d, indent=1))
    return dst


def trial_path(raw: Path, label: str) -> Path:
    return raw / f"{CYCLIST}_{label}.c3d"


def edit_subject(raw: Path, **changes) -> None:
    sf = raw / f"{CYCLIST}_subject.json"
    d = json.loads(sf.read_text())
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    sf.write_text(json.dumps(d, indent=1))


def spoil(path: Path, fn) -> None:
    rec = read_recording(path)
    fn(rec)
    write_recording(rec, path)


def run(raw: Path, tmp_path: Path, **options):
    return process_all(raw.parent, tmp_path / "processed", truth=options.pop("truth", None),
                       options=Options(**options))


def assert_failed(report, name: str, *fragments: str) -> str:
    assert name in report.failed, f"{name} not failed: {report.failed}"
    msg = report.failed[name]
    print(f"{name}: {msg}")   # what the user sees (pytest -s shows it)
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"
    return msg


def processed_names(report) -> set[str]:
    return set(report.processed)


def rotate(rec, R) -> None:
    rec.markers = rec.markers @ np.asarray(R, float).T


def all_trials(raw: Path) -> list[Path]:
    return sorted(raw.glob("*.c3d"))


# --- marker units ------------------------------------------------------------------------------

@pytest.mark.slow
def test_markers_in_metres_under_a_mm_header(raw, tmp_path):
    for p in all_trials(raw):
        spoil(p, lambda r: setattr(r, "markers", r.markers / 1000))   # written as mm: values in m
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST} (all trials)", "C01_static.c3d", "0.2-0.8 of the stature",
                  "about 1e+03 times too small", "m values under an 'mm' header", "POINT:UNITS")
    assert not report.processed and not (tmp_path / "processed" / CYCLIST).exists()


def test_pedalling_trial_in_metres_under_a_mm_header(raw, tmp_path):
    spoil(trial_path(raw, "100rpm_13Nm"), lambda r: setattr(r, "markers", r.markers / 1000))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "C01_100rpm_13Nm.c3d", "crank radius fitted to the "
                  "spindle markers is 0.1725 mm", "172.5 mm", "m values under an 'mm' header")
    assert f"{CYCLIST}_60rpm_13Nm" in report.processed


def test_millimetre_values_under_an_m_header(raw, tmp_path):
    for p in all_trials(raw):
        spoil(p, lambda r: setattr(r, "markers", r.markers * 1000))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST} (all trials)", "C01_static.c3d", "mm values under an 'm' header")


def test_static_trial_in_centimetres_under_a_mm_header(raw, tmp_path):
    spoil(raw / f"{CYCLIST}_static.c3d", lambda r: setattr(r, "markers", r.markers * 10))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST} (all trials)", "C01_static.c3d", "about 10 times too large")


def test_static_trial_at_another_scale_than_the_pedalling_trials(raw, tmp_path):
    spoil(raw / f"{CYCLIST}_static.c3d", lambda r: setattr(r, "markers", r.markers * 1.5))
    report = run(raw, tmp_path)
    msg = assert_failed(report, f"{CYCLIST} (all trials)", "C01_static.c3d", "times those of the pedalling",
                        "another cyclist")
    import re
    ratio = float(re.search(r"are ([\d.]+) times those", msg).group(1))
    assert 1.4 < ratio < 1.6, msg   # the factor 1.5 applied, to the lab's cluster variation


# --- forces ------------------------------------------------------------------------------------

def test_force_channel_in_volts_is_refused(raw, tmp_path):
    spoil(trial_path(raw, "100rpm_13Nm"), lambda r: setattr(r, "analog_units", ["V", "V"]))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "R_PEDAL_NORMAL is in 'V'", "amplifier's calibration")
    assert {f"{CYCLIST}_60rpm_13Nm", f"{CYCLIST}_140rpm_13Nm"} <= processed_names(report)


def test_force_channel_without_a_unit_is_refused(raw, tmp_path):
    spoil(trial_path(raw, "100rpm_13Nm"), lambda r: setattr(r, "analog_units", ["", ""]))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "R_PEDAL_NORMAL has no unit", "ANALOG:UNITS")


def test_newton_values_under_a_kN_unit(raw, tmp_path):
    spoil(trial_path(raw, "100rpm_13Nm"), lambda r: setattr(r, "analog_units", ["kN", "kN"]))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "N values under a 'kN' unit", "ANALOG:UNITS")


def test_pound_force_is_converted(raw, tmp_path):
    lbf = 4.4482216152605

    def to_lbf(r):
        r.analogs = r.analogs / lbf
        r.analog_units = ["lbf", "lbf"]
    spoil(trial_path(raw, "100rpm_13Nm"), to_lbf)
    report = run(raw, tmp_path)
    assert f"{CYCLIST}_100rpm_13Nm" in report.processed, report.failed
    back = read_recording(trial_path(raw, "100rpm_13Nm"))
    assert back.analog_units == ["N", "N"]


def test_pound_force_values_under_a_newton_unit(raw, tmp_path):
    spoil(trial_path(raw, "100rpm_13Nm"), lambda r: setattr(r, "analogs", r.analogs / 4.4482216152605))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "lbf values under an 'N' unit", "0.6-1.4 times the label's")


def test_reversed_force_sign(raw, tmp_path):
    spoil(trial_path(raw, "60rpm_13Nm"), lambda r: setattr(r, "analogs", -r.analogs))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_60rpm_13Nm", "mean crank power of the recorded leg is -",
                  "wrong sign")


# --- subject file ------------------------------------------------------------------------------

@pytest.mark.parametrize("mass", [64100, 0, -5])
def test_body_mass_outside_physiological_range(raw, tmp_path, mass):
    edit_subject(raw, mass_kg=mass)
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST} (all trials)", "C01_subject.json", f"mass is {float(mass)!r} kg",
                  "30-160 kg")
    assert not report.processed


def test_subject_range_override_is_reported(raw, tmp_path):
    edit_subject(raw, mass_kg=25.0)
    report = run(raw, tmp_path, allow=frozenset({"subject-range"}))
    assert f"{CYCLIST}_60rpm_13Nm" in report.processed
    assert any("subject-range overridden" in w for w in report.warnings)
    meta = json.loads((tmp_path / "processed" / CYCLIST / f"{CYCLIST}_60rpm_13Nm.json").read_text())
    assert any("mass is 25.0 kg" in m for m in meta["checks_overridden"])


@pytest.mark.parametrize("key", ["knee_width_mm", "ankle_width_mm"])
def test_missing_joint_width(raw, tmp_path, key):
    edit_subject(raw, **{key: None})
    report = run(raw, tmp_path)
    assert_failed(report, CYCLIST, f"missing {key}", "calliper")
    assert not list((tmp_path / "processed").rglob("*_model.json"))


def test_duplicate_condition_in_the_trial_list(raw, tmp_path):
    sf = raw / f"{CYCLIST}_subject.json"
    d = json.loads(sf.read_text())
    dup = dict(next(t for t in d["trials"] if t.get("cadence_rpm") == 100))
    dup["file"] = f"{CYCLIST}_140rpm_13Nm.c3d"   # a second entry labelled 100 rpm
    d["trials"] = [t for t in d["trials"] if t.get("cadence_rpm") != 140] + [dup]
    sf.write_text(json.dumps(d))
    report = run(raw, tmp_path)
    assert_failed(report, CYCLIST, "condition 100rpm_13Nm is listed twice", "C01_140rpm_13Nm.c3d")


def test_unknown_override_is_an_error(raw, tmp_path):
    with pytest.raises(ValueError, match="not a check that can be overridden"):
        run(raw, tmp_path, allow=frozenset({"marker-units"}))


# --- cadence, crank ----------------------------------------------------------------------------

def test_recording_saved_under_another_conditions_name(raw, tmp_path, lab):
    shutil.copy(lab / "raw" / CYCLIST / f"{CYCLIST}_100rpm_13Nm.c3d", trial_path(raw, "60rpm_13Nm"))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_60rpm_13Nm", "measured cadence 100.0 rpm", "60 rpm +/- 10 %",
                  "listed as 60rpm_13Nm", "wrong condition")


def test_mislabelled_trial_with_truth_and_override_is_reported_not_a_traceback(raw, tmp_path, lab):
    shutil.copy(lab / "raw" / CYCLIST / f"{CYCLIST}_100rpm_13Nm.c3d", trial_path(raw, "60rpm_13Nm"))
    report = run(raw, tmp_path, truth=lab / "truth", allow=frozenset({"cadence", "power"}))
    assert_failed(report, f"{CYCLIST}_60rpm_13Nm", "not the same recording")
    assert f"{CYCLIST}_140rpm_13Nm" in report.processed


def test_crank_that_does_not_turn(raw, tmp_path):
    def freeze(r):
        i = [r.marker_labels.index(m) for m in ("R_PED_LAT", "R_PED_MED", "R_PED_FRT")]
        r.markers[:, i] = np.nanmean(r.markers[:, i], axis=0)
    spoil(trial_path(raw, "140rpm_13Nm"), freeze)
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_140rpm_13Nm", "0.00 revolutions: the crank does not turn")


def test_wrong_crank_length_in_the_subject_file(raw, tmp_path):
    edit_subject(raw, crank_length_mm=150.0)
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_60rpm_13Nm", "150 mm", "crank_length_mm")


# --- lab frame and side ------------------------------------------------------------------------

Z_UP = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]        # the lab's y becomes z (Vicon's default)
FACING_MINUS_X = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]


@pytest.mark.parametrize("R,what", [(Z_UP, "the vertical (foot to hip in the static trial) is +z"),
                                    (FACING_MINUS_X, "direction of travel (the pedal at the top of the crank circle) is -x")])
def test_lab_frame_other_than_y_up_x_forward_is_refused_or_rotated(raw, tmp_path, R, what):
    for p in all_trials(raw):
        spoil(p, lambda r: rotate(r, R))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST} (all trials)", what, "--rotate-lab")
    report = run(raw, tmp_path, rotate_lab=True)
    assert f"{CYCLIST}_100rpm_13Nm" in report.processed, report.failed
    assert any("rotated into the pipeline's frame" in w for w in report.warnings)


def test_left_leg_or_mirrored_data(raw, tmp_path):
    for p in all_trials(raw):
        spoil(p, lambda r: rotate(r, np.diag([1.0, 1.0, -1.0])))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_60rpm_13Nm", "lateral spindle marker is", "medial of the medial one",
                  "other leg")


def test_swapped_marker_labels_in_one_trial(raw, tmp_path):
    def swap(r):
        i, j = r.marker_labels.index("R_THI1"), r.marker_labels.index("R_SHK1")
        r.markers[:, [i, j]] = r.markers[:, [j, i]]
    spoil(trial_path(raw, "100rpm_13Nm"), swap)
    report = run(raw, tmp_path)
    msg = assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "in the static trial", "swapped")
    assert "check the label of R_SHK1 and R_THI1 in this trial" in msg
    assert f"{CYCLIST}_60rpm_13Nm" in report.processed   # the rest goes on, calibrated without it


def test_pedal_marker_off_its_place_in_one_trial_fails_the_ik_residual(raw, tmp_path):
    def shift(r):
        r.markers[:, r.marker_labels.index("R_PED_FRT"), 0] += 0.06
    spoil(trial_path(raw, "100rpm_13Nm"), shift)
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "marker R_PED_FRT is", "(RMS) from where the "
                  "calibrated leg puts it", "under 20 mm")


# --- static trial ------------------------------------------------------------------------------

def test_pedalling_file_as_the_static_trial(raw, tmp_path):
    shutil.copy(trial_path(raw, "60rpm_13Nm"), raw / f"{CYCLIST}_static.c3d")
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST} (all trials)", "C01_static.c3d", "in the static trial",
                  "standing still")


# --- TRC + MOT start times ---------------------------------------------------------------------

def _as_trc(raw: Path, label: str, mot_shift_s: float) -> None:
    """Re-export one trial as TRC + MOT, the MOT's time column shifted by mot_shift_s."""
    c3d = trial_path(raw, label)
    rec = read_recording(c3d)
    write_recording(rec, c3d.with_suffix(".trc"))
    mot = c3d.with_suffix(".mot")
    lines = mot.read_text().splitlines()
    end = lines.index("endheader") + 2
    for i in range(end, len(lines)):
        f = lines[i].split("\t")
        f[0] = f"{float(f[0]) + mot_shift_s:.6f}"
        lines[i] = "\t".join(f)
    mot.write_text("\n".join(lines) + "\n")
    c3d.unlink()
    sf = raw / f"{CYCLIST}_subject.json"
    sf.write_text(sf.read_text().replace(c3d.name, c3d.with_suffix(".trc").name))


def test_mot_starting_after_the_trc_is_refused(raw, tmp_path):
    _as_trc(raw, "100rpm_13Nm", 0.5)
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "C01_100rpm_13Nm.mot", "forces start +0.500 s after",
                  "trim the markers")


def test_mot_starting_before_the_trc_is_honoured(raw, tmp_path):
    # forces that start 0.1 s before the markers (and cover them): taken at the markers' times
    _as_trc(raw, "100rpm_13Nm", 0.0)
    mot = raw / f"{CYCLIST}_100rpm_13Nm.mot"
    lines = mot.read_text().splitlines()
    end = lines.index("endheader") + 2
    first = lines[end].split("\t")
    pre = ["\t".join([f"{-0.1 + k / 2000:.6f}"] + first[1:]) for k in range(200)]
    mot.write_text("\n".join(lines[:end] + pre + lines[end:]) + "\n")
    rec = read_recording(raw / f"{CYCLIST}_100rpm_13Nm.trc")
    assert rec.analog_start_s == pytest.approx(-0.1) and rec.marker_start_s == 0.0
    report = run(raw, tmp_path)
    assert f"{CYCLIST}_100rpm_13Nm" in report.processed, report.failed


# --- stale output, and the command line ----------------------------------------------------------

def test_failed_trial_leaves_no_stale_output(raw, tmp_path):
    report = run(raw, tmp_path)
    out = tmp_path / "processed" / CYCLIST
    assert (out / f"{CYCLIST}_100rpm_13Nm.csv").is_file() and not report.failed
    spoil(trial_path(raw, "100rpm_13Nm"), lambda r: setattr(r, "analogs", -r.analogs))
    report = run(raw, tmp_path)
    assert f"{CYCLIST}_100rpm_13Nm" in report.failed
    assert not (out / f"{CYCLIST}_100rpm_13Nm.csv").exists()
    assert str(out / f"{CYCLIST}_100rpm_13Nm.csv") in report.removed
    assert (out / f"{CYCLIST}_60rpm_13Nm.csv").is_file()
    summary = json.loads((tmp_path / "processed" / "processing_report.json").read_text())
    assert f"{CYCLIST}_100rpm_13Nm" in summary["failed"]
    assert not list((tmp_path / "processed").glob(".*"))


@pytest.mark.slow
def test_command_line_exit_status_and_no_traceback(raw, tmp_path):
    edit_subject(raw, knee_width_mm=None)
    p = subprocess.run([sys.executable, "-m", "pipelines.processing.process", "--raw", str(raw.parent),
                        "--out", str(tmp_path / "processed")], capture_output=True, text=True)
    assert p.returncode == 1
    assert "Traceback" not in p.stderr and "FAILED C01: " in p.stderr and "knee_width_mm" in p.stderr


def test_every_row_has_its_test():
    import re
    doc = (Path(__file__).resolve().parents[1] / "docs" / "bad-input.md").read_text()
    rows = [ln for ln in doc.splitlines() if ln.startswith("| ") and not ln.startswith("| input")]
    here = "".join(Path(__file__).with_name(f).read_text()
                   for f in ("test_bad_input.py", "test_bad_opensim_input.py", "test_batch.py", "test_dask.py"))
    for row in rows:
        names = re.findall(r"`(test_\w+)`", row.rsplit("|", 2)[-2])
        assert names, f"row without a test: {row}"
        for n in names:
            assert f"def {n}(" in here, f"{n} (docs/bad-input.md) is not a test"


def test_subject_id_other_than_its_folder(raw, tmp_path):
    edit_subject(raw, id="C09")
    report = run(raw, tmp_path)
    assert_failed(report, CYCLIST, "C01_subject.json: id 'C09' is not the folder's name 'C01'")


def test_isometric_task_that_fails_is_reported_and_the_rest_goes_on(raw, tmp_path, monkeypatch):
    import pipelines.processing.process as process

    def broken(*a, **k):
        raise ValueError("no posture")
    monkeypatch.setattr(process, "isometric_trial", broken)
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_isometric", "C01_model.json: isometric task failed: no posture")
    assert f"{CYCLIST}_60rpm_13Nm" in report.processed


def test_a_stage_that_raises_is_reported_and_the_run_goes_on(monkeypatch, capsys, tmp_path):
    import pipelines.reproduce as reproduce
    ran = []

    def boom(options, log):
        raise IndexError("list index out of range")
    monkeypatch.setattr(reproduce, "STAGES", [("boom", boom), ("after", lambda options, log: ran.append(1))])
    rc = reproduce.main(["--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and ran == [1]
    assert "stage boom failed: IndexError: list index out of range" in err and "Traceback" not in err


@pytest.mark.parametrize("key,value,shown", [("height_cm", 1.66, "height is 0.0166 m"),
                                             ("crank_length_mm", 0.1725, "crank_length is 0.0001725 m")])
def test_subject_value_in_the_wrong_unit(raw, tmp_path, key, value, shown):
    edit_subject(raw, **{key: value})
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST} (all trials)", "C01_subject.json", shown)


def test_sex_without_mass_fractions(raw, tmp_path):
    edit_subject(raw, sex="X")
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST} (all trials)", "sex 'X' has no de Leva mass fractions")
    assert not (tmp_path / "processed" / CYCLIST).exists()


def test_normal_and_radial_force_channels_swapped(raw, tmp_path):
    spoil(trial_path(raw, "100rpm_13Nm"), lambda r: setattr(r, "analogs", r.analogs[:, ::-1].copy()))
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_100rpm_13Nm", "mean crank", "expected")


def test_both_rates_doubled_in_the_header(raw, tmp_path):
    def double(r):
        r.marker_rate, r.analog_rate = 2 * r.marker_rate, 2 * r.analog_rate
    spoil(trial_path(raw, "60rpm_13Nm"), double)
    report = run(raw, tmp_path)
    assert_failed(report, f"{CYCLIST}_60rpm_13Nm", "measured cadence 120.0 rpm", "60 rpm +/- 10 %")


def test_a_left_leg_marker_set_is_refused(raw, tmp_path):
    from pipelines.recordings.markersets import PACKAGE_DIR
    toml = tmp_path / "left.toml"
    toml.write_text((PACKAGE_DIR / "virtual_lab.toml").read_text().replace('side = "right"', 'side = "left"'))
    with pytest.raises(ValueError, match="side 'left'; the model is a right leg: mirror the recordings"):
        process_all(raw.parent, tmp_path / "processed", marker_set=toml)
