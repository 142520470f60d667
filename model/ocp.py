"""The optimal-control problem of the study (sections 2.6-2.7), declared with Pyomo.DAE.

One problem per processed trial, fibre combination and cost:

    min  J = s_phy J_phy + s_track J_track  (+ the reserves' penalties)            (eq. 2.2)
    s.t. dq/dt = u,   M(q) du/dt = f(q, u, tau, thigh motion, pedal force)    (skeleton)
         da_i/dt = activation_rate(e_i, a_i)                               (activation)
         tau_knee = tau_actuator + sum_i r_knee,i F_i,   tau_ankle = sum_i r_ankle,i F_i
         0 <= e_i, a_i <= 1
         sum_{i of muscle p} F_i = F0_p f_T,p                (compliant tendon only: equilibrium)

Variables, per node t of the ContinuousSet (50 forward finite-difference intervals):
states q[j, t], u[j, t] for j in (knee, ankle) (rad, rad/s) and a[i, t] for the muscle set's
units i (model.muscle_sets; the study's: pf1, pf2, df; the triceps surae's: gasmed_pf1, ...,
soleus_pf2, df); controls e[i, t] (excitations) and tau_act[t] (N m, the knee's ideal
actuator; with the knee driven by its muscles, ModelSettings.knee, a penalised reserve:
`add_knee_reserve`). The paths of muscles that cross the hip read its prescribed flexion q_hip[t]
and rate u_hip[t] (`add_hip_joint`). With a compliant tendon (ModelSettings.tendon) each muscle p adds the state f_T[p, t]
(its tendon's force over F0_p) and its rate df_T[p, t] (1/s), a control. The hip's 6 d.o.f. are
prescribed from inverse kinematics and the pedal's force is applied as measured; both enter the skeleton through its inputs (model.skeleton). Nothing is
scaled: every variable is in SI units of order one (activations, rad, rad/s) except tau_act,
whose values are tens of N m.

Costs live in `COSTS` ("act": eq. 2.3, "meta": eq. 2.4, one model structure: eq. 2.3 is eq. 2.4
under constants, `cost_act`); a cost is any function of the model that returns J_phy, so a user
can add one without touching this module (README).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, fields, replace
from typing import Callable, Sequence

import numpy as np
import pyomo.dae as dae
import pyomo.environ as pyo

from model.activation import activation_rate
from model.curves import tendon_length_from_force, tendon_length_rate
from model.declaration import declared_expressions, snapshot, structure_spec
from model.defaults import (ANKLE_SUPPORTS, DEFAULT_RESERVE, DEFAULT_SETTINGS, KNEE_RESERVE,
                            FIBRE_COMBINATIONS, SEATED_PELVIS_TILT, TRICEPS_SURAE_F0,
                            ReserveActuator, CostConstants, CurveParameters, ModelSettings, Tendon)
from model.fibres import FibreType
from model.force import tendon_force
from model.leg import COORDINATES
from model.metabolics import metabolic_rate, scaling_for
from model.muscle_paths import load_paths
from model.muscle_sets import MuscleSetError, check_available
from model.reporting import report
from model.muscle_tendon_unit import fibre_length, fibre_velocity, normalised_shortening_velocity
from model.units import Unit, problem_units
from model.skeleton import ARGS, derive, evaluate, param_values, thigh_inputs

JOINTS = ("knee", "ankle")
COORD_OF = {"knee": "knee_flexion", "ankle": "ankle_dorsiflexion"}


@dataclass(frozen=True)
class FibreParams:
    """A plantarflexor unit's fibre type as the model's mutable Params (m.fibre_V0[i],
    m.fibre_k[i], m.fibre_tau_act[i], m.fibre_tau_deact[i]): the same fields as FibreType, so the
    curves take either; `set_fibres` puts a FibreType's values in."""

    name: str
    V0: object
    k: object
    tau_act: object
    tau_deact: object


def add_fibre_params(m: pyo.ConcreteModel, fibres: Sequence[FibreType]) -> list[FibreParams]:
    """One set of fibre Params per fibre slot (pf1, pf2), shared by every split muscle's unit in
    that slot, so that one model serves every fibre combination and sensitivity variant with
    the same number of units (a muscle not split has its fixed type: DORSIFLEXOR_FIBRE)."""
    m.PF = pyo.Set(initialize=[f"pf{i + 1}" for i in range(len(fibres))])
    init = dict(zip(m.PF, fibres))
    m.fibre_V0 = pyo.Param(m.PF, mutable=True, initialize=lambda m, i: init[i].V0, doc="V0, l0/s")
    m.fibre_k = pyo.Param(m.PF, mutable=True, initialize=lambda m, i: init[i].k, doc="force-velocity curvature")
    m.fibre_tau_act = pyo.Param(m.PF, mutable=True, initialize=lambda m, i: init[i].tau_act, doc="activation time constant, s")
    m.fibre_tau_deact = pyo.Param(m.PF, mutable=True, initialize=lambda m, i: init[i].tau_deact, doc="deactivation time constant, s")
    return [FibreParams(i, m.fibre_V0[i], m.fibre_k[i], m.fibre_tau_act[i], m.fibre_tau_deact[i]) for i in m.PF]


def set_fibres(m: pyo.ConcreteModel, fibres: str | Sequence[FibreType]) -> None:
    """Put a fibre combination ("slow-fast", "mixed-mixed" or FibreTypes, one per plantarflexor
    unit) into a model from `build_model`."""
    from model.curves import force_velocity
    fibre_list = FIBRE_COMBINATIONS[fibres] if isinstance(fibres, str) else tuple(fibres)
    if len(fibre_list) != len(m.PF):
        raise ValueError(f"{len(fibre_list)} fibre types for a model with {len(m.PF)} plantarflexor units")
    for i, f in zip(m.PF, fibre_list):
        force_velocity(-0.5, f.k, m.curves)  # raises for a curvature the curve cannot take
        m.fibre_V0[i].set_value(f.V0)
        m.fibre_k[i].set_value(f.k)
        m.fibre_tau_act[i].set_value(f.tau_act)
        m.fibre_tau_deact[i].set_value(f.tau_deact)
    m.fibre_list = fibre_list


