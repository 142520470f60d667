"""The EMG channel checks (pipelines/processing/emg_checks.py) on synthetic signals of a known
kind, and on the lab's real channels (reference_data/sit-stand-s01), as they are and made wrong
in one way each."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from pipelines.processing import pipeline_settings as ps
from pipelines.processing.emg_checks import check_emg_channel, left_out_warning
from pipelines.recordings.reference_data import reference_dir
from pipelines.recordings.spike2 import read_spike2

RATE = 2000.0
#: 20 s of a 70 rpm cycle
T = np.arange(int(20 * RATE)) / RATE
SMR = reference_dir() / "sit-stand-s01" / "subject01_standing_10_70.smr.gz"
MUSCLES = ("GMax", "RF", "VL", "BF", "TA", "SOL", "GasM")


def _carrier(seed: int, band: tuple[float, float] = (30.0, 150.0)) -> np.ndarray:
    """Gaussian noise in `band` (surface EMG's power lies mostly at 50-150 Hz), of unit s.d."""
    x = sosfiltfilt(butter(4, band, btype="bandpass", fs=RATE, output="sos"),
                    np.random.default_rng(seed).standard_normal(len(T)))
    return x / x.std()


def _emg_like(seed: int = 0) -> np.ndarray:
    """One burst a crank cycle (70 rpm) on a quiet floor of 5 % of the burst: 1 mV at its peak."""
    phase = 2 * np.pi * 70 / 60 * T
    amplitude = 0.05 + np.clip(np.cos(phase), 0, None) ** 2
    return 1e-3 * amplitude * _carrier(seed)


def test_a_modulated_gaussian_emg_passes():
    c = check_emg_channel(_emg_like(), RATE)
    assert c.ok, c
    assert c.modulation > 5 * ps.EMG_NOISE_MIN_MODULATION and c.median_hz < 120


def test_a_muscle_active_throughout_passes():
    """Unmodulated, but with EMG's spectrum: a tonic muscle, not a noise floor."""
    c = check_emg_channel(1e-3 * _carrier(1), RATE)
    assert c.modulation < ps.EMG_NOISE_MIN_MODULATION and c.ok, c


def test_a_flat_channel_is_flagged_flat():
    """An input at a constant offset, and one on a 16-bit converter's few lowest levels
    (a 152.6 uV step, as the lab's file), are flat."""
    for v in (np.full(len(T), 0.3), np.round(3e-5 * _carrier(2) / 152.6e-6) * 152.6e-6):
        c = check_emg_channel(v, RATE)
        assert c.reasons == ("flat",) and c.levels <= ps.EMG_FLAT_MAX_LEVELS, c


def test_a_clipped_channel_is_flagged_clipped():
    """The EMG-like signal through an amplifier whose rails sit at a quarter of its peak."""
    v = _emg_like()
    rail = 0.25 * np.abs(v).max()
    c = check_emg_channel(np.clip(v, -rail, rail), RATE)
    assert c.reasons == ("clipped",) and c.clipped_fraction > 0.05, c
    assert check_emg_channel(v, RATE).clipped_fraction < 1e-3


@pytest.mark.parametrize("mains_hz", [50.0, 60.0])
def test_a_mains_sinusoid_with_tiny_noise_is_flagged_mains(mains_hz):
    v = 1e-3 * np.sin(2 * np.pi * mains_hz * T + 0.3) + 1e-6 * _carrier(3, (20, 450))
    c = check_emg_channel(v, RATE)
    assert c.reasons == ("mains",) and c.mains_hz == mains_hz and c.mains_fraction > 0.99, c


def test_stationary_noise_is_flagged_a_noise_floor():
    """White noise, at any scale (here 0.1 uV): its envelope's loud level is about 1.4 times its
    quiet one (EMG_NOISE_MIN_MODULATION's 'about 1.5'), its median frequency the band's middle."""
    v = 1e-7 * np.random.default_rng(4).standard_normal(len(T))
    c = check_emg_channel(v, RATE)
    assert c.reasons == ("noise floor",), c
    assert 1.2 < c.modulation < 1.6 and abs(c.median_hz - 235) < 10


def test_the_warning_names_the_file_the_channel_and_what_to_do():
    c = check_emg_channel(np.full(len(T), 0.3), RATE)
    w = left_out_warning("trial.smr", "TA", "tibant_r", c)
    assert w.startswith("trial.smr: EMG channel TA (on tibant_r)") and "left out" in w
    assert "1 distinct values" in w and "check the electrodes, cable and amplifier" in w


# --- the lab's real channels ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def real():
    return read_spike2(SMR)


def test_the_real_channels_as_they_are(real):
    """Six of the seven pass. TA does not: its envelope's loud level is 1.9 times its quiet one
    (the other channels: 32 to 161; white noise: 1.4), its band's median frequency is 251 Hz
    (white noise: 235; the others 34-217), a quarter of that power sits on the 50 Hz lines and 40 %
    of the channel's whole power lies below 5 Hz: no tibialis anterior burst above its noise."""
    checks = {m: check_emg_channel(real[m].values, real[m].rate) for m in MUSCLES}
    for m, c in checks.items():
        print(m, c)
    assert {m for m, c in checks.items() if not c.ok} == {"TA"}
    assert checks["TA"].reasons == ("noise floor",)
    assert all(c.clipped_fraction < 1e-3 and c.mains_fraction < 0.2 for m, c in checks.items() if m != "TA")


def test_real_channels_made_wrong_are_flagged(real):
    """The real soleus through rails at a fifth of its range; the real vastus lateralis replaced
    by 50 Hz hum at its RMS on the file's own converter steps."""
    sol = real["SOL"].values
    lo, hi = np.percentile(sol, [40, 60])
    assert check_emg_channel(np.clip(sol, lo, hi), RATE).reasons == ("clipped",)
    vl = real["VL"].values
    t = np.arange(len(vl)) / real["VL"].rate
    step = 10.0 / 65536  # the file's converter step, V
    hum = np.round(np.sqrt(2) * vl.std() * np.sin(2 * np.pi * 50 * t) / step) * step
    assert check_emg_channel(hum + 0.5 * step * (np.arange(len(t)) % 2), RATE).reasons == ("mains",)
