"""A solved problem, checked from the outside: from `Result.series` and the processed trial
alone, with the library's numpy functions (never the Pyomo model), every unit's fibre length and
velocity, force, metabolic rate and activation dynamics are recomputed with the unit's own fibre
type and time constants, and the muscles' ankle torque is compared with inverse dynamics.

What the study fixes is typed here, not read from the optimal-control code: the two
plantarflexor units share gasmed_r's path and split its F0 equally, pf1 is the slow (or mixed)
fibre and pf2 the fast (or mixed) one, the dorsiflexor is tibant_r with mixed fibres (study 2.2,
2.4), and muscle-tendon length and moment arms come from the fitted paths scaled to the cyclist.
With the triceps-surae set, each of gasmed_r, gaslat_r and soleus_r is split so, each unit with
its own muscle's architecture and path, and the gastrocnemii's forces act at the knee too.
With a compliant tendon, each muscle's tendon length follows from its reported force by OpenSim's
DeGrooteFregly2016Muscle curve, typed here (l_T / l_ts = 1 + ln((f_T + 0.2)/0.2) strain / ln 6),
its units' fibres lie between the path's length and that tendon, and their forces along the
tendon sum to the tendon's at every node.

Tolerances follow from the discretisation and Ipopt's tolerances (constr_viol_tol 1e-6 on every
equality in SI units):
- quantities that are algebraic functions of the nodal variables (path length, fibre length,
  force, metabolic rate, muscle torque) agree to what a 1e-6 violation of the path equalities can
  move them: 1e-6 m in length, 1e-6 m times the joint speed in velocity, relative 1e-5 in force;
- the activation ODE holds at each interval to 1e-5 1/s (two equalities, each within 1e-6);
- fibre velocity is the time derivative of fibre length: the forward difference of the length
  series differs from the nodal velocity by the truncation error h/2 |l''| of a forward
  difference, so the bound is h max|l''| (l'' from the series' own second differences);
- the skeleton's inverse dynamics of the simulated motion give the muscles' ankle torque to
  1e-4 N m (the dynamics equalities hold to 1e-6 N m; the inertia times the 1e-6 rad/s^2 error
  of the velocity differences is far smaller).
"""
from __future__ import annotations

import numpy as np
import pytest

from model.activation import activation_rate
from dataclasses import replace

from model.defaults import (COMPLIANT_TENDON, DEFAULT_SETTINGS, FAST, GASMED, LEG_MUSCLES, MIXED, SLOW, TIBANT,
                            TRICEPS_SURAE)
from model.muscle_tendon_unit import MuscleTendonUnit
from model.force import tendon_force
from model.metabolics import metabolic_rate, normalised_metabolic_rate
from model.muscle_paths import load_paths
from model.muscle_tendon_unit import fibre_length, fibre_velocity, normalised_shortening_velocity
from model.ocp import build_problem
from solving.solution import solve
from model.skeleton import generalised_forces, thigh_inputs
from pipelines.study.one_simulation import load_inputs

#: unit -> (OpenSim path, fibre type, share of that muscle's F0), per muscle set and fibre
#: combination (study 2.4; the triceps-surae set: each muscle split as the study splits gasmed_r)
EXPECTED_UNITS = {
    ("study", "slow-fast"): {"pf1": ("gasmed_r", SLOW, 0.5), "pf2": ("gasmed_r", FAST, 0.5),
                             "df": ("tibant_r", MIXED, 1.0)},
    ("study", "mixed-mixed"): {"pf1": ("gasmed_r", MIXED, 0.5), "pf2": ("gasmed_r", MIXED, 0.5),
                               "df": ("tibant_r", MIXED, 1.0)},
    ("triceps-surae", "slow-fast"): {
        **{f"{m}_pf1": (f"{m}_r", SLOW, 0.5) for m in ("gasmed", "gaslat", "soleus")},
        **{f"{m}_pf2": (f"{m}_r", FAST, 0.5) for m in ("gasmed", "gaslat", "soleus")},
        "df": ("tibant_r", MIXED, 1.0)},
}
#: the leg's knee muscles: one mixed unit each, beside the triceps surae split as above
KNEE_MUSCLES = ("vasmed_r", "vasint_r", "vaslat_r", "recfem_r", "bflh_r", "bfsh_r", "semimem_r", "semiten_r")
EXPECTED_UNITS["leg", "slow-fast"] = {**EXPECTED_UNITS["triceps-surae", "slow-fast"],
                                     **{m.removesuffix("_r"): (m, MIXED, 1.0) for m in KNEE_MUSCLES}}