# --- building blocks -------------------------------------------------------------------------
def add_time_and_states(m: pyo.ConcreteModel, duration: float, nodes: int) -> None:
    """ContinuousSet over the normalised cycle [0, 1] (t_real = t T), states q, u, a and their
    DerivativeVars (d/dt_real), controls e, tau_act; discretised by forward finite differences
    (study 2.7) with the step h = T / nodes a mutable Param, so that one built model serves
    trials of any duration (`set_trial` sets T and h)."""
    m.t = dae.ContinuousSet(bounds=(0.0, 1.0))
    m.JOINTS = pyo.Set(initialize=JOINTS)
    m.UNITS = pyo.Set(initialize=[u.name for u in m.units])
    m.q = pyo.Var(m.JOINTS, m.t)
    m.u = pyo.Var(m.JOINTS, m.t)
    m.a = pyo.Var(m.UNITS, m.t, bounds=(0.0, 1.0))
    m.e = pyo.Var(m.UNITS, m.t, bounds=(0.0, 1.0))
    m.tau_act = pyo.Var(m.t)
    m.dq = dae.DerivativeVar(m.q, wrt=m.t)
    m.du = dae.DerivativeVar(m.u, wrt=m.t)
    m.da = dae.DerivativeVar(m.a, wrt=m.t)
    if m.tendon.compliant:
        add_tendon_states(m)
    report(m, m.q, "angle_rad")
    report(m, m.u, "velocity_rad_s")
    report(m, m.tau_act, "knee_actuator_nm")
    report(m, m.e, "excitation")
    report(m, m.a, "activation")
    pyo.TransformationFactory("dae.finite_difference").apply_to(m, wrt=m.t, nfe=nodes, scheme="FORWARD")
    m.T = pyo.Param(initialize=duration, mutable=True, doc="cycle duration, s")
    m.h = pyo.Param(initialize=duration / nodes, mutable=True, doc="collocation step T / nodes, s")
    m.nodes = list(m.t)
    m.index = {t: k for k, t in enumerate(m.nodes)}
    m.interior = m.nodes[:-1]  # a forward difference has no derivative at the last node
    m.trapezoid = pyo.Param(m.t, initialize={t: 0.5 if t in (m.nodes[0], m.nodes[-1]) else 1.0 for t in m.nodes},
                            doc="the trapezoid rule's weight of each node, in steps h")
    _forward_differences_in_real_time(m)


def _forward_differences_in_real_time(m: pyo.ConcreteModel) -> None:
    """Pyomo.DAE writes dx[t_k] = (x[t_k+1] - x[t_k]) / (t_k+1 - t_k) with the set's numbers;
    the same equations are re-declared with the step the Param m.h, so the derivatives are
    per second of the trial and a new duration needs no rebuild. The next node is read by index
    from the Param m.next_node (not looked up in a dict by the node's value), so the rule needs
    nothing of the node but its index (solving.templates)."""
    m.next_node = pyo.Param(m.interior, initialize=dict(zip(m.nodes[:-1], m.nodes[1:])), within=pyo.Any,
                            doc="the node after each interval's first")
    pairs = ((m.dq, m.q), (m.du, m.u), (m.da, m.a)) + (((m.df_T, m.f_T),) if m.tendon.compliant else ())
    for dv, v in pairs:
        name = f"{dv.local_name}_disc_eq"
        keys = list(getattr(m, name).keys())
        m.del_component(name)
        m.add_component(name, pyo.Constraint(keys, rule=lambda m, i, t, dv=dv, v=v:
                                             dv[i, t] == (v[i, m.next_node[t]] - v[i, t]) / m.h))


#: Bounds of a compliant tendon's normalised force f_T = F_T / F0 (dimensionless): the tendon
#: curve's inverse needs f_T > -c3 (-0.2); a little below zero lets a unit's fibres push
#: (beyond V0, f_V < 0) as with a rigid tendon, and 5 F0 no fibre reaches.
TENDON_FORCE_BOUNDS = (-0.1, 5.0)
#: Bounds of df_T, 1/s: MuscleRedundancySolver's (De Groote et al. 2016's implementation: its
#: control, bounded by +-1, is df_T / 10); the study's tasks ask for at most a few F0 per second,
#: and the tendon comparison's report section names every solution that reaches them. Unbounded, Ipopt reached optima of
#: 10-800 times the cost from some seeds (oscillating tendon forces, the motion untracked) where
#: with them seeds 0-2 reach one optimum (measured on the study's and the triceps surae's sets,
#: 60 rpm / 13 and 44 N m and 140 rpm, both costs).
TENDON_FORCE_RATE_BOUNDS = (-10.0, 10.0)
#: A compliant tendon's force in the initial guess, F0 (dimensionless): a light constant load, as
#: the study's trials ask (the plantarflexor's mean force is a few per cent of F0); a guess in
#: static equilibrium with the random activations led to worse optima from more seeds.
TENDON_FORCE_GUESS = 0.05


def add_tendon_states(m: pyo.ConcreteModel) -> None:
    """A compliant tendon per muscle (the muscles of m.units' paths, m.TENDONS), shared by all of
    its fibre-type units: the state f_T[p, t] = F_T / F0_p (F0_p: the sum of its units' F0) and
    its rate df_T[p, t] (1/s), a DerivativeVar that acts as a control (the implicit formulation
    of De Groote et al. 2016, Ann Biomed Eng 44:2922); the equilibrium that ties them to the
    fibres is `add_tendon_equilibrium`. Declared before the discretisation."""
    m.TENDONS = pyo.Set(initialize=sorted({u.path for u in m.units}))
    m.f_T = pyo.Var(m.TENDONS, m.t, bounds=TENDON_FORCE_BOUNDS, initialize=TENDON_FORCE_GUESS)
    m.df_T = dae.DerivativeVar(m.f_T, wrt=m.t, bounds=TENDON_FORCE_RATE_BOUNDS)
    report(m, m.f_T, "tendon_force_norm")
    report(m, m.df_T, "tendon_force_rate_per_s")


