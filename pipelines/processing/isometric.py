"""The simulated isometric ramp (study 2.5) as a processed trial of the pedalling form.

Knee straight and ankle neutral (every coordinate at the neutral pose of the static trial),
all velocities zero, for 1.5 s. An external force pushes the ball of the foot up (vertical, at
the spindle centre, as a footplate under the forefoot would), F(t) = F_peak sin^2(pi t / T):
a smooth ramp up and down. F_peak is chosen so that, without gravity, holding the posture needs
a plantarflexor tendon force of 80 % of the two fibres' combined F0:
F_peak * x_spindle = 0.8 F0 |r_ankle(0, 0)| (x_spindle: the spindle's lever arm about the
ankle axis, r_ankle: the plantarflexor's moment arm at the posture).
"""
from __future__ import annotations

import numpy as np

from model.defaults import GASMED
from model.leg import COORDINATES, forward_kinematics
from model.muscle_paths import load_paths
from pipelines.processing import pipeline_settings
from pipelines.processing.calibration import SubjectModel
from pipelines.processing.inverse_dynamics import inverse_dynamics
from pipelines.processing.trial import TrialKinematics


def isometric_peak_force(model: SubjectModel) -> float:
    path = load_paths()["gasmed_r"].scaled(model.mtu_scale)
    r = abs(path.moment_arm("ankle_dorsiflexion", {"knee_flexion": pipeline_settings.ISOMETRIC_KNEE,
                                                   "ankle_dorsiflexion": pipeline_settings.ISOMETRIC_ANKLE}))
    return pipeline_settings.ISOMETRIC_PEAK_FRACTION * GASMED.F0 * r / model.leg.spindle[0]


def isometric_trial(model: SubjectModel, hip_position: np.ndarray, nodes: int = pipeline_settings.NODES) -> TrialKinematics:
    """At nodes + 1 times over the task; hip held where it was in the static trial."""
    t = np.linspace(0.0, pipeline_settings.ISOMETRIC_DURATION_S, nodes + 1)
    q = np.zeros((t.size, len(COORDINATES)))
    q[:, :3] = hip_position
    q[:, 6], q[:, 7] = pipeline_settings.ISOMETRIC_KNEE, pipeline_settings.ISOMETRIC_ANKLE
    zero = np.zeros_like(q)
    force = np.zeros((t.size, 3))
    force[:, 1] = isometric_peak_force(model) * np.sin(np.pi * t / pipeline_settings.ISOMETRIC_DURATION_S) ** 2
    Q = inverse_dynamics(q, zero, zero, model.leg, force)
    from pipelines.recordings.crank import CrankCircle
    no_crank = CrankCircle(centre=np.full(3, np.nan), radius=0.0, up=np.array([0, 1.0, 0]),
                           forward=np.array([1.0, 0, 0]), rms_residual=0.0)
    return TrialKinematics(time=t, q=q, qd=zero, qdd=zero, crank_angle=np.zeros_like(t),
                           circle=no_crank, force_on_foot=force,
                           spindle=forward_kinematics(q, model.leg).spindle, Q=Q,
                           marker_rms=np.zeros_like(t))