#: the reference model's architecture (LaiUhlrich2022.osim, as OpenSim 4.6 reads it)
ARCHITECTURE = {"gasmed_r": GASMED, "tibant_r": TIBANT,
                "gaslat_r": MuscleTendonUnit("gaslat_r", F0=1575.0590163934401, l0=0.069, l_ts=0.374, alpha0=0.21022682),
                "soleus_r": MuscleTendonUnit("soleus_r", F0=6194.8426229508204, l0=0.044000000006492297,
                                             l_ts=0.28135, alpha0=0.38142888),
                "vasmed_r": MuscleTendonUnit("vasmed_r", F0=2747.82295081966, l0=0.11, l_ts=0.208, alpha0=0.42222253),
                "vasint_r": MuscleTendonUnit("vasint_r", F0=1697.36065573771, l0=0.117, l_ts=0.205, alpha0=0.06309973),
                "vaslat_r": MuscleTendonUnit("vaslat_r", F0=5148.76721311476, l0=0.117, l_ts=0.221, alpha0=0.25286729),
                "recfem_r": MuscleTendonUnit("recfem_r", F0=2191.74098360656, l0=0.07589948570776486, l_ts=0.4504,
                                             alpha0=0.2170149),
                "bflh_r": MuscleTendonUnit("bflh_r", F0=1313.18360655738, l0=0.09760050029329186, l_ts=0.3325,
                                           alpha0=0.17591823),
                "bfsh_r": MuscleTendonUnit("bfsh_r", F0=557.11475409836, l0=0.11030072513105804,
                                           l_ts=0.10581791424960163, alpha0=0.26422317),
                "semimem_r": MuscleTendonUnit("semimem_r", F0=2200.9868852459, l0=0.086, l_ts=0.335, alpha0=0.25456146),
                "semiten_r": MuscleTendonUnit("semiten_r", F0=591.295081967214, l0=0.19300118447397843,
                                              l_ts=0.24720046213967523, alpha0=0.241295)}
#: rad: the pelvis's tilt of a recording without a pelvis (the measured seated sprint's mean,
#: -6.19 deg): the hip joint's flexion is the thigh's less it
PELVIS_TILT = np.radians(-6.19)
COORD = {"knee": "knee_flexion", "ankle": "ankle_dorsiflexion"}
#: (trial, fibre combination, cost, muscle set): a fast pedalling cycle (fibre speeds near the
#: slow V0's reach), a slow heavy one, the isometric ramp, and the fast cycle with the whole
#: triceps surae (biarticular gastrocnemii, monoarticular soleus)
CASES = [("C01_140rpm_13Nm", "slow-fast", "meta", "study"), ("C02_60rpm_44Nm", "mixed-mixed", "act", "study"),
         ("C01_isometric", "slow-fast", "meta", "study"),
         ("C01_140rpm_13Nm", "slow-fast", "meta", "triceps-surae"),
         # a compliant tendon (full suite only: two structures more to compile)
         pytest.param(("C01_140rpm_13Nm", "slow-fast", "meta", "study-compliant"), marks=pytest.mark.slow),
         pytest.param(("C01_isometric", "slow-fast", "act", "triceps-surae-compliant"), marks=pytest.mark.slow),
         # the knee driven by its muscles: the vasti, rectus femoris and hamstrings, three of
         # them across the prescribed hip (full suite only: a structure more to compile)
         pytest.param(("C02_60rpm_44Nm", "slow-fast", "act", "leg"), marks=pytest.mark.slow)]
SETS = {"study": DEFAULT_SETTINGS, "triceps-surae": replace(DEFAULT_SETTINGS, muscles=TRICEPS_SURAE),
        "leg": replace(DEFAULT_SETTINGS, muscles=LEG_MUSCLES, knee="muscles")}
