"""Every modelling constant of the project, in one place (SI units unless a name says otherwise).

Each value names its source; `docs/modelling-choices.md` gives the reasoning. To try other values,
build your own instances (`dataclasses.replace(DEFAULT_CURVES, gamma=0.5)`,
`FibreType(...)`, `replace(GASMED, F0=...)`) and pass them to the functions that take them; nothing
in the library reads a constant from anywhere else.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from model.fibres import FibreType
from model.muscle_sets import Muscle, MuscleSet, MuscleSetError, load_muscle_set, reference_unit

# --- Fibre types (study section 2.4) -----------------------------------------------------------
#: tau_act / tau_deact for every type (study section 2.4, after its reference [26]).
ACT_DEACT_RATIO = 0.6

SLOW = FibreType.from_activation_ratio("slow", V0=5.0, k=0.18, tau_act=0.045,
                                       act_deact_ratio=ACT_DEACT_RATIO)
MIXED = FibreType.from_activation_ratio("mixed", V0=7.5, k=0.235, tau_act=0.035,
                                        act_deact_ratio=ACT_DEACT_RATIO)
FAST = FibreType.from_activation_ratio("fast", V0=10.0, k=0.25, tau_act=0.025,
                                       act_deact_ratio=ACT_DEACT_RATIO)
FIBRE_TYPES: dict[str, FibreType] = {f.name: f for f in (SLOW, MIXED, FAST)}
# MIXED is the mean of SLOW and FAST in V0, k and tau_act; its metabolic rate is the mean of
# theirs at every normalised velocity, because the metabolic scaling C(V0) = s(V0) V0 is linear
# in V0 (model.metabolics.MetabolicScaling; study 2.3).

#: The study's two plantarflexor fibre combinations (study section 2.4).
FIBRE_COMBINATIONS: dict[str, tuple[FibreType, FibreType]] = {
    "slow-fast": (SLOW, FAST),
    "mixed-mixed": (MIXED, MIXED),
}


# --- Curve shapes -------------------------------------------------------------------------------
@dataclass(frozen=True)
class CurveParameters:
    """Shape constants of the normalised muscle curves (all dimensionless).

    gamma : width of the Gaussian active force-length curve, exp(-(l-1)^2/gamma)
        (Thelen 2003, J Biomech Eng 125:70; OpenSim Thelen2003Muscle `KshapeActive`).
    kPE : exponential shape of the passive force-length curve (OpenSim Thelen2003Muscle
        `KshapePassive`; De Groote et al. 2016, Ann Biomed Eng 44:2922).
    e0 : fibre strain at which passive force equals F0 (same sources, `FmaxMuscleStrain`).
    l_min : normalised length at which the passive curve is shifted to zero, so passive force is
        never negative (the offset of OpenSim 4's DeGrooteFregly2016Muscle, whose minimum
        normalised fibre length is 0.2); it leaves f_P(l0) = 0.018.
    fv_ecc_max : asymptote of the lengthening force-velocity branch, F/F0 as lengthening
        velocity grows (Thelen 2003 `Flen` = 1.8; Katz 1939, J Physiol 96:45).
    meta_ecc_floor : asymptote of the lengthening metabolic branch as a fraction of the
        isometric rate phi(0); active stretch liberates less energy than isometric contraction
        (Abbott, Aubert & Hill 1951; Constable et al. 1997, J Physiol 505:205). Our choice of
        value, not a fitted one.
    act_smoothing : steepness b of the tanh switch between activation and deactivation time
        constants, per unit of (u - a) (De Groote et al. 2016 use b = 10).
    """

    gamma: float = 0.45
    kPE: float = 4.0
    e0: float = 0.6
    l_min: float = 0.2
    fv_ecc_max: float = 1.8
    meta_ecc_floor: float = 0.5
    act_smoothing: float = 10.0


DEFAULT_CURVES = CurveParameters()


# --- Metabolic model (study section 2.3) -------------------------------------------------------
#: Minetti & Alexander (1997, J Theor Biol 186:467) rate function
#: phi(v) = (n0 + n1 v + n2 v^2) / (1 + d1 v + d2 v^2 + d3 v^3), v = shortening velocity / V0.
MINETTI_NUMERATOR = (0.054, 0.506, 2.46)
MINETTI_DENOMINATOR = (1.0, -1.13, 12.8, -1.64)

#: Peak mechanical efficiency (work / (work + heat)) that the fibre-type metabolic scaling is
#: calibrated to. Barclay, Weber & Gibbs (2004, J Physiol 559:519): initial efficiency of mouse
#: soleus (slow) 0.30 +/- 0.01 and EDL (fast) 0.23 +/- 0.01, the mouse data behind the study's
#: reference [40] lineage (Barclay et al. 1993, J Physiol 472:61 found the same ordering).
PEAK_EFFICIENCY_SLOW = 0.30
PEAK_EFFICIENCY_FAST = 0.23
#: Published (slow, fast) peak efficiencies the calibration can take, by source name; the first
#: entry is the default (the two constants above). The robustness study runs every entry
#: (pipelines/study/robustness_sweeps.py); docs/modelling-choices.md cites each.
PEAK_EFFICIENCY_SOURCES: dict[str, tuple[float, float]] = {
    "barclay2004": (PEAK_EFFICIENCY_SLOW, PEAK_EFFICIENCY_FAST),
    # the same paper's net efficiency (work over initial + recovery enthalpy, 10 contractions):
    # soleus 0.126 +/- 0.007, EDL 0.117 +/- 0.005 - the whole metabolic cost, not only the
    # contractile one
    "barclay2004_net": (0.126, 0.117),
    # He, Bottinelli, Pellegrino, Ferenczi & Reggiani (2000) Biophys J 79:945: human permeabilised
    # single fibres, 12 C; maximum efficiency "similar (0.21-0.27) for all fiber types" (type 1,
    # 2A, 2A-2B): both at the range's midpoint, i.e. no difference between the types
    "he2000_human": (0.24, 0.24),
    # Curtin & Woledge (1993), dogfish myotomal fibres in sinusoidal work loops, 12 C: red (slow)
    # 0.507 +/- 0.045 (J Exp Biol 185:195), white (fast) 0.41 +/- 0.02 (J Exp Biol 183:137)
    "curtin_woledge1993": (0.507, 0.41),
}


# --- Costs (study 2.6, eqs. 2.2-2.4) ------------------------------------------------------------
@dataclass(frozen=True)
class CostConstants:
    """One set of scaling and weighting constants for every simulation (study 2.6: "kept
    constant for all simulations"); these defaults are the study's, so a problem built with
    them is the study's problem.

    s_phy, s_track : scale the physiological and tracking terms (eq. 2.2); dimensionless.
    s_meta : kg m / W (pedalling; kg / W isometric): brings the metabolic term of eq. 2.4 to the
        order of the activation term. None (the default): the muscle set's own
        (`MuscleSet.s_meta`, declared with each set below), since the rule that sets it
        (model/cost_scaling.py) depends on the set's muscles; a number here overrides it.
    s_act : dimensionless; 1, so that the activation term stays as eq. 2.3 has it (of order
        0.01-1) and the metabolic term is scaled to it (the scaling rule).
    w_meta, w_act = 1 - w_meta : the weights of eq. 2.4. 0.95: the lowest value of the robustness
        grid (pipelines.study.robustness_sweeps.W_META_VALUES) at which every pedalling simulation of the
        study keeps the metabolic share of J_phy above the study's 0.7 (at 0.9, 60 rpm / 44 N m
        had 0.67), chosen by that constraint alone; no w_meta up to 0.99 brings the isometric task
        there (docs/modelling-choices.md, "The scaling rule").
    """

    s_phy: float = 1.0
    s_track: float = 100.0
    s_meta: float | None = None
    s_act: float = 1.0
    w_meta: float = 0.95
    w_act: float = 0.05


DEFAULT_COST_CONSTANTS = CostConstants()

#: The simulation from which the scaling rule (model/cost_scaling.py) sets s_meta: cyclist,
#: condition and fibre combination, solved under the min-activation cost with seed 0 (study 2.6
#: leaves the choice open; docs/modelling-choices.md, "The scaling rule"). A batch without this
#: trial (a user's own recordings) takes its first slow-fast pedalling trial at the lowest
#: cadence instead (pipelines.study.jobs.reference_trial).
REFERENCE_SIMULATION = ("C01", "60rpm_13Nm", "slow-fast")


# --- Muscles (reference_data/models/LaiUhlrich2022.osim; model/muscle_sets.py) ----------------
#: Each muscle's architecture as the reference model declares it (F0, l0, l_ts, alpha0), read from
#: its .osim file by name. Medial gastrocnemius: the study's plantarflexor.
GASMED = reference_unit("gasmed_r")
#: Tibialis anterior: the dorsiflexor.
TIBANT = reference_unit("tibant_r")
#: Fibre type of the dorsiflexor in every simulation (study section 2.4).
DORSIFLEXOR_FIBRE = MIXED

#: The study's muscles (section 2.2; its Discussion notes the missing synergists): gasmed_r split
#: into two units with equal F0 shares, one per fibre type of the combination (pf1, pf2), and
#: tibant_r (df) of DORSIFLEXOR_FIBRE.
#: s_meta (kg m / W): the scaling rule (model/cost_scaling.py) applied to REFERENCE_SIMULATION with
#: these muscles and the defaults above, s_meta = s_act A / M = 0.002444555 / 0.08400214 (the
#: virtual cohort at seed 0); the report applies the rule again at every run and says when this
#: value is no longer the rule's (after an edit of the model or the data).
STUDY_MUSCLES = MuscleSet("study", (
    Muscle("gasmed_r", label=""),
    Muscle("tibant_r", label="df", shares=(), fibre=DORSIFLEXOR_FIBRE.name)),
    description="the study's: gasmed_r as two fibre-type units, tibant_r", s_meta=0.0291011)
#: The whole triceps surae: both gastrocnemii (biarticular: they act at the knee too) and the
#: soleus, each split by the study's rule, and tibant_r. The real cyclist's own scaled model
#: names the lateral gastrocnemius gaslat140_r (reference_data/wilkinson-seated-sprint).
TRICEPS_SURAE = MuscleSet("triceps-surae", (
    Muscle("gasmed_r", label="gasmed_"),
    Muscle("gaslat_r", label="gaslat_", aliases=("gaslat140_r",)),
    Muscle("soleus_r", label="soleus_"),
    Muscle("tibant_r", label="df", shares=(), fibre=DORSIFLEXOR_FIBRE.name)),
    description="gasmed_r, gaslat_r and soleus_r, each as two fibre-type units, tibant_r",
    # the scaling rule with these muscles, as for STUDY_MUSCLES: 0.09875341 / 0.4065177
    s_meta=0.242925)
#: Fibre type of each knee muscle of LEG_MUSCLES, one unit each (not split: the study's question
#: is asked of the plantarflexors). Human vastus lateralis, rectus femoris and the hamstrings hold
#: about 35-65 % type I fibres at autopsy (Johnson, Polgar, Weightman & Appleton 1973, J Neurol
#: Sci 18:111), neither a slow nor a fast muscle: the mixed type, as the dorsiflexor's.
KNEE_MUSCLE_FIBRE = MIXED
#: The knee's muscles of the reference model beside the triceps surae and tibant_r, so that the
#: knee can be driven by muscles (ModelSettings.knee "muscles"): the three vasti, rectus femoris
#: (hip and knee) and the hamstrings' four heads (three of them cross the hip), each one unit of
#: KNEE_MUSCLE_FIBRE; the plantarflexors split as in TRICEPS_SURAE. Gracilis, sartorius and
#: tensor fasciae latae (4 % of the knee muscles' F0) are left out.
LEG_MUSCLES = MuscleSet("leg", (
    *TRICEPS_SURAE.muscles,
    *(Muscle(name, label=name.removesuffix("_r"), shares=(), fibre=KNEE_MUSCLE_FIBRE.name)
      for name in ("vasmed_r", "vasint_r", "vaslat_r", "recfem_r", "bflh_r", "bfsh_r", "semimem_r",
                   "semiten_r"))),
    description="the triceps surae (each as two fibre-type units), tibant_r, the vasti, rectus "
                "femoris and the hamstrings (one mixed unit each)",
    # the scaling rule with these muscles and the knee driven by them, as for STUDY_MUSCLES:
    # 0.1302129 / 1.085776
    s_meta=0.119926)
MUSCLE_SETS: dict[str, MuscleSet] = {s.name: s for s in (STUDY_MUSCLES, TRICEPS_SURAE, LEG_MUSCLES)}


def muscle_set(name_or_file: str | Path) -> MuscleSet:
    """A named set (MUSCLE_SETS) or one declared in a TOML file (model.muscle_sets)."""
    if str(name_or_file) in MUSCLE_SETS:
        return MUSCLE_SETS[str(name_or_file)]
    path = Path(name_or_file)
    if path.suffix == ".toml" or path.is_file():
        return load_muscle_set(path)
    raise MuscleSetError(f"muscle set {str(name_or_file)!r} is neither one of {', '.join(MUSCLE_SETS)} "
                         "nor a .toml file (model/muscle_sets.py shows one)")


# --- Tendon (study 2.2: rigid; its Discussion names compliance as the main limitation) ---------
#: The tendon models a simulation can have: "rigid" (the study's) or "compliant" (one tendon per
#: muscle in series with all of its fibre-type units: model.ocp.add_tendon_states).
TENDON_KINDS = ("rigid", "compliant")
#: Tendon strain at F0 of the compliant tendon, dimensionless: OpenSim's DeGrooteFregly2016Muscle
#: default (De Groote et al. 2016, Ann Biomed Eng 44:2922), and the human gastrocnemius tendon's
#: strain at maximal isometric force, 4.9 +/- 1 % (Maganaris & Paul 2002, J Biomech 35:1639).
TENDON_STRAIN_AT_F0 = 0.049
#: The strains at F0 the robustness study runs (rigid besides), over the range measured in vivo
#: for the human triceps surae's tendinous tissue at maximal or near-maximal force: the medial
#: gastrocnemius's distal aponeurosis 1.4 +/- 0.4 % and the free Achilles tendon 8.0 +/- 1.2 %
#: (Magnusson et al. 2003, Acta Physiol Scand 177:185, at 2641 N), and the default between them
#: (Maganaris & Paul 2002; Muramatsu et al. 2001, J Appl Physiol 90:1671: Achilles tendon
#: 5.1 +/- 1.1 %, aponeurosis 5.9 +/- 1.6 % at MVC). A strain measured at maximal voluntary force
#: is taken as the strain at F0.
TENDON_STRAIN_VALUES = (0.014, TENDON_STRAIN_AT_F0, 0.08)


@dataclass(frozen=True)
class Tendon:
    """The tendon of every muscle: rigid (length l_ts, the study's) or compliant, with OpenSim's
    DeGrooteFregly2016Muscle force-length curve

        f_T(l~) = c1 exp(kT (l~ - c2)) - c3,   l~ = l_T / l_ts,   kT = ln((1 + c3)/c1) / strain_at_F0,

    (De Groote et al. 2016 with OpenSim 4's c2 = 1 and c3 = c1 = 0.2, so that f_T(1) = 0 and
    f_T(1 + strain_at_F0) = 1; model.curves.tendon_force_length).

    kind : "rigid" or "compliant" (TENDON_KINDS).
    strain_at_F0 : tendon strain at which its force is F0, dimensionless (TENDON_STRAIN_AT_F0).
    c1, c2, c3 : the curve's constants, dimensionless (OpenSim 4, DeGrooteFregly2016Muscle).
    """

    kind: str = "rigid"
    strain_at_F0: float = TENDON_STRAIN_AT_F0
    c1: float = 0.2
    c2: float = 1.0
    c3: float = 0.2

    def __post_init__(self):
        if self.kind not in TENDON_KINDS:
            raise ValueError(f"tendon {self.kind!r} is not one of {', '.join(TENDON_KINDS)}")
        if not self.strain_at_F0 > 0:
            raise ValueError(f"tendon strain at F0 {self.strain_at_F0!r} must be positive")

    @property
    def compliant(self) -> bool:
        return self.kind == "compliant"

    @property
    def kT(self) -> float:
        """The curve's stiffness constant, dimensionless."""
        return math.log((1.0 + self.c3) / self.c1) / (1.0 + self.strain_at_F0 - self.c2)


RIGID_TENDON = Tendon()
COMPLIANT_TENDON = Tendon("compliant")


# --- The knee (study 2.2: an ideal actuator; its Discussion: no synergists or antagonists) -----
#: What drives the knee: "actuator" (the study's: an ideal torque at no cost, so the knee asks
#: nothing of a muscle) or "muscles" (the muscle set's knee muscles, the ideal actuator kept as a
#: reserve penalised in the ankle's form: KNEE_RESERVE; model.ocp.add_knee_reserve).
KNEE_SUPPORTS = ("actuator", "muscles")
#: Pelvis tilt, rad (OpenSim's pelvis_tilt: the hip joint's flexion is the thigh's angle from
#: vertical minus it), of a cyclist whose recording has no pelvis: the mean over the steady cycles
#: of the one seated cyclist measured with one (reference_data/wilkinson-seated-sprint:
#: -6.19 deg, -8.7 to -2.9 deg over the cycles). Enters only the paths of muscles that cross the
#: hip (model.muscle_paths).
SEATED_PELVIS_TILT = math.radians(-6.19)


# --- Everything a simulation's model is made of, carried by every job -----------------------
@dataclass(frozen=True)
class ModelSettings:
    """The modelling constants one simulation uses that a study may vary: the cost constants
    (eq. 2.2-2.4), the curve shapes, the peak efficiencies (slow, fast; dimensionless) that
    calibrate the fibre-type metabolic scaling (model.metabolics.calibrate_metabolic_scaling),
    the muscle set (model.muscle_sets; MUSCLE_SETS), the tendon (Tendon: rigid as the study,
    or compliant) and what drives the knee (KNEE_SUPPORTS: the study's ideal actuator, or its
    muscles with the actuator as a penalised reserve).
    Hashable and serialisable (dataclasses.asdict): the batch's cache key and the compiled
    route's structure key both include it."""

    cost_constants: CostConstants = DEFAULT_COST_CONSTANTS
    curves: CurveParameters = DEFAULT_CURVES
    peak_efficiency_slow: float = PEAK_EFFICIENCY_SLOW
    peak_efficiency_fast: float = PEAK_EFFICIENCY_FAST
    muscles: MuscleSet = STUDY_MUSCLES
    tendon: Tendon = RIGID_TENDON
    knee: str = "actuator"

    def __post_init__(self):
        if self.knee not in KNEE_SUPPORTS:
            raise ValueError(f"knee {self.knee!r} is not one of {', '.join(KNEE_SUPPORTS)}")

    def resolved(self) -> "ModelSettings":
        """These settings with s_meta given: the cost constants' own, else the muscle set's
        (`MuscleSet.s_meta`); unchanged where neither gives one (the scaling rule must)."""
        c = self.cost_constants
        if c.s_meta is not None or self.muscles.s_meta is None:
            return self
        return replace(self, cost_constants=replace(c, s_meta=self.muscles.s_meta))


DEFAULT_SETTINGS = ModelSettings()


# --- When a recording asks more of the ankle than the muscles can give ----------------------
#: Ankle support a simulation may use: "none" (the study), "reserve" (an ideal ankle torque,
#: penalised so that it acts only where the muscles cannot) or "strength" (the plantarflexor with
#: the whole triceps surae's F0). The study's own trials always run with "none".
ANKLE_SUPPORTS = ("none", "reserve", "strength")
#: F0 of the whole right triceps surae in the reference model (gasmed_r 3115.5 + gaslat_r 1575.1 +
#: soleus_r 6194.8 N). The strength setting gives the study's single plantarflexor (gasmed_r's
#: path and architecture) this F0; the triceps-surae set gives each muscle its own.
TRICEPS_SURAE_F0 = sum(reference_unit(m.name).F0 for m in TRICEPS_SURAE.split_muscles)


@dataclass(frozen=True)
class ReserveActuator:
    """An ideal torque actuator at a joint, as OpenSim's CMC and Moco reserve actuators: the
    cost adds weight x (1/T) int (tau_res / optimal_torque)^2 dt to J. The ankle's reserve (an
    ankle support: DEFAULT_RESERVE) and, with the knee driven by its muscles, the knee's ideal
    actuator (KNEE_SUPPORTS: KNEE_RESERVE) are penalised in this one form, each with its own
    optimal torque.

    optimal_torque : N m. Its marginal cost, 2 tau_res / optimal_torque^2 per N m and second,
        exceeds that of a fully active plantarflexor (2 / its torque capacity, 35-200 N m over a
        cycle: at most 0.06) once tau_res passes 3 N m, so the reserve takes at most a few N m
        that a muscle could give. A smaller value makes the reserve so dear that the solution
        leaves the recorded ankle angle instead (1 N m: 2-4.5 degrees RMSE on the real cyclist,
        against 0.4 degrees at 10 N m; tried at 1, 3 and 10 N m on that trial only, judged by
        tracking and by where the reserve acts, not by any of the study's results); a reserve must
        close the dynamics, not change the motion (Hicks et al. 2015, J Biomech Eng 137:020905).
    weight : dimensionless, relative to J = s_phy J_phy + s_track J_track.
    """

    optimal_torque: float = 10.0
    weight: float = 1.0


DEFAULT_RESERVE = ReserveActuator()
#: The knee's reserve when its muscles drive it: the ankle's form and weight, and its optimal
#: torque chosen by the ankle's method (tried at 1, 3 and 10 N m on the cohort's and both real
#: cyclists' trials, judged by tracking and by where the reserve acts). A quadratic reserve
#: costs nothing at zero while a muscle's first newton metre costs a finite amount (the
#: metabolic term is linear in activation), so the reserve always takes a baseline of about
#: optimal_torque^2 times the muscles' marginal cost, whatever the knee's demand: at 10 N m
#: 0.2-0.5 N m over the whole cycle, 5.0-5.1 % of the net knee torque where that torque is
#: smallest (80 rpm, 14 N m). The knee's muscles suffice at every recorded pose, so the reason
#: the ankle's reserve is cheap (a single plantarflexor that cannot give a sprint's torque) does
#: not hold: at 3 N m the knee tracks as at 10 (at most 0.26 deg from the recording) with a
#: tenth of the baseline; at 1 N m too, but where the muscles cannot give the knee's demand
#: (the study's set, no knee extensor) the solution leaves the recorded knee angle by 7.8 deg
#: (2.7 deg at 3 N m, 0.3 at 10) instead of closing the dynamics (Hicks et al. 2015,
#: J Biomech Eng 137:020905: angle errors under 2-5 deg RMS).
KNEE_RESERVE = ReserveActuator(optimal_torque=3.0)
