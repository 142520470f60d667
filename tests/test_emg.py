"""The EMG route's pieces: the Spike2 reader on the real file (reference_data/sit-stand-s01) and
the linear envelope on a synthetic signal with a known envelope."""
from __future__ import annotations

import gzip
import math
import shutil

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from pipelines.processing.emg import emg_envelope
from pipelines.recordings.recording import RecordingError
from pipelines.recordings.reference_data import reference_dir
from pipelines.recordings.spike2 import read_spike2

SMR = reference_dir() / "sit-stand-s01" / "subject01_standing_10_70.smr.gz"
#: the channels the lab's file holds (its README), with the SI unit each is read in
CHANNELS = {"Angle": "rad", "R.Rad": "N", "L.Rad": "N", "R.Tan": "N", "L.Tan": "N", "RPM": "rad/s",
            "PWR": "W", **{m: "V" for m in ("GMax", "RF", "VL", "BF", "TA", "SOL", "GasM")}}


def test_the_real_spike2_file_is_read_in_si_units():
    ch = read_spike2(SMR)
    assert {name: c.unit for name, c in ch.items()} == CHANNELS
    assert all(c.si and c.rate == 2000.0 for c in ch.values())
    duration = len(ch["Angle"].values) / ch["Angle"].rate
    assert duration == pytest.approx(25.6, abs=0.05)
    # the crank angle turns through a revolution (deg in the file, rad here), and the cadence
    # channel (rpm in the file) agrees with the angle's own rate: about 70 rpm
    angle = ch["Angle"].values
    assert 0 <= angle.min() < 0.1 and 2 * math.pi - 0.1 < angle.max() <= 2 * math.pi + 1e-6
    # (the lab sampled the crank at a lower rate: the angle holds between its updates)
    turned = np.unwrap(angle)
    from_angle = abs(turned[-1] - turned[0]) / duration * 60 / (2 * math.pi)
    rpm = np.mean(ch["RPM"].values) * 60 / (2 * math.pi)
    print("mean cadence from the angle (rpm)", from_angle, "from its channel", rpm)
    assert np.median(ch["RPM"].values) * 60 / (2 * math.pi) == pytest.approx(70, abs=5)
    # the ergometer's own cadence channel reads 5 % above the angle's mean rate in this file
    # (59.1 against 62.1 rpm): within 10 %, and a unit error (rpm read as rad/s) is a factor 9.5
    assert from_angle == pytest.approx(rpm, rel=0.10)


def test_a_file_that_is_not_spike2_names_itself(tmp_path):
    bad = tmp_path / "trial.smr"
    bad.write_bytes(b"not a spike2 file" * 100)
    with pytest.raises(RecordingError, match="trial.smr: not a Spike2 file neo can read"):
        read_spike2(bad)
    with pytest.raises(RecordingError, match="Spike2 file not found"):
        read_spike2(tmp_path / "missing.smr")


def test_a_gzipped_and_a_plain_file_read_alike(tmp_path):
    plain = tmp_path / "trial.smr"
    with gzip.open(SMR, "rb") as fin, open(plain, "wb") as fout:
        shutil.copyfileobj(fin, fout)
    a, b = read_spike2(SMR), read_spike2(plain)
    assert a.keys() == b.keys() and all(np.array_equal(a[k].values, b[k].values) for k in a)


def test_the_envelope_of_a_modulated_noise_is_its_known_amplitude():
    # a carrier of Gaussian noise in the EMG's band, its amplitude A(t) modulated at 1.2 Hz: the
    # rectified mean of Gaussian noise of s.d. s is sqrt(2/pi) s, so the envelope is sqrt(2/pi)
    # s A(t) with s the carrier's own s.d.
    rate, seconds = 2000.0, 20.0
    t = np.arange(int(rate * seconds)) / rate
    rng = np.random.default_rng(0)
    carrier = sosfiltfilt(butter(4, (30, 400), btype="bandpass", fs=rate, output="sos"), rng.standard_normal(len(t)))
    carrier /= carrier.std()
    amplitude = 1.0 + 0.8 * np.sin(2 * np.pi * 1.2 * t)
    env = emg_envelope(amplitude * carrier + 0.3, rate)  # an offset, as an amplifier leaves
    expected = math.sqrt(2 / math.pi) * amplitude
    # the envelope keeps a ripple of the rectified noise (about 0.6 s sqrt(10/400) ~ 0.1 s here);
    # averaged over the modulation's 22 inner cycles, as the route averages over crank cycles,
    # it falls by sqrt(22) to about 2.5 % of the mean, so its largest excursion over a cycle's
    # 1666 samples stays within about four of those
    period = int(rate / 1.2)
    cycles = [slice(k * period, (k + 1) * period) for k in range(1, int(seconds * 1.2) - 1)]
    mean_env = np.mean([env[c] for c in cycles], axis=0)
    mean_expected = np.mean([expected[c] for c in cycles], axis=0)
    rel = np.abs(mean_env / mean_expected - 1)
    print("cycle-averaged envelope / expected - 1: max", rel.max(), "mean ratio", mean_env.mean() / mean_expected.mean())
    assert mean_env.mean() / mean_expected.mean() == pytest.approx(1.0, abs=0.02)
    assert rel.max() < 0.10
    assert np.corrcoef(mean_env, mean_expected)[0, 1] > 0.99


