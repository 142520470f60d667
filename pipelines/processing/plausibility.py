"""Plausibility at the edge: is a readable recording physically what it claims to be?

A file can be read and still be wrong: markers in metres under a "mm" header, forces in kN or
with the wrong sign, a lab whose vertical is z, left-leg data, the 100 rpm trial under the 60 rpm
name, a static trial that moves, a crank that never turns. Each check here is a small pure
function of measured numbers that returns a `Finding` (or None when all is well): the measured
value, the expected range and what to do, with the file named. Measurements that need a
recording (`measure_crank`, `lab_up_from_static`, ...) are separate functions, so another input
route (e.g. OpenSim-processed kinematics) can measure its own way and reuse the checks.

`Checks.enforce` turns a finding into an error (`Implausible`), or, for the checks a user may
override on purpose (`OVERRIDABLE`, `--allow CHECK`), into a recorded warning that the report
lists. Thresholds, with their reasons: pipelines/processing/pipeline_settings.py. Catalogue of faults and
what the user sees: docs/bad-input.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from pipelines.processing import pipeline_settings
# how a failed check is reported and applied, shared with the readers of recordings
from pipelines.recordings.checks import OVERRIDABLE, Checks, Finding, Implausible  # noqa: F401
from pipelines.recordings.checks import check_duplicate_labels  # noqa: F401

#: the lab's axes the pipeline works in (ISB / OpenSim): x forward, y up, z lateral (right)
LAB_AXES = {"forward": np.array([1.0, 0.0, 0.0]), "up": np.array([0.0, 1.0, 0.0]),
            "lateral": np.array([0.0, 0.0, 1.0])}
AXIS_NAMES = ("x", "y", "z")


def _fmt_mm(x_m: float) -> str:
    return f"{1000 * x_m:.4g} mm"


def _unit_hint(ratio: float) -> str:
    """What a length ratio (measured / expected) says about the unit."""
    for factor, hint in ((1000.0, "mm values under an 'm' header"), (1e-3, "m values under an 'mm' header"),
                         (10.0, "mm values under a 'cm' header"), (0.1, "cm values under an 'mm' header"),
                         (100.0, "cm values under an 'm' header"), (0.01, "m values under a 'cm' header"),
                         (25.4, "mm values read as inches"), (1 / 25.4, "inch values under an 'mm' header")):
        if abs(math.log(ratio / factor)) < math.log(1.5):
            big = factor if factor > 1 else 1 / factor
            return f"the markers look about {big:.3g} times too {'large' if ratio > 1 else 'small'}: {hint}?"
    return ""


# --- subject file ---------------------------------------------------------------------------------

def check_subject_ranges(values: dict[str, float], where: str) -> list[Finding]:
    """Each subject value (SI) inside its physiological envelope (settings.SUBJECT_RANGES)."""
    out = []
    for name, (lo, hi, unit) in pipeline_settings.SUBJECT_RANGES.items():
        v = values.get(name)
        if v is None:
            continue
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
            out.append(Finding("subject-range", where, f"{name} is {v!r} {unit}",
                               f"{lo:g}-{hi:g} {unit}", f"correct {name} in the subject file "
                               "(units there: height_cm, mass_kg, *_mm)"))
    return out


# --- static trial ---------------------------------------------------------------------------------

def check_static_still(markers: np.ndarray, labels: Sequence[str], where: str) -> Finding | None:
    """The static trial is quiet standing: no marker's position varies by more than
    STATIC_MAX_SD_M (standard deviation over the trial)."""
    sd = np.sqrt(np.nansum(np.nanvar(markers, axis=0), axis=-1))   # (n_markers,)
    i = int(np.nanargmax(sd))
    if sd[i] <= pipeline_settings.STATIC_MAX_SD_M:
        return None
    return Finding("static-moves", where, f"marker {labels[i]} moves by {_fmt_mm(sd[i])} (s.d.) in the "
                   "static trial", f"at most {_fmt_mm(pipeline_settings.STATIC_MAX_SD_M)} (standing still)",
                   "list the static calibration trial (standing, neutral pose) as type 'static', "
                   "not a pedalling or walking trial")


def lab_up_from_static(static_markers: np.ndarray, upper: Sequence[int], lower: Sequence[int]) -> np.ndarray:
    """Unit vector from the foot's markers to the thigh's in the static trial (standing): the
    lab's vertical as the recording has it."""
    mean = np.nanmean(static_markers, axis=0)
    v = np.nanmean(mean[list(upper)], axis=0) - np.nanmean(mean[list(lower)], axis=0)
    return v / np.linalg.norm(v)


