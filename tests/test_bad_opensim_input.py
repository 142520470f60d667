"""Physically wrong input on the OpenSim route (docs/bad-input.md): each test spoils a copy of the
real seated sprint in reference_data/ in one way, as a user's export could, and runs the
processing command on it. Each fault is refused (exit status 1) with the file, the measured value
and what to do, and nothing is written for the cyclist; the clean copy processes with no warning.
The OpenSim route runs OpenSim in a process of its own (pipelines.runtime.own_process)."""
import importlib.util
import json

import numpy as np
import pytest

from pipelines.processing.process import main as process
from real_recording import IK, LOADS, copy_real_recording, edit_storage

pytestmark = pytest.mark.skipif(importlib.util.find_spec("opensim") is None,
                                reason="the opensim extra is not installed here")


def run(raw, tmp_path, *extra):
    """The processing command on `raw` (holding W01): (exit status, report, its stderr)."""
    out = tmp_path / "processed"
    rc = process(["--raw", str(raw), "--out", str(out), *extra])
    return rc, json.loads((out / "processing_report.json").read_text()), out


@pytest.fixture
def raw(tmp_path):
    root = tmp_path / "raw"
    copy_real_recording(root)
    return root


def assert_refused(raw, tmp_path, capsys, *needles):
    rc, report, out = run(raw, tmp_path)
    err = capsys.readouterr().err
    assert rc == 1 and report["processed"] == [], report
    message = report["failed"]["W01_s01c0101"]
    for n in needles:
        assert n in message, message
    assert message in err                          # printed too, with the trial named
    assert not (out / "W01").exists()               # nothing written for the cyclist
    return message


def _columns(labels, data, names):
    return [labels.index(n) for n in names if n in labels]


@pytest.mark.slow
def test_the_real_recording_passes_every_check(raw, tmp_path):
    rc, report, out = run(raw, tmp_path)
    assert rc == 0 and report["processed"] == ["W01_s01c0101"] and report["warnings"] == []
    meta = json.loads((out / "W01" / "W01_s01c0101.json").read_text())
    assert meta["checks_overridden"] == [] and meta["warnings"] == []


@pytest.mark.slow
def test_angles_in_radians_under_a_degrees_header(raw, tmp_path, capsys):
    def to_radians(labels, data):
        for i, name in enumerate(labels):
            if not name.startswith("pelvis_t"):  # the rotations
                data[:, i] = np.radians(data[:, i])
    edit_storage(raw / "W01" / IK, to_radians)
    msg = assert_refused(raw, tmp_path, capsys, IK, "the knee's flexion moves by", "radians under a header")
    assert "no angle exceeds pi deg (57.3 times that" in msg


@pytest.mark.slow
def test_knee_sign_opposite_to_opensims(raw, tmp_path, capsys):
    def flip(labels, data):
        data[:, labels.index("knee_angle_r")] *= -1
    edit_storage(raw / "W01" / IK, flip)
    assert_refused(raw, tmp_path, capsys, IK, "the knee flexion runs from -118 to -36 deg", "sign is the opposite of OpenSim's")


@pytest.mark.slow
def test_force_of_the_foot_on_the_pedal(raw, tmp_path, capsys):
    def flip(labels, data):
        data[:, _columns(labels, data, ["forceRightX", "forceRightY", "forceRightZ"])] *= -1
    edit_storage(raw / "W01" / LOADS, flip)
    assert_refused(raw, tmp_path, capsys, LOADS, "mean crank power of the recorded leg is -",
                   "the foot's on the pedal")


@pytest.mark.slow
def test_a_pedal_that_carries_no_load(raw, tmp_path, capsys):
    def zero(labels, data):
        data[:, _columns(labels, data, ["forceRightX", "forceRightY", "forceRightZ"])] = 0.0
    edit_storage(raw / "W01" / LOADS, zero)
    assert_refused(raw, tmp_path, capsys, LOADS, "the right pedal's force peaks at 0 N", "carry no load")


@pytest.mark.slow
def test_loads_in_a_lab_frame_with_z_up(raw, tmp_path, capsys):
    def z_up(labels, data):  # (x, y, z) -> (x, -z, y): the same vectors in a frame whose z is up
        for prefix in ("forceRight", "pointRight", "forceLeft", "pointLeft"):
            y, z = labels.index(prefix + "Y"), labels.index(prefix + "Z")
            data[:, [y, z]] = np.column_stack([-data[:, z], data[:, y]])
    edit_storage(raw / "W01" / LOADS, z_up)
    assert_refused(raw, tmp_path, capsys, LOADS, "from the right foot", "mean force on the foot points +z",
                   "another frame than the kinematics")


@pytest.mark.slow
def test_left_and_right_legs_exchanged(raw, tmp_path, capsys):
    def swap(labels, data):
        for i, name in enumerate(labels):
            if name.endswith("_r") and name[:-2] + "_l" in labels:
                j = labels.index(name[:-2] + "_l")
                data[:, [i, j]] = data[:, [j, i]]
    edit_storage(raw / "W01" / IK, swap)
    assert_refused(raw, tmp_path, capsys, LOADS, "nearer the left foot", "legs' coordinates look exchanged")


def test_missing_values_in_the_ik(raw, tmp_path, capsys):
    def gap(labels, data):
        data[100:141, labels.index("knee_angle_r")] = np.nan
    edit_storage(raw / "W01" / IK, gap)
    assert_refused(raw, tmp_path, capsys, IK, "column knee_angle_r has no value at 41 rows, first at rows 101-141",
                   "fill the gap")


@pytest.mark.slow
def test_an_unusual_joint_range_can_be_allowed(raw, tmp_path, capsys):
    """An ankle beyond the reference model's range is refused unless the user says the data are
    right (--allow joint-range): then processed, the override in the report and the trial's JSON."""
    def extreme(labels, data):
        data[:, labels.index("ankle_angle_r")] -= 40.0   # degrees: down to about -65
    edit_storage(raw / "W01" / IK, extreme)
    assert_refused(raw, tmp_path, capsys, IK, "the ankle dorsiflexion runs from", "--allow joint-range")
    rc, report, out = run(raw, tmp_path / "allowed", "--allow", "joint-range")
    assert report["processed"] == ["W01_s01c0101"]
    assert any("check joint-range overridden (--allow joint-range)" in w for w in report["warnings"])
    meta = json.loads((out / "W01" / "W01_s01c0101.json").read_text())
    assert meta["checks_overridden"] and meta["checks_overridden"][0].startswith("joint-range: ")


@pytest.mark.slow
def test_a_crank_length_that_is_not_the_pedals_circle(raw, tmp_path, capsys):
    """The subject file may give the crank length; the pedal's circle must agree with it."""
    p = raw / "W01" / "W01_subject.json"
    p.write_text(json.dumps(json.loads(p.read_text()) | {"crank_length_mm": 200}))
    assert_refused(raw, tmp_path, capsys, LOADS, "the subject file's crank length 200 mm")