def test_filters_that_do_not_fit_the_recording_are_refused():
    with pytest.raises(ValueError, match="do not fit a 500 Hz recording"):
        emg_envelope(np.zeros(1000), 500.0)


def test_burst_timing_and_lag_of_known_curves():
    """A raised-cosine burst from 60 to 180 deg on a floor: its onset and offset where it crosses
    20 % of its range (analytic), its peak at 120 deg; a burst across top dead centre is one burst;
    a curve that never falls to the threshold has no onset; the lag of a copy shifted by 30 deg is
    +30 (late)."""
    from pipelines.study.emg_comparison import BURST_THRESHOLD, burst, circular_lag
    a = np.linspace(0.0, 360.0, 361)

    def bump(centre: float, half: float) -> np.ndarray:
        d = (a - centre + 180.0) % 360.0 - 180.0
        return 0.1 + np.where(np.abs(d) < half, 0.5 * (1 + np.cos(np.pi * d / half)), 0.0)

    b = burst(a, bump(120.0, 60.0))
    # 0.5 (1 + cos(pi d / 60)) = 0.2 at |d| = 60 arccos(-0.6) / pi
    edge = 60.0 * np.arccos(2 * BURST_THRESHOLD - 1) / np.pi
    assert abs(b["peak_deg"] - 120.0) < 1.0
    assert abs(b["onset_deg"] - (120.0 - edge)) < 1.0 and abs(b["offset_deg"] - (120.0 + edge)) < 1.0
    wrapped = burst(a, bump(350.0, 60.0))
    assert abs(wrapped["onset_deg"] - (350.0 - edge)) < 1.0 and abs(wrapped["offset_deg"] - (edge - 10.0)) < 1.0
    flat = burst(a, np.ones_like(a))
    assert np.isnan(flat["onset_deg"]) and np.isnan(flat["offset_deg"])
    x = bump(120.0, 60.0)[:-1]
    assert abs(circular_lag(np.roll(x, 30), x, 1.0) - 30.0) < 1e-9


def test_a_muscles_activation_is_its_units_weighted_by_f0():
    """Two units of one muscle (F0 1000 and 3000 N) at activations 0.2 and 0.6: 0.5; a muscle the
    simulation does not model: None."""
    import pandas as pd
    from pipelines.study.emg_comparison import flexes, muscle_activation
    series = pd.DataFrame({"gasmed_pf1_activation": [0.2, 0.2], "gasmed_pf2_activation": [0.6, 0.6],
                           "df_activation": [0.3, 0.4]})
    units = [{"unit": "gasmed_pf1", "muscle": "gasmed_r", "slot": "pf1", "F0_n": 1000.0},
             {"unit": "gasmed_pf2", "muscle": "gasmed_r", "slot": "pf2", "F0_n": 3000.0},
             {"unit": "df", "muscle": "tibant_r", "slot": None, "F0_n": 1200.0}]
    assert np.allclose(muscle_activation(series, units, "gasmed_r"), 0.5)
    assert np.allclose(muscle_activation(series, units, "tibant_r"), [0.3, 0.4])
    assert muscle_activation(series, units, "soleus_r") is None
    assert flexes(units, "gasmed_r") == "plantarflexion" and flexes(units, "tibant_r") == "dorsiflexion"


# --- the electromechanical delay -------------------------------------------------------------------

CADENCE_RPM = 70.0
PERIOD_S = 60.0 / CADENCE_RPM


def _bump(angle: np.ndarray, centre: float, half: float = 60.0) -> np.ndarray:
    d = (angle - centre + 180.0) % 360.0 - 180.0
    return 0.1 + np.where(np.abs(d) < half, 0.5 * (1 + np.cos(np.pi * d / half)), 0.0)


def test_the_delay_shifts_the_envelope_later_by_its_crank_angle():
    """An envelope that leads the prediction by exactly the delay's crank angle at 70 rpm (50 ms:
    21 deg, written here as the burst's centre, not by the code's shift): with no delay the
    prediction is late by those 21 deg; with the delay, lag 0 and r ~ 1."""
    from pipelines.study.emg_comparison import EMG_DELAY_S, compare_curves, delayed
    u = np.linspace(0.0, 1.0, 201)
    angle = 360.0 * u
    lead_deg = 360.0 * EMG_DELAY_S / PERIOD_S
    assert lead_deg == pytest.approx(21.0)
    s = np.linspace(0.0, 1.0, 51)
    prediction = _bump(360.0 * s, 140.0)
    envelope = _bump(angle, 140.0 - lead_deg)
    plain = compare_curves(u, angle, s, prediction, envelope, envelope)
    assert abs(plain["lag_deg"] - lead_deg) <= 1.8 and plain["r_mean"] < 0.97  # one EMG step: 1.8 deg
    shifted = delayed(envelope, EMG_DELAY_S / PERIOD_S)
    after = compare_curves(u, angle, s, prediction, shifted, shifted)
    assert abs(after["lag_deg"]) <= 1.8 and after["r_mean"] > 0.999
    assert abs(after["emg_mean_peak_deg"] - 140.0) <= 1.8
    # circular: a burst that crosses top dead centre comes out whole on the other side
    wrapped = delayed(_bump(angle, 350.0), 30.0 / 360.0)
    assert np.allclose(wrapped[:-1], _bump(angle, 20.0)[:-1], atol=1e-3) and wrapped[0] == wrapped[-1]
    assert delayed(envelope, 0.0) is not None and np.array_equal(delayed(envelope, 0.0), envelope)


