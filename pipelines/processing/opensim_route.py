"""The OpenSim route: a trial already processed in OpenSim (IK result + external loads + the
cyclist's scaled model) onto the project's leg, written as the C3D route writes its trials.

1. Read and check: the IK result (.mot, degrees), the external loads (.mot: force and point of
   application in ground, applied to the foot) and the scaled model (.osim, which must have
   gasmed_r and tibant_r); both .mot files must cover the same times.
2. Filter coordinates and loads with the pipeline's zero-lag Butterworth (settings.CUTOFF_HZ).
3. Poses with OpenSim: femur, tibia and talus frames in ground at every frame (all the model's
   coordinates as recorded, so pelvis and hip place the femur). The project's thigh is the femur:
   hip translations = femur origin (the hip centre), hip angles = its orientation decomposed as
   Rz(flexion) Rx(adduction) Ry(rotation) (model.leg). Knee and ankle angles are knee_angle_r and
   ankle_angle_r as recorded. The project's knee and ankle offsets are the trial means of the
   tibia origin in the thigh and the talus origin in the shank; the pedal's force acts at the
   point fixed in the foot that reproduces its recorded moment about the ankle best (the
   recorded point of application moves on the foot by centimetres); their spread (the OpenSim joints the project's hinges do not have:
   the walker knee's translations, the oblique ankle axis, subtalar and mtp) is reported.
   Subtalar and mtp: they move the point of application through OpenSim's kinematics as recorded;
   the project's foot is one rigid body (talus + calcaneus + toes at zero subtalar and mtp angles).
4. Segment inertias from the scaled model (pipelines.processing.reference_model reads any model
   of the reference model's layout); nothing is added for shoe or pedal (the loads are measured at
   the pedal-foot interface).
5. Muscle paths: the reference fit scaled by the scaled model's gasmed_r (l0 + l_ts) ratio (the
   scale tool's factor); its difference from the scaled model's own path lengths, as OpenSim
   computes them at the recorded poses, is reported.
6. Crank: a circle fitted to the right pedal's point of application (residual reported), crank
   angle from it; whole cycles from the steady part (settings.STEADY_CADENCE_TOLERANCE); the most
   representative steady cycle is simulated. Cadence and crank torque (both pedals) are measured.
7. Inverse dynamics with the project's Newton-Euler, cross-checked against OpenSim's
   InverseDynamicsTool on the scaled model with the same filtered coordinates and loads.
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from model.muscle_sets import reference_unit
from model.leg import Leg, forward_kinematics, rot
from pipelines.recordings.crank import CrankCircle, crank_torque, cycle_cadence_and_torque, fit_crank_circle
from pipelines.processing import plausibility
from pipelines.processing import pipeline_settings
from pipelines.processing.calibration import SubjectModel
from pipelines.processing.filtering import lowpass
from pipelines.processing.inverse_dynamics import inverse_dynamics
from pipelines.processing.reference_model import load_reference_leg
from pipelines.processing.trial import (TrialError, TrialKinematics, choose_cycle, label_warnings,  # noqa: F401
                                        whole_cycle_bounds)
from pipelines.recordings.opensim_files import Storage, read_storage, write_storage
from pipelines.recordings.checks import Checks
from pipelines.recordings.recording import RecordingError
from pipelines.recordings.subject import Subject, Trial


@dataclass(frozen=True)
class OpenSimTrial:
    """The three files of one trial, read and checked."""

    ik: Storage
    loads: Storage
    model_path: Path
    right: tuple[str, str]            # force and point column prefixes of the right pedal
    left: tuple[str, str] | None
    #: reference-model name -> the name in the cyclist's model, of the study's two muscles and
    #: those of the named muscle sets the model has (`route_muscles`)
    muscles: dict[str, str] = field(default_factory=dict)


@dataclass
class RouteResult:
    model: SubjectModel
    tk: TrialKinematics
    steady: tuple[float, float]       # s, first and last top dead centre of the steady part
    steady_cycles: int
    crank_torque: np.ndarray          # (n,) N m, both pedals (or twice the right one)
    info: dict                        # what the route measured and how well it fit (for meta)
    coordinates: dict[str, np.ndarray]  # filtered model coordinates, rad or m (for the ID check)


# --- reading ------------------------------------------------------------------------------------
def _prefixes(loads: Storage, side: str) -> tuple[str, str] | None:
    for f, p in pipeline_settings.OPENSIM_LOAD_PREFIXES[side]:
        if all(f"{f}{a}" in loads.labels and f"{p}{a}" in loads.labels for a in "XYZ") or \
           all(f"{f}{a}" in loads.labels and f"{p}{a}" in loads.labels for a in "xyz"):
            return f, p
    return None


def _xyz(st: Storage, prefix: str) -> np.ndarray:
    axes = "XYZ" if f"{prefix}X" in st.labels else "xyz"
    return np.stack([st.column(f"{prefix}{a}") for a in axes], 1)


def read_opensim_trial(subject: Subject, trial: Trial) -> OpenSimTrial:
    """The trial's three files, with checks that name the file and say what to do."""
    folder = subject.folder
    ik = read_storage(folder / trial.file, "check 'file' of the trial in the subject file (the "
                      "OpenSim IK result, .mot)")
    if ik.in_degrees is not True:
        raise RecordingError(ik.path, f"the header says inDegrees={ik.header.get('indegrees', '(missing)')}; "
                             "the route reads OpenSim IK results as the IK tool writes them, angles "
                             "in degrees", "export the coordinates again in degrees (inDegrees=yes)")
    loads = read_storage(folder / trial.loads, "check 'loads' of the trial in the subject file "
                         "(the external-loads .mot that OpenSim's inverse dynamics used)")
    # a gap would end in a least-squares failure that names neither the file nor the rows
    Checks().enforce(plausibility.check_missing_values(dict(zip(ik.labels, ik.data.T)), ik.time, str(ik.path)),
                     plausibility.check_missing_values(dict(zip(loads.labels, loads.data.T)), loads.time, str(loads.path)))
    right = _prefixes(loads, "right")
    if right is None:
        raise RecordingError(loads.path, "no right-pedal force and point columns (looked for "
                             + ", ".join(f"{f}X/{p}X" for f, p in pipeline_settings.OPENSIM_LOAD_PREFIXES["right"])
                             + f"; it has {', '.join(loads.labels)})",
                             "name the columns as OpenSim's ExternalForce identifiers expect")
    dt = float(np.mean(np.diff(ik.time)))
    if loads.time[0] > ik.time[0] + dt / 2 or loads.time[-1] < ik.time[-1] - dt / 2:
        raise RecordingError(loads.path, f"its times ({loads.time[0]:.3f} to {loads.time[-1]:.3f} s) "
                             f"do not cover those of {ik.path.name} ({ik.time[0]:.3f} to "
                             f"{ik.time[-1]:.3f} s)", "export the loads of the same trial and time "
                             "range as the IK result")
    model_path = folder / trial.model
    if not model_path.is_file():
        raise RecordingError(model_path, "file not found", "check 'model' of the trial in the subject "
                             "file (the cyclist's scaled OpenSim model, .osim)")
    text = model_path.read_text(errors="replace")
    for muscle in pipeline_settings.OPENSIM_MUSCLES:
        if f'name="{muscle}"' not in text:
            raise RecordingError(model_path, f"the model has no muscle {muscle}; the study's "
                                 f"plantarflexor and dorsiflexor are {' and '.join(pipeline_settings.OPENSIM_MUSCLES)}",
                                 "scale a model that has them (e.g. reference_data/models/"
                                 "LaiUhlrich2022.osim) to the cyclist")
    muscles = route_muscles(text)
    for body in pipeline_settings.OPENSIM_BODIES.values():
        if f'<Body name="{body}"' not in text:
            raise RecordingError(model_path, f"the model has no body {body}",
                                 "use a model of the Rajagopal/LaiUhlrich layout")
    return OpenSimTrial(ik=ik, loads=loads, model_path=model_path, right=right,
                        left=_prefixes(loads, "left"), muscles=muscles)


