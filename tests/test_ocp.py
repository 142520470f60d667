"""The optimal-control problem: skeleton against inverse dynamics, optimality, cost shares,
seeds, failures, and a user-defined cost."""
import json

import numpy as np
import pyomo.environ as pyo
import pytest

from model.ocp import build_problem, consistent_velocities
from solving.solution import solve
from model.skeleton import generalised_forces, thigh_inputs
from pipelines.simulate import main as simulate_main
from pipelines.study.one_simulation import load_inputs


@pytest.fixture(scope="module")
def processed(virtual_lab):
    return virtual_lab[0] / "processed"


@pytest.mark.parametrize("trial", ["C01_60rpm_44Nm", "C02_140rpm_13Nm", "C01_isometric"])
def test_skeletal_equations_reproduce_inverse_dynamics(processed, trial):
    tr, sm = load_inputs(processed, trial)
    g = tr.grid
    q, qd, qdd, F = tr.arrays()
    tau = generalised_forces(q[:, 6:8], qd[:, 6:8], qdd[:, 6:8], thigh_inputs(q, qd, qdd, sm.leg, F), sm.leg)
    rms = np.sqrt(np.mean((tau - g[["load_knee_flexion_Nm", "load_ankle_dorsiflexion_Nm"]].to_numpy()) ** 2, axis=0))
    print(trial, "RMS difference knee, ankle:", rms)
    # two independent formulations (Kane's equations here, Newton-Euler in the pipeline) of the
    # same rigid bodies: measured 5e-4 to 1.2e-3 N m RMS (docs/modelling-choices.md); 2e-3 is
    # far below what a missing inertia term changes (tests/test_skeleton.py)
    assert np.all(rms < 2e-3)


@pytest.mark.parametrize("trial", ["C01_100rpm_13Nm", "C01_isometric"])
@pytest.mark.parametrize("cost", ["act", "meta"])
def test_solves_to_optimality_with_the_required_shares(processed, trial, cost):
    tr, sm = load_inputs(processed, trial)
    m = build_problem(tr, sm, "slow-fast", cost, seed=0)
    r = solve(m)
    print(trial, cost, r.status, r.iterations, r.shares, r.timings)
    assert r.ok, r.message
    assert r.shares["phy_share"] > 0.9
    if cost == "meta" and tr.meta["task"] == "pedalling":
        assert r.shares["meta_share"] > 0.7  # the study's constraint, met by its constants
    elif cost == "meta":  # no w_meta up to 0.99 meets it in the isometric task (docs/modelling-choices.md)
        assert 0.3 < r.shares["meta_share"] < 0.7
    s = r.series
    for i in ("pf1", "pf2", "df"):
        assert s[f"{i}_activation"].between(-1e-8, 1 + 1e-8).all()
        assert s[f"{i}_excitation"].between(-1e-8, 1 + 1e-8).all()
    # the solution satisfies its dynamics to the constraint tolerance and tracks the motion
    viol = max(abs(pyo.value(c.body) - pyo.value(c.upper)) for c in m.component_data_objects(pyo.Constraint, active=True))
    assert viol < 1e-6
    ankle_rmse = np.degrees(np.sqrt(np.mean((s.ankle_angle_rad - s.ankle_angle_exp_rad) ** 2)))
    assert ankle_rmse < 1.0


@pytest.mark.slow
def test_three_seeds_reach_the_same_optimum(processed):
    tr, sm = load_inputs(processed, "C02_80rpm_14Nm")
    J = [solve(build_problem(tr, sm, "slow-fast", "meta", seed=s)).objective for s in (0, 1, 2)]
    print("objectives:", J)
    assert max(J) - min(J) < 1e-4 * abs(np.mean(J))


def test_a_failed_solve_is_marked_failed_and_leaves_no_time_series(processed, tmp_path):
    rc = simulate_main(["--trial", "C01_isometric", "--cost", "act", "--max-iter", "3",
                        "--processed", str(processed), "--out", str(tmp_path)])
    assert rc == 1
    d = json.loads((tmp_path / "C01_isometric_slow-fast_act_s0.json").read_text())
    assert d["status"] == "failed" and "Maximum number of iterations" in d["message"]
    assert not list(tmp_path.glob("*.csv")) and not list(tmp_path.glob(".*tmp*"))


@pytest.mark.slow
def test_a_user_defined_cost(processed):
    from user_costs import fatigue  # the README's example

    tr, sm = load_inputs(processed, "C01_60rpm_13Nm")
    r = solve(build_problem(tr, sm, "slow-fast", fatigue, seed=0))
    assert r.ok and r.shares["phy_share"] > 0.5
    # the term is the one minimised and is what the series give: (1/T) sum_i int a^3 dt, left
    # rectangles over the intervals as declared
    s = r.series
    h = np.diff(s.time_s.to_numpy())
    cubes = sum(s[f"{i}_activation"].to_numpy()[:-1] ** 3 for i in ("pf1", "pf2", "df"))
    assert r.terms["J_fatigue"] == pytest.approx(r.terms["J_phy"], rel=1e-12)
    assert r.terms["J_fatigue"] == pytest.approx(np.sum(h * cubes) / s.time_s.iloc[-1], rel=1e-8)


def test_consistent_velocities_are_forward_differences():
    q = np.array([[0.0, 1.0], [0.1, 1.2], [0.3, 1.1]])
    # the last node's: the forward differences extrapolated linearly
    np.testing.assert_allclose(consistent_velocities(q, 0.1), [[1.0, 2.0], [2.0, -1.0], [3.0, -4.0]])