def check_static_size(static_markers: np.ndarray, upper: Sequence[int], lower: Sequence[int],
                      height: float, where: str) -> Finding | None:
    """Marker units of the static trial: the distance from the foot's markers to the thigh's,
    standing, is a fraction of the stature (STATIC_LEG_FRACTION_RANGE)."""
    mean = np.nanmean(static_markers, axis=0)
    d = float(np.linalg.norm(np.nanmean(mean[list(upper)], axis=0) - np.nanmean(mean[list(lower)], axis=0)))
    lo, hi = pipeline_settings.STATIC_LEG_FRACTION_RANGE
    if lo <= d / height <= hi:
        return None
    hint = _unit_hint(d / (height * (lo + hi) / 2))
    return Finding("marker-units", where, f"the foot and thigh markers stand {_fmt_mm(d)} apart in the "
                   f"static trial, {d / height:.3g} of the stature ({height:.3g} m)",
                   f"{lo:g}-{hi:g} of the stature",
                   (hint + " Fix the file's POINT:UNITS (TRC: Units)") if hint else
                   "check height_cm in the subject file and the static trial's units")


def check_static_scale(static_d: np.ndarray, trial_d: np.ndarray, where: str) -> Finding | None:
    """Distances between markers of one segment (rigid clusters) agree in the static trial and
    the pedalling trials (median over them): the same units and the same markers."""
    ok = np.isfinite(static_d) & np.isfinite(trial_d) & (trial_d > 0)
    if not ok.any():
        return None
    ratio = float(np.median(static_d[ok] / trial_d[ok]))
    if abs(ratio - 1) <= pipeline_settings.STATIC_SCALE_TOLERANCE:
        return None
    return Finding("static-scale", where, f"distances between a segment's markers are {ratio:.3g} "
                   "times those of the pedalling trials", f"1 +/- {pipeline_settings.STATIC_SCALE_TOLERANCE:g}",
                   "the static trial is in another unit or of another cyclist; check its "
                   "POINT:UNITS (or TRC Units) and that it is this cyclist's")


def check_clusters_rigid(static_d: np.ndarray, trial_d: np.ndarray, pairs: Sequence[tuple[str, str]],
                         where: str) -> Finding | None:
    """Each pair of a segment's markers keeps its static-trial distance in a pedalling trial
    (within CLUSTER_MAX_DISTANCE_CHANGE_M): otherwise two labels are swapped or a marker moved."""
    dev = np.abs(trial_d - static_d)
    if not np.isfinite(dev).any() or np.nanmax(dev) <= pipeline_settings.CLUSTER_MAX_DISTANCE_CHANGE_M:
        return None
    bad = [pairs[i] for i in np.flatnonzero(dev > pipeline_settings.CLUSTER_MAX_DISTANCE_CHANGE_M)]
    names = [n for pair in bad for n in pair]
    most = max(names.count(n) for n in names)
    worst = " and ".join(sorted({n for n in names if names.count(n) == most}))
    i = int(np.nanargmax(dev))
    return Finding("marker-labels", where, f"markers {pairs[i][0]} and {pairs[i][1]} are "
                   f"{_fmt_mm(trial_d[i])} apart, {_fmt_mm(static_d[i])} in the static trial "
                   f"(the pairs that changed most often involve {worst})",
                   f"the same within {_fmt_mm(pipeline_settings.CLUSTER_MAX_DISTANCE_CHANGE_M)} (markers on one segment)",
                   f"check the label of {worst} in this trial (swapped?) and that no marker came loose")