def route_muscles(model_text: str) -> dict[str, str]:
    """The study's two muscles (pipeline_settings.OPENSIM_MUSCLES) and every muscle of the named muscle sets
    (model.defaults.MUSCLE_SETS) that a cyclist's model has, under its reference name or one of
    its aliases there (a scaled model may rename one: gaslat140_r), reference name -> its name
    in the model."""
    import re
    from model.defaults import MUSCLE_SETS
    available = set(re.findall(r'<\w+Muscle\w* name="([^"]+)"', model_text))
    out = {m: m for m in pipeline_settings.OPENSIM_MUSCLES}
    for s in MUSCLE_SETS.values():
        for m in s.muscles:
            name = s.model_name(m.name, available)
            if name is not None:
                out.setdefault(m.name, name)
    return out


# --- OpenSim's kinematics ------------------------------------------------------------------------
def _load_model(path: Path):
    try:
        import opensim as osim
    except ImportError:
        raise RecordingError(path, "the OpenSim route needs OpenSim's Python package, which is not "
                             "installed here", "pip install -e '.[opensim]' (make setup does)") from None
    osim.Logger.setLevelString("error")
    osim.Logger.removeFileSink()  # no opensim.log beside the recordings or in the working folder
    model = osim.Model(str(path))
    state = model.initSystem()
    return osim, model, state


