"""Does an EMG channel carry a muscle's signal? Checked before its envelope is compared with
anything, since a channel without one still gives an envelope, and a noise's envelope divided by
its own peak looks like a muscle's.

Four ways a channel carries no muscle's signal, each a measure of the channel against itself
(the file's EMG is at an amplifier's output whose gain it does not state), with its threshold in
pipelines/processing/pipeline_settings.py:
- flat: a lead or cable off, an input shorted: the channel takes only a few distinct values;
- clipped: a saturated amplifier: a substantial part of the record sits at its extremes;
- mains: hum only: most of the band's power lies on the 50 or 60 Hz lines and their harmonics;
- noise floor: an electrode off the muscle, or on a silent one: the envelope never rises above
  its quiet level, and the spectrum is white rather than EMG's (a muscle active throughout keeps
  EMG's spectrum, and passes).
A channel flagged is named in a warning with its file and what to do, and left out of the
comparison (pipelines.processing.process records it in the trial's metadata)."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import welch

from pipelines.processing import pipeline_settings
from pipelines.processing.emg import emg_envelope

#: what each reason means, and what to do about it
REMEDIES = {
    "flat": "a lead or cable off, or the input shorted: check the electrodes, cable and amplifier",
    "clipped": "the amplifier saturated: record again with a lower gain",
    "mains": "mains hum, not a muscle: check the electrodes' contact and the reference electrode",
    "noise floor": "no muscle's signal above the amplifier's noise: check the electrode's placement "
                   "and contact",
}


@dataclass(frozen=True)
class ChannelCheck:
    """A channel's check values and the reasons it carries no muscle's signal (none: it does).
    Measures a flat channel has no use for are NaN."""

    levels: int              # distinct values over the record
    clipped_fraction: float  # of the samples, held at the record's maximum or minimum
    mains_fraction: float    # of the band's power, on the lines of the worse mains frequency
    mains_hz: float          # that frequency
    modulation: float        # the envelope's loud over quiet level (EMG_MODULATION_PERCENTILES)
    median_hz: float         # the band's power spectrum's median frequency
    reasons: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.reasons

    def as_dict(self) -> dict:
        return {**asdict(self), "reasons": list(self.reasons)}


def _held(mask: np.ndarray, least: int) -> np.ndarray:
    """Where `mask` holds for at least `least` samples in a row."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    held = np.zeros(len(mask), bool)
    for start, end in zip(edges[::2], edges[1::2]):
        held[start:end] = end - start >= least
    return held


def clipped_fraction(v: np.ndarray, rate: float, tolerance: float = pipeline_settings.EMG_CLIP_TOLERANCE,
                     hold_s: float = pipeline_settings.EMG_CLIP_MIN_HOLD_S) -> float:
    """The fraction of the samples held within `tolerance` of the range of either extreme for at
    least `hold_s` seconds in a row."""
    lo, hi = float(v.min()), float(v.max())
    near, least = tolerance * (hi - lo), max(2, int(np.ceil(hold_s * rate)))
    return float(np.mean(_held(v <= lo + near, least) | _held(v >= hi - near, least)))


def band_spectrum(v: np.ndarray, rate: float, band: tuple[float, float] = pipeline_settings.EMG_BAND_HZ):
    """Welch's power spectrum of `v` (mean removed) inside `band`: (frequencies Hz, powers)."""
    n = int(round(pipeline_settings.EMG_SPECTRUM_SEGMENT_S * rate))
    f, p = welch(v - v.mean(), fs=rate, nperseg=min(n, len(v)))
    inside = (f >= band[0]) & (f <= band[1])
    return f[inside], p[inside]


def mains_fraction(f: np.ndarray, p: np.ndarray, mains_hz: float,
                   half_width: float = pipeline_settings.EMG_MAINS_LINE_HALF_WIDTH_HZ) -> float:
    """The fraction of the power `p` at frequencies `f` that lies within `half_width` of a
    harmonic of `mains_hz`."""
    harmonic = np.round(f / mains_hz)
    on_line = (harmonic >= 1) & (np.abs(f - harmonic * mains_hz) <= half_width)
    return float(p[on_line].sum() / p.sum())


def median_frequency(f: np.ndarray, p: np.ndarray) -> float:
    """The frequency below which half of the power `p` lies."""
    c = np.cumsum(p)
    return float(f[int(np.searchsorted(c, c[-1] / 2))])