# --- the crank ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CrankMeasurement:
    """What the spindle markers and the pedal forces say about a pedalling trial (SI)."""

    span_m: float            # largest extent of the spindle's path
    radius_m: float          # fitted crank radius
    circle_residual: float   # RMS distance from the circle / radius
    revolutions: float       # crank revolutions over the trial
    cadence_rpm: float       # mean cadence over the whole revolutions
    normal: np.ndarray       # unit normal of the crank plane
    forward: np.ndarray      # direction of the spindle at the top of the circle
    mean_torque_nm: float    # recorded leg's mean crank torque (normal force x radius)
    mean_power_w: float      # recorded leg's mean crank power


def measure_crank(spindle: np.ndarray, t: np.ndarray, up: np.ndarray,
                  f_normal: np.ndarray | None = None, t_force: np.ndarray | None = None) -> CrankMeasurement:
    """Measure the crank from spindle positions (n, 3) at times t, with the lab's vertical `up`
    (found from the static trial), and optionally the normal pedal force at times t_force."""
    from pipelines.recordings.crank import fit_crank_circle
    ok = np.isfinite(spindle).all(axis=1)
    p, tt = spindle[ok], t[ok]
    span = float(np.max(np.ptp(p, axis=0))) if len(p) else 0.0
    nan = float("nan")
    try:
        circle = fit_crank_circle(p, up=up)
    except (ValueError, np.linalg.LinAlgError, FloatingPointError):
        return CrankMeasurement(span, nan, nan, 0.0, nan, np.full(3, nan), np.full(3, nan), nan, nan)
    theta = circle.angle(p)
    revs = float((theta[-1] - theta[0]) / (2 * np.pi))
    k = np.floor((theta - theta[0]) / (2 * np.pi))
    whole = k < np.floor(revs) if revs >= 1 else np.ones_like(k, bool)
    dur = tt[whole][-1] - tt[whole][0] if whole.sum() > 1 else nan
    cadence = float((theta[whole][-1] - theta[whole][0]) / dur * 60 / (2 * np.pi)) if whole.sum() > 1 else nan
    torque = power = nan
    if f_normal is not None and t_force is not None and whole.sum() > 1:
        sel = (t_force >= tt[whole][0]) & (t_force <= tt[whole][-1])
        omega = np.gradient(theta, tt)
        tau = f_normal[sel] * circle.radius
        torque = float(np.mean(tau))
        power = float(np.mean(tau * np.interp(t_force[sel], tt, omega)))
    normal = np.cross(circle.forward, circle.up)
    return CrankMeasurement(span, circle.radius, circle.rms_residual / circle.radius, revs, cadence,
                            normal, circle.forward, torque, power)


def check_crank_turns(m: CrankMeasurement, where: str) -> Finding | None:
    """The spindle goes round: its path is a circle (in whatever unit it is in) and makes at
    least MIN_REVOLUTIONS forward turns."""
    if not m.circle_residual <= pipeline_settings.CRANK_MAX_CIRCLE_RESIDUAL:
        return Finding("crank-turns", where, f"the spindle's path (over {_fmt_mm(m.span_m)}) is "
                       f"{100 * m.circle_residual:.0f} % of its radius off a circle" if np.isfinite(m.circle_residual)
                       else f"the spindle's path (over {_fmt_mm(m.span_m)}) is no circle",
                       f"under {100 * pipeline_settings.CRANK_MAX_CIRCLE_RESIDUAL:.0f} %",
                       "the crank does not turn in this recording, or the spindle markers are "
                       "wrong: check that it is a pedalling trial and the spindle markers' labels")
    if not m.revolutions >= pipeline_settings.MIN_REVOLUTIONS:
        sense = ("backwards" if m.revolutions < 0 else
                 f"{m.revolutions:.2f} revolutions: the crank does not turn" if m.revolutions < 0.5
                 else f"only {m.revolutions:.2f} revolutions")
        return Finding("crank-turns", where, f"the crank turns {sense}", f"at least "
                       f"{pipeline_settings.MIN_REVOLUTIONS:g} forward revolution", "record at least one full "
                       "revolution of a pedalling trial, and check the spindle markers")
    return None