def _transform(osim, frame, state) -> tuple[np.ndarray, np.ndarray]:
    X = frame.getTransformInGround(state)
    R, p = X.R(), X.p()
    return (np.array([[R.get(i, j) for j in range(3)] for i in range(3)]),
            np.array([p.get(i) for i in range(3)]))


def model_coordinates(ot: OpenSimTrial, model) -> dict[str, np.ndarray]:
    """The model's coordinates as recorded (rad for rotations, m for translations), filtered."""
    cs = model.getCoordinateSet()
    rate = 1.0 / float(np.mean(np.diff(ot.ik.time)))
    out = {}
    for i in range(cs.getSize()):
        c = cs.get(i)
        if c.getName() in ot.ik.labels:
            x = ot.ik.column(c.getName())
            x = np.radians(x) if c.getMotionType() == 1 else x  # 1: rotational
            out[c.getName()] = lowpass(x, rate)
    for name in (pipeline_settings.OPENSIM_KNEE, pipeline_settings.OPENSIM_ANKLE):
        if name not in out:
            raise RecordingError(ot.ik.path, f"no column {name}", "export every coordinate of the model")
    return out


def poses_in_ground(ot: OpenSimTrial, coords: dict[str, np.ndarray], loaded=None) -> dict:
    """Per frame: rotation (n, 3, 3) and origin (n, 3) in ground of femur, tibia, talus and calcn,
    and the two muscles' path lengths (n,), m, all by OpenSim. `loaded`: _load_model of the
    trial's model if the caller has it (its state is moved through the trial's poses)."""
    osim, model, state = loaded or _load_model(ot.model_path)
    cs = model.getCoordinateSet()
    bodies = model.getBodySet()
    names = dict(pipeline_settings.OPENSIM_BODIES)
    muscles = {m: model.getMuscles().get(name) for m, name in (ot.muscles or {m: m for m in pipeline_settings.OPENSIM_MUSCLES}).items()}
    n = len(ot.ik.time)
    out = {k: (np.zeros((n, 3, 3)), np.zeros((n, 3))) for k in names}
    lengths = {m: np.zeros(n) for m in muscles}
    handles = [(cs.get(k), v) for k, v in coords.items()]
    for i in range(n):
        for c, v in handles:
            c.setValue(state, float(v[i]), False)
        model.realizePosition(state)
        for k, b in names.items():
            R, p = _transform(osim, bodies.get(b), state)
            out[k][0][i], out[k][1][i] = R, p
        for m, mus in muscles.items():
            lengths[m][i] = mus.getLength(state)
    return {"frames": out, "lengths": lengths}