def test_the_comparison_table_has_each_measure_with_and_without_the_delay(tmp_path):
    """A constructed processed trial (70 rpm) whose soleus envelope leads its one simulation's
    predicted soleus activation by the delay, and whose TA channel the processing left out: four
    rows, SOL's activation and excitation at 0 and 50 ms; with no delay the prediction is 21 deg
    late, with it on time; TA is not compared although the model has tibant_r."""
    import json
    import pandas as pd
    from pipelines.study.emg_comparison import EMG_DELAY_S, emg_comparison
    folder = tmp_path / "S01"
    (folder / "emg").mkdir(parents=True)
    u = np.linspace(0.0, 1.0, 201)
    lead_deg = 360.0 * EMG_DELAY_S / PERIOD_S
    env = _bump(360.0 * u, 140.0 - lead_deg)
    pd.DataFrame({"cycle_fraction": u, "time_s": u * PERIOD_S, "crank_angle_rad": 2 * np.pi * u,
                  "SOL_cycle": env, "SOL_mean": env, "SOL_sd": 0.0 * u}).to_csv(folder / "emg" / "S01_t.csv", index=False)
    pd.DataFrame({"time_s": u * PERIOD_S}).to_csv(folder / "S01_t.csv", index=False)
    meta = {"subject": "S01", "emg": {"file": "emg/S01_t.csv", "muscles": {"SOL": "soleus_r", "TA": "tibant_r"},
                                      "left_out": {"TA": {"muscle": "tibant_r", "reasons": ["noise floor"]}},
                                      "cycles": 5, "simulated_cycle": 0}}
    (folder / "S01_t.json").write_text(json.dumps(meta))
    s = np.linspace(0.0, 1.0, 51)
    a = _bump(360.0 * s, 140.0)
    pd.DataFrame({"time_s": s * PERIOD_S, "sol_activation": a, "sol_excitation": a,
                  "df_activation": a, "df_excitation": a}).to_csv(tmp_path / "series.csv", index=False)
    sims = pd.DataFrame([{"sim_id": "x", "trial": "S01_t", "status": "optimal", "muscles": "m",
                          "fibres": "mixed", "cost": "act"}])
    units = [{"unit": "sol", "muscle": "soleus_r", "slot": "pf1", "F0_n": 1.0},
             {"unit": "df", "muscle": "tibant_r", "slot": None, "F0_n": 1.0}]
    table = emg_comparison(sims, {"x": {"series_file": str(tmp_path / "series.csv"), "muscle_units": units}}, tmp_path)
    assert len(table) == 4 and set(table.channel) == {"SOL"}
    assert sorted(zip(table.signal, table.delay_ms)) == [("activation", 0.0), ("activation", 50.0),
                                                          ("excitation", 0.0), ("excitation", 50.0)]
    plain, late = table[table.delay_ms == 0].iloc[0], table[table.delay_ms == 50].iloc[0]
    assert late.delay_deg == pytest.approx(lead_deg) and plain.delay_deg == 0.0
    assert abs(plain.lag_deg - lead_deg) <= 1.8 and abs(late.lag_deg) <= 1.8
    assert late.r_mean > 0.999 > plain.r_mean
    assert plain.predicted_peak_deg == late.predicted_peak_deg  # the prediction itself is not moved


def test_the_late_upstroke_share_of_known_curves():
    """The share of a curve's area above its minimum in the crank's fourth quadrant (270-360 deg):
    a raised-cosine burst inside it gives 1, one in the downstroke 0, and a sinusoid of one period
    that peaks at 315 deg its analytic share."""
    from pipelines.study.emg_comparison import quadrant_share
    angle = np.linspace(0.0, 360.0, 361)
    burst = lambda centre: np.clip(np.cos(np.radians(angle - centre) * 4.0), 0.0, None) * (  # noqa: E731
        np.abs((angle - centre + 180.0) % 360.0 - 180.0) < 22.5)
    assert quadrant_share(angle, burst(315.0)) == pytest.approx(1.0)
    assert quadrant_share(angle, burst(120.0)) == pytest.approx(0.0)
    # 1 + cos(x - 315 deg): the area above its minimum (0) over 270-360 is (90 + 2 sin 45 deg (180/pi)) / 360
    wave = 1.0 + np.cos(np.radians(angle - 315.0))
    expected = (90.0 + 2.0 * math.sin(math.radians(45.0)) * 180.0 / math.pi) / 360.0
    assert quadrant_share(angle, wave) == pytest.approx(expected, rel=2e-3)