def check_crank_radius(m: CrankMeasurement, crank_length: float, where: str,
                       source: str = "the spindle markers") -> Finding | None:
    """Fitted crank radius = the subject file's crank length (marker units, crank entry);
    `source`: what the circle was fitted to."""
    ratio = m.radius_m / crank_length
    if abs(ratio - 1) <= pipeline_settings.CRANK_LENGTH_TOLERANCE:
        return None
    hint = _unit_hint(ratio)
    return Finding("marker-units", where, f"the crank radius fitted to {source} is "
                   f"{_fmt_mm(m.radius_m)}, the subject file's crank length {_fmt_mm(crank_length)}",
                   f"within {100 * pipeline_settings.CRANK_LENGTH_TOLERANCE:.0f} % of each other",
                   (hint + " Fix the file's POINT:UNITS (TRC: Units)") if hint else
                   f"check crank_length_mm in the subject file and {source}")


def check_cadence(m: CrankMeasurement, cadence_rpm: float, label: str, where: str) -> Finding | None:
    """Measured mean cadence within CADENCE_TOLERANCE of the trial's label."""
    if abs(m.cadence_rpm / cadence_rpm - 1) <= pipeline_settings.CADENCE_TOLERANCE:
        return None
    return Finding("cadence", where, f"measured cadence {m.cadence_rpm:.1f} rpm", f"{cadence_rpm:g} rpm "
                   f"+/- {100 * pipeline_settings.CADENCE_TOLERANCE:.0f} % (the trial is listed as {label})",
                   "the file is listed under the wrong condition: correct the trial list in the "
                   "subject file")


def check_power_sign(m: CrankMeasurement, expected: str, fix: str, where: str) -> Finding | None:
    """The recorded leg drives the crank: its mean crank power over the whole revolutions is
    positive (a pedalling cyclist's is, whatever the load); negative is a reversed force."""
    if not (np.isfinite(m.mean_power_w) and m.mean_power_w < 0):
        return None
    return Finding("force-sign", where, f"mean crank power of the recorded leg is "
                   f"{m.mean_power_w:.0f} W (torque {m.mean_torque_nm:.1f} N m)", expected, fix)


def check_power(m: CrankMeasurement, torque_nm: float, power_w: float, label: str,
                where: str) -> Finding | None:
    """Sign and size of the recorded leg's crank power and torque against the label (both legs):
    a negative mean is a reversed channel; a factor is a force-unit slip."""
    if not (np.isfinite(m.mean_power_w) and np.isfinite(m.mean_torque_nm)):
        return None
    sign = check_power_sign(m, f"about +{power_w / 2:.0f} W (half of the label's {power_w:g} W)",
                            "the normal pedal force has the wrong sign (it must be positive when it "
                            "drives the crank forward): flip the channel's sign in the export or the "
                            "amplifier settings", where)
    if sign:
        return sign
    lo, hi = pipeline_settings.POWER_RATIO_RANGE
    for what, measured, label_value, unit in (("power", m.mean_power_w, power_w, "W"),
                                              ("torque", m.mean_torque_nm, torque_nm, "N m")):
        r = 2 * measured / label_value
        if not lo <= r <= hi:
            # measured / expected: too large by 1000 is newtons read as kN, and so on
            hint = next((f" (a factor {f:.3g}: {u}?)" for f, u in ((1000, "N values under a 'kN' unit"),
                         (1e-3, "kN values under an 'N' unit"), (4.448, "N values under an 'lbf' unit"),
                         (1 / 4.448, "lbf values under an 'N' unit")) if abs(math.log(r / f)) < math.log(1.3)), "")
            return Finding("power", where, f"twice the recorded leg's mean crank {what} is "
                           f"{2 * measured:.4g} {unit}{hint}",
                           f"{lo:g}-{hi:g} times the label's {label_value:g} {unit} ({label})",
                           "check the force channels' units (ANALOG:UNITS), calibration and order "
                           "(the normal channel drives the crank, the radial one runs along the "
                           "arm), and that the trial is listed under its condition")
    return None


# --- lab frame and side ---------------------------------------------------------------------------

def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1))))


def describe_axis(v: np.ndarray) -> str:
    i = int(np.argmax(np.abs(v)))
    return f"{'+' if v[i] > 0 else '-'}{AXIS_NAMES[i]}"


