"""Every constant of the virtual lab, in one place (SI units; sources or reasons beside each).

These describe the *world* the lab records, not the model the pipeline fits: the cyclists'
anthropometry, the bike fit, the movement and the instruments.
"""
from __future__ import annotations

import math

# --- Cohort (study 2.5: three female cyclists) --------------------------------------------
N_CYCLISTS = 3
HEIGHT_MEAN_M, HEIGHT_SD_M = 1.692, 0.042   # study 2.5
MASS_MEAN_KG, MASS_SD_KG = 66.3, 2.0        # study 2.5
SEX = "F"

# --- Female segment parameters, de Leva (1996, J Biomech 29:1223), Table 4 -------------------
# lengths as fractions of stature (de Leva's female reference stature 1.735 m), masses as
# fractions of body mass, centre of mass from the proximal joint as a fraction of length,
# radii of gyration (sagittal, transverse, longitudinal) as fractions of length.
DE_LEVA_STATURE_M = 1.735
THIGH_LENGTH_FRAC = 0.3685 / DE_LEVA_STATURE_M    # hip centre to knee centre
SHANK_LENGTH_FRAC = 0.4323 / DE_LEVA_STATURE_M    # knee centre to lateral malleolus
FOOT_LENGTH_FRAC = 0.2283 / DE_LEVA_STATURE_M     # heel to tip of the longest toe
THIGH_MASS_FRAC, SHANK_MASS_FRAC, FOOT_MASS_FRAC = 0.1478, 0.0481, 0.0129
THIGH_COM_FRAC, SHANK_COM_FRAC, FOOT_COM_FRAC = 0.3612, 0.4416, 0.4014  # foot: from the heel
THIGH_GYRATION = (0.364, 0.162, 0.369)  # about the segment's (x, y, z): y is its long axis
SHANK_GYRATION = (0.267, 0.093, 0.271)
FOOT_GYRATION = (0.139, 0.299, 0.279)   # foot: long axis is x (heel to toe)
#: ankle centre above the sole and behind the heel-toe line origin, fractions of foot length
#: (our estimate from de Leva's foot geometry; a lab measures it as malleolus height)
ANKLE_HEIGHT_FRAC = 0.29
ANKLE_FROM_HEEL_FRAC = 0.25
#: cleat under the first metatarsal head, from the heel, fraction of foot length (bike-fit
#: convention: the pedal spindle under the ball of the foot)
CLEAT_FROM_HEEL_FRAC = 0.72
SHOE_SOLE_M = 0.010        # shoe sole under the foot
PEDAL_STACK_M = 0.012      # sole to spindle axis
SHOE_MASS_KG = 0.30        # cycling shoe, added to the foot (typical road shoe)
PEDAL_MASS_KG = 0.15       # pedal body, welded to the foot at the spindle (typical road pedal)
#: knee and ankle widths (epicondyles, malleoli) as fractions of stature, for the subject file;
#: about 9.6 and 6.8 cm at the cohort's mean height (typical adult female calliper values)
KNEE_WIDTH_FRAC = 0.057
ANKLE_WIDTH_FRAC = 0.040

# --- Bike fit ---------------------------------------------------------------------------------
#: crank length (m) by stature: 170 mm below 1.65 m, 172.5 mm to 1.72 m, 175 mm above
CRANK_LENGTH_BY_STATURE = ((1.65, 0.170), (1.72, 0.1725), (math.inf, 0.175))
SEAT_TUBE_ANGLE = math.radians(73.5)   # road frames 72-74 degrees
#: the saddle (hip centre on the seat-tube line) is placed where the knee's least and greatest
#: flexion and its range are closest, in the least-squares sense, to the published measurements
#: below (KNEE_TARGETS_DEG); a distance outside an interval counts from its nearer end.
#: The rigid leg cannot meet all three: with de Leva's female leg and these cranks, the knee's
#: range at a least flexion of 46 degrees is about 80 degrees (docs/virtual-lab.md)
SADDLE_SEARCH_STEP_M = 0.002   # grid on which the fit brackets its optimum before refining it
CRANK_CENTRE = (0.60, 0.30, 0.0)       # bottom bracket in the lab frame, m (anywhere will do)
PEDAL_LATERAL_M = 0.090                 # right pedal centre from the bike's mid-plane, m
HIP_LATERAL_M = 0.090                   # right hip centre from the mid-plane: leg plane vertical

# --- Movement -----------------------------------------------------------------------------------
#: Published joint angles of submaximal seated cycling, degrees (flexion / dorsiflexion positive):
#: Ericson MO, Nisell R, Nemeth G (1988) J Orthop Sports Phys Ther 9:273-278: six subjects on an
#: ergometer, sagittal cine film at 60 Hz; least and greatest angles over the cycle. Pedalling rate
#: had no significant effect on the joint motions; workload a small but significant one (changes
#: of about 2 degrees, which the authors judge of no clinical relevance).
ERICSON_1988_DEG = {"knee_flexion": (46.0, 112.0), "ankle_dorsiflexion": (-2.0, 22.0),
                    "hip_flexion": (32.0, 70.0)}