SETS |= {f"{k}-compliant": replace(v, tendon=COMPLIANT_TENDON) for k, v in list(SETS.items())}


def tendon_length(f: np.ndarray, l_ts: float, strain_at_F0: float) -> np.ndarray:
    """OpenSim 4's DeGrooteFregly2016Muscle tendon curve, c1 exp(kT (l - 1)) - c3 with c1 = c3 =
    0.2 and kT = ln 6 / strain, inverted: the tendon's length (m) at normalised force f."""
    return l_ts * (1.0 + np.log((f + 0.2) / 0.2) * strain_at_F0 / np.log(6.0))


class Solved:
    """One solved case and everything recomputed from its series with numpy."""

    def __init__(self, processed, trial, fibres, cost, muscles):
        self.trial, subject = load_inputs(processed, trial)
        self.leg = subject.leg
        self.fibres, self.cost = fibres, cost
        self.result = solve(build_problem(self.trial, subject, fibres, cost, seed=0, settings=SETS[muscles]))
        assert self.result.ok, f"{trial} {fibres} {cost}: {self.result.message}"
        s = self.series = self.result.series
        self.t = s.time_s.to_numpy()
        self.h = np.diff(self.t)
        scale = self.trial.meta["mtu_scale"]
        self.q = {c: s[f"{j}_angle_rad"].to_numpy() for j, c in COORD.items()}
        self.qdot = {c: s[f"{j}_velocity_rad_s"].to_numpy() for j, c in COORD.items()}
        # the prescribed hip joint: the recorded thigh's flexion less the pelvis's tilt, its rate
        # the forward differences of that (the last node's extrapolated)
        hip = self.trial.grid["hip_flexion_rad"].to_numpy() - PELVIS_TILT
        rate = np.diff(hip) / np.diff(self.trial.grid["time_s"].to_numpy())
        self.q["hip_joint_flexion"], self.qdot["hip_joint_flexion"] = hip, np.append(rate, 2 * rate[-1] - rate[-2])
        self.units = {}
        self.compliant = muscles.endswith("-compliant")
        muscles = muscles.removesuffix("-compliant")
        assert {c.removesuffix("_activation") for c in s.columns if c.endswith("_activation")} == set(
            EXPECTED_UNITS[muscles, fibres])
        for unit, (path_name, fibre, share) in EXPECTED_UNITS[muscles, fibres].items():
            base = ARCHITECTURE[path_name].scaled(scale)
            mtu = base.with_force(base.F0 * share)
            path = load_paths()[path_name].scaled(scale)
            l_mt = path.length(self.q)
            v_mt = path.lengthening_velocity(self.q, self.qdot)
            r_ankle = path.moment_arm("ankle_dorsiflexion", self.q)
            r_knee = path.moment_arm("knee_flexion", self.q)
            self.units[unit] = dict(mtu=mtu, fibre=fibre, l_mt=l_mt, v_mt=v_mt, r_ankle=r_ankle, r_knee=r_knee,
                                    path=path_name, share=share, l_t=None, v_t=None)
            if self.compliant:  # the tendon's length from its force; its velocity as reported
                f = s[f"{path_name}_tendon_force_norm"].to_numpy()
                self.units[unit] |= {"l_t": tendon_length(f, base.l_ts, COMPLIANT_TENDON.strain_at_F0),
                                     "v_t": s[f"{path_name}_tendon_velocity_m_s"].to_numpy()}

    def col(self, unit, name):
        return self.series[f"{unit}_{name}"].to_numpy()


def _case_id(c) -> str:
    return "-".join(c.values[0] if hasattr(c, "values") else c)


@pytest.fixture(scope="module", params=CASES, ids=[_case_id(c) for c in CASES])
def solved(request, virtual_lab):
    root, _ = virtual_lab
    return Solved(root / "processed", *request.param)


