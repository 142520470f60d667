"""A real lab's raw files as they come (reference_data/sit-stand-s01: markers in a TRC, the static
trial in metres, a Spike2 file with the crank and EMG, no pedal markers): the route that finds the
spindle from the crank angle, on synthetic markers of known geometry, on the real files, and on
copies of them made wrong in one way each (the files themselves are never edited)."""
from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from pipelines.processing.crank_from_angle import align, fit_spindle, foot_poses
from pipelines.recordings.reference_data import standing_cyclist_dir

REAL = standing_cyclist_dir()
SUBJECT = "S01_subject.json"
TRIAL = "S01_70rpm_19.5Nm"


# --- the fit on markers of known geometry ---------------------------------------------------------

def _rz(b: np.ndarray) -> np.ndarray:
    c, s = np.cos(b), np.sin(b)
    R = np.zeros((len(b), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def test_the_route_recovers_a_known_crank_spindle_and_time_offset():
    """Foot markers carried round a crank of known centre, length and angle zero, the pedal
    rocking on the way, with 1 mm of noise; an angle channel on a clock 5.003 s ahead with a
    cadence that wanders and surges twice a revolution; crank forces mostly downward. Each step
    recovers what it should: the spindle and its circle from the foot alone (2 mm, 0.5 %), the
    channel's zero from the forces (2 deg), the offset within one marker frame, the crank the
    forces follow, and the centre and spindle in the foot with the stated length (2 mm)."""
    from pipelines.processing.crank_from_angle import force_direction_zero, circular_point
    rng = np.random.default_rng(4)
    centre, L, zero, offset = np.array([0.31, 0.26, -0.11]), 0.1725, 2.64, 5.003
    s_f = np.array([0.306, -0.010, -0.115])
    local = np.array([[0.10, 0.04, -0.13], [0.28, 0.02, -0.04], [0.39, 0.05, -0.09]])
    t_angle = np.arange(0.0, 20.0, 1 / 2000)
    phi = 2 * np.pi * (1.15 * t_angle + sum(a * np.sin(2 * np.pi * f * t_angle + p) for a, f, p in
                                            ((0.08, 0.13, 0.4), (0.05, 0.31, 2.1), (0.03, 0.47, 4.0)))
                       + 0.012 * np.sin(4 * np.pi * 1.15 * t_angle))
    th_e = phi + zero  # the crank's angle from top dead centre
    F = 300 + 250 * np.clip(np.sin(th_e), 0, None)          # a downward push, largest in the downstroke
    tilt = np.radians(5) * np.sin(th_e)                     # a few degrees off the vertical
    tangential = F * np.sin(th_e + tilt) + rng.normal(0, 5, len(th_e))
    radial_inward = F * np.cos(th_e + tilt) + rng.normal(0, 5, len(th_e))  # the lab's sign
    z = force_direction_zero(phi, tangential, radial_inward)
    assert z.radial_sign == -1 and z.tangential_sign == 1 and z.direction == 1 and z.concentration > 0.95
    assert abs(np.degrees(np.angle(np.exp(1j * (z.zero_rad - zero))))) < 2.0
    t_m = 0.01 + np.arange(800) / 100.0
    th = np.interp(t_m + offset, t_angle, th_e)
    spindle = centre + L * (np.cos(th)[:, None] * [0, 1, 0] + np.sin(th)[:, None] * [1, 0, 0])
    R = _rz(0.25 * np.sin(th) - 0.3)
    o = spindle - np.einsum("nij,j->ni", R, s_f)
    markers = np.einsum("nij,mj->nmi", R, local) + o[:, None] + rng.normal(0, 0.001, (len(t_m), 3, 3))
    Rf, of = foot_poses(markers, local)
    s_point, circle = circular_point(Rf, of, local.mean(axis=0))
    assert np.linalg.norm(s_point[:2] - s_f[:2]) < 0.002 and abs(circle.radius / L - 1) < 0.005
    a = align(t_m, circle.angle(np.einsum("nij,j->ni", Rf, s_point) + of), t_angle, phi, z)
    assert abs(a.offset_s - offset) < 0.01 and a.same_crank and a.side_margin_rev > 0.25, a
    assert a.cadence_margin > 0.1 and np.degrees(a.angle_rms_rad) < 1.0
    fit = fit_spindle(t_m, Rf, of, t_angle, phi, a.offset_s, z.zero_rad, z.direction, L, circle.up,
                      circle.forward, axial=float(s_f @ np.cross(circle.forward, circle.up)))
    assert np.linalg.norm(fit.centre - centre) < 0.002, fit.centre
    assert np.linalg.norm(fit.spindle_in_foot - s_f) < 0.002, fit.spindle_in_foot
    assert fit.rms_residual_m < 0.003


@pytest.mark.parametrize("tangential, radial, direction", [(1, 1, 1), (-1, 1, 1), (1, -1, 1), (1, 1, -1)],
                         ids=["as-the-lab", "tangential-flipped", "radial-flipped", "angle-backwards"])
def test_the_forces_signs_and_the_angles_zero_follow_the_data(tangential, radial, direction):
    """What the route takes from the ergometer's data, on copies whose data say otherwise: a
    tangential channel whose sign is flipped (negative drives the crank), a radial channel
    positive outward instead of inward, an angle channel that falls as the cyclist pedals. Each is
    found (tangential_sign, radial_sign, direction) and the channel's zero stays within 2 deg."""
    from pipelines.processing.crank_from_angle import force_direction_zero
    rng = np.random.default_rng(7)
    zero = 2.64
    t = np.arange(0.0, 10.0, 1 / 2000)
    phi = direction * 2 * np.pi * (1.15 * t + 0.05 * np.sin(2 * np.pi * 0.31 * t))  # the channel
    th_e = direction * phi + zero  # the crank's angle from top dead centre
    F = 300 + 250 * np.clip(np.sin(th_e), 0, None)
    tilt = np.radians(5) * np.sin(th_e)
    z = force_direction_zero(phi, tangential * F * np.sin(th_e + tilt) + rng.normal(0, 5, len(t)),
                             radial * F * np.cos(th_e + tilt) + rng.normal(0, 5, len(t)))
    assert (z.tangential_sign, z.radial_sign, z.direction) == (tangential, -radial, direction)
    assert abs(np.degrees(np.angle(np.exp(1j * (z.zero_rad - zero))))) < 2.0 and z.concentration > 0.95


# --- the real files --------------------------------------------------------------------------------

def _copy(tmp: Path) -> Path:
    """The real cyclist's folder, copied (the tests spoil copies, never the files)."""
    folder = tmp / "sit-stand-s01"
    shutil.copytree(REAL, folder)
    return folder


def _process(folder: Path, out: Path):
    from pipelines.processing.process import process_cyclist_folder
    report = process_cyclist_folder(folder, out)
    meta = out / "S01" / f"{TRIAL}.json"
    return report, (json.loads(meta.read_text()) if meta.is_file() else None)


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    out = tmp_path_factory.mktemp("processed")
    report, meta = _process(REAL, out)
    assert report.processed == [TRIAL], report.failed
    return out, meta, report


def test_the_real_trial_is_processed_as_the_lab_wrote_it(real):
    """The markers at 100 Hz (the time column and the camera rate, not the header's DataRate), the
    ergometer's clock 10.06 s from the markers' (distinctly, and the forces on the markers' crank),
    the spindle within the fit's bounds, a crank the foot markers measure within 2 % of the stated
    175 mm, the forces' signs found (the recorded leg drives the crank; the radial channel positive
    inward), the dead left crank noted, and a cycle at the label's 70 rpm."""
    from pipelines.processing import pipeline_settings as ps
    _, meta, report = real
    c = meta["crank_from_angle"]
    assert 10.0 < c["offset_s"] < 10.12 and c["cadence_margin"] >= ps.CRANK_FIT_MIN_MARGIN
    assert c["side_margin_rev"] >= ps.CRANK_SIDE_MIN_MARGIN_REV
    assert c["fit_rms_m"] < ps.CRANK_FIT_MAX_RESIDUAL_M and c["foot_circle_rms_m"] < 0.002
    assert abs(c["foot_circle_radius_m"] / 0.175 - 1) < 0.02
    assert c["tangential_sign"] == 1 and c["radial_sign"] == -1
    assert abs(meta["measured_cadence_rpm"] - 70) < 3
    warnings = " ".join(report.warnings)
    assert "DataRate 2000 Hz contradicts its time column" in warnings
    assert "L.Rad stays between" in warnings and "a dead crank" in warnings
    # what the route found from the data asks nothing of the user: a finding, not a warning
    assert "the ergometer's clock runs" not in warnings
    assert any("the ergometer's clock runs +10.0" in f and "R.Tan drives the crank" in f for f in report.findings)


def test_the_emg_envelopes_over_the_trial_cycles(real):
    """Each channel that carries a muscle's signal over the trial's whole cycles: the mean's peak
    is 1 (normalised within the trial), the simulated cycle is one of them, and the soleus's main
    burst is in the downstroke (the alignment puts the muscles where pedalling puts them). TA is
    left out as a noise floor (tests/test_emg_checks.py says why), named in a warning with the
    file, and has no envelope."""
    import pandas as pd
    from pipelines.study.emg_comparison import burst
    out, meta, report = real
    emg = meta["emg"]
    table = pd.read_csv(out / "S01" / emg["file"])
    assert set(emg["muscles"]) == {"GMax", "RF", "VL", "BF", "SOL", "GasM"}
    assert set(emg["left_out"]) == {"TA"} and emg["left_out"]["TA"]["reasons"] == ["noise floor"]
    assert set(emg["checks"]) == {*emg["muscles"], "TA"} and not any(c.startswith("TA_") for c in table)
    warned = [w for w in report.warnings if "EMG channel TA" in w]
    assert len(warned) == 1 and "subject01_standing_10_70.smr.gz" in warned[0] and warned[0] in meta["warnings"]
    for ch in emg["muscles"]:
        assert np.isclose(table[f"{ch}_mean"].max(), 1.0) and (table[f"{ch}_sd"] >= 0).all()
    assert 0 <= emg["simulated_cycle"] < emg["cycles"] >= 5
    b = burst(np.degrees(table.crank_angle_rad), table.SOL_mean)
    assert 45 < b["peak_deg"] < 150, b


def _spoil_emg(folder: Path, channel: str, spoil) -> None:
    """The Spike2 copy's `channel`, its 16-bit samples replaced in place by `spoil(samples)` (the
    data blocks found by neo's raw reader)."""
    from neo.rawio.spike2rawio import Spike2RawIO
    smr = folder / "subject01_standing_10_70.smr.gz"
    plain = folder / "plain.smr"
    plain.write_bytes(gzip.decompress(smr.read_bytes()))
    io = Spike2RawIO(filename=str(plain))
    io.parse_header()
    k = next(i for i, c in enumerate(io._channel_infos) if c.get("title") == channel)
    blocks = io._all_data_blocks[k][["pos", "size"]].tolist()
    del io
    data = bytearray(plain.read_bytes())
    plain.unlink()
    raw = np.concatenate([np.frombuffer(bytes(data[p:p + 2 * n]), "<i2") for p, n in blocks])
    new, at = np.asarray(spoil(raw)).astype("<i2"), 0
    for p, n in blocks:
        data[p:p + 2 * n] = new[at:at + n].tobytes()
        at += n
    smr.write_bytes(gzip.compress(bytes(data)))


def test_a_clipped_emg_channel_is_left_out_with_a_warning(tmp_path):
    """The Spike2 copy's soleus channel through rails at its 40th and 60th percentiles: the trial
    is processed, SOL left out as clipped (the warning names the file, the channel and a lower
    gain), no envelope of it, the other channels as before."""
    folder = _copy(tmp_path)
    _spoil_emg(folder, "SOL", lambda v: np.clip(v, *np.percentile(v, [40, 60]).round()))
    report, meta = _process(folder, tmp_path / "out")
    assert meta is not None, report.failed
    emg = meta["emg"]
    assert set(emg["left_out"]) == {"SOL", "TA"} and emg["left_out"]["SOL"]["reasons"] == ["clipped"]
    assert emg["checks"]["SOL"]["clipped_fraction"] > 0.2
    assert set(emg["muscles"]) == {"GMax", "RF", "VL", "BF", "GasM"}
    warned = " ".join(w for w in report.warnings if "EMG channel SOL" in w)
    assert "subject01_standing_10_70.smr.gz: EMG channel SOL (on soleus_r)" in warned
    assert "clipped" in warned and "lower gain" in warned


def test_the_alignment_on_a_copy_shifted_by_a_known_offset(real, tmp_path):
    """The markers exported without their first 137 frames (the time column starting again at
    0 s, as the pipeline's TRC writer numbers frames): the offset found grows by 1.38 s, within one
    marker frame."""
    from pipelines.recordings import read_recording
    from pipelines.recordings.opensim_files import write_trc
    _, meta, _ = real
    folder = _copy(tmp_path)
    trc = folder / "subject01_standing_10_70.trc.gz"
    rec = read_recording(trc)
    shifted = folder / "shifted.trc"
    write_trc(shifted, rec.marker_labels, rec.marker_rate, rec.markers[137:])
    subject = json.loads((folder / SUBJECT).read_text())
    subject["trials"][1]["file"] = shifted.name
    (folder / SUBJECT).write_text(json.dumps(subject))
    report, moved = _process(folder, tmp_path / "out")
    assert moved is not None, report.failed
    assert abs(moved["crank_from_angle"]["offset_s"] - meta["crank_from_angle"]["offset_s"] - 1.38) <= 0.01


def _with_subject(tmp: Path, edit) -> Path:
    """A copy of the folder whose subject file `edit(subject dict)` has changed."""
    folder = _copy(tmp)
    subject = json.loads((folder / SUBJECT).read_text())
    edit(subject)
    (folder / SUBJECT).write_text(json.dumps(subject))
    return folder


def _channels(**names):
    """An edit naming other channels in the pedalling trial's ergometer entry."""
    return lambda subject: subject["trials"][1]["ergometer"].update(names)


def _refused(folder: Path, out: Path) -> str:
    report, meta = _process(folder, out)
    assert meta is None and report.failed, report.processed
    return " ".join(report.failed.values())


def test_a_unit_less_angle_channel_is_refused(tmp_path):
    """The Spike2 copy's angle channel with its unit string emptied: refused, the file and the
    channel named."""
    folder = _copy(tmp_path)
    smr = folder / "subject01_standing_10_70.smr.gz"
    data = bytearray(gzip.decompress(smr.read_bytes()))
    at = data.find(b"\x03Deg")
    assert at > 0
    data[at] = 0  # the Pascal string's length: no unit
    smr.write_bytes(gzip.compress(bytes(data)))
    why = _refused(folder, tmp_path / "out")
    assert "subject01_standing_10_70.smr.gz" in why and "channel Angle (the angle channel) is in 'no unit'" in why


def test_a_dead_crank_named_for_the_forces_is_refused(tmp_path):
    """The subject file's copy naming the left crank's channels (constant in this file)."""
    folder = _with_subject(tmp_path, _channels(tangential="L.Tan", radial="L.Rad"))
    why = _refused(folder, tmp_path / "out")
    assert "force channel L.Rad stays between -2500" in why and "a dead crank" in why


def test_a_wrong_crank_length_is_refused(tmp_path):
    """crank_length_mm 150 in the subject file's copy: the foot markers' crank disagrees."""
    folder = _with_subject(tmp_path, lambda subject: subject.update(crank_length_mm=150.0))
    why = _refused(folder, tmp_path / "out")
    assert "the foot markers circle the crank at 176.7 mm, the subject file's crank length is 150.0 mm" in why


def test_markers_that_do_not_ride_the_crank_are_refused(tmp_path):
    """A marker set whose 'foot' is the shank's markers: no point of the shank rides a circle."""
    from pipelines.recordings.markersets import PACKAGE_DIR
    folder = _copy(tmp_path)
    text = (PACKAGE_DIR / "sit_stand.toml").read_text()
    for a, b in (("rcal", "x1"), ("rmt5", "x2"), ("rtoe", "x3"), ("rsh1", "rcal"), ("rsh2", "rmt5"), ("rsh4", "rtoe"),
                 ("x1", "rsh1"), ("x2", "rsh2"), ("x3", "rsh4")):
        text = text.replace(f'"{a}"', f'"{b}"')
    (folder / "sit_stand.toml").write_text(text)  # the subject file's marker set, beside it
    why = _refused(folder, tmp_path / "out")
    assert "no point of the foot rides a circle" in why and "at most 5 mm" in why


def test_swapped_force_channels_are_refused(tmp_path):
    """The subject file's copy naming the radial channel as the tangential and the other way
    round: the forces' direction still follows the angle channel, a quarter revolution off, so
    neither crank's match with the foot's angle is clear, and the message names the swap."""
    folder = _with_subject(tmp_path, _channels(tangential="R.Rad", radial="R.Tan"))
    why = _refused(folder, tmp_path / "out")
    assert "the crank the forces follow is ambiguous" in why and "the right way round" in why


def test_the_report_and_figure_skip_the_left_out_channel_and_show_both_delays(real, tmp_path):
    """The real processed trial against a constructed simulation (no solve) that models the
    soleus, the medial gastrocnemius and tibialis anterior: TA is not compared although the model
    has its muscle; the report names it, why it is left out and every channel's check values, and
    gives every compared measure at 0 and 50 ms; the figure draws the delayed envelopes and names
    TA in its title's data."""
    import pandas as pd
    from pipelines.figures.emg_figure import emg_figure
    from pipelines.report.emg_section import emg_section
    from pipelines.study.emg_comparison import emg_comparison
    out, meta, _ = real
    s = np.linspace(0.0, 1.0, 51)
    burst = 0.05 + 0.5 * (1 + np.cos(2 * np.pi * (s - 0.3)))
    cols = {"time_s": s * meta["duration_s"]}
    units = []
    for unit, muscle, slot in (("sol1", "soleus_r", "pf1"), ("sol2", "soleus_r", "pf2"),
                               ("gm1", "gasmed_r", "pf1"), ("gm2", "gasmed_r", "pf2"), ("df", "tibant_r", None)):
        cols[f"{unit}_activation"] = cols[f"{unit}_excitation"] = burst
        units.append({"unit": unit, "muscle": muscle, "slot": slot, "F0_n": 1000.0})
    pd.DataFrame(cols).to_csv(tmp_path / "series.csv", index=False)
    sims = pd.DataFrame([{"sim_id": "s1", "trial": TRIAL, "status": "optimal", "muscles": "triceps-surae",
                          "fibres": "slow-fast", "cost": "meta"}])
    rows = {"s1": {"series_file": str(tmp_path / "series.csv"), "muscle_units": units}}
    table = emg_comparison(sims, rows, out)
    assert set(table.channel) == {"SOL", "GasM"} and sorted(set(table.delay_ms)) == [0.0, 50.0]
    text = "\n".join(emg_section(table, out, tmp_path))
    assert "TA (on tibant_r) is left out of the comparison: a noise floor" in text
    assert sum(line.startswith(f"| {c} | ") for line in text.splitlines() for c in meta["emg"]["checks"]) >= 7
    delay_rows = [line for line in text.splitlines() if line.startswith(("| SOL | triceps-surae", "| GasM | triceps-surae"))]
    assert sorted(line.split(" | ")[4] for line in delay_rows) == ["0", "0", "50", "50"]
    paths = emg_figure(TRIAL, table, sims, rows, out, tmp_path / "figures")
    data = pd.read_csv([p for p in paths if p.suffix == ".csv"][0])
    assert {"EMG SOL mean, 50 ms later", "EMG GasM mean, 50 ms later"} <= set(data.curve)
    assert not any("TA" in c for c in data.curve)