def muscle_values(path: Path, loaded=None, names: dict[str, str] | None = None) -> dict[str, dict[str, float]]:
    """F0, l0, l_ts of the route's muscles in a model, as OpenSim reads them, by reference name
    (`names`: reference name -> name in the model, default the study's two; `loaded`:
    _load_model(path) if the caller has it)."""
    _, model, _ = loaded or _load_model(path)
    ms = model.getMuscles()
    names = names or {m: m for m in pipeline_settings.OPENSIM_MUSCLES}
    return {m: {"F0": ms.get(n).getMaxIsometricForce(), "l0": ms.get(n).getOptimalFiberLength(),
                "l_ts": ms.get(n).getTendonSlackLength(), "name_in_model": n} for m, n in names.items()}


def model_anthropometry(path: Path, loaded=None) -> dict[str, float]:
    """Body mass (sum of the bodies, kg) and height (m): acromion height above the lowest foot
    marker in the default (standing) pose over settings.SHOULDER_HEIGHT_FRACTION (`loaded`:
    _load_model(path) if the caller has it, its state still in the default pose)."""
    osim, model, state = loaded or _load_model(path)
    bodies = model.getBodySet()
    mass = sum(bodies.get(i).getMass() for i in range(bodies.getSize()))
    model.realizePosition(state)
    ms = model.getMarkerSet()
    y = {ms.get(i).getName(): ms.get(i).getLocationInGround(state).get(1) for i in range(ms.getSize())}
    shoulders = [y[m] for m in pipeline_settings.SHOULDER_MARKERS if m in y]
    height = ((np.mean(shoulders) - min(y.values())) / pipeline_settings.SHOULDER_HEIGHT_FRACTION
              if shoulders else math.nan)
    return {"mass_kg": float(mass), "height_m": float(height)}


# --- onto the project's leg ----------------------------------------------------------------------
def hip_angles(R: np.ndarray) -> np.ndarray:
    """(flexion, adduction, rotation) (n, 3), rad, with R = Rz(flex) Rx(add) Ry(rot) (model.leg)."""
    add = np.arcsin(np.clip(R[:, 2, 1], -1, 1))
    rot_ = np.arctan2(-R[:, 2, 0], R[:, 2, 2])
    flex = np.arctan2(-R[:, 0, 1], R[:, 1, 1])
    return np.stack([flex, add, rot_], 1)


def _local(R: np.ndarray, origin: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, float]:
    """Mean position of points (n, 3) in the frames (R, origin), and its rms spread, m."""
    loc = np.einsum("nji,nj->ni", R, points - origin)
    mean = loc.mean(0)
    return mean, float(np.sqrt(np.mean(np.sum((loc - mean) ** 2, 1))))


def _skew(v: np.ndarray) -> np.ndarray:
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1), np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], 1)


def moment_point(R: np.ndarray, origin: np.ndarray, point: np.ndarray, force: np.ndarray
                 ) -> tuple[np.ndarray, float]:
    """The point s fixed in the frames (R, origin) at which the force gives the recorded moment
    about the origin best: min sum |(R s) x F - (p - o) x F|^2 (linear least squares), and the
    rms moment error, N m. The recorded point of application moves on the foot (a centre of
    pressure); the project's pedal force acts at one point fixed in the foot."""
    A = -_skew(force) @ R                                   # (R s) x F = -[F]x R s
    b = np.cross(point - origin, force)
    s, *_ = np.linalg.lstsq(A.reshape(-1, 3), b.reshape(-1), rcond=None)
    err = np.einsum("nij,j->ni", A, s) - b
    return s, float(np.sqrt(np.mean(np.sum(err ** 2, 1))))


