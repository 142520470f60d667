"""The pedal spindle of a trial recorded without pedal markers: from the ergometer's crank angle,
its crank forces, the crank length and the foot markers, which carry the spindle round the crank.

Two recordings on two clocks, markers and ergometer, with nothing to sync them. Each says some of
the crank's angle, and the route joins what they say:

1. The foot alone (`circular_point`): the spindle centre is the point fixed in the shoe whose path
   is a circle (a clipless pedal turns about it while it rides the crank). The circle gives the
   crank centre, the crank length the markers measure, and the crank angle th_f(t) from top dead
   centre in the direction of pedalling, on the markers' clock.
2. The ergometer alone (`force_direction_zero`): the angle channel phi reads the crank's angle
   from some zero of its own. The foot's force on the pedal points nearly straight down (the
   rider's weight and the push of the downstroke); the crank-frame components of a downward force
   F at crank angle th are F sin th (tangential, driving) and -F cos th (radial, outward). So
   atan2(tangential, -radial) against phi, averaged with |F| as weight, is the angle of the
   instrumented crank where phi reads zero; the spread of that average says how vertical the
   force was. The tangential channel's sign is the one that drives the crank (a positive mean:
   the cyclist pedals against the brake), the radial's the one that concentrates the average.
3. The clocks (`align`): th_f(t) = phi(t + dt) + zero for the instrumented crank, or + zero + pi
   if the forces are the other crank's. At a steady cadence any dt passes for some other zero, so
   first the cadence: the foot's angular speed and the channel's, low-passed below the
   revolutions' rhythm (CADENCE_LOWPASS_HZ), correlate best at dt_c (one marker frame at a time
   over every dt the ergometer covers; the margin over the next peak a second away says how
   distinct it is). Then, with the zero from step 2 fixed, the angle itself: within half a
   revolution of dt_c each crank has one dt where the foot's angle and the channel's agree best;
   the forces are the crank's whose dt lies nearer dt_c, and that dt (to a tenth of a frame) is
   the offset.
4. The spindle (`fit_spindle`): with dt, the zero and the stated crank length L, the spindle's
   place in the foot s_f and the centre c are linear least squares of

       R_f(t) s_f + o_f(t) = c + L (cos th(t) up + sin th(t) forward),  th = phi(t + dt) + zero   (1)

   with R_f, o_f the foot cluster's pose (Kabsch, from its static positions). The crank's plane
   does not see the spindle's place along the axle; the marker set's `spindle_axial` markers (the
   cleat under the ball of the foot) pin it. The path of (1)'s right side becomes the trial's
   spindle marker; its residual is checked.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipelines.processing.filtering import lowpass
from pipelines.processing.pipeline_settings import CADENCE_LOWPASS_HZ
from pipelines.processing.rigid import fit_poses

#: the sub-frame refinement's step, in marker frames
FINE_STEP_FRAMES = 0.1
#: an angle channel's noise about a held value, rad: 0.2 deg, ten times the lab's file's
#: quantum (0.011 deg, between which a held value flickers) and a twentieth of its update step
ANGLE_NOISE_RAD = np.radians(0.2)
#: low-pass of the unwrapped angle channel before it is read at the marker times, Hz: the
#: channel is quantised and held (see unwrapped_angle) and the markers are filtered at 12 Hz
ANGLE_LOWPASS_HZ = 12.0
UP = np.array([0.0, 1.0, 0.0])  # the pipeline's vertical (pipelines.recordings.crank.UP)


def unwrapped_angle(angle: np.ndarray, rate: float) -> np.ndarray:
    """The angle channel unwrapped, read only where it moves on, and low-passed (rad).

    An ergometer's angle output may update more slowly than it is sampled and hold its value in
    between (the lab's file: about 4 deg steps every 10 ms at 70 rpm), and its sensor may stall
    through a dead band (the lab's file: about 20 deg, 40-50 ms a revolution): a held value is not
    the crank standing still. So a value counts at the first sample where it has moved on by more
    than the channel's noise (ANGLE_NOISE_RAD) from the last one that counted, and the angle is
    interpolated in between."""
    v = np.unwrap(np.asarray(angle, float))
    fresh, last = [0], v[0]
    for i in np.flatnonzero(np.abs(np.diff(v)) > 0) + 1:
        if abs(v[i] - last) > ANGLE_NOISE_RAD:
            fresh.append(i)
            last = v[i]
    fresh = np.asarray(fresh)
    v = np.interp(np.arange(len(v)), fresh, v[fresh])
    return lowpass(v, rate, ANGLE_LOWPASS_HZ)


def foot_poses(markers: np.ndarray, static_local: np.ndarray):
    """Foot cluster poses (R (n, 3, 3), o (n, 3)) of markers (n, k, 3) from their static
    positions (k, 3)."""
    return fit_poses(static_local, markers)


def circular_point(R: np.ndarray, o: np.ndarray, start: np.ndarray):
    """Step 1: the point fixed in the foot (its static-aligned frame) whose path R s + o is most
    nearly a circle, searched from `start`: (s, its crank circle: pipelines.recordings.crank)."""
    from scipy.optimize import minimize
    from pipelines.recordings.crank import fit_crank_circle

    def path(s):
        return np.einsum("nij,j->ni", R, s) + o

    res = minimize(lambda s: fit_crank_circle(path(s)).rms_residual, np.asarray(start, float),
                   method="Nelder-Mead", options={"xatol": 1e-5, "fatol": 1e-7, "maxiter": 3000})
    return res.x, fit_crank_circle(path(res.x))


@dataclass(frozen=True)
class ForceZero:
    """Step 2: where the angle channel's zero lies on the instrumented crank, from its forces."""

    zero_rad: float          # the instrumented crank's angle from TDC when the channel reads 0
    direction: int           # +1: the channel increases with pedalling; -1: it decreases
    tangential_sign: int     # the sign that makes the tangential channel drive the crank
    radial_sign: int         # the sign that makes the radial channel positive outward
    concentration: float     # |weighted mean of exp(i (force angle - channel angle))|, 0-1


def force_direction_zero(phi: np.ndarray, tangential: np.ndarray, radial: np.ndarray) -> ForceZero:
    """Step 2 (see the module) over the samples given (the ergometer's, pedalling): the channel
    rises or falls as the cyclist pedals forward, the tangential force's mean drives the crank
    against the brake, and of the radial channel's two signs the one whose force direction
    follows the channel more closely is the outward one."""
    direction = 1 if phi[-1] > phi[0] else -1
    tangential_sign = 1 if np.mean(tangential) > 0 else -1
    best = None
    for radial_sign in (1, -1):
        th = np.arctan2(tangential_sign * tangential, -radial_sign * radial)
        weight = np.hypot(tangential, radial)
        z = np.sum(weight * np.exp(1j * (th - direction * phi))) / np.sum(weight)
        if best is None or abs(z) > best.concentration:
            best = ForceZero(float(np.mod(np.angle(z), 2 * np.pi)), direction, tangential_sign,
                             radial_sign, float(abs(z)))
    return best


def _correlation(x: np.ndarray, y: np.ndarray) -> float:
    x, y = x - x.mean(), y - y.mean()
    return float(x @ y / np.sqrt((x @ x) * (y @ y)))


def _angle_rms(th_f: np.ndarray, phi_at: np.ndarray) -> float:
    """RMS of the wrapped difference of two angle series (rad)."""
    d = np.angle(np.exp(1j * (th_f - phi_at)))
    return float(np.sqrt(np.mean(d**2)))


@dataclass(frozen=True)
class Alignment:
    """Step 3: the offset between the clocks and which crank the forces follow."""

    offset_s: float            # ergometer clock = marker clock + offset_s
    cadence_offset_s: float    # the cadence step's offset
    cadence_r: float           # the cadences' correlation there
    cadence_margin: float      # cadence_r less the next peak's at least a second away
    same_crank: bool           # the forces follow the markers' crank (False: the other one)
    side_margin_rev: float     # how much nearer cadence_offset_s, in revolutions, the chosen crank's offset lies
    angle_rms_rad: float       # the foot's crank angle against the channel's at the offset


def align(t_m: np.ndarray, th_f: np.ndarray, t_angle: np.ndarray, phi: np.ndarray,
          zero: ForceZero) -> Alignment:
    """Step 3 (see the module): `th_f`, the foot's crank angle at the marker times `t_m`; phi,
    the unwrapped, filtered channel at `t_angle`. Raises ValueError when the ergometer's
    recording does not cover the markers'."""
    dt_frame = float(np.median(np.diff(t_m)))
    lo, hi = t_angle[0] - t_m[0], t_angle[-1] - t_m[-1]
    if hi < lo:
        raise ValueError(f"the angle channel covers {t_angle[-1] - t_angle[0]:.2f} s, the markers "
                         f"{t_m[-1] - t_m[0]:.2f} s: it cannot cover every marker frame")
    offsets = lo + dt_frame * np.arange(int(np.floor((hi - lo) / dt_frame)) + 1)
    foot_speed = lowpass(np.gradient(th_f, t_m), 1.0 / dt_frame, CADENCE_LOWPASS_HZ)
    channel = zero.direction * phi
    channel_speed = lowpass(np.gradient(channel, t_angle), 1.0 / float(np.median(np.diff(t_angle))),
                            CADENCE_LOWPASS_HZ)
    r = np.array([_correlation(foot_speed, np.interp(t_m + d, t_angle, channel_speed)) for d in offsets])
    best = int(np.argmax(r))
    peaks = [i for i in range(1, len(r) - 1) if r[i] >= r[i - 1] and r[i] >= r[i + 1]
             and abs(offsets[i] - offsets[best]) >= 1.0]
    margin = float(r[best] - max(r[i] for i in peaks)) if peaks else float(r[best])
    # the angle itself, for each crank, within half a revolution of the cadence's offset
    period = 2 * np.pi / abs(float(np.mean(np.gradient(th_f, t_m))))
    near = offsets[np.abs(offsets - offsets[best]) <= period / 2]
    found = {}
    for same, z in ((True, zero.zero_rad), (False, zero.zero_rad + np.pi)):
        rms = [_angle_rms(th_f, np.interp(t_m + d, t_angle, channel) + z) for d in near]
        k = int(np.argmin(rms))
        fine = near[k] + dt_frame * FINE_STEP_FRAMES * np.arange(-10, 11)
        fine = fine[(fine >= lo) & (fine <= hi)]
        rms = [_angle_rms(th_f, np.interp(t_m + d, t_angle, channel) + z) for d in fine]
        j = int(np.argmin(rms))
        found[same] = (float(fine[j]), float(rms[j]))
    distance = {same: abs(d - offsets[best]) for same, (d, _) in found.items()}
    same = distance[True] <= distance[False]
    return Alignment(offset_s=found[same][0], cadence_offset_s=float(offsets[best]), cadence_r=float(r[best]),
                     cadence_margin=margin, same_crank=bool(same),
                     side_margin_rev=float((distance[not same] - distance[same]) / period),
                     angle_rms_rad=found[same][1])


@dataclass(frozen=True)
class SpindleFit:
    """Step 4: eq. (1) with the crank length stated, the path the pipeline uses."""

    offset_s: float            # ergometer clock = marker clock + offset_s
    centre: np.ndarray         # (3,) crank centre, lab, m
    spindle_in_foot: np.ndarray  # (3,) m, in the foot's static-aligned frame
    crank_length_m: float      # as stated
    up: np.ndarray             # unit vector of the crank plane toward top dead centre
    forward: np.ndarray        # unit vector of the plane, the spindle's direction at TDC
    zero_rad: float            # the markers' crank's angle from TDC where the channel reads 0
    direction: int             # +1: the channel increases with pedalling; -1: it decreases
    rms_residual_m: float      # of eq. (1), over all frames, m

    def crank_angle(self, phi: np.ndarray) -> np.ndarray:
        """The crank angle from top dead centre in the direction of pedalling (rad)."""
        return self.direction * np.asarray(phi) + self.zero_rad

    def spindle(self, phi: np.ndarray) -> np.ndarray:
        """(n, 3) spindle centre, lab, m, at the channel's angles `phi`."""
        th = self.crank_angle(phi)
        return (self.centre + self.crank_length_m * (np.cos(th)[:, None] * self.up
                                                      + np.sin(th)[:, None] * self.forward))


def fit_spindle(t_m: np.ndarray, R: np.ndarray, o: np.ndarray, t_angle: np.ndarray, phi: np.ndarray,
                offset_s: float, zero_rad: float, direction: int, crank_length: float,
                up: np.ndarray, forward: np.ndarray, axial: float, axial_weight: float = 1.0) -> SpindleFit:
    """Step 4 (see the module): s_f and c of eq. (1), the spindle's place along the axle (the unit
    normal up x forward) pinned at `axial` with `axial_weight` relative to all the frames'
    equations (a pin, not a nudge: the frames see that direction only through the noise of the
    foot's out-of-plane rotations)."""
    th = direction * np.interp(t_m + offset_s, t_angle, phi) + zero_rad
    target = crank_length * (np.cos(th)[:, None] * up + np.sin(th)[:, None] * forward) - o
    m = R.shape[0]
    eye = np.broadcast_to(np.eye(3), (m, 3, 3))
    A = np.concatenate([R, -eye], axis=2).reshape(3 * m, 6)
    s = np.sqrt(axial_weight * m)
    normal = np.cross(forward, up)
    x, *_ = np.linalg.lstsq(np.vstack([A, np.concatenate([s * normal, np.zeros(3)])[None]]),
                            np.concatenate([target.reshape(-1), [s * axial]]), rcond=None)
    r = (A @ x - target.reshape(-1)).reshape(-1, 3)
    return SpindleFit(offset_s=offset_s, centre=x[3:6], spindle_in_foot=x[:3], crank_length_m=float(crank_length),
                      up=up, forward=forward, zero_rad=float(np.mod(zero_rad, 2 * np.pi)), direction=direction,
                      rms_residual_m=float(np.sqrt(np.mean(np.sum(r**2, axis=1)))))


@dataclass(frozen=True)
class CrankFromAngle:
    """A trial with its spindle computed: the recording the pipeline goes on with, the steps'
    results, what the route found (`finding`: the clocks' offset, the angle's zero and direction,
    the forces' signs, the crank; it asks nothing of the user) and what reading the ergometer
    noted (`notes`: a dead crank's channels, for example)."""

    recording: object             # pipelines.recordings.Recording with the spindle and forces
    circle_radius_m: float        # step 1: the foot's spindle circle
    circle_rms_m: float
    zero: ForceZero               # step 2
    alignment: Alignment          # step 3
    fit: SpindleFit               # step 4
    notes: tuple[str, ...]
    finding: str = ""
    foot_markers: tuple[str, ...] = ()     # the markers the foot's poses came from
    spindle_markers: tuple[str, ...] = ()  # the computed ones added to the recording

    def summary(self) -> dict:
        """What the processed trial's metadata records of the route (SI; angles in rad)."""
        a, z, f = self.alignment, self.zero, self.fit
        return {"offset_s": f.offset_s, "cadence_offset_s": a.cadence_offset_s, "cadence_r": a.cadence_r,
                "cadence_margin": a.cadence_margin, "side_margin_rev": a.side_margin_rev,
                "angle_rms_rad": a.angle_rms_rad, "force_direction_concentration": z.concentration,
                "foot_circle_radius_m": self.circle_radius_m, "foot_circle_rms_m": self.circle_rms_m,
                "fit_rms_m": f.rms_residual_m, "crank_length_m": f.crank_length_m,
                "crank_centre_m": f.centre.tolist(), "spindle_in_foot_m": f.spindle_in_foot.tolist(),
                "angle_zero_rad": f.zero_rad, "angle_direction": f.direction,
                "tangential_sign": z.tangential_sign, "radial_sign": z.radial_sign}


def crank_findings(c: CrankFromAngle, where: str) -> list:
    """The route's checks, most telling first (bounds and reasons: pipeline_settings.CRANK_* and
    CRANK_LENGTH_TOLERANCE), as Findings."""
    from pipelines.processing import pipeline_settings
    from pipelines.processing.plausibility import Finding
    a, z, f = c.alignment, c.zero, c.fit
    out = []
    if c.circle_rms_m > pipeline_settings.CRANK_CIRCLE_MAX_RMS_M:
        out.append(Finding("crank-fit", where, f"no point of the foot rides a circle: the most nearly "
                           f"circular one is {1000 * c.circle_rms_m:.1f} mm (RMS) off its circle",
                           f"at most {1000 * pipeline_settings.CRANK_CIRCLE_MAX_RMS_M:g} mm", "check that the marker set's "
                           "foot markers are on the shoe (and the trial is pedalling)"))
    elif abs(c.circle_radius_m / f.crank_length_m - 1) > pipeline_settings.CRANK_LENGTH_TOLERANCE:
        out.append(Finding("crank-fit", where, f"the foot markers circle the crank at "
                           f"{1000 * c.circle_radius_m:.1f} mm, the subject file's crank length is "
                           f"{1000 * f.crank_length_m:.1f} mm", f"within {100 * pipeline_settings.CRANK_LENGTH_TOLERANCE:.0f} % "
                           "of each other", "check crank_length_mm in the subject file and the markers' unit"))
    if z.concentration < pipeline_settings.CRANK_FORCE_MIN_CONCENTRATION:
        out.append(Finding("crank-fit", where, f"the crank forces' direction against the angle channel is "
                           f"spread (concentration {z.concentration:.2f}): they do not say where the channel's "
                           "zero lies", f"at least {pipeline_settings.CRANK_FORCE_MIN_CONCENTRATION:g}", "check that the "
                           "ergometer entry names this crank's tangential and radial channels and its angle"))
    if a.cadence_margin < pipeline_settings.CRANK_FIT_MIN_MARGIN:
        out.append(Finding("crank-fit", where, f"the foot's cadence correlates with the ergometer's at "
                           f"{a.cadence_offset_s:+.3f} s (r {a.cadence_r:.2f}) by only {a.cadence_margin:.2f} more "
                           "than at the next-best offset", f"a margin of at least {pipeline_settings.CRANK_FIT_MIN_MARGIN:g}",
                           "the offset is ambiguous (too steady a cadence, or too short a trial); record "
                           "a longer trial, or sync the two systems with a trigger"))
    if a.side_margin_rev < pipeline_settings.CRANK_SIDE_MIN_MARGIN_REV:
        out.append(Finding("crank-fit", where, f"the crank the forces follow is ambiguous (the two cranks' "
                           f"offsets lie within {a.side_margin_rev:.2f} revolutions of each other's distance "
                           "from the cadence's: the forces' zero sits near a quarter revolution from either crank)",
                           f"at least {pipeline_settings.CRANK_SIDE_MIN_MARGIN_REV:g} revolutions", "check that the ergometer "
                           "entry names the tangential and the radial channel the right way round (swapped, "
                           "they turn the forces' direction by a quarter revolution); else record a longer "
                           "trial, or sync the two systems with a trigger"))
    elif not a.same_crank:
        out.append(Finding("crank-fit", where, "the crank forces follow the other crank than the markers' "
                           "leg (their zero fits the foot's angle half a revolution away)", "the markers' leg's "
                           "crank", "name the other crank's force channels in the ergometer entry, or record "
                           "the instrumented leg's markers (a left leg: mirror it and use a right-leg marker set)"))
    if np.degrees(a.angle_rms_rad) > pipeline_settings.CRANK_ANGLE_MAX_RMS_DEG:
        out.append(Finding("crank-fit", where, f"the foot's crank angle and the channel's differ by "
                           f"{np.degrees(a.angle_rms_rad):.1f} deg (RMS) at the offset {a.offset_s:+.3f} s",
                           f"at most {pipeline_settings.CRANK_ANGLE_MAX_RMS_DEG:g} deg", "check that the angle channel is "
                           "the crank's (in degrees or radians) and the ergometer file this trial's"))
    if f.rms_residual_m > pipeline_settings.CRANK_FIT_MAX_RESIDUAL_M:
        out.append(Finding("crank-fit", where, f"the foot markers' spindle point lies "
                           f"{1000 * f.rms_residual_m:.1f} mm (RMS) off the stated {1000 * f.crank_length_m:.1f} mm "
                           "crank's circle", f"at most {1000 * pipeline_settings.CRANK_FIT_MAX_RESIDUAL_M:.0f} mm",
                           "check crank_length_mm in the subject file and the ergometer file"))
    return out


def _static_mean(static, names) -> np.ndarray:
    return np.stack([np.nanmean(static.marker(n), axis=0) for n in names])


def crank_from_angle(rec, erg, static, ms, crank_length: float, where: str) -> CrankFromAngle:
    """The trial `rec` (markers only) with the marker set's computed spindle marker and the force
    channels of the pipeline (trial.FORCE_CHANNELS: tangential positive driving the crank, radial
    positive outward) made from the ergometer `erg` (pipelines.recordings.ergometer.Ergometer),
    on the markers' clock; steps 1-4 of the module. `static`: the static trial (its foot and
    `ms.spindle_axial` markers); `crank_length`, m. Raises ValueError (the clocks cannot be
    compared) or Implausible (a check failed)."""
    from dataclasses import replace
    from pipelines.processing.plausibility import Checks
    from pipelines.processing.trial import FORCE_CHANNELS, clean_markers
    foot = [m.name for m in ms.on("foot") if m.static]
    clean = clean_markers(rec)
    R, o = foot_poses(np.stack([clean.marker(n) for n in foot], axis=1), _static_mean(static, foot))
    ok = np.isfinite(o).all(axis=1)
    t_m = clean.marker_time[ok]
    s_point, circle = circular_point(R[ok], o[ok], _static_mean(static, foot).mean(axis=0))
    th_f = circle.angle(np.einsum("nij,j->ni", R[ok], s_point) + o[ok])
    angle = erg.angle
    phi = unwrapped_angle(angle.values, angle.rate)
    tan = np.interp(angle.time, erg.tangential.time, erg.tangential.values)
    rad = np.interp(angle.time, erg.radial.time, erg.radial.values)
    # step 2 over the ergometer's pedalling: where the crank turns at least half the mean cadence
    speed = np.abs(lowpass(np.gradient(phi, angle.time), angle.rate, CADENCE_LOWPASS_HZ))
    moving = speed > 0.5 * np.median(speed[speed > np.percentile(speed, 50)])
    zero = force_direction_zero(phi[moving], tan[moving], rad[moving])
    alignment = align(t_m, th_f, angle.time, phi, zero)
    this_zero = zero.zero_rad if alignment.same_crank else zero.zero_rad + np.pi
    axial = float(_static_mean(static, ms.spindle_axial).mean(axis=0) @ np.cross(circle.forward, circle.up))
    fit = fit_spindle(t_m, R[ok], o[ok], angle.time, phi, alignment.offset_s, this_zero, zero.direction,
                      crank_length, circle.up, circle.forward, axial)
    result = CrankFromAngle(None, float(circle.radius), float(circle.rms_residual), zero, alignment, fit, ())
    Checks().enforce(*crank_findings(result, where))
    finding = (f"{where}: the ergometer's clock runs {alignment.offset_s:+.3f} s from the markers' (the "
             f"cadences correlate best at {alignment.cadence_offset_s:+.3f} s, r {alignment.cadence_r:.2f}, "
             f"{alignment.cadence_margin:.2f} above any other peak; then the foot's crank angle and the angle "
             f"channel {angle.name} agree to {np.degrees(alignment.angle_rms_rad):.1f} deg RMS); the channel "
             f"reads 0 with the markers' crank {np.degrees(fit.zero_rad):.1f} deg past top dead centre (from "
             f"the forces' direction, concentration {zero.concentration:.3f}) and "
             f"{'increases' if zero.direction > 0 else 'decreases'} with pedalling; the forces follow the "
             f"markers' crank (the other crank's offset lies {alignment.side_margin_rev:.2f} revolutions "
             f"further from the cadence's); {erg.tangential.name} {'drives' if zero.tangential_sign > 0 else 'brakes'} "
             f"the crank when positive, {erg.radial.name} is positive "
             f"{'outward' if zero.radial_sign > 0 else 'toward the crank centre'}; the foot's spindle circles "
             f"a {1000 * circle.radius:.1f} mm crank to {1000 * circle.rms_residual:.1f} mm RMS (the subject "
             f"file: {1000 * crank_length:.1f} mm) and lies {1000 * fit.rms_residual_m:.1f} mm (RMS) from the "
             "stated crank's circle")
    notes = list(erg.notes)
    spindle = fit.spindle(np.interp(clean.marker_time + fit.offset_s, angle.time, phi))
    names = list(ms.spindle)
    markers = np.concatenate([rec.markers, np.repeat(spindle[:, None, :], len(names), axis=1)], axis=1)
    t_f = erg.tangential.time - fit.offset_s
    forces = np.column_stack([zero.tangential_sign * erg.tangential.values,
                              zero.radial_sign * np.interp(erg.tangential.time, erg.radial.time, erg.radial.values)])
    out = replace(rec, marker_labels=list(rec.marker_labels) + names, markers=markers,
                  analog_labels=list(FORCE_CHANNELS), analog_rate=erg.tangential.rate,
                  analogs=forces, analog_units=["N", "N"],
                  analog_descriptions=[f"{erg.tangential.name} x {zero.tangential_sign:+d}",
                                       f"{erg.radial.name} x {zero.radial_sign:+d}"],
                  analog_start_s=float(t_f[0]), path=f"{rec.path} + {Path(erg.path).name}",
                  notes=list(rec.notes) + notes)
    return replace(result, recording=out, notes=tuple(notes), finding=finding, foot_markers=tuple(foot),
                   spindle_markers=tuple(names))