def test_fibre_length_and_velocity_follow_from_the_joint_angles(solved):
    speed = sum(np.abs(v) for v in solved.qdot.values())
    for unit, u in solved.units.items():
        l = fibre_length(u["l_mt"], u["mtu"], u["l_t"])
        v = fibre_velocity(u["l_mt"], u["v_mt"], u["mtu"], u["l_t"], u["v_t"])
        print(unit, "max |l - l_series|", np.abs(solved.col(unit, "fibre_length_m") - l).max(),
              "max |v - v_series|", np.abs(solved.col(unit, "fibre_velocity_m_s") - v).max())
        np.testing.assert_allclose(solved.col(unit, "fibre_length_m"), l, rtol=0, atol=1e-6, err_msg=unit)
        assert np.all(np.abs(solved.col(unit, "fibre_velocity_m_s") - v) <= 1e-6 * speed + 1e-9), unit


def test_fibre_velocity_is_the_rate_of_change_of_fibre_length(solved):
    if solved.trial.meta["task"] == "isometric":
        pytest.skip("no motion to differentiate in the isometric task")
    for unit in solved.units:
        l, v = solved.col(unit, "fibre_length_m"), solved.col(unit, "fibre_velocity_m_s")
        forward = np.diff(l) / solved.h
        curvature = np.abs(np.diff(l, 2)) / solved.h[:-1] ** 2
        # forward difference: (l(t+h) - l(t))/h - l'(t) = (h/2) l''(xi) (Taylor), with l'' from
        # the second differences of the solution
        bound = 0.5 * solved.h.max() * curvature.max()
        err = np.abs(forward - v[:-1])
        print(unit, "max |dl/dt - v|", err.max(), "bound", bound, "max |v|", np.abs(v).max())
        assert err.max() <= bound, unit
        assert bound < 0.2 * np.abs(v).max()  # the check is sharp enough to see a sign error


def test_forces_are_the_hill_model_of_each_units_own_fibre_type(solved):
    for unit, u in solved.units.items():
        a = solved.col(unit, "activation")
        F = tendon_force(a, u["l_mt"], u["v_mt"], u["mtu"], u["fibre"], l_t=u["l_t"], v_t=u["v_t"])
        np.testing.assert_allclose(solved.col(unit, "force_n"), F, rtol=1e-5, atol=1e-3, err_msg=unit)


def test_metabolic_rates_are_those_of_each_units_own_fibre_type(solved):
    for unit, u in solved.units.items():
        a = solved.col(unit, "activation")
        v_f = fibre_velocity(u["l_mt"], u["v_mt"], u["mtu"], u["l_t"], u["v_t"])
        v_norm = normalised_shortening_velocity(v_f, u["mtu"], u["fibre"].V0)
        E = metabolic_rate(a, v_norm, u["mtu"], u["fibre"])
        np.testing.assert_allclose(solved.col(unit, "metabolic_rate_w"), E, rtol=1e-5, atol=1e-6, err_msg=unit)
        if u["fibre"] == MIXED:  # the study's mixed fibre: the mean of the slow and fast rates (2.3)
            mean = (normalised_metabolic_rate(v_norm, SLOW) + normalised_metabolic_rate(v_norm, FAST)) / 2
            np.testing.assert_allclose(solved.col(unit, "metabolic_rate_w"), a * u["mtu"].F0 * u["mtu"].l0 * mean,
                                       rtol=1e-5, atol=1e-6, err_msg=unit)


def test_a_compliant_tendon_is_its_curve_and_its_units_are_in_equilibrium_with_it(solved):
    if not solved.compliant:
        pytest.skip("a rigid tendon")
    s = solved.series
    paths = {u["path"] for u in solved.units.values()}
    for p in paths:
        mine = {unit: u for unit, u in solved.units.items() if u["path"] == p}
        u0 = next(iter(mine.values()))
        np.testing.assert_allclose(s[f"{p}_tendon_length_m"], u0["l_t"], rtol=0, atol=1e-9, err_msg=p)
        # equilibrium: the units' forces along the tendon are the tendon's, F0_p f_T
        F0 = sum(u["mtu"].F0 for u in mine.values())
        assert sum(u["share"] for u in mine.values()) == pytest.approx(1.0)
        along = sum(solved.col(unit, "force_n") for unit in mine)
        np.testing.assert_allclose(along, F0 * s[f"{p}_tendon_force_norm"], rtol=1e-5, atol=1e-3, err_msg=p)
        # the units of one muscle share its fibre length (one attachment, one pennation)
        first = solved.col(next(iter(mine)), "fibre_length_m")
        for unit in mine:
            np.testing.assert_allclose(solved.col(unit, "fibre_length_m"), first, rtol=0, atol=1e-12)
        # the tendon's velocity is the rate of change of its length (forward differences, with
        # the truncation bound of the fibre velocity test)
        l, v = u0["l_t"], u0["v_t"]
        err = np.abs(np.diff(l) / solved.h - v[:-1])
        bound = 0.5 * solved.h.max() * (np.abs(np.diff(l, 2)) / solved.h[:-1] ** 2).max() + 1e-9
        print(p, "max |dl_T/dt - v_T|", err.max(), "bound", bound, "max |v_T|", np.abs(v).max())
        assert err.max() <= bound, p