def project_leg(frames: dict, q_knee: np.ndarray, q_ankle: np.ndarray, point: np.ndarray,
                force: np.ndarray, model_path: Path, fit: np.ndarray
                ) -> tuple[np.ndarray, Leg, dict[str, float]]:
    """The project's 8 coordinates (n, 8) and leg from OpenSim's femur, tibia and talus frames."""
    R_f, o_f = frames["thigh"]
    q = np.zeros((len(q_knee), 8))
    q[:, :3], q[:, 3:6], q[:, 6], q[:, 7] = o_f, hip_angles(R_f), q_knee, q_ankle
    knee, s_knee = _local(R_f, o_f, frames["shank"][1])
    R_s = R_f @ rot("z", -q_knee)
    knee_g = o_f + np.einsum("nij,j->ni", R_f, knee)
    ankle, s_ankle = _local(R_s, knee_g, frames["foot"][1])
    R_a = R_s @ rot("z", q_ankle)
    ankle_g = knee_g + np.einsum("nij,j->ni", R_s, ankle)
    _, s_spindle = _local(R_a[fit], ankle_g[fit], point[fit])
    spindle, moment_rms = moment_point(R_a[fit], ankle_g[fit], point[fit], force[fit])
    ref = load_reference_leg(model_path)
    leg = Leg(knee=tuple(knee), ankle=tuple(ankle), spindle=tuple(spindle), thigh=ref.thigh,
              shank=ref.shank, foot=ref.foot)
    spread = {"knee_centre_spread_m": s_knee, "ankle_centre_spread_m": s_ankle,
              "pedal_point_spread_in_foot_m": s_spindle,
              "pedal_point_moment_rms_nm": moment_rms}
    return q, leg, spread


def steady_part(theta: np.ndarray, t: np.ndarray) -> tuple[list[tuple[float, float]], np.ndarray]:
    """The longest run of consecutive whole cycles whose cadences stay within
    settings.STEADY_CADENCE_TOLERANCE of the run's first; (cycles, cadences in rpm)."""
    cycles = whole_cycle_bounds(theta, t)
    rpm = np.array([60.0 / (b - a) for a, b in cycles])
    best = (0, 0)
    for i in range(len(cycles)):
        j = i
        while j + 1 < len(cycles) and abs(rpm[j + 1] - rpm[i]) <= pipeline_settings.STEADY_CADENCE_TOLERANCE * rpm[i]:
            j += 1
        if j - i + 1 > best[1] - best[0] or (j - i + 1 == best[1] - best[0] and rpm[i] > rpm[best[0]]):
            best = (i, j + 1)
    return cycles[best[0]:best[1]], rpm[best[0]:best[1]]


def _slice(tk: TrialKinematics, sel: np.ndarray) -> TrialKinematics:
    return TrialKinematics(time=tk.time[sel], q=tk.q[sel], qd=tk.qd[sel], qdd=tk.qdd[sel],
                           crank_angle=tk.crank_angle[sel], circle=tk.circle,
                           force_on_foot=tk.force_on_foot[sel], spindle=tk.spindle[sel], Q=tk.Q[sel],
                           marker_rms=tk.marker_rms[sel])


def _turning(point: np.ndarray, where: Path) -> CrankCircle:
    try:
        circle = fit_crank_circle(point)
    except ValueError as exc:
        raise TrialError(f"{where}: {exc}") from None
    revolutions = abs(circle.angle(point)[-1] - circle.angle(point)[0]) / (2 * np.pi)
    if revolutions < 1.0 or not 0.05 < circle.radius < 0.3:
        raise TrialError(f"{where}: the right pedal's point of application does not go round a "
                         f"crank ({revolutions:.2f} revolutions on a circle of {circle.radius * 1000:.0f} mm "
                         f"radius, rms {circle.rms_residual * 1000:.0f} mm off it): the crank does not "
                         "turn. The route needs the pedal's position in ground (not a centre of "
                         "pressure on a fixed plate) over at least one whole revolution")
    return circle