def modulation(v: np.ndarray, rate: float) -> float:
    """The envelope's high percentile over its low one (EMG_MODULATION_PERCENTILES): how far a
    burst rises above the channel's quiet level. Infinite when the quiet level is not positive."""
    lo, hi = np.percentile(emg_envelope(v, rate), pipeline_settings.EMG_MODULATION_PERCENTILES)
    return float(hi / lo) if lo > 0 else float("inf")


def check_emg_channel(values: np.ndarray, rate: float) -> ChannelCheck:
    """The check values of one raw EMG channel sampled at `rate` Hz, and the reasons it carries
    no muscle's signal (see the module). Raises ValueError when the band does not fit the rate."""
    v = np.asarray(values, float)
    levels = int(len(np.unique(v)))
    if levels <= pipeline_settings.EMG_FLAT_MAX_LEVELS:
        nan = float("nan")
        return ChannelCheck(levels, nan, nan, nan, nan, nan, ("flat",))
    clipped = clipped_fraction(v, rate)
    f, p = band_spectrum(v, rate)
    mains = {hz: mains_fraction(f, p, hz) for hz in pipeline_settings.EMG_MAINS_HZ}
    hz = max(mains, key=mains.get)
    mod, median = modulation(v, rate), median_frequency(f, p)
    reasons = tuple(r for r, bad in (
        ("clipped", clipped > pipeline_settings.EMG_CLIP_MAX_FRACTION),
        ("mains", mains[hz] > pipeline_settings.EMG_MAINS_MAX_FRACTION),
        ("noise floor", mod < pipeline_settings.EMG_NOISE_MIN_MODULATION and median > pipeline_settings.EMG_NOISE_MIN_MEDIAN_HZ)) if bad)
    return ChannelCheck(levels, clipped, mains[hz], hz, mod, median, reasons)


def why_left_out(check: ChannelCheck) -> str:
    """Each reason with the value that gave it and its bound."""
    said = {
        "flat": f"flat: {check.levels} distinct values over the record (at most {pipeline_settings.EMG_FLAT_MAX_LEVELS})",
        "clipped": f"clipped: {100 * check.clipped_fraction:.1f} % of the samples at its extremes "
                   f"(more than {100 * pipeline_settings.EMG_CLIP_MAX_FRACTION:g} %)",
        "mains": f"mains hum: {100 * check.mains_fraction:.0f} % of its {pipeline_settings.EMG_BAND_HZ[0]:g}-"
                 f"{pipeline_settings.EMG_BAND_HZ[1]:g} Hz power on the {check.mains_hz:g} Hz lines (more than "
                 f"{100 * pipeline_settings.EMG_MAINS_MAX_FRACTION:g} %)",
        "noise floor": f"a noise floor: its envelope's loud level {check.modulation:.2f} times its quiet "
                       f"one (under {pipeline_settings.EMG_NOISE_MIN_MODULATION:g}) and a white spectrum (median "
                       f"{check.median_hz:.0f} Hz, over {pipeline_settings.EMG_NOISE_MIN_MEDIAN_HZ:g} Hz)",
    }
    return "; ".join(f"{said[r]}: {REMEDIES[r]}" for r in check.reasons)


def left_out_warning(path: str, channel: str, muscle: str, check: ChannelCheck) -> str:
    """The warning naming the file and channel, why it is left out, and what to do."""
    return (f"{path}: EMG channel {channel} (on {muscle}) carries no muscle's signal, so it is left out "
            f"of the comparison with the model: {why_left_out(check)}")


def screen_channels(emg: dict, muscles: dict[str, str], path: str) -> tuple[dict, dict, dict]:
    """Each of a trial's EMG channels (`emg`: name -> Spike2Channel; `muscles`: name -> the model's
    muscle it is on) checked: (the channels that carry a muscle's signal, {channel left out:
    its muscle, reasons, why and warning}, {channel: its check values}) for the trial's metadata."""
    checks = {c: check_emg_channel(ch.values, ch.rate) for c, ch in emg.items()}
    left_out = {c: {"muscle": muscles[c], "reasons": list(k.reasons), "why": why_left_out(k),
                    "warning": left_out_warning(path, c, muscles[c], k)} for c, k in checks.items() if not k.ok}
    kept = {c: ch for c, ch in emg.items() if c not in left_out}
    return kept, left_out, {c: k.as_dict() for c, k in checks.items()}