def add_tendon_kinematics(m: pyo.ConcreteModel, tendon: Tendon) -> None:
    """Each compliant tendon's length and lengthening velocity from its force (the inverse of its
    force-length curve, model.curves.tendon_length_from_force):
    l_T = l_ts (c2 + ln((f_T + c3)/c1) / kT) (m), v_T = l_ts df_T / (kT (f_T + c3)) (m/s)."""
    l_ts = {u.path: u.mtu.l_ts for u in m.units}  # a muscle's units share its tendon
    m.l_T = pyo.Expression(m.TENDONS, m.t, rule=lambda m, p, t: l_ts[p] * tendon_length_from_force(
        m.f_T[p, t], tendon), doc="tendon length, m")
    m.v_T = pyo.Expression(m.TENDONS, m.t, rule=lambda m, p, t: l_ts[p] * tendon_length_rate(
        m.f_T[p, t], m.df_T[p, t], tendon), doc="tendon lengthening velocity, m/s")
    report(m, m.l_T, "tendon_length_m")
    report(m, m.v_T, "tendon_velocity_m_s")


def add_tendon_equilibrium(m: pyo.ConcreteModel) -> None:
    """Fibre-tendon equilibrium at every node: the forces of a muscle's units along its tendon
    (m.F) sum to its tendon's, sum_i F_i / F0_p = f_T,p (written over F0_p, of order one). The
    last node's df_T repeats the last interval's, as the controls do (`add_last_controls`)."""
    F0 = {}
    for u in m.units:
        F0[u.path] = F0.get(u.path, 0.0) + u.mtu.F0
    m.tendon_equilibrium = pyo.Constraint(m.TENDONS, m.t, rule=lambda m, p, t: sum(
        m.F[u.name, t] for u in m.units if u.path == p) / F0[p] == m.f_T[p, t])
    last, before = m.nodes[-1], m.nodes[-2]
    m.hold_df_T = pyo.Constraint(m.TENDONS, rule=lambda m, p: m.df_T[p, last] == m.df_T[p, before])


def add_muscles(m: pyo.ConcreteModel, curves: CurveParameters) -> None:
    """Muscle-tendon kinematics from the joint angles (fitted paths), fibre kinematics (rigid
    tendon, or each muscle's compliant one: `add_tendon_kinematics`), the units' forces along
    their tendons, joint torques and metabolic rates (with the model's fibre-type
    scaling m.metabolic_scaling, calibrated from its settings' peak efficiencies).

    Each path's length L, lengthening velocity and moment arms r_j = -dL/dq_j are variables
    defined by equality constraints, so each polynomial is written (and differentiated) once per
    node although the two plantarflexor units share it and force, torque and metabolic rate all
    use it."""
    paths = {u.path: load_paths()[u.path].scaled(m.mtu_scale) for u in m.units}  # Param scale
    m.paths = paths
    unit = {u.name: u for u in m.units}
    m.PATHS = pyo.Set(initialize=sorted(paths))
    m.PJ = pyo.Set(dimen=2, initialize=[(p, j) for p in sorted(paths) for j in JOINTS
                                        if COORD_OF[j] in paths[p].coordinates])

    add_hip_joint(m)

    def angles(t):
        return {**{COORD_OF[j]: m.q[j, t] for j in JOINTS}, HIP_COORD: m.q_hip[t]}

    m.L = pyo.Var(m.PATHS, m.t, initialize=0.4)
    m.r = pyo.Var(m.PJ, m.t, initialize=0.03)
    m.path_length = pyo.Constraint(m.PATHS, m.t, rule=lambda m, p, t: m.L[p, t] == paths[p].length(angles(t)))
    m.path_moment_arm = pyo.Constraint(m.PJ, m.t, rule=lambda m, p, j, t:
                                       m.r[p, j, t] == paths[p].moment_arm(COORD_OF[j], angles(t)))
    m.l_mt = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: m.L[unit[i].path, t])
    m.v_mt = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: -sum(
        m.r[unit[i].path, j, t] * m.u[j, t] for j in JOINTS if (unit[i].path, j) in m.PJ)
        - hip_lengthening(m, paths[unit[i].path], angles(t), t))
    if m.tendon.compliant:
        add_tendon_kinematics(m, m.tendon)

    def tendon(i, t):  # (l_T, v_T) of unit i's tendon; (None, None): rigid
        return (m.l_T[unit[i].path, t], m.v_T[unit[i].path, t]) if m.tendon.compliant else (None, None)

    m.l_f = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: fibre_length(
        m.l_mt[i, t], unit[i].mtu, tendon(i, t)[0]), doc="fibre length, m")
    m.v_f = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: fibre_velocity(
        m.l_mt[i, t], m.v_mt[i, t], unit[i].mtu, *tendon(i, t)), doc="fibre lengthening velocity, m/s")
    m.F = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: tendon_force(
        m.a[i, t], m.l_mt[i, t], m.v_mt[i, t], unit[i].mtu, unit[i].fibre, curves, *tendon(i, t)),
        doc="force along the tendon, N")
    m.v_norm = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: normalised_shortening_velocity(
        m.v_f[i, t], unit[i].mtu, unit[i].fibre.V0), doc="shortening velocity, l0/s over V0")
    m.E_dot = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: metabolic_rate(
        m.a[i, t], m.v_norm[i, t], unit[i].mtu, unit[i].fibre, m.metabolic_scaling, curves),
        doc="metabolic rate, W")
    m.tau_mus = pyo.Expression(m.JOINTS, m.t, rule=lambda m, j, t: sum(
        m.r[unit[i].path, j, t] * m.F[i, t] for i in m.UNITS if (unit[i].path, j) in m.PJ),
        doc="muscles' joint torque, N m")
    report(m, m.F, "force_n")
    report(m, m.l_f, "fibre_length_m")
    report(m, m.v_f, "fibre_velocity_m_s")
    report(m, m.E_dot, "metabolic_rate_w")
    report(m, m.tau_mus, "muscle_torque_nm")