def snap_to_axes(v: np.ndarray) -> np.ndarray:
    """The signed lab axis closest to v."""
    out = np.zeros(3)
    i = int(np.argmax(np.abs(v)))
    out[i] = np.sign(v[i])
    return out


def lab_frame_rotation(up: np.ndarray, forward: np.ndarray) -> np.ndarray | None:
    """The rotation (3, 3) taking the recording's axes to the pipeline's (x forward, y up,
    z lateral), from the measured up and forward directions snapped to the nearest lab axes;
    None if they do not make a right-handed frame (a mirrored lab)."""
    u, f = snap_to_axes(up), snap_to_axes(forward)
    if abs(u @ f) > 0.5:
        return None
    R = np.stack([f, u, np.cross(f, u)])   # rows: where x, y, z of the pipeline point
    return R


def check_lab_frame(up: np.ndarray, forward: np.ndarray, where: str) -> Finding | None:
    """The recording's vertical (from the static trial) is +y and its direction of travel (the
    spindle at the top of the crank circle) is +x, each within LAB_AXIS_TOLERANCE_DEG."""
    tol = pipeline_settings.LAB_AXIS_TOLERANCE_DEG
    bad = []
    a_up, a_fw = _angle_deg(up, LAB_AXES["up"]), _angle_deg(forward, LAB_AXES["forward"])
    if a_up > tol:
        bad.append(f"the vertical (foot to hip in the static trial) is {describe_axis(up)}")
    if a_fw > tol:
        bad.append(f"the direction of travel (the pedal at the top of the crank circle) is "
                   f"{describe_axis(forward)}")
    if not bad:
        return None
    fix = ("export the trials in a frame with y up and x in the direction of travel, or pass "
           "--rotate-lab to rotate this cyclist's recordings into it")
    if lab_frame_rotation(up, forward) is None:
        fix = "the measured axes do not make a lab frame: check the static trial and the spindle markers"
    return Finding("lab-frame", where, " and ".join(bad), f"+y up and +x forward (within {tol:g} deg)", fix)


def check_side(lateral_minus_medial: np.ndarray, lateral_axis: np.ndarray, side: str,
               where: str) -> Finding | None:
    """The pedal's lateral spindle marker lies lateral of its medial one along the side the
    marker set names (right: +z); otherwise the data are of the other leg, or mirrored."""
    d = float(np.nanmedian(lateral_minus_medial @ lateral_axis))
    expected = 1.0 if side == "right" else -1.0
    if d * expected > 0:
        return None
    return Finding("side", where, f"the lateral spindle marker is {_fmt_mm(abs(d))} "
                   f"{'medial' if d * expected < 0 else 'level with'} of the medial one",
                   f"lateral along {'+' if expected > 0 else '-'}z for the {side} leg (the marker set's)",
                   "these look like data of the other leg, or a mirrored lab frame (one axis "
                   "flipped): record the leg the marker set names, or mirror the data (z -> -z) "
                   "and the marker labels before processing")


# --- forces ---------------------------------------------------------------------------------------

def check_force_units(units: Sequence[str], channels: Sequence[str], known: Iterable[str],
                      where: str) -> Finding | None:
    """The force channels are in newtons (after conversion from a known force unit)."""
    known = list(known)
    for ch, u in zip(channels, units):
        if u != "N":
            return Finding("force-units", where, f"force channel {ch} is in {u!r}" if u else
                           f"force channel {ch} has no unit", f"a force unit ({', '.join(known)})",
                           "set the channel's ANALOG:UNITS to its force unit; a voltage must be "
                           "converted with the amplifier's calibration first")
    return None


# --- calibration and inverse kinematics -----------------------------------------------------------

def check_segment_lengths(lengths: dict[str, float], height: float, where: str) -> list[Finding]:
    """Calibrated segment lengths as fractions of stature inside SEGMENT_LENGTH_FRACTIONS."""
    out = []
    for seg, (lo, hi) in pipeline_settings.SEGMENT_LENGTH_FRACTIONS.items():
        f = lengths[seg] / height
        if not lo <= f <= hi:
            out.append(Finding("segment-lengths", where, f"the calibrated {seg} is {_fmt_mm(lengths[seg])} "
                               f"= {f:.3f} of the stature ({height:.3g} m)", f"{lo:g}-{hi:g} of the stature",
                               "check height_cm in the subject file, the static trial's units and "
                               "the thigh and shank marker labels"))
    return out