def process_opensim_trial(subject: Subject, trial: Trial, checks: Checks | None = None) -> RouteResult:
    """The route for one trial (module docstring), with every plausibility check of the other
    routes that its data allow (pipelines.processing.plausibility; `checks` applies them:
    Checks(allow) for overrides): missing values, the joint angles' unit, sign and range, the
    pedal's point on the right foot (frame, side), its load, the force's sign and the crank."""
    checks = checks or Checks()
    ot = read_opensim_trial(subject, trial)
    loaded = _load_model(ot.model_path)  # one model for coordinates, muscles, anthropometry, poses
    coords = model_coordinates(ot, loaded[1])
    angles = {"knee_flexion": coords[pipeline_settings.OPENSIM_KNEE], "ankle_dorsiflexion": coords[pipeline_settings.OPENSIM_ANKLE],
              "hip_flexion": coords.get("hip_flexion_r", np.zeros(1))}
    checks.enforce(plausibility.check_joint_angles(angles, str(ot.ik.path), unit="deg"))
    t = ot.ik.time
    rate = 1.0 / float(np.mean(np.diff(t)))
    at = lambda x: np.stack([np.interp(t, ot.loads.time, x[:, i]) for i in range(3)], 1)  # noqa: E731
    force = lowpass(at(_xyz(ot.loads, ot.right[0])), rate)
    point = lowpass(at(_xyz(ot.loads, ot.right[1])), rate)
    where = ot.loads.path
    # from the model's default state, before poses_in_ground moves it through the trial
    mv, anth = muscle_values(ot.model_path, loaded, ot.muscles), model_anthropometry(ot.model_path, loaded)
    pg = poses_in_ground(ot, coords, loaded)
    other = pg["frames"].get("other_foot", (None, None))[1]
    checks.enforce(plausibility.check_pedal_on_the_foot(point, pg["frames"]["foot"][1], other, force, f"{where} with {ot.ik.path.name}"),
                   plausibility.check_pedal_load(force, anth["mass_kg"], str(where)))
    # crank: fit on the whole trial, find the steady part, refit there
    circle = _turning(point, where)
    cycles, _ = steady_part(circle.angle(point), t)
    if not cycles:
        raise TrialError(f"{where}: no whole crank cycle; record at least one full revolution")
    sel = (t >= cycles[0][0] - 1 / rate) & (t <= cycles[-1][1] + 1 / rate)
    circle = fit_crank_circle(point[sel])
    theta = circle.angle(point)
    cycles, rpm = steady_part(theta, t)
    if not cycles:
        raise TrialError(f"{where}: no whole crank cycle in the steady part")
    steady = (cycles[0][0], cycles[-1][1])
    sel = (t >= steady[0] - 2 / rate) & (t <= steady[1] + 2 / rate)
    tau_right = crank_torque(force, point, circle)
    m = plausibility.measure_crank(point[sel], t[sel], plausibility.LAB_AXES["up"], tau_right[sel] / circle.radius, t[sel])
    checks.enforce(
        plausibility.check_power_sign(m, "positive (the pedal's force on the foot drives the crank forward)",
                            "the force looks like the foot's on the pedal; OpenSim's external loads "
                            "are the pedal's force on the foot: flip the force columns' sign", str(where)),
        plausibility.check_crank_radius(m, subject.crank_length, str(where), "the right pedal's points of application")
        if np.isfinite(subject.crank_length)
        else plausibility.check_crank_radius_range(m, str(where)))
    q, leg, spread = project_leg(pg["frames"], coords[pipeline_settings.OPENSIM_KNEE], coords[pipeline_settings.OPENSIM_ANKLE],
                                 point, force, ot.model_path, sel)
    spline = CubicSpline(t, q)
    q, qd, qdd = spline(t), spline(t, 1), spline(t, 2)
    Q = inverse_dynamics(q, qd, qdd, leg, force)
    tk = TrialKinematics(time=t, q=q, qd=qd, qdd=qdd, crank_angle=theta, circle=circle,
                         force_on_foot=force, spindle=forward_kinematics(q, leg).spindle, Q=Q,
                         marker_rms=np.zeros(len(t)))
    torque = tau_right
    if ot.left is not None:
        f_l = lowpass(at(_xyz(ot.loads, ot.left[0])), rate)
        p_l = lowpass(at(_xyz(ot.loads, ot.left[1])), rate)
        c_l = fit_crank_circle(p_l[sel])
        torque = torque + crank_torque(f_l, p_l, c_l)
    else:
        torque = 2 * torque  # bilateral symmetry, as the virtual lab's conditions
    # muscle paths: the reference fit scaled by the scale tool's factor; its difference
    ref = {m: reference_unit(m) for m in mv}
    factors = {m: (v["l0"] + v["l_ts"]) / (ref[m].l0 + ref[m].l_ts) for m, v in mv.items()}
    scale = factors["gasmed_r"]
    from model.muscle_paths import load_paths
    paths = load_paths()
    # the hip joint's flexion as recorded (the paths of muscles across the hip read it), and the
    # pelvis tilt that gives it from the thigh's flexion in ground, on average over the steady part
    hip_joint = coords.get("hip_flexion_r", np.full(len(t), np.nan))
    angles = {"knee_flexion": q[sel, 6], "ankle_dorsiflexion": q[sel, 7], "hip_joint_flexion": hip_joint[sel]}
    path_diff = {m: float(np.sqrt(np.mean((paths[m].scaled(scale).length(angles) - pg["lengths"][m][sel]) ** 2)))
                 for m in mv if m in paths}
    sm = SubjectModel(subject=subject.id, mass=anth["mass_kg"], leg=leg, markers={}, weights={},
                      mtu_scale=float(scale), scale={"mtu_gasmed_r": factors["gasmed_r"],
                                                     "mtu_tibant_r": factors["tibant_r"]},
                      residuals_m=spread)
    info = {"source_files": [str(ot.ik.path), str(ot.loads.path), str(ot.model_path)],
            "height_m": anth["height_m"], "crank_circle_rms_residual_m": circle.rms_residual,
            "crank_torque_from": "both pedals" if ot.left else "twice the right pedal",
            "steady_start_s": steady[0], "steady_end_s": steady[1], "steady_cycles": len(cycles),
            "steady_cadence_rpm": [float(x) for x in rpm],
            "mtu_scale_tibant_r": factors["tibant_r"],
            "mtu_scale_by_muscle": factors,
            "muscle_names_in_model": {m: v["name_in_model"] for m, v in mv.items()},
            "path_rmse_vs_scaled_model_m": path_diff, **spread,
            **({"pelvis_tilt_rad": float(np.mean(q[sel, 3] - hip_joint[sel]))} if np.isfinite(hip_joint).all() else {}),
            "subtalar_range_deg": _range_deg(coords, "subtalar_angle_r", sel),
            "mtp_range_deg": _range_deg(coords, "mtp_angle_r", sel)}
    return RouteResult(model=sm, tk=tk, steady=steady, steady_cycles=len(cycles),
                       crank_torque=torque, info=info, coordinates=coords)


