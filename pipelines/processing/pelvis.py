"""The pelvis's tilt over a trial, from its markers, for the paths of the muscles that cross the
hip (model.ocp.hip_joint_angles: the hip joint's flexion is the thigh's less the pelvis's tilt).

The tilt is the pelvis cluster's rotation about the ground's z axis (the leg's mediolateral axis,
model.leg) from its pose in the static trial, where the cyclist stands upright: that pose is taken
as OpenSim's zero pelvis tilt, as the thigh's is taken as zero hip flexion. The sign is the
thigh's: rotating the pelvis's front (the anterior iliac spines) upward is positive, OpenSim's
pelvis_tilt. A recording whose marker set has no pelvis has no tilt here
(model.defaults.SEATED_PELVIS_TILT serves for it)."""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from pipelines.processing.rigid import fit_poses
from pipelines.recordings import Recording
from pipelines.recordings.markersets import MarkerSet


def pelvis_tilt(static: Recording, trial: Recording, ms: MarkerSet) -> np.ndarray | None:
    """The pelvis's tilt (rad) at each of the trial's marker frames, both recordings in the
    model's ground frame and gap-filled; None when the marker set has no pelvis."""
    names = [m.name for m in ms.markers if m.segment == "pelvis"]
    if not names:
        return None
    local = np.stack([np.nanmean(static.marker(n), axis=0) for n in names])
    R, _ = fit_poses(local, np.stack([trial.marker(n) for n in names], axis=1))
    # R = Rz(tilt) Rx(.) Ry(.) as the thigh's angles (model.leg): tilt from R's first column
    return np.arctan2(R[:, 1, 0], R[:, 0, 0])


def pelvis_columns(static: Recording, trial: Recording, ms: MarkerSet, t_grid: np.ndarray) -> dict[str, np.ndarray]:
    """The grid's column pelvis_tilt_rad at marker-clock times `t_grid` (a cubic spline through
    the frames, as the grid's other coordinates), or none."""
    tilt = pelvis_tilt(static, trial, ms)
    if tilt is None:
        return {}
    ok = np.isfinite(tilt)
    return {"pelvis_tilt_rad": CubicSpline(trial.marker_time[ok], np.unwrap(tilt[ok]))(t_grid)}
