"""Where the virtual lab's markers sit on the leg, and how the cameras see them.

Nominal positions follow anatomical landmarks and cluster placements on the lateral side (the
cameras view the right leg from the right); each cyclist's markers land a few millimetres off
nominal (settings.MARKER_PLACEMENT_SD_M). Pedal markers sit on the pedal, which is welded to the
foot (clipped in), so they are expressed in the foot frame.
"""
from __future__ import annotations

import numpy as np

from model.leg import Poses, points_in_ground
from pipelines.recordings.markersets import MarkerSet
from pipelines.virtual_lab import world
from pipelines.virtual_lab.cohort import Cyclist

SEGMENT_FRAME = {"thigh": "thigh", "shank": "shank", "foot": "foot", "pedal": "foot"}


def nominal_positions(c: Cyclist) -> dict[str, tuple[float, float, float]]:
    """Nominal marker positions (m) in their segment's frame (pedal markers: foot frame)."""
    L_t, L_s, L_f, h_a = c.leg.thigh_length, c.leg.shank_length, c.foot_length, c.ankle_height
    heel_x = -world.ANKLE_FROM_HEEL_FRAC * L_f
    sole = -(h_a + world.SHOE_SOLE_M)
    sx, sy, _ = c.leg.spindle
    half_knee, half_ankle = c.knee_width / 2, c.ankle_width / 2
    return {
        "R_GTR": (0.0, 0.02, 0.08),
        "R_THI1": (0.03, -0.45 * L_t, 0.075),
        "R_THI2": (-0.02, -0.65 * L_t, 0.07),
        "R_LFE": (0.0, -L_t, half_knee),
        "R_FH": (-0.01, -0.06, half_knee),
        "R_SHK1": (0.035, -0.40 * L_s, 0.045),
        "R_SHK2": (0.0, -0.65 * L_s, 0.05),
        "R_LMAL": (0.0, -L_s + 0.005, half_ankle),
        "R_HEEL": (heel_x - 0.01, 0.35 * sole, 0.0),
        "R_DOR": (0.25 * L_f, 0.45 * sole, 0.01),
        "R_MT5": (heel_x + 0.68 * L_f, 0.8 * sole, 0.045),
        "R_TOE": (heel_x + 0.92 * L_f, 0.7 * sole, 0.0),
        "R_PED_LAT": (sx, sy, 0.045),
        "R_PED_MED": (sx, sy, -0.045),
        "R_PED_FRT": (sx + 0.05, sy - 0.005, 0.0),
    }


def place_markers(c: Cyclist, marker_set: MarkerSet, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """This cyclist's marker positions in their segment frames, nominal + placement error.

    Pedal markers are on the rigid pedal: they are placed exactly (no skin)."""
    nominal = nominal_positions(c)
    missing = [m.name for m in marker_set.markers if m.name not in nominal]
    if missing:
        raise ValueError(f"the virtual lab has no placement rule for markers {missing}")
    placed = {}
    for m in marker_set.markers:
        error = 0.0 if m.segment == "pedal" else world.MARKER_PLACEMENT_SD_M * rng.standard_normal(3)
        placed[m.name] = np.asarray(nominal[m.name]) + error
    return placed


def observe(poses: Poses, marker_set: MarkerSet, local: dict[str, np.ndarray],
            rng: np.random.Generator, labels: list[str], gaps: bool) -> np.ndarray:
    """Marker positions (n_frames, n_markers, 3) in m as the cameras record them: exact
    positions plus noise, and (if `gaps`) a few short gaps as NaN."""
    seg = {m.name: SEGMENT_FRAME[m.segment] for m in marker_set.markers}
    xyz = np.stack([points_in_ground(poses, seg[name], local[name]) for name in labels], axis=1)
    xyz = xyz + world.MARKER_NOISE_M * rng.standard_normal(xyz.shape)
    if gaps:
        n = xyz.shape[0]
        for _ in range(world.GAPS_PER_TRIAL):
            j = int(rng.integers(len(labels)))
            length = int(rng.integers(world.GAP_FRAMES[0], world.GAP_FRAMES[1] + 1))
            start = int(rng.integers(10, n - length - 10))  # not at the ends: fillable
            xyz[start:start + length, j] = np.nan
    return xyz