def _range_deg(coords: dict, name: str, sel: np.ndarray) -> list[float] | None:
    if name not in coords:
        return None
    x = np.degrees(coords[name][sel])
    return [float(x.min()), float(x.max())]


def choose_steady_cycle(r: RouteResult, where: str) -> tuple[int, tuple[float, float]]:
    """The most representative whole cycle of the steady part (as the C3D route chooses)."""
    t = r.tk.time
    sel = (t >= r.steady[0] - 1e-3) & (t <= r.steady[1] + 1e-3)
    sel |= np.r_[sel[1:], False] | np.r_[False, sel[:-1]]  # a frame either side of the ends
    return choose_cycle(_slice(r.tk, sel), where)


def measured_condition(r: RouteResult, bounds: tuple[float, float]) -> dict[str, float]:
    """Cadence (rpm, from the cycle's duration) and mean crank torque (N m, over the cycle)."""
    return cycle_cadence_and_torque(r.tk.time, r.crank_torque, bounds)


# --- OpenSim's inverse dynamics on the scaled model, for the cross-check --------------------------
def opensim_id_tool(r: RouteResult, subject: Subject, trial: Trial,
                    bounds: tuple[float, float]) -> dict[str, np.ndarray]:
    """Generalised forces of knee_angle_r and ankle_angle_r (N m) by OpenSim's
    InverseDynamicsTool on the scaled model, from the route's filtered coordinates and loads,
    over `bounds` (s), at the IK's times; with 'time'."""
    import opensim as osim
    osim.Logger.setLevelString("error")
    ot = read_opensim_trial(subject, trial)
    _, model, _ = _load_model(ot.model_path)
    cs = model.getCoordinateSet()
    t = r.tk.time
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        names = list(r.coordinates)
        deg = [np.degrees(r.coordinates[n]) if cs.get(n).getMotionType() == 1 else r.coordinates[n]
               for n in names]
        write_storage(tmp / "q.mot", names, t, np.stack(deg, 1), in_degrees=True)
        fcols, data = [], []
        for side, pre in (("right", ot.right), ("left", ot.left)):
            if pre is None:
                continue
            rate = 1.0 / float(np.mean(np.diff(t)))
            for prefix in pre:
                x = np.stack([np.interp(t, ot.loads.time, c) for c in _xyz(ot.loads, prefix).T], 1)
                data.append(lowpass(x, rate))
                fcols += [f"{side}_{prefix}{a}" for a in "xyz"]
        write_storage(tmp / "loads.mot", fcols, t, np.hstack(data), in_degrees=False)
        el = osim.ExternalLoads()
        el.setDataFileName(str(tmp / "loads.mot"))
        for side, pre, body in (("right", ot.right, "calcn_r"), ("left", ot.left, "calcn_l")):
            if pre is None:
                continue
            ef = osim.ExternalForce()
            ef.setName(f"pedal_{side}")
            ef.set_applied_to_body(body)
            ef.set_force_expressed_in_body("ground")
            ef.set_point_expressed_in_body("ground")
            ef.set_force_identifier(f"{side}_{pre[0]}")
            ef.set_point_identifier(f"{side}_{pre[1]}")
            ef.set_data_source_name(str(tmp / "loads.mot"))
            el.cloneAndAppend(ef)
        el.printToXML(str(tmp / "loads.xml"))
        tool = osim.InverseDynamicsTool()
        tool.setModel(model)
        tool.setCoordinatesFileName(str(tmp / "q.mot"))
        tool.setExternalLoadsFileName(str(tmp / "loads.xml"))
        tool.setLowpassCutoffFrequency(-1)  # already filtered, as the project's
        tool.setStartTime(bounds[0])
        tool.setEndTime(bounds[1])
        tool.setResultsDir(str(tmp))
        tool.setOutputGenForceFileName("id.sto")
        excluded = osim.ArrayStr()
        excluded.append("Muscles")
        tool.setExcludedForces(excluded)
        with _quiet_stdout():
            ok = tool.run()
        if not ok:
            raise RuntimeError(f"{ot.model_path}: OpenSim's InverseDynamicsTool failed")
        st = read_storage(tmp / "id.sto")
    return {"time": st.time, "knee_flexion": st.column(f"{pipeline_settings.OPENSIM_KNEE}_moment"),
            "ankle_dorsiflexion": st.column(f"{pipeline_settings.OPENSIM_ANKLE}_moment")}


@contextmanager
def _quiet_stdout():
    """The tool prints the model's summary on the C level's stdout; keep the pipeline's output
    readable (errors still go to stderr and into the exception)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def id_agreement(r: RouteResult, ref: dict[str, np.ndarray]) -> dict[str, float]:
    """RMSE (N m), largest difference (N m) and r^2 of the project's knee and ankle torques
    against OpenSim's, at OpenSim's times."""
    out = {}
    for j, name in ((6, "knee_flexion"), (7, "ankle_dorsiflexion")):
        ours = np.interp(ref["time"], r.tk.time, r.tk.Q[:, j])
        d = ours - ref[name]
        out[f"{name}_rmse_nm"] = float(np.sqrt(np.mean(d ** 2)))
        out[f"{name}_max_diff_nm"] = float(np.max(np.abs(d)))
        out[f"{name}_r2"] = float(np.corrcoef(ours, ref[name])[0, 1] ** 2)
        out[f"{name}_range_nm"] = [float(ref[name].min()), float(ref[name].max())]
    return out