def check_ik_residual(rms_by_marker: dict[str, float], where: str) -> Finding | None:
    """No marker's RMS inverse-kinematics error over the trial above IK_MAX_MARKER_RMS_M."""
    worst = max(rms_by_marker, key=lambda k: rms_by_marker[k])
    e = rms_by_marker[worst]
    if e <= pipeline_settings.IK_MAX_MARKER_RMS_M:
        return None
    return Finding("ik-residual", where, f"marker {worst} is {_fmt_mm(e)} (RMS) from where the "
                   "calibrated leg puts it", f"under {_fmt_mm(pipeline_settings.IK_MAX_MARKER_RMS_M)}",
                   f"check {worst}'s label in this trial (swapped with another marker?) and "
                   "that it did not move on the skin")


# --- every route: the leg's joint angles and the pedal's load -------------------------------------

def check_joint_angles(angles_rad: dict[str, np.ndarray], where: str, unit: str = "deg") -> Finding | None:
    """The leg's joint angles (rad, OpenSim's convention: hip and knee flexion, ankle
    dorsiflexion positive) inside their anatomical ranges (settings.JOINT_RANGES_DEG). Read
    from a file that declares degrees (`unit`), angles that are all under pi "degrees" while the
    knee would move as a pedalling knee does (settings.MIN_KNEE_RANGE_DEG) at 180/pi times its
    values are radians under a degrees header; a joint whose values, negated, fit its range has
    the opposite sign convention; anything else is a range to check (overridable: `--allow
    joint-range`)."""
    knee = np.degrees(angles_rad["knee_flexion"])
    knee_range = float(np.ptp(knee))
    scaled = knee_range * 180.0 / math.pi
    small = all(float(np.max(np.abs(np.degrees(a)))) < math.pi for a in angles_rad.values())
    if unit == "deg" and small and scaled >= pipeline_settings.MIN_KNEE_RANGE_DEG:
        return Finding("angle-units", where, f"the knee's flexion moves by {knee_range:.3g} deg over "
                       f"the trial, and no angle exceeds pi deg ({180 / math.pi:.1f} times that, "
                       f"{scaled:.0f} deg, would be a pedalling knee's)", f"at least {pipeline_settings.MIN_KNEE_RANGE_DEG:g} deg",
                       "the angles look like radians under a header that declares degrees: "
                       "export them in degrees, or declare radians (inDegrees=no) and convert")
    for joint, (lo, hi) in pipeline_settings.JOINT_RANGES_DEG.items():
        x = np.degrees(angles_rad[joint])
        a, b = float(np.min(x)), float(np.max(x))
        if lo <= a and b <= hi:
            continue
        name = joint.replace("_", " ")
        if lo <= -b and -a <= hi:
            return Finding("joint-sign", where, f"the {name} runs from {a:.0f} to {b:.0f} deg",
                           f"{lo:g} to {hi:g} deg ({name} positive, OpenSim's convention)",
                           "its sign is the opposite of OpenSim's: flip it in the export (or the "
                           "model's coordinate) and run again")
        return Finding("joint-range", where, f"the {name} runs from {a:.0f} to {b:.0f} deg",
                       f"{lo:g} to {hi:g} deg (the reference model's range)",
                       "check the coordinate's column, unit and sign convention")
    return None


def check_pedal_load(force_on_foot: np.ndarray, mass_kg: float, where: str) -> Finding | None:
    """The pedal's channels carry a pedalling load: a peak force of at least
    settings.PEDAL_MIN_PEAK_FORCE_BW body weights."""
    from model.leg import GRAVITY
    peak = float(np.nanmax(np.linalg.norm(force_on_foot, axis=1)))
    weight = mass_kg * float(np.linalg.norm(GRAVITY))
    if peak >= pipeline_settings.PEDAL_MIN_PEAK_FORCE_BW * weight:
        return None
    return Finding("pedal-load", where, f"the right pedal's force peaks at {peak:.3g} N "
                   f"({peak / weight:.2g} of the cyclist's {weight:.0f} N weight)",
                   f"at least {pipeline_settings.PEDAL_MIN_PEAK_FORCE_BW:g} body weights",
                   "its channels carry no load: export the right pedal's force (check the columns' "
                   "names and that the pedal was recording)")