#: the paths' name of the hip joint's flexion (OpenSim's hip_flexion_r: the thigh relative to the
#: pelvis; model.muscle_paths), beside the leg's knee and ankle coordinates
HIP_COORD = "hip_joint_flexion"


def add_hip_joint(m: pyo.ConcreteModel) -> None:
    """The hip joint's flexion q_hip[t] (rad) and rate u_hip[t] (rad/s), prescribed: mutable
    Params that `set_trial` fills from the thigh's recorded flexion less the pelvis's tilt, and
    their forward differences (`hip_joint_angles`). Only the paths of muscles that cross the hip
    read them."""
    m.q_hip = pyo.Param(m.t, initialize=0.0, mutable=True, doc="hip joint flexion, rad")
    m.u_hip = pyo.Param(m.t, initialize=0.0, mutable=True, doc="hip joint flexion rate, rad/s")


def hip_lengthening(m: pyo.ConcreteModel, path, angles: dict, t: float):
    """r_hip(q) u_hip (m/s), which a path's lengthening velocity loses to the prescribed hip
    motion (v = -sum_j r_j u_j); 0 for a path that does not cross the hip (no term is written)."""
    if HIP_COORD not in path.coordinates:
        return 0.0
    return path.moment_arm(HIP_COORD, angles) * m.u_hip[t]


def hip_joint_angles(q: np.ndarray, pelvis_tilt, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The hip joint's flexion (rad) at each node from the leg's coordinates (model.leg:
    hip_flexion is the thigh's about the ground's z) and the pelvis's tilt (rad, OpenSim's
    pelvis_tilt; one value or one per node): thigh flexion = pelvis tilt + hip flexion, as in
    OpenSim's sagittal plane; and its rate (rad/s), the forward differences of those angles over
    the step h (`consistent_velocities`), so that a hip-crossing path's lengthening velocity is
    the rate its length changes at in the discretised problem, as the knee's and ankle's are."""
    q_hip = q[:, COORDINATES.index("hip_flexion")] - pelvis_tilt
    return q_hip, consistent_velocities(q_hip[:, None], h)[:, 0]


def trial_pelvis_tilt(trial):
    """A processed trial's pelvis tilt (rad): per node where its recording measured the pelvis
    (the grid's pelvis_tilt_rad: pipelines.processing.pelvis), else its metadata's one value
    (pelvis_tilt_rad: the OpenSim route's), else SEATED_PELVIS_TILT."""
    if "pelvis_tilt_rad" in trial.grid:
        return trial.grid["pelvis_tilt_rad"].to_numpy()
    return trial.meta.get("pelvis_tilt_rad", SEATED_PELVIS_TILT)


def add_knee_reserve(m: pyo.ConcreteModel, reserve: ReserveActuator = KNEE_RESERVE) -> None:
    """With the knee driven by its muscles (ModelSettings.knee "muscles"), the knee's ideal
    actuator tau_act is a reserve penalised in the ankle's form (`add_ankle_reserve`; its own
    optimal torque, model.defaults.KNEE_RESERVE):
    J_knee_reserve = weight (1/T) int (tau_act / optimal_torque)^2 dt (trapezoid), added to J;
    the study's ideal actuator costs nothing, and its model has no such term (`build_model`)."""
    m.knee_reserve_integrand = pyo.Expression(m.t, rule=lambda m, t: m.h * m.trapezoid[t] * (
        m.tau_act[t] / reserve.optimal_torque) ** 2)
    m.J_knee_reserve = pyo.Expression(expr=reserve.weight * sum(
        m.knee_reserve_integrand[t] for t in m.nodes) / m.T)


def add_activation_dynamics(m: pyo.ConcreteModel, curves: CurveParameters) -> None:
    """da_i/dt = activation_rate(e_i, a_i) with each unit's time constants."""
    unit = {u.name: u for u in m.units}
    m.activation_dynamics = pyo.Constraint(m.UNITS, m.interior, rule=lambda m, i, t:
                                           m.da[i, t] == activation_rate(m.e[i, t], m.a[i, t], unit[i].fibre, curves))


def add_skeleton_dynamics(m: pyo.ConcreteModel) -> None:
    """dq/dt = u and M(q) du/dt = f(q, u, tau, inputs), tau = (tau_act + tau_mus_knee, tau_mus_ankle).

    The thigh's inputs (w, alpha, v, b, g, F per node: `model.skeleton.thigh_inputs`) and the
    leg's segment parameters are mutable Params m.thigh[t, c] and m.leg[name]; the equations'
    common subexpressions are named Expressions m.skeleton_cse[k, t], so each is written to the
    solver (and differentiated) once per node rather than at every use. Each is declared by a rule
    of its node alone, as every indexed component of the model is, so that a converter can call the
    rule once with a placeholder for the node (solving.templates)."""
    eq = derive()
    m.INPUTS = pyo.RangeSet(0, 17)
    m.thigh = pyo.Param(m.t, m.INPUTS, initialize=0.0, mutable=True,
                        doc="thigh motion and pedal force in thigh axes (model.skeleton.INPUTS)")
    m.LEG = pyo.Set(initialize=eq.params)
    m.leg = pyo.Param(m.LEG, initialize=0.0, mutable=True, doc="segment geometry (m), masses (kg), inertias (kg m^2)")
    m.kinematics = pyo.Constraint(m.JOINTS, m.interior, rule=lambda m, j, t: m.dq[j, t] == m.u[j, t])
    inputs, leg = dict(zip(ARGS[6:], m.INPUTS)), set(eq.params)

    def value(t):  # a name of the equations (model.skeleton.ARGS, PARAMS, x0, ...) at node t
        args = {"q_k": lambda: m.q["knee", t], "q_a": lambda: m.q["ankle", t],
                "u_k": lambda: m.u["knee", t], "u_a": lambda: m.u["ankle", t],
                "tau_k": lambda: m.tau_act[t] + m.tau_mus["knee", t],
                "tau_a": lambda: m.tau_mus["ankle", t] + m.tau_res[t]}
        return lambda n: (args[n]() if n in args else m.thigh[t, inputs[n]] if n in inputs
                          else m.leg[n] if n in leg else m.skeleton_cse[int(n[1:]), t])

    # built subexpression by subexpression (all nodes of x0, then of x1, ...), each reading the
    # earlier ones at its node
    m.SKELETON_CSE = pyo.RangeSet(0, eq.n_subexpressions - 1)
    m.skeleton_cse = pyo.Expression(m.SKELETON_CSE, m.interior, rule=lambda m, k, t: evaluate(
        eq.subexpressions[k], value(t)))
    m.skeleton = pyo.Constraint([0, 1], m.interior, rule=lambda m, r, t: (
        evaluate(eq.mass_matrix_terms[2 * r], value(t)) * m.du["knee", t]
        + evaluate(eq.mass_matrix_terms[2 * r + 1], value(t)) * m.du["ankle", t]
        == evaluate(eq.forcing_terms[r], value(t))))


def consistent_velocities(q_exp: np.ndarray, h: float) -> np.ndarray:
    """The experimental angular velocities the discretised problem can match exactly, one per
    node: forward differences of the experimental angles, (q[k+1] - q[k]) / h, at the N
    interval nodes, and at the last node their linear extrapolation, 2 v[N-1] - v[N-2], so that
    the acceleration the last interval implies is the one before it. The spline derivatives
    differ from the forward differences by O(h q''), which would set a floor under the tracking
    error (0.5 degrees at 50 nodes) that no weight could remove; at the last node they would ask
    for half the interval's acceleration, and the knee actuator jumped by 14-30 N m over the
    last interval to give it (docs/modelling-choices.md, "The cycle's last node")."""
    v = np.diff(q_exp, axis=0) / h
    return np.vstack([v, 2 * v[-1:] - v[-2:-1]])


def add_tracking(m: pyo.ConcreteModel) -> None:
    """J_track = (1/n) sum over the 4 tracked states and the n = N + 1 nodes of squared errors
    (eq. 2.5: the mean over the tracked points), against the mutable Params m.q_exp[j, t] (rad)
    and m.u_exp[j, t] (rad/s: `consistent_velocities`). The last node is tracked too: otherwise
    the controls of the last interval move a state no term sees, and the optimum let the foot
    go there (docs/modelling-choices.md, "The cycle's last node")."""
    m.q_exp = pyo.Param(m.JOINTS, m.t, initialize=0.0, mutable=True, doc="tracked angles, rad")
    m.u_exp = pyo.Param(m.JOINTS, m.t, initialize=0.0, mutable=True, doc="tracked velocities, rad/s")
    m.track_error = pyo.Expression(m.JOINTS, m.t, rule=lambda m, j, t: (
        (m.q[j, t] - m.q_exp[j, t]) ** 2 + (m.u[j, t] - m.u_exp[j, t]) ** 2))
    m.J_track = pyo.Expression(expr=sum(m.track_error[j, t] for t in m.nodes for j in JOINTS) / len(m.nodes))
    report(m, m.q_exp, "angle_exp_rad")


def _integral(m: pyo.ConcreteModel, integrand: pyo.Expression) -> pyo.Expression:
    """Trapezoidal integral over the cycle, summed over the units, of an integrand declared per
    unit and node with its weight h m.trapezoid[t]; the trapezoid (not left rectangles) so that
    the activation at the last node is costed too."""
    return sum(integrand[i, t] for i in m.UNITS for t in m.nodes)


def add_cost_integrals(m: pyo.ConcreteModel) -> None:
    """int sum_i a_i^2 dt (s) and int sum_i E_dot_i dt (J), and the two terms of eq. 2.4 at any
    solution, whichever cost it minimised: meta_term = (1/T) int E_dot dt / (m dx) (W/(kg m);
    W/kg for the isometric task, `set_trial`) and act_term = (1/T) int sum a^2 dt
    (dimensionless), unweighted, and scaled by s_meta and s_act (the quantities the scaling
    rule, model/cost_scaling.py, makes equal at its reference simulation)."""
    m.a2_integrand = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: m.h * m.trapezoid[t] * m.a[i, t] ** 2)
    m.E_integrand = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: m.h * m.trapezoid[t] * m.E_dot[i, t])
    m.int_a2 = pyo.Expression(expr=_integral(m, m.a2_integrand), doc="s")
    m.int_E = pyo.Expression(expr=_integral(m, m.E_integrand), doc="J")
    m.meta_term = pyo.Expression(expr=m.int_E / m.meta_norm / m.T, doc="W/(kg m), or W/kg if dx = 0")
    m.act_term = pyo.Expression(expr=m.int_a2 / m.T, doc="dimensionless")
    m.meta_term_scaled = pyo.Expression(expr=m.s_meta * m.meta_term)
    m.act_term_scaled = pyo.Expression(expr=m.s_act * m.act_term)