#: Yum H, Kim H, Lee T, Park MS, Lee SY (2021) Cycling kinematics in healthy adults for
#: musculoskeletal rehabilitation guidance. BMC Musculoskelet Disord 22:1044: 31 adults, 3-D
#: motion capture, saddle at 85.5 % of inseam; sagittal ranges of motion (no sex or age effect)
YUM_2021_RANGE_DEG = {"knee_flexion": 75.2, "ankle_dorsiflexion": 26.9, "hip_flexion": 43.9}
#: the knee targets of the bike fit, deg: (least flexion, greatest flexion, range), each an
#: interval spanned by the measurements above
KNEE_TARGETS_DEG = {
    "least": (ERICSON_1988_DEG["knee_flexion"][0],) * 2,
    "greatest": (ERICSON_1988_DEG["knee_flexion"][1],) * 2,
    "range": (ERICSON_1988_DEG["knee_flexion"][1] - ERICSON_1988_DEG["knee_flexion"][0],
              YUM_2021_RANGE_DEG["knee_flexion"]),
}
#: ankle dorsiflexion over the crank cycle: the shape measured in the real recording (its
#: Fourier series, pipelines/virtual_lab/measured.py) rescaled to this cyclist's range about the
#: mid-range. Range drawn per cyclist, uniformly between the two published ranges (24 and 26.9
#: degrees); mid-range Ericson's (-2 + 22) / 2 = 10 degrees dorsiflexion (the only source here that
#: gives the ankle's absolute angles; its zero is standing, as the lab's)
ANKLE_RANGE = (math.radians(ERICSON_1988_DEG["ankle_dorsiflexion"][1] - ERICSON_1988_DEG["ankle_dorsiflexion"][0]),
               math.radians(YUM_2021_RANGE_DEG["ankle_dorsiflexion"]))
ANKLE_MID = math.radians(0.5 * sum(ERICSON_1988_DEG["ankle_dorsiflexion"]))
#: neither cadence nor load changes the joint patterns: Ericson et al. found no significant effect
#: of pedalling rate, and workload effects of about 2 degrees without a direction we could use
#: (the defaults below). Sanderson, Martin, Honeyman & Keefer (2006, J Electromyogr Kinesiol
#: 16:642) did find one, from 50 to 110 rpm at 200 W: the ankle more plantarflexed and its range
#: smaller. A slope per 20 rpm of cadence above ANKLE_SLOPE_REFERENCE_RPM, of the range
#: (ANKLE_RANGE_SLOPE, rad) and of the mid-range (ANKLE_MID_SLOPE, rad, dorsiflexion positive),
#: gives every cyclist that dependence; docs/modelling-choices.md gives the plausible values.
ANKLE_RANGE_SLOPE = 0.0
ANKLE_MID_SLOPE = 0.0
ANKLE_SLOPE_REFERENCE_RPM = 60.0
#: the ankle pattern's timing: a shift of the measured shape in crank angle (rad, positive: later
#: in the cycle), the knee and hip following through the loop closure on the crank. The shape is
#: the real recording's, so by default its timing too (0); docs/modelling-choices.md gives the
#: plausible shifts
ANKLE_PHASE = 0.0

#: hip joint centre sway on the saddle (amplitude per axis, m) at once and twice the crank
#: frequency, and thigh axial rotation (rad): small
HIP_SWAY_M = (0.004, 0.003, 0.002)
HIP_ROTATION_AMPLITUDE = math.radians(2.0)
#: fluctuation of crank angular velocity at twice the crank frequency (two power strokes),
#: fraction of the mean; larger at high torque and low cadence
CADENCE_FLUCTUATION = {"high_torque": 0.03, "low_torque": 0.01}
HIGH_TORQUE_NM = 30.0

# --- Trials and instruments -------------------------------------------------------------------
MARKER_RATE_HZ = 100.0                  # study 2.5 (Optotrak)
ANALOG_RATE_HZ = 2000.0                 # study 2.5 (Powerforce pedals)
CYCLES_PER_TRIAL = 10                   # at least 8 whole cycles
STATIC_DURATION_S = 2.0
MARKER_NOISE_M = 0.0005                 # 0.5 mm
MARKER_PLACEMENT_SD_M = 0.005           # where the marker lands relative to the nominal spot
GAPS_PER_TRIAL = 3
GAP_FRAMES = (3, 10)                    # 30-100 ms: short enough for a spline gap filler
FORCE_NOISE_N = 2.0                     # pedal force channel noise, N
#: cycle-to-cycle variation of pedal-force magnitude (fraction, one value per cycle)
FORCE_CYCLE_SD = 0.03
#: Kautz et al. (1991) group used for each condition's pedal-force shape: the high-workload
#: group for the 44 N m condition, the low-workload group for the rest
KAUTZ_GROUP = {"high": 1, "low": 0}