def check_pedal_on_the_foot(point: np.ndarray, foot: np.ndarray, other_foot: np.ndarray | None,
                            force_on_foot: np.ndarray, where: str) -> Finding | None:
    """The right pedal's point of application (n, 3) stays on the right foot: within
    settings.PEDAL_POINT_MAX_FROM_FOOT_M of where the kinematics put the foot (n, 3) at 95 % of
    the frames. Otherwise the loads belong to the other foot (nearer `other_foot`), or are in
    another frame than the kinematics (the mean force on the foot, which points up while
    pedalling, says which axis the loads take for vertical)."""
    d = np.linalg.norm(point - foot, axis=1)
    far = float(np.nanpercentile(d, 95))
    if far <= pipeline_settings.PEDAL_POINT_MAX_FROM_FOOT_M:
        return None
    measured = (f"the right pedal's point of application is {float(np.nanmedian(d)):.2f} m from the "
                f"right foot (median; {far:.2f} m at the 95th percentile)")
    expected = f"within {pipeline_settings.PEDAL_POINT_MAX_FROM_FOOT_M:g} m of it over the whole trial"
    if other_foot is not None and np.nanmedian(np.linalg.norm(point - other_foot, axis=1)) < np.nanmedian(d):
        return Finding("side", where, measured + ", nearer the left foot", expected,
                       "the legs' coordinates look exchanged (the _r columns hold the left leg's) or "
                       "the loads' sides are: export each leg's coordinates under its own names and "
                       "the right pedal's loads as the right foot's")
    up = np.nanmean(force_on_foot, axis=0)
    vertical = describe_axis(up / np.linalg.norm(up)) if np.all(np.isfinite(up)) and np.linalg.norm(up) > 0 else "unknown"
    return Finding("loads-frame", where, measured + f"; the loads' mean force on the foot points {vertical}",
                   expected + ", with the mean force pointing up (+y, OpenSim's ground)",
                   "the loads look expressed in another frame than the kinematics (another vertical "
                   "or forward axis): export them in the IK's ground frame")


def check_missing_values(columns: dict[str, np.ndarray], time: np.ndarray, where: str) -> Finding | None:
    """Every value of the columns is a number: the first column with a gap, and its rows."""
    for name, x in columns.items():
        bad = ~np.isfinite(np.asarray(x, dtype=float))
        if not bad.any():
            continue
        rows = np.flatnonzero(bad)
        runs = np.split(rows, np.flatnonzero(np.diff(rows) > 1) + 1)
        first = runs[0]
        return Finding("missing-values", where,
                       f"column {name} has no value at {len(rows)} rows, first at rows "
                       f"{first[0] + 1}-{first[-1] + 1} ({time[first[0]]:.3f}-{time[first[-1]]:.3f} s)"
                       + (f" and in {len(runs) - 1} more runs" if len(runs) > 1 else ""),
                       "a number in every row", "fill the gap (OpenSim's IK or the loads' export), "
                       "or cut the trial to the rows that have values")
    return None


def check_crank_radius_range(m: CrankMeasurement, where: str) -> Finding | None:
    """Without a crank length in the subject file: the fitted crank radius is a crank's
    (settings.SUBJECT_RANGES["crank_length"])."""
    lo, hi, _ = pipeline_settings.SUBJECT_RANGES["crank_length"]
    if lo <= m.radius_m <= hi:
        return None
    return Finding("marker-units", where, f"the crank radius fitted to the right pedal's points of "
                   f"application is {_fmt_mm(m.radius_m)}", f"{_fmt_mm(lo)} to {_fmt_mm(hi)} (cranks sold)",
                   "check the points' unit (metres in an OpenSim loads file) and that they are the "
                   "pedal's, or give crank_length_mm in the subject file if the crank is unusual")