def add_last_controls(m: pyo.ConcreteModel) -> None:
    """Controls are held over each interval; the last node's have no interval, so they repeat
    the last interval's (otherwise nothing would determine them)."""
    last, before = m.nodes[-1], m.nodes[-2]
    m.hold_e = pyo.Constraint(m.UNITS, rule=lambda m, i: m.e[i, last] == m.e[i, before])
    m.hold_tau = pyo.Constraint(expr=m.tau_act[last] == m.tau_act[before])


def cost_meta(m: pyo.ConcreteModel) -> pyo.Expression:
    """min-metabolic-activation, eq. 2.4: w_meta s_meta M + w_act s_act A, with M the metabolic
    integral normalised by m.meta_norm (mass times pedal distance; for the isometric task,
    dx = 0, mass alone: `set_trial`) and A the activation term (`add_cost_integrals`). The
    constants are the Params of `add_cost_constants`; each part is a named Expression, and so a
    reported term."""
    m.J_meta_part = pyo.Expression(expr=m.w_meta * m.meta_term_scaled)
    m.J_act_part = pyo.Expression(expr=m.w_act * m.act_term_scaled)
    return m.J_meta_part + m.J_act_part


#: eq. 2.4's constants under which it is eq. 2.3 (`cost_act`): no metabolic weight, the
#: activation term unweighted and unscaled
MIN_ACTIVATION = {"w_meta": 0.0, "w_act": 1.0, "s_act": 1.0}


