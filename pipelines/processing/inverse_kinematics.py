"""Inverse kinematics: the 8 coordinates that best place the model's markers on the recorded
ones, frame by frame, by weighted least squares (Gauss-Newton on all frames at once, started from
the cluster poses; Lu & O'Connor 1999 call this global optimisation)."""
from __future__ import annotations

import numpy as np

from model.leg import COORDINATES, SEGMENT_COORDINATES, forward_kinematics, joint_axes, points_in_ground
from pipelines.processing import pipeline_settings
from pipelines.processing.calibration import SubjectModel
from pipelines.processing.rigid import fit_poses
from pipelines.recordings import Recording


def _initial_guess(model: SubjectModel, rec: Recording) -> np.ndarray:
    R, o = {}, {}
    for seg in ("thigh", "shank", "foot"):
        names = [n for n, (s, _) in model.markers.items() if s == seg]
        local = np.stack([model.markers[n][1] for n in names])
        R[seg], o[seg] = fit_poses(local, np.stack([rec.marker(n) for n in names], axis=1))
    q = np.zeros((rec.n_frames, len(COORDINATES)))
    Rt = R["thigh"]
    q[:, :3] = o["thigh"]
    q[:, 4] = np.arcsin(np.clip(Rt[:, 2, 1], -1, 1))          # R = Rz(f) Rx(a) Ry(r)
    q[:, 3] = np.arctan2(-Rt[:, 0, 1], Rt[:, 1, 1])
    q[:, 5] = np.arctan2(-Rt[:, 2, 0], Rt[:, 2, 2])
    rel_knee = np.swapaxes(Rt, 1, 2) @ R["shank"]             # Rz(-knee)
    q[:, 6] = -np.arctan2(rel_knee[:, 1, 0], rel_knee[:, 0, 0])
    rel_ankle = np.swapaxes(R["shank"], 1, 2) @ R["foot"]     # Rz(ankle)
    q[:, 7] = np.arctan2(rel_ankle[:, 1, 0], rel_ankle[:, 0, 0])
    return q


def _weighted_jacobian(axes: list, pts: np.ndarray, sw: np.ndarray, unmoved: list[np.ndarray]) -> np.ndarray:
    """d(marker position)/dq times the markers' sqrt(weight) sw (n, m, 1): (n, m, 3, 8),
    C-ordered. Coordinate j moves a marker along its translation axis, or by axis x (marker -
    pivot) for a rotation, unless the marker is on a segment above it (`unmoved[j]`: zero).
    Built one coordinate at a time in a block of its own (contiguous writes), then transposed
    once: the same products as marker by marker, so the same numbers."""
    n, m, _ = pts.shape
    Jt = np.empty((len(axes), n, m, 3))
    for j, (pivot, axis) in enumerate(axes):
        Jt[j] = axis[:, None] if pivot is None else np.cross(axis[:, None], pts - pivot[:, None])
        Jt[j][:, unmoved[j]] = 0.0
        Jt[j] *= sw
    return np.moveaxis(Jt, 0, -1).copy()


def inverse_kinematics(model: SubjectModel, rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates q (n_frames, 8) and the RMS marker error per frame (m), for a recording
    whose markers are gap-filled (a marker still missing in a frame gets no weight there)."""
    names = list(model.markers)
    seg = [model.markers[n][0] for n in names]
    local = [np.asarray(model.markers[n][1]) for n in names]
    observed = np.stack([rec.marker(n) for n in names], axis=1)        # (n, m, 3)
    w = np.array([model.weights[n] for n in names])[None, :] * np.isfinite(observed).all(-1)
    observed = np.nan_to_num(observed)
    sw = np.sqrt(w)[..., None]
    q = _initial_guess(model, rec)
    n_coord = len(COORDINATES)
    unmoved = [np.flatnonzero([SEGMENT_COORDINATES[s] <= j for s in seg]) for j in range(n_coord)]
    for _ in range(pipeline_settings.IK_MAX_ITER):
        poses = forward_kinematics(q, model.leg)
        axes = joint_axes(q, poses)
        pts = np.stack([points_in_ground(poses, s, l) for s, l in zip(seg, local)], axis=1)
        r = (pts - observed) * sw                                         # (n, m, 3)
        J = _weighted_jacobian(axes, pts, sw, unmoved)
        Jf = J.reshape(q.shape[0], -1, n_coord)
        step = np.linalg.solve(np.einsum("nki,nkj->nij", Jf, Jf),
                               np.einsum("nki,nk->ni", Jf, r.reshape(q.shape[0], -1))[..., None])[..., 0]
        q -= step
        if np.max(np.abs(step)) < pipeline_settings.IK_TOL_RAD:
            break
    poses = forward_kinematics(q, model.leg)
    pts = np.stack([points_in_ground(poses, s, l) for s, l in zip(seg, local)], axis=1)
    err = np.sqrt(np.sum(w[..., None] * (pts - observed) ** 2, axis=(1, 2)) / np.maximum(w.sum(1), 1e-12))
    return q, err


def marker_errors(model: SubjectModel, rec: Recording, q: np.ndarray) -> dict[str, np.ndarray]:
    """Distance (m) of each recorded marker from the model's at coordinates q, per frame (NaN
    where the marker is missing): for the residual check, which names the worst marker."""
    poses = forward_kinematics(q, model.leg)
    return {n: np.linalg.norm(points_in_ground(poses, s, np.asarray(l)) - rec.marker(n), axis=-1)
            for n, (s, l) in model.markers.items()}