def test_activation_dynamics_hold_with_each_units_own_time_constants(solved):
    for unit, u in solved.units.items():
        a, e = solved.col(unit, "activation"), solved.col(unit, "excitation")
        residual = np.diff(a) / solved.h - activation_rate(e[:-1], a[:-1], u["fibre"])
        print(unit, u["fibre"].name, "max |residual| (1/s)", np.abs(residual).max())
        assert np.abs(residual).max() < 1e-5, unit


def test_the_activation_check_tells_the_fibre_types_apart(solved):
    # the dynamics of a fibre with other time constants would leave a large residual: without
    # this, the check above could pass for a solution with the wrong time constants
    # (a unit that stays inactive, e = a = 0, has no dynamics to tell: the triceps surae's slow
    # soleus at 140 rpm; at least one unit of each type must be active)
    active = {unit: u for unit, u in solved.units.items() if np.ptp(solved.col(unit, "activation")) > 0.05}
    assert {u["fibre"].name for u in active.values()} == {u["fibre"].name for u in solved.units.values()}
    for unit, u in active.items():
        a, e = solved.col(unit, "activation"), solved.col(unit, "excitation")
        for other in (SLOW, MIXED, FAST):
            if (other.tau_act, other.tau_deact) == (u["fibre"].tau_act, u["fibre"].tau_deact):
                continue
            wrong = np.diff(a) / solved.h - activation_rate(e[:-1], a[:-1], other)
            assert np.abs(wrong).max() > 1e-2, (unit, other.name)


def test_muscle_ankle_torque_equals_inverse_dynamics_of_the_simulated_motion(solved):
    s = solved.series
    tau_muscles = sum(u["r_ankle"] * solved.col(unit, "force_n") for unit, u in solved.units.items())
    np.testing.assert_allclose(s.ankle_muscle_torque_nm, tau_muscles, rtol=1e-6, atol=1e-4)
    # the biarticular gastrocnemii act at the knee too, each with its own path's moment arm
    tau_knee = sum(u["r_knee"] * solved.col(unit, "force_n") for unit, u in solved.units.items())
    np.testing.assert_allclose(s.knee_muscle_torque_nm, tau_knee, rtol=1e-6, atol=1e-4)
    # inverse dynamics of what was simulated: the motion (q, u, forward differences of u) with
    # the thigh's motion and pedal force of the trial
    q, qd, qdd, F = solved.trial.arrays()
    q_sim = np.column_stack([solved.q["knee_flexion"], solved.q["ankle_dorsiflexion"]])
    u_sim = np.column_stack([solved.qdot["knee_flexion"], solved.qdot["ankle_dorsiflexion"]])
    udot = np.diff(u_sim, axis=0) / solved.h[:, None]
    tau = generalised_forces(q_sim[:-1], u_sim[:-1], udot, thigh_inputs(q, qd, qdd, solved.leg, F)[:-1], solved.leg)
    print("max |ankle ID - muscles| (N m)", np.abs(tau[:, 1] - tau_muscles[:-1]).max(),
          "knee", np.abs(tau[:, 0] - s.knee_actuator_nm[:-1] - s.knee_muscle_torque_nm[:-1]).max())
    np.testing.assert_allclose(tau[:, 1], tau_muscles[:-1], rtol=0, atol=1e-4)
    np.testing.assert_allclose(tau[:, 0], (s.knee_actuator_nm + s.knee_muscle_torque_nm)[:-1], rtol=0, atol=1e-4)