def cost_act(m: pyo.ConcreteModel) -> pyo.Expression:
    """min-activation, eq. 2.3: A = (1/T) sum_i int a_i^2 dt (m.act_term). Declared as eq. 2.4
    (`cost_meta`) under the constants MIN_ACTIVATION (`constants_for` puts them in): 0 s_meta M +
    1 (1 A) is A exactly in floating point, and so are its derivatives, so the two built-in costs
    are one model structure (one compiled solver per muscle set, one built model per worker:
    pipelines.study.one_simulation.model_for). Its parts are reported as eq. 2.4's: J_meta_part = 0,
    J_act_part = A."""
    return cost_meta(m)


COSTS: dict[str, Callable[[pyo.ConcreteModel], pyo.Expression]] = {"act": cost_act, "meta": cost_meta}


#: s_meta's Param in a min-activation problem whose settings leave it open: eq. 2.3 weighs the
#: metabolic term by 0; 1 leaves the reported meta_term_scaled equal to the unscaled term
PLACEHOLDER_S_META = 1.0


def constants_for(settings: ModelSettings, cost: str | Callable) -> CostConstants:
    """The cost constants a problem under `cost` gets from `settings` (s_meta given:
    ModelSettings.resolved). Eq. 2.3 (cost "act") gets MIN_ACTIVATION in place of the settings'
    weights and s_act, and with no s_meta anywhere (a min-activation job's settings:
    model.cost_scaling.settings_for_cost) 1 in its Param (PLACEHOLDER_S_META: eq. 2.3 weighs the
    metabolic term by 0); any other cost without s_meta is an error that says what to give."""
    c = settings.resolved().cost_constants
    if cost == "act" or cost is COSTS["act"]:
        return replace(c, s_meta=PLACEHOLDER_S_META if c.s_meta is None else c.s_meta, **MIN_ACTIVATION)
    if c.s_meta is not None:
        return c
    raise MuscleSetError(f"muscle set {settings.muscles.name!r} declares no s_meta and the cost constants "
                         "give none: write `s_meta = ...` (kg m / W) into the set, or pass "
                         "CostConstants(s_meta=...); the reproduction derives it by the scaling rule "
                         "(model/cost_scaling.py) and reports the value")


def add_cost_constants(m: pyo.ConcreteModel, c: CostConstants) -> None:
    """The constants of eqs. 2.2 and 2.4 as mutable Params m.s_phy, m.s_track, m.s_meta, m.s_act,
    m.w_meta, m.w_act (dimensionless, except s_meta: kg m / W for pedalling, as
    docs/modelling-choices.md): a muscle set brings its own s_meta, a sweep varies w_meta, and
    eq. 2.3 is eq. 2.4 under MIN_ACTIVATION (`cost_act`), without a new model structure (one
    compiled solver serves every value).
    `set_cost_constants` changes them."""
    for f in fields(CostConstants):
        m.add_component(f.name, pyo.Param(initialize=float(getattr(c, f.name)), mutable=True,
                                          doc=f"cost constant {f.name} (model.defaults.CostConstants)"))
    m.cost_constants = c


def set_cost_constants(m: pyo.ConcreteModel, c: CostConstants) -> None:
    """Put another set of cost constants into a model from `build_model` (its Params and
    m.cost_constants, m.settings)."""
    for f in fields(CostConstants):
        getattr(m, f.name).set_value(float(getattr(c, f.name)))
    m.cost_constants = c
    m.settings = replace(m.settings, cost_constants=c)


def add_ankle_reserve(m: pyo.ConcreteModel, reserve: ReserveActuator = DEFAULT_RESERVE) -> None:
    """An ideal ankle torque tau_res[t] (N m) added to the muscles' in the skeleton dynamics (call
    before add_skeleton_dynamics), penalised like OpenSim's CMC/Moco reserves:
    J_reserve = weight (1/T) int (tau_res / optimal_torque)^2 dt (trapezoid), added to J. A
    control held over each interval: declared at the interval nodes (m.interior), and the last
    node's value in the trapezoid is the last interval's (`reserve_torque`). Every model has it;
    it is fixed at zero (so J_reserve = 0 and the problem is the study's) unless the ankle support
    is "reserve" (`set_ankle_support`), so one model structure serves both."""
    m.tau_res = pyo.Var(m.interior, initialize=0.0)
    m.held_from = pyo.Param(m.t, initialize={t: min(t, m.interior[-1]) for t in m.nodes},
                            doc="the interval node whose control holds at each node")
    m.tau_reserve = pyo.Expression(m.t, rule=lambda m, t: reserve_torque(m, t), doc="N m")
    m.reserve_integrand = pyo.Expression(m.t, rule=lambda m, t: m.h * m.trapezoid[t] * (
        m.tau_reserve[t] / reserve.optimal_torque) ** 2)
    m.J_reserve = pyo.Expression(expr=reserve.weight * sum(
        m.reserve_integrand[t] for t in m.nodes) / m.T)
    report(m, m.tau_reserve, "ankle_reserve_torque_nm")


def reserve_torque(m: pyo.ConcreteModel, t: float):
    """tau_res at node t (the last node holds the last interval's: m.held_from)."""
    return m.tau_res[m.held_from[t]]


def set_ankle_support(m: pyo.ConcreteModel, support: str) -> None:
    """The ankle support of the next solve (model.defaults.ANKLE_SUPPORTS): "reserve" frees
    m.tau_res, "none" and "strength" fix it at zero; it starts at zero either way, whatever an
    earlier solve left. "strength" is a structure of its own (the plantarflexor's F0 is a
    constant of the model): `build_model(..., ankle_support="strength")`."""
    if support not in ANKLE_SUPPORTS:
        raise ValueError(f"ankle_support {support!r} is not one of {', '.join(ANKLE_SUPPORTS)}")
    if (support == "strength") != (m.plantarflexor_F0 is not None):
        raise ValueError(f"ankle_support {support!r} needs a model built with "
                         f"ankle_support={'strength' if support == 'strength' else 'none or reserve'}")
    for t in m.interior:
        m.tau_res[t].set_value(0.0)
    if support == "reserve":
        m.tau_res.unfix()
    else:
        m.tau_res.fix(0.0)
    m.ankle_support = support


