"""The virtual cohort: three female cyclists, their legs and their bikes."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from model.leg import Leg, Segment
from pipelines.virtual_lab import world


@dataclass(frozen=True)
class Cyclist:
    """A cyclist of the virtual lab and her bike fit (SI units)."""

    id: str
    height: float            # m
    mass: float              # kg
    sex: str
    crank_length: float      # m
    knee_width: float        # m, epicondyle to epicondyle (a lab measures it with calipers)
    ankle_width: float       # m, malleolus to malleolus
    leg: Leg
    foot_length: float       # m
    ankle_height: float      # m, ankle centre above the sole
    hip_offset: tuple[float, float, float]  # hip centre from the crank centre, m
    ankle_mid: float         # rad, mid-range of this cyclist's ankle dorsiflexion
    ankle_range: float       # rad, its range over the cycle
    ankle_phase: float = world.ANKLE_PHASE              # rad of crank angle, the pattern's shift
    ankle_range_slope: float = world.ANKLE_RANGE_SLOPE  # rad per 20 rpm above the reference cadence
    ankle_mid_slope: float = world.ANKLE_MID_SLOPE      # rad per 20 rpm above the reference cadence

    def ankle_at(self, cadence_rpm: float) -> tuple[float, float]:
        """(mid-range, range) of the ankle pattern at a cadence (rad): with a slope, they change
        by it per 20 rpm above settings.ANKLE_SLOPE_REFERENCE_RPM."""
        if not (self.ankle_range_slope or self.ankle_mid_slope):
            return self.ankle_mid, self.ankle_range
        k = (cadence_rpm - world.ANKLE_SLOPE_REFERENCE_RPM) / 20.0
        return self.ankle_mid + self.ankle_mid_slope * k, self.ankle_range + self.ankle_range_slope * k


@dataclass(frozen=True)
class LabOverrides:
    """Deliberate departures from the lab's movement settings, for the robustness sweeps
    (pipelines/study/robustness_inputs.py). None keeps the setting; the default changes nothing.

    ankle_range: rad, every cyclist's ankle dorsiflexion range over the cycle, about the same
        mid-range (settings.ANKLE_MID), instead of the per-cyclist draw from settings.ANKLE_RANGE
        (the draw is still made, so every other random choice stays the same).
    knee_range: rad, the knee flexion range the saddle fit aims at, alone, instead of
        settings.KNEE_TARGETS_DEG; where the rigid leg cannot reach it, the saddle goes where
        its range comes closest (the achieved range is recorded in the lab's stamp).
    ankle_phase: rad of crank angle, the ankle pattern's shift (settings.ANKLE_PHASE); the
        saddle fit sees the shifted pattern.
    ankle_range_slope, ankle_mid_slope: rad per 20 rpm above settings.ANKLE_SLOPE_REFERENCE_RPM,
        the ankle range's and mid-range's cadence dependence (settings.ANKLE_RANGE_SLOPE).
    """

    ankle_range: float | None = None
    knee_range: float | None = None
    ankle_phase: float | None = None
    ankle_range_slope: float | None = None
    ankle_mid_slope: float | None = None

    def __post_init__(self):
        for name in ("ankle_range", "knee_range"):
            v = getattr(self, name)
            if v is not None and not (0.0 < v < math.pi):
                raise ValueError(f"LabOverrides.{name} = {v!r} rad: give a range between 0 and "
                                 "pi rad (convert degrees with math.radians)")
        if self.ankle_phase is not None and not abs(self.ankle_phase) <= math.pi:
            raise ValueError(f"LabOverrides.ankle_phase = {self.ankle_phase!r} rad: give a shift "
                             "between -pi and pi rad (convert degrees with math.radians)")

    @property
    def is_default(self) -> bool:
        return all(getattr(self, f) is None for f in _OVERRIDE_FIELDS)

    def knee_targets(self) -> dict[str, tuple[float, float]]:
        """The saddle fit's targets, deg (knee_misfit)."""
        if self.knee_range is None:
            return world.KNEE_TARGETS_DEG
        return {"range": (math.degrees(self.knee_range),) * 2}

    def to_json(self) -> dict[str, float]:
        """The overrides that are set, in degrees (empty for the default lab)."""
        return {_JSON_NAME[f]: math.degrees(getattr(self, f)) for f in _OVERRIDE_FIELDS
                if getattr(self, f) is not None}


_OVERRIDE_FIELDS = ("ankle_range", "knee_range", "ankle_phase", "ankle_range_slope", "ankle_mid_slope")
_JSON_NAME = {"ankle_range": "ankle_range_deg", "knee_range": "knee_range_deg", "ankle_phase": "ankle_phase_deg",
              "ankle_range_slope": "ankle_range_slope_deg_per_20rpm",
              "ankle_mid_slope": "ankle_mid_slope_deg_per_20rpm"}


def _standardised(rng: np.random.Generator, n: int) -> np.ndarray:
    """n draws rescaled to sample mean 0 and sample s.d. 1, so the cohort has the study's
    mean and s.d. exactly."""
    z = rng.standard_normal(n)
    return (z - z.mean()) / z.std(ddof=1)


def female_leg(height: float, mass: float) -> tuple[Leg, float, float]:
    """The leg of a female cyclist from de Leva (1996): (Leg, foot length, ankle height)."""
    L_t, L_s = world.THIGH_LENGTH_FRAC * height, world.SHANK_LENGTH_FRAC * height
    L_f = world.FOOT_LENGTH_FRAC * height
    h_a = world.ANKLE_HEIGHT_FRAC * L_f
    heel_x = -world.ANKLE_FROM_HEEL_FRAC * L_f          # heel, in the foot frame (origin at ankle)
    sole_y = -(h_a + world.SHOE_SOLE_M)
    spindle = (heel_x + world.CLEAT_FROM_HEEL_FRAC * L_f, sole_y - world.PEDAL_STACK_M, 0.0)

    def segment(name, m, com, length, gyration):
        return Segment(name, m, tuple(com), tuple(m * (g * length) ** 2 for g in gyration))

    thigh = segment("thigh", world.THIGH_MASS_FRAC * mass, (0.0, -world.THIGH_COM_FRAC * L_t, 0.0), L_t,
                    world.THIGH_GYRATION)
    shank = segment("shank", world.SHANK_MASS_FRAC * mass, (0.0, -world.SHANK_COM_FRAC * L_s, 0.0), L_s,
                    world.SHANK_GYRATION)
    # foot + shoe + pedal: combined mass and centre of mass; inertia of the foot alone plus the
    # point masses (the shoe at the foot's centre of mass, the pedal at the spindle)
    m_foot = world.FOOT_MASS_FRAC * mass
    com_foot = np.array([heel_x + world.FOOT_COM_FRAC * L_f, 0.5 * sole_y, 0.0])
    m_total = m_foot + world.SHOE_MASS_KG + world.PEDAL_MASS_KG
    com = ((m_foot + world.SHOE_MASS_KG) * com_foot + world.PEDAL_MASS_KG * np.array(spindle)) / m_total
    I = np.array([(m_foot * (g * L_f) ** 2) for g in world.FOOT_GYRATION])
    for m_pt, p in ((m_foot + world.SHOE_MASS_KG, com_foot), (world.PEDAL_MASS_KG, np.array(spindle))):
        d = p - com
        I += m_pt * (d @ d - d**2)  # parallel axis, principal axes kept (all offsets in x-y)
    foot = Segment("foot", m_total, tuple(com), tuple(I))
    return Leg.straight(L_t, L_s, spindle=spindle, thigh=thigh, shank=shank, foot=foot), L_f, h_a


def crank_length_for(height: float) -> float:
    return next(L for limit, L in world.CRANK_LENGTH_BY_STATURE if height < limit)


#: crank angles at which the bike fit evaluates the knee, rad
FIT_GRID = np.linspace(0.0, 2 * math.pi, 721)


def knee_over_cycle(hip: np.ndarray, leg: Leg, crank_length: float, ankle_mid: float,
                    ankle_range: float, ankle_phase: float = 0.0) -> np.ndarray:
    """Knee flexion (rad) on FIT_GRID of a planar leg with its hip at `hip` (x, y) from the crank
    centre and this cyclist's ankle pattern. Raises ValueError if the leg cannot reach."""
    from pipelines.virtual_lab.kinematics import ankle_pattern, planar_leg_angles
    spindle = crank_length * np.stack([np.sin(FIT_GRID), np.cos(FIT_GRID)], -1)
    _, knee = planar_leg_angles(np.broadcast_to(hip, spindle.shape), spindle,
                                ankle_pattern(FIT_GRID, ankle_mid, ankle_range, ankle_phase), leg)
    return knee


def knee_misfit(knee: np.ndarray, targets: dict[str, tuple[float, float]] = world.KNEE_TARGETS_DEG) -> float:
    """Sum of squared distances (deg^2) of the knee's least and greatest flexion and its range
    from the target intervals (deg; the published ones, settings.KNEE_TARGETS_DEG, unless an
    override gives others); zero inside an interval."""
    q = np.degrees(knee)
    values = {"least": q.min(), "greatest": q.max(), "range": np.ptp(q)}
    total = 0.0
    for name, (lo, hi) in targets.items():
        total += max(lo - values[name], 0.0, values[name] - hi) ** 2
    return float(total)


def fit_saddle(leg: Leg, crank_length: float, ankle_mid: float, ankle_range: float,
               targets: dict[str, tuple[float, float]] = world.KNEE_TARGETS_DEG,
               ankle_phase: float = 0.0) -> np.ndarray:
    """Hip centre (x, y) from the crank centre on the seat-tube line, at the distance whose knee
    comes closest to the target knee angles (knee_misfit): a grid from half the leg's length
    out to where it can no longer reach every crank angle, then refined around its best point."""
    u = np.array([-math.cos(world.SEAT_TUBE_ANGLE), math.sin(world.SEAT_TUBE_ANGLE)])

    def misfit(d: float) -> float:
        return knee_misfit(knee_over_cycle(d * u, leg, crank_length, ankle_mid, ankle_range, ankle_phase),
                           targets)

    grid, costs = [], []
    d = 0.5 * (leg.thigh_length + leg.shank_length)
    while True:
        try:
            costs.append(misfit(d))
        except ValueError:
            break
        grid.append(d)
        d += world.SADDLE_SEARCH_STEP_M
    if len(grid) < 3:
        raise ValueError("the leg cannot reach the pedals from the seat-tube line")
    i = int(np.clip(np.argmin(costs), 1, len(grid) - 2))
    best = minimize_scalar(misfit, bounds=(grid[i - 1], grid[i + 1]), method="bounded",
                           options={"xatol": 1e-9})
    return float(best.x) * u


def cohort_ids() -> list[str]:
    """The cyclists' ids, C01 to C03 (make_cohort), without drawing the cohort."""
    return [f"C{i + 1:02d}" for i in range(world.N_CYCLISTS)]


def make_cohort(rng: np.random.Generator, overrides: LabOverrides = LabOverrides()) -> list[Cyclist]:
    """Three cyclists with the study's mean and s.d. of height and mass (taller, heavier), and
    the movement settings' `overrides` (the same random draws either way)."""
    heights = np.sort(world.HEIGHT_MEAN_M + world.HEIGHT_SD_M * _standardised(rng, world.N_CYCLISTS))
    masses = np.sort(world.MASS_MEAN_KG + world.MASS_SD_KG * _standardised(rng, world.N_CYCLISTS))
    order = rng.permutation(world.N_CYCLISTS)  # ids do not give away the height order
    cyclists = []
    for i, j in enumerate(order):
        # as a lab records them: stature to the millimetre, mass to 0.1 kg
        h, m = round(float(heights[j]), 3), round(float(masses[j]), 1)
        leg, L_f, h_a = female_leg(h, m)
        crank = crank_length_for(h)
        a_range = float(rng.uniform(*world.ANKLE_RANGE))
        if overrides.ankle_range is not None:
            a_range = float(overrides.ankle_range)
        phase = world.ANKLE_PHASE if overrides.ankle_phase is None else float(overrides.ankle_phase)
        hip_xy = fit_saddle(leg, crank, world.ANKLE_MID, a_range, overrides.knee_targets(), phase)
        cyclists.append(Cyclist(
            id=cohort_ids()[i], height=h, mass=m, sex=world.SEX, crank_length=crank,
            knee_width=round(world.KNEE_WIDTH_FRAC * h, 3), ankle_width=round(world.ANKLE_WIDTH_FRAC * h, 3),
            leg=leg, foot_length=L_f, ankle_height=h_a,
            hip_offset=(float(hip_xy[0]), float(hip_xy[1]), world.HIP_LATERAL_M - world.PEDAL_LATERAL_M),
            ankle_mid=world.ANKLE_MID, ankle_range=a_range, ankle_phase=phase,
            ankle_range_slope=world.ANKLE_RANGE_SLOPE if overrides.ankle_range_slope is None else float(overrides.ankle_range_slope),
            ankle_mid_slope=world.ANKLE_MID_SLOPE if overrides.ankle_mid_slope is None else float(overrides.ankle_mid_slope)))
    return cyclists


def fitted_knee_deg(c: Cyclist) -> dict[str, float]:
    """The knee flexion of the cyclist's bike fit (planar leg, no sway), deg: least, greatest
    and range over the crank cycle."""
    q = np.degrees(knee_over_cycle(np.asarray(c.hip_offset[:2]), c.leg, c.crank_length,
                                   c.ankle_mid, c.ankle_range, c.ankle_phase))
    return {"least": float(q.min()), "greatest": float(q.max()), "range": float(np.ptp(q))}