def test_muscle_ankle_torque_follows_the_experimental_inverse_dynamics(solved):
    # against the pipeline's inverse dynamics of the recorded motion: the simulated motion
    # tracks the recorded one to within a degree, not exactly, so this is a looser check
    tau_muscles = sum(u["r_ankle"] * solved.col(unit, "force_n") for unit, u in solved.units.items())
    tau_id = solved.trial.grid["load_ankle_dorsiflexion_Nm"].to_numpy()
    rmse = np.sqrt(np.mean((tau_muscles - tau_id) ** 2))
    r = np.corrcoef(tau_muscles, tau_id)[0, 1]
    print("ankle torque RMSE vs experimental ID (N m)", rmse, "range", np.ptp(tau_id), "r", r)
    assert rmse < 0.1 * np.ptp(tau_id)
    assert r > 0.98


def _last_node_velocity_error(solved, joint):
    _, qd, _, _ = solved.trial.arrays()
    c = ("knee", "ankle").index(joint)
    err = abs(solved.series[f"{joint}_velocity_rad_s"].iloc[-1] - qd[-1, 6 + c])
    print(joint, "last node velocity error (rad/s)", err)
    return err


@pytest.mark.parametrize("joint", ["knee", "ankle"])
def test_the_last_nodes_velocity_follows_the_recorded_motion(solved, joint):
    # the last interval's controls move only the last node's state: untracked, the optimum let
    # the foot go there (ankle errors 1.9-9.7 rad/s) and, with the knee actuator free, the knee
    # (579 rad/s, a 12 kN m actuator). 1 rad/s: a few times the tracking error of the interior
    # nodes against the recorded (spline) velocity.
    assert _last_node_velocity_error(solved, joint) < 1.0


def test_the_reported_cost_integrals_are_the_trapezoid_of_the_reported_series(solved):
    # recomputed with numpy's trapezoid rule from the series and the trial's own mass, pedal
    # distance and duration: a change to the quadrature weights, or a term that is not the
    # model's, fails here even when the solve succeeds
    s, terms, meta = solved.series, solved.result.terms, solved.trial.meta
    t = s.time_s.to_numpy()
    units = solved.units
    int_E = np.trapezoid(sum(s[f"{i}_metabolic_rate_w"].to_numpy() for i in units), t)
    int_a2 = np.trapezoid(sum(s[f"{i}_activation"].to_numpy() ** 2 for i in units), t)
    T = meta["duration_s"]
    dx = meta.get("pedal_distance_m", 0.0)
    norm = meta["model_mass_kg"] * (dx if dx > 0 else 1.0)
    assert t[-1] == pytest.approx(T, rel=1e-12)
    assert terms["int_E"] == pytest.approx(int_E, rel=1e-9)
    assert terms["int_a2"] == pytest.approx(int_a2, rel=1e-9)
    assert terms["meta_term"] == pytest.approx(int_E / norm / T, rel=1e-9)
    assert terms["act_term"] == pytest.approx(int_a2 / T, rel=1e-9)
    # eq. 2.5 over every node, against the forward differences of the recorded angles
    q_exp = np.column_stack([s.knee_angle_exp_rad, s.ankle_angle_exp_rad])
    u_fd = np.diff(q_exp, axis=0) / np.diff(t)[:, None]
    u_exp = np.vstack([u_fd, 2 * u_fd[-1] - u_fd[-2]])
    q_sim = np.column_stack([s.knee_angle_rad, s.ankle_angle_rad])
    u_sim = np.column_stack([s.knee_velocity_rad_s, s.ankle_velocity_rad_s])
    J_track = (np.sum((q_sim - q_exp) ** 2) + np.sum((u_sim - u_exp) ** 2)) / len(t)
    assert terms["J_track"] == pytest.approx(J_track, rel=1e-6, abs=1e-15)
    if solved.cost == "act":
        assert terms["J_phy"] == pytest.approx(int_a2 / T, rel=1e-9)