# --- the problem -------------------------------------------------------------------------------
def build_model(fibres: str | Sequence[FibreType] = "slow-fast", cost: str | Callable = "meta",
                nodes: int = 50, cost_constants: CostConstants | None = None,
                curves: CurveParameters | None = None, duration: float = 1.0,
                ankle_support: str = "none",
                settings: ModelSettings = DEFAULT_SETTINGS) -> pyo.ConcreteModel:
    """The problem's structure for a cost ("act", "meta" or a function of the model returning
    J_phy) and a number of collocation intervals, with a fibre combination ("slow-fast",
    "mixed-mixed" or a list of FibreTypes) as Params that `set_fibres` changes; every per-trial
    quantity is a mutable Param that `set_trial` fills (cyclist's scale m.mtu_scale, mass m.mass,
    pedal distance m.dx, duration m.T and step m.h, thigh inputs m.thigh, segment parameters
    m.leg, tracked m.q_exp and m.u_exp). `ankle_support` (model.defaults.ANKLE_SUPPORTS): "none"
    as the study, "reserve" (add_ankle_reserve; `set_ankle_support` switches between the two) or
    "strength" (the plantarflexor with TRICEPS_SURAE_F0: a structure of its own).

    `settings` (model.defaults.ModelSettings) gives the cost constants (mutable Params:
    `add_cost_constants`, `set_cost_constants`), the curves and the peak efficiencies the
    metabolic scaling is calibrated to; the last two are baked into the model's expressions
    (m.settings, m.cost_constants, m.curves, m.metabolic_scaling). `cost_constants` and
    `curves`, if given, replace the settings' own."""
    if ankle_support not in ANKLE_SUPPORTS:
        raise ValueError(f"ankle_support {ankle_support!r} is not one of {', '.join(ANKLE_SUPPORTS)}")
    settings = replace(settings, **({"cost_constants": cost_constants} if cost_constants else {}),
                       **({"curves": curves} if curves else {})).resolved()
    cost_constants, curves = constants_for(settings, cost), settings.curves
    t0 = time.perf_counter()
    fibre_list = FIBRE_COMBINATIONS[fibres] if isinstance(fibres, str) else tuple(fibres)
    cost_fn = COSTS[cost] if isinstance(cost, str) else cost
    m = pyo.ConcreteModel(name=f"{fibres if isinstance(fibres, str) else 'custom'} "
                               f"{cost if isinstance(cost, str) else cost_fn.__name__}")
    m.mtu_scale = pyo.Param(initialize=1.0, mutable=True, doc="cyclist's muscle-tendon scale factor")
    m.mass = pyo.Param(initialize=1.0, mutable=True, doc="cyclist's model mass, kg")
    m.dx = pyo.Param(initialize=0.0, mutable=True, doc="pedal distance over the cycle, m")
    m.meta_norm = pyo.Param(initialize=1.0, mutable=True,
                            doc="normaliser of the metabolic integral: mass dx (kg m), or mass (kg) if dx = 0")
    m.settings = settings
    add_cost_constants(m, cost_constants)
    m.curves = curves
    m.metabolic_scaling = scaling_for(settings)
    m.ankle_support = ankle_support
    m.plantarflexor_F0 = TRICEPS_SURAE_F0 if ankle_support == "strength" else None
    m.muscles = settings.muscles
    m.tendon = settings.tendon
    m.knee = settings.knee
    check_available(m.muscles)
    m.units = problem_units(add_fibre_params(m, fibre_list), m.mtu_scale, m.plantarflexor_F0, m.muscles)
    set_fibres(m, fibre_list)
    add_time_and_states(m, duration, nodes)
    t_disc = time.perf_counter()
    add_muscles(m, curves)
    if m.tendon.compliant:
        add_tendon_equilibrium(m)
    add_activation_dynamics(m, curves)
    add_ankle_reserve(m, DEFAULT_RESERVE)
    if m.knee == "muscles":
        add_knee_reserve(m, KNEE_RESERVE)
    add_skeleton_dynamics(m)
    add_tracking(m)
    add_cost_integrals(m)
    add_last_controls(m)
    m.declared_expressions = declared_expressions(m)  # what the rules made, before the cost
    m.J_phy = pyo.Expression(expr=cost_fn(m))
    J = m.s_phy * m.J_phy + m.s_track * m.J_track + m.J_reserve
    m.J = pyo.Objective(expr=J + m.J_knee_reserve if m.knee == "muscles" else J)
    set_ankle_support(m, ankle_support)
    t_model = time.perf_counter()
    m.structure_timings = {"declare_and_discretise_s": t_disc - t0, "equations_and_costs_s": t_model - t_disc}
    m.cost_fn = cost_fn
    built_in = cost_fn in COSTS.values()  # both declare eq. 2.4 (`cost_act`): one structure
    m.structure_spec = structure_spec(len(fibre_list), cost_meta if built_in else cost_fn, built_in, nodes,
                                      settings, ankle_support)
    m.built_snapshot = snapshot(m)
    m.seed = None
    return m


