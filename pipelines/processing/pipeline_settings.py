"""Every setting of the biomechanics pipeline, in one place (SI units)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from pipelines.recordings.reference_data import reference_model

# --- Filtering (zero lag: the filter runs forwards and backwards) -----------------------------
#: markers and pedal forces share one cut-off, so inverse dynamics combines kinematics and
#: kinetics of the same bandwidth (Bisseling & Hof 2006, J Biomech 39:2438; Kristianslund et
#: al. 2012, J Biomech 45:666). 12 Hz passes the first five harmonics of pedalling at 140 rpm.
CUTOFF_HZ = 12.0
#: order of the Butterworth design; run twice (filtfilt), the response is of order 4
BUTTERWORTH_ORDER = 2

# --- Gap filling ------------------------------------------------------------------------------
#: samples on either side of a gap that its cubic spline is fitted to
GAP_SPLINE_SUPPORT = 10

# --- Equipment the model adds to the foot (a lab knows its own; measure yours) -----------------
SHOE_MASS_KG = 0.30    # typical road cycling shoe
PEDAL_MASS_KG = 0.15   # typical road pedal body, at the spindle

# --- Reference model ------------------------------------------------------------------------
#: the OpenSim reference model: reference_data/ in the repository, or $REFERENCE_DATA
REFERENCE_MODEL = reference_model()
#: bodies of the reference model that make up the pipeline's three segments
THIGH_BODY, SHANK_BODY, FOOT_BODIES = "femur_r", "tibia_r", ("talus_r", "calcn_r", "toes_r")

#: where segment masses come from. "de_leva": de Leva's (1996, J Biomech 29:1223) sex-specific
#: fractions of body mass, with the reference model's centres of mass and radii of gyration
#: scaled by segment length; "reference_model": the reference model's masses scaled by body mass
#: (OpenSim's scale tool, which keeps the generic model's distribution: its foot is 2.1 % of body
#: mass, against 1.3 % for women in de Leva's tables).
SEGMENT_MASSES = "de_leva"
#: de Leva (1996) Table 4: thigh, shank, foot mass as fractions of body mass
DE_LEVA_MASS_FRACTIONS = {"F": {"thigh": 0.1478, "shank": 0.0481, "foot": 0.0129},
                          "M": {"thigh": 0.1416, "shank": 0.0433, "foot": 0.0137}}

# --- Joint-centre calibration -----------------------------------------------------------------
#: weight of the anatomical prior (epicondyle / malleolus minus half the joint width) in the
#: functional (SCoRE) fit of knee and ankle centres, per metre^2 of prior error, relative to
#: the fit's per-frame residuals: only fixes the centre along the hinge axis, which the
#: movement leaves free
ANATOMICAL_PRIOR_WEIGHT = 1e-3

# --- Inverse kinematics -----------------------------------------------------------------------
IK_MAX_ITER = 20
IK_TOL_RAD = 1e-10     # Gauss-Newton stops when no coordinate moves more than this

# --- Cycles and the collocation grid ---------------------------------------------------------
#: forward finite-difference intervals of the optimal-control problem (study 2.7)
NODES = 50

# --- The isometric task (study 2.5) -----------------------------------------------------------
ISOMETRIC_DURATION_S = 1.5
#: peak plantarflexor force as a fraction of the two fibres' combined F0
ISOMETRIC_PEAK_FRACTION = 0.8
#: posture: knee straight, ankle neutral (the study's 180 and 90 degrees)
ISOMETRIC_KNEE, ISOMETRIC_ANKLE = 0.0, 0.0
ISOMETRIC_CYCLIST = "C01"   # the study's one cyclist for the isometric task: the first
DEG = math.pi / 180.0

# --- Plausibility at the edge (pipelines/processing/plausibility.py) --------------------------
# Each threshold below separates "recorded in another unit, frame or file than claimed" from
# ordinary between-cyclist and between-lab variation; none is tuned to the virtual lab's data
# (which sits far inside every range: see docs/bad-input.md).

#: fitted crank radius vs the subject file's crank length, relative. The spindle markers' mean
#: lies on the spindle axis, so the two agree to marker placement (a few mm, < 3 %); every unit
#: slip is a factor of 10 or more (mm/cm/m) or 25.4 (inch), and a wrong crank entry in the subject
#: file is at least 2.5 mm (the step between cranks sold), so 10 % catches all of them.
CRANK_LENGTH_TOLERANCE = 0.10
#: spindle path: RMS distance from the fitted circle over the radius above which the path is not
#: a circle (marker noise and pedal-marker placement give < 1 %; a wrong spindle marker, > 10 %)
CRANK_MAX_CIRCLE_RESIDUAL = 0.10
#: a spindle computed from the ergometer's crank angle (pipelines/processing/crank_from_angle.py).
#: The foot's most nearly circular point: RMS distance from its circle, m. A rigid shoe's markers
#: keep a point on the pedal's axle within a millimetre or two of a circle (the lab's trial:
#: 0.3 mm); a marker set whose "foot" is not on the shoe has no point within centimetres of one
CRANK_CIRCLE_MAX_RMS_M = 0.005
#: the crank forces' direction against the angle channel (step 2): the concentration of the
#: force-weighted mean must be at least this, or the forces are not mostly vertical on the
#: instrumented crank and do not say where the channel's zero lies (a force channel of another
#: crank or none gives a spread direction; the lab's trial: 0.989)
CRANK_FORCE_MIN_CONCENTRATION = 0.9
#: low-pass of both angular speeds in the cadence step, Hz: below the twice-a-revolution rhythm
#: of a pedalling cadence (2 Hz at 60 rpm) and above the revolution-to-revolution changes
CADENCE_LOWPASS_HZ = 1.0
#: the time offset's cadence step: the foot's and the ergometer's cadences must correlate at the
#: offset found by at least this much more than at any other peak a second or more away, or the
#: offset is ambiguous (a steady cadence lets a shift in time pass for one of the angle's zero).
#: Not stricter: the angle step then holds the crank's angle, so a peak one revolution wrong would
#: pair each frame with the forces of that angle a revolution away (costing the revolutions'
#: differences, not a phase error). The real trial: 0.69 (r 0.94); without its first 1.4 s, 0.10;
#: its last 3 s alone: 0.01
CRANK_FIT_MIN_MARGIN = 0.05
#: the crank the forces follow: its offset must lie nearer the cadence's by at least this many
#: revolutions than the other crank's (half a revolution apart by construction): the cadence step's
#: offset is good to about a tenth of a revolution (the lab's trial: its windows scatter by 0.1 s
#: at 0.86 s a revolution), so a quarter keeps the choice clear of its error
CRANK_SIDE_MIN_MARGIN_REV = 0.25
#: the foot's crank angle against the channel's at the offset, RMS deg: the channel's updates,
#: dead band and sensor nonlinearity leave a degree or two (the lab's trial: 1.5 deg); another
#: channel or another trial's file, tens of degrees
CRANK_ANGLE_MAX_RMS_DEG = 5.0
#: eq. (1)'s RMS residual with the stated crank length, m: shoe markers on a moving foot sit a
#: few mm off a rigid cluster (the lab's trial: 5.7 mm); a crank length wrong by 10 % (17 mm)
#: puts the spindle point that far off
CRANK_FIT_MAX_RESIDUAL_M = 0.015
#: least number of crank revolutions in a pedalling trial (one whole cycle is simulated)
MIN_REVOLUTIONS = 1.0
#: measured mean cadence vs the trial's label, relative (the study's conditions are at least
#: 20 rpm = 14 % apart at 140 rpm, so 10 % cannot confuse two conditions)
CADENCE_TOLERANCE = 0.10
#: twice the recorded leg's mean crank power (and torque) vs the label's, as a ratio: the pedal
#: measures one leg, the label is both. The range admits a strong leg asymmetry (mean left-right
#: differences of 5-20 % are usual in trained cyclists; 40 % either way is far outside them)
#: while a force unit slip (factor 4.45 for lbf, 1000 for kN) or a half-dead channel is refused
POWER_RATIO_RANGE = (0.6, 1.4)
#: static trial: the largest standard deviation of any marker's position over the trial, m.
#: Quiet standing sways a few mm (virtual lab: 0.6 mm of noise); a pedalling trial moves > 0.1 m
STATIC_MAX_SD_M = 0.010
#: static vs pedalling trial: distances between a segment's markers (rigid clusters) agree to
#: skin motion and noise (a few %); a unit slip in one of the files is a factor of 10 or more
STATIC_SCALE_TOLERANCE = 0.10
#: static trial: distance from the foot's markers (mean) to the thigh's (mean) standing, as a
#: fraction of stature. Anthropometrically about 0.35-0.45 (mid-thigh to mid-foot, de Leva 1996
#: segment lengths); 0.2-0.8 admits any marker placement and refuses every unit slip
STATIC_LEG_FRACTION_RANGE = (0.2, 0.8)
#: a pair of markers on one segment may change its static-trial distance by this much, m, in a
#: pedalling trial: skin over the thigh and shank slides by up to about 1-2 cm against bone in
#: cycling-sized movements; two swapped labels change a distance by their separation (> 5 cm)
CLUSTER_MAX_DISTANCE_CHANGE_M = 0.025
#: segment lengths as fractions of stature: de Leva (1996, Table 4) female hip-knee 0.212 and
#: knee-malleolus 0.249 (male 0.245, 0.246), +/- 30 %: wider than adult variation in segment
#: proportions, narrower than any unit slip
SEGMENT_LENGTH_FRACTIONS = {"thigh": (0.15, 0.32), "shank": (0.17, 0.33)}
#: subject values outside these envelopes are typing or unit errors, not people: (low, high), SI
SUBJECT_RANGES = {
    "height": (1.30, 2.20, "m"),        # adult stature, well outside 1st-99th percentiles
    "mass": (30.0, 160.0, "kg"),        # adult cyclists; a value in g or lb falls outside
    "crank_length": (0.140, 0.200, "m"),  # cranks sold are 145-200 mm
    "knee_width": (0.060, 0.150, "m"),  # femoral epicondyles, adults about 85-110 mm
    "ankle_width": (0.045, 0.110, "m"),  # malleoli, adults about 60-80 mm
}
#: lab frame: the largest angle, deg, between a measured axis (up: foot to hip in the static
#: trial; forward: the spindle's direction at the top of the crank circle; lateral: the crank
#: plane's normal) and the lab axis it is taken for. Standing legs and bikes lean far less than
#: 30 degrees; a lab rotated by 90 or 180 degrees is far outside it
LAB_AXIS_TOLERANCE_DEG = 30.0
#: inverse kinematics: the largest RMS error of any one marker over a trial, m. OpenSim's IK
#: best practice ("Simulation with OpenSim - Best Practices", OpenSim documentation) asks for an
#: RMS error under 2 cm and a maximum under 2-4 cm; this pipeline's markers
#: fit to about 0.4 mm, so 20 mm means a swapped label, a marker that fell off or a wrong set
IK_MAX_MARKER_RMS_M = 0.020

#: the leg's joint angles, deg, in OpenSim's convention (hip and knee flexion and ankle
#: dorsiflexion positive), on every route: the reference model's coordinate ranges
#: (LaiUhlrich2022.osim: hip flexion -30 to 120, knee 0 to 140, ankle -50 to 50), widened by 10
#: degrees for the inverse kinematics' noise. A reversed sign puts the knee's whole cycle below
#: zero; the virtual lab's cyclists (hip 35 to 92, knee 44 to 127, ankle -3 to 23) and the real
#: seated sprint (29 to 89, 29 to 121, -26 to 30) sit far inside
JOINT_RANGES_DEG = {"hip_flexion": (-40.0, 130.0), "knee_flexion": (-10.0, 150.0),
                    "ankle_dorsiflexion": (-60.0, 60.0)}
#: the least knee flexion range over a pedalling trial, deg, for telling radians read as degrees
#: (which move it by under 3) from a pedalling knee: a crank of at least 140 mm moves the foot by
#: 280 mm, and the knee by 80-83 degrees in the virtual lab and 92 in the real sprint
MIN_KNEE_RANGE_DEG = 30.0
#: the right pedal's point of application, m from the foot (OpenSim's talus origin, where the
#: model's forward kinematics puts it) that it must stay within at 95 % of the frames: it lies
#: under the forefoot, 0.14-0.16 m from the talus in the real sprint, in a foot about 0.26 m
#: long (de Leva 1996: 0.15 of stature); the other foot, the other pedal or another lab frame are
#: a crank diameter (0.3 m and more) or a body height away
PEDAL_POINT_MAX_FROM_FOOT_M = 0.25
#: the pedal's peak force over a trial, as a fraction of body weight, below which its channels
#: carry no load: the study's lightest condition (13 N m) peaks at 0.3-0.4 body weights in the
#: virtual lab, the real sprint at 1.4; a dead or unplugged channel reads noise
PEDAL_MIN_PEAK_FORCE_BW = 0.1

# --- The OpenSim route (trials processed in OpenSim: IK .mot + external loads .mot + .osim) ---
#: bodies and coordinates of the scaled model that the route maps onto the project's leg
#: (Rajagopal et al. 2016 / LaiUhlrich2022 naming, which OpenCap and most cycling models share)
OPENSIM_BODIES = {"thigh": "femur_r", "shank": "tibia_r", "foot": "talus_r", "loaded": "calcn_r",
                  "other_foot": "talus_l"}
OPENSIM_KNEE, OPENSIM_ANKLE = "knee_angle_r", "ankle_angle_r"
OPENSIM_MUSCLES = ("gasmed_r", "tibant_r")
#: the external-loads columns of the right and left pedal: force and point of application,
#: both in ground, each followed by X, Y, Z (Wilkinson's naming, then OpenSim's ground-force one)
OPENSIM_LOAD_PREFIXES = {"right": (("forceRight", "pointRight"), ("ground_force_r_v", "ground_force_r_p")),
                         "left": (("forceLeft", "pointLeft"), ("ground_force_l_v", "ground_force_l_p"))}
#: the steady part of a trial: the longest run of consecutive whole cycles whose cadences stay
#: within this fraction of the run's first cycle (a sprint starts from rest and ends coasting;
#: 10 %, the tolerance of the label check (LABEL_TOLERANCE), for the same reason)
STEADY_CADENCE_TOLERANCE = 0.10
#: a subject file's cadence or torque label that disagrees with the measured value by more than
#: this fraction gets a warning
LABEL_TOLERANCE = 0.10
#: Drillis & Contini (1966), as tabulated by Winter (2009, Biomechanics and Motor Control of Human
#: Movement, Fig. 4.1): shoulder (acromion) height is 0.818 of stature. The route estimates a
#: cyclist's height from the scaled model's acromion markers with it (height is reported only).
SHOULDER_HEIGHT_FRACTION = 0.818
SHOULDER_MARKERS = ("racr", "lacr")
#: what a trial whose ankle demand exceeds the muscles' capacity gets on the OpenSim route:
#: "reserve" (an ideal, penalised ankle torque, model.defaults.ReserveActuator), "strength" (the
#: whole triceps surae's F0, model.defaults.TRICEPS_SURAE_F0), "auto" (strength where that
#: capacity suffices, else the reserve) or "none" (as the study: the dynamics then cannot be met).
#: The study's own (virtual) trials always run with "none".
OPENSIM_ANKLE_SUPPORT = "reserve"

# --- Surface EMG (pipelines/processing/emg.py) ----------------------------------------------
#: band-pass of the raw surface EMG, Hz: 20 Hz high-pass, the corner at which De Luca et al. (2010,
#: J Biomech 43:1573) find movement artefact and baseline noise removed with the least loss of
#: EMG; 450 Hz low-pass, near SENIAM's "about 500 Hz" (Hermens et al. 2000, J Electromyogr
#: Kinesiol 10:361) and below a 2000 Hz recording's Nyquist frequency
EMG_BAND_HZ = (20.0, 450.0)
#: low-pass of the rectified EMG (the linear envelope), Hz: our choice, for a comparison with
#: the model's activations. Activation dynamics with the study's time constants (25-45 ms) pass
#: little above 1/(2 pi tau) = 3.5-6.4 Hz, so 10 Hz keeps every feature an activation can show
#: (and the first eight harmonics of a 70 rpm cycle) while smoothing the EMG's stochastic ripple
EMG_ENVELOPE_HZ = 10.0
#: order of both Butterworth designs, run forward and back (filtfilt): zero lag
EMG_FILTER_ORDER = 4

# --- Which EMG channels carry a muscle's signal (pipelines/processing/emg_checks.py) -----------
# The file's EMG is at the amplifier's output, its gain not stated, so every check is a ratio of
# the channel to itself; none is set from the lab's channels (their values: docs/modelling-choices.md).
#: a channel that takes at most this many distinct values over the whole record is flat (a lead
#: or cable off, an input shorted): a 16-bit converter has 65536 levels, and surface EMG at any
#: usable gain spans hundreds of them (the lab's channels: 771 to 10002), while an unconnected
#: input sits on the few levels of the converter's own noise; 16 levels are 4 bits of it
EMG_FLAT_MAX_LEVELS = 16
#: a sample within this fraction of the channel's range (minimum to maximum) of its maximum or
#: minimum, held there for EMG_CLIP_MIN_HOLD_S or longer, is at a rail
EMG_CLIP_TOLERANCE = 0.001
#: ... for this long, s: a 50 or 60 Hz sinusoid stays within 0.1 % of its range of a peak for
#: under 0.4 ms, and an EMG's own peaks (20-450 Hz) pass as fast, while a saturated amplifier holds
#: the rail as long as its input lies beyond it
EMG_CLIP_MIN_HOLD_S = 0.001
#: a channel with more than this fraction of its samples at a rail is clipped: an EMG that stays
#: inside the amplifier's range reaches its extremes in isolated samples (a Gaussian-like signal
#: has a handful of its 50 000 within 0.1 % of its range of either extreme), while a saturated
#: amplifier holds the rail through every burst; 1 % of the record is a substantial part of it
EMG_CLIP_MAX_FRACTION = 0.01
#: the mains frequencies (Hz) whose harmonics a hum puts into the band: 50 Hz grids and 60 Hz ones
EMG_MAINS_HZ = (50.0, 60.0)
#: the half width of each mains line, Hz, in a spectrum of 1 Hz resolution: a grid holds its
#: frequency within a fraction of a hertz, and the Hann window spreads a line over two bins
#: either side of it
EMG_MAINS_LINE_HALF_WIDTH_HZ = 2.0
#: Welch's segments for a channel's power spectrum, s (1 Hz resolution, Hann window)
EMG_SPECTRUM_SEGMENT_S = 1.0
#: a channel with more than this fraction of its power in the band (EMG_BAND_HZ) on the mains
#: lines is mains hum: the lines cover about a tenth of the band (nine 5 Hz lines of 50 Hz in
#: 430 Hz), so a broadband EMG puts about a tenth of its power there and a hum nearly all; more
#: than half means interference, not a muscle, carries the band
EMG_MAINS_MAX_FRACTION = 0.5
#: the percentiles of a channel's envelope over the record that give its modulation, the ratio
#: of its loud level to its quiet level
EMG_MODULATION_PERCENTILES = (5.0, 95.0)
#: a channel whose envelope's modulation stays below this (6 dB) and whose spectrum is white
#: (EMG_NOISE_MIN_MEDIAN_HZ) is a noise floor: every muscle this pipeline compares bursts and
#: rests once a crank cycle in pedalling (Hug & Dorel 2009, J Electromyogr Kinesiol 19:182,
#: review the patterns), while stationary noise's envelope varies by its ripple only (about 1.5
#: with these filters: tests/test_emg_checks.py)
EMG_NOISE_MIN_MODULATION = 2.0
#: ... and whose power spectrum's median frequency in the band lies above this, Hz: white noise
#: in the 20-450 Hz band has its median at the band's middle, 235 Hz, while surface EMG's power
#: lies mostly at 50-150 Hz (De Luca 2002, Surface electromyography: detection and recording,
#: DelSys Inc.); 175 Hz lies between. So a muscle active throughout the cycle (unmodulated, but
#: with EMG's spectrum) is not called noise
EMG_NOISE_MIN_MEDIAN_HZ = 175.0


@dataclass(frozen=True)
class Options:
    """Deliberate departures from the defaults above, each recorded in the processing report
    (here, not in pipelines.processing.process: a process that only hands work to another
    makes them without importing processing and SciPy)."""

    allow: frozenset[str] = frozenset()   # plausibility checks overridden (plausibility.OVERRIDABLE)
    rotate_lab: bool = False              # rotate a lab frame other than x forward, y up
