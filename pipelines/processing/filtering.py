"""Gap filling and zero-lag low-pass filtering of marker and force signals."""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, sosfiltfilt

from pipelines.processing import pipeline_settings
from pipelines.recordings.recording import nan_runs


def fill_gaps(x: np.ndarray, support: int = pipeline_settings.GAP_SPLINE_SUPPORT) -> np.ndarray:
    """Fill NaN runs of a (n,) or (n, k) signal column by column with a cubic spline through
    `support` samples on each side (validation has already refused gaps too long to fill).
    A gap touching either end of the trial cannot be bridged and stays NaN."""
    x = np.array(x, dtype=float, copy=True)
    cols = x.reshape(x.shape[0], -1)
    t = np.arange(x.shape[0])
    for j in range(cols.shape[1]):
        for start, length in nan_runs(np.isnan(cols[:, j])):
            lo, hi = start - support, start + length + support
            if start == 0 or start + length == len(t):
                continue
            idx = np.r_[max(lo, 0):start, start + length:min(hi, len(t))]
            idx = idx[np.isfinite(cols[idx, j])]
            if idx.size < 4:
                continue
            cols[start:start + length, j] = CubicSpline(idx, cols[idx, j])(t[start:start + length])
    return cols.reshape(x.shape)


def lowpass(x: np.ndarray, rate: float, cutoff: float = pipeline_settings.CUTOFF_HZ,
            order: int = pipeline_settings.BUTTERWORTH_ORDER) -> np.ndarray:
    """Zero-lag Butterworth low-pass along axis 0 (forward and backward, so the response is of
    order 2 x `order`, with the -3 dB point moved a little below `cutoff`)."""
    sos = butter(order, cutoff, btype="low", fs=rate, output="sos")
    return sosfiltfilt(sos, x, axis=0)