def set_trial(m: pyo.ConcreteModel, trial, subject_model, seed: int = 0) -> None:
    """Put one processed trial (pipelines.processing.processed.ProcessedTrial) and its cyclist's calibrated
    model (SubjectModel) into a model from `build_model`, and a fresh random initial guess
    (`random_initial_guess`). Every Param that depends on the trial is set here."""
    t0 = time.perf_counter()
    q, qd, qdd, F = trial.arrays()
    if len(q) != len(m.nodes):
        raise ValueError(f"trial {trial.name}: {len(q) - 1} intervals, the model has {len(m.nodes) - 1}; "
                         "build a model with build_model(..., nodes=...) for it")
    duration = trial.meta["duration_s"]
    m.T.set_value(duration)
    m.h.set_value(duration / (len(m.nodes) - 1))
    m.mtu_scale.set_value(trial.meta["mtu_scale"])
    mass, dx = trial.meta["model_mass_kg"], trial.meta.get("pedal_distance_m", 0.0)
    m.mass.set_value(mass)
    m.dx.set_value(dx)
    m.meta_norm.set_value(mass * dx if dx > 0 else mass)
    q_hip, u_hip = hip_joint_angles(q, trial_pelvis_tilt(trial), duration / (len(m.nodes) - 1))
    for k, t in enumerate(m.nodes):
        m.q_hip[t].set_value(float(q_hip[k]))
        m.u_hip[t].set_value(float(u_hip[k]))
    inputs = thigh_inputs(q, qd, qdd, subject_model.leg, F)
    for k, t in enumerate(m.nodes):
        for c in m.INPUTS:
            m.thigh[t, c].set_value(float(inputs[k, c]))
    for p, v in zip(m.LEG, param_values(subject_model.leg)):
        m.leg[p].set_value(float(v))
    q_exp = q[:, 6:8]
    u_exp = consistent_velocities(q_exp, duration / (len(m.nodes) - 1))
    for c, j in enumerate(JOINTS):
        for k, t in enumerate(m.nodes):
            m.q_exp[j, t].set_value(float(q_exp[k, c]))
            m.u_exp[j, t].set_value(float(u_exp[k, c]))
    m.trial_name = trial.name
    m.experiment = {"q": q_exp, "u": qd[:, 6:8], "knee_torque": trial.grid["load_knee_flexion_Nm"].to_numpy(),
                    "ankle_torque": trial.grid["load_ankle_dorsiflexion_Nm"].to_numpy()}
    t1 = time.perf_counter()
    m.seed = seed
    random_initial_guess(m, seed)
    t2 = time.perf_counter()
    m.trial_timings = {"parameter_update_s": t1 - t0, "initial_guess_s": t2 - t1}


def build_problem(trial, subject_model, fibres: str | Sequence[FibreType] = "slow-fast",
                  cost: str | Callable = "meta", seed: int = 0,
                  cost_constants: CostConstants | None = None,
                  curves: CurveParameters | None = None,
                  ankle_support: str = "none",
                  settings: ModelSettings = DEFAULT_SETTINGS) -> pyo.ConcreteModel:
    """The problem for one processed trial, the cyclist's calibrated model, a fibre combination
    and a cost: `build_model` then `set_trial`. The initial guess is random:
    see `random_initial_guess`."""
    t0 = time.perf_counter()
    m = build_model(fibres, cost, len(trial.grid) - 1, cost_constants, curves,
                    ankle_support=ankle_support, settings=settings)
    set_trial(m, trial, subject_model, seed)
    m.build_seconds = time.perf_counter() - t0
    m.timings = {**m.structure_timings, **m.trial_timings}
    return m


def random_initial_guess(m: pyo.ConcreteModel, seed: int) -> None:
    """Excitations and activations uniform on [0, 1], the knee actuator normal about zero with a
    20 N m s.d., angles and rates about the experiment's with 0.05 rad and 0.5 rad/s s.d.; every
    draw from numpy's default_rng(seed)."""
    rng = np.random.default_rng(seed)
    n = len(m.nodes)
    qs, us = {}, {}
    for c, j in enumerate(JOINTS):
        qs[j] = m.experiment["q"][:, c] + 0.05 * rng.standard_normal(n)
        us[j] = m.experiment["u"][:, c] + 0.5 * rng.standard_normal(n)
        for k, t in enumerate(m.nodes):
            m.q[j, t].set_value(float(qs[j][k]), skip_validation=True)
            m.u[j, t].set_value(float(us[j][k]), skip_validation=True)
    for i in m.UNITS:
        for t in m.nodes:
            m.a[i, t].set_value(float(rng.uniform()), skip_validation=True)
            m.e[i, t].set_value(float(rng.uniform()), skip_validation=True)
    for t in m.nodes:
        m.tau_act[t].set_value(float(20.0 * rng.standard_normal()), skip_validation=True)
    # path variables start consistent with the guessed angles (numpy, the paths at this scale)
    scale = pyo.value(m.mtu_scale)
    angles = {**{COORD_OF[j]: qs[j] for j in JOINTS}, HIP_COORD: np.array([pyo.value(m.q_hip[t]) for t in m.nodes])}
    for p in m.PATHS:
        path = load_paths()[p].scaled(scale)
        L = path.length(angles)
        for k, t in enumerate(m.nodes):
            m.L[p, t].set_value(float(L[k]), skip_validation=True)
        for pp, j in m.PJ:
            if pp == p:
                r = path.moment_arm(COORD_OF[j], angles)
                for k, t in enumerate(m.nodes):
                    m.r[p, j, t].set_value(float(r[k]), skip_validation=True)
    # derivative variables start from the forward differences of that guess
    h = pyo.value(m.h)
    for k, t in enumerate(m.nodes[:-1]):
        t1 = m.nodes[k + 1]
        for j in JOINTS:
            m.dq[j, t].set_value((m.q[j, t1].value - m.q[j, t].value) / h, skip_validation=True)
            m.du[j, t].set_value((m.u[j, t1].value - m.u[j, t].value) / h, skip_validation=True)
        for i in m.UNITS:
            m.da[i, t].set_value((m.a[i, t1].value - m.a[i, t].value) / h, skip_validation=True)
    if m.tendon.compliant:
        tendon_initial_guess(m)


def tendon_initial_guess(m: pyo.ConcreteModel) -> None:
    """A compliant tendon starts at TENDON_FORCE_GUESS all cycle (df_T = 0): no random draw, so
    the rest of the guess is the rigid model's for the same seed."""
    for p in m.TENDONS:
        for t in m.nodes:
            m.f_T[p, t].set_value(TENDON_FORCE_GUESS)
            m.df_T[p, t].set_value(0.0)


def numeric_units(m: pyo.ConcreteModel) -> list[Unit]:
    """The model's units at the current trial's scale, with float architecture (for numpy)."""
    return problem_units(m.fibre_list, pyo.value(m.mtu_scale), m.plantarflexor_F0, m.muscles)
