"""The solver chain: a Pyomo.DAE problem solved through cyipopt, and clear set-up errors."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyomo.dae as dae
import pyomo.environ as pyo
import pytest

from model.activation import activation_rate
from model.defaults import SLOW
from smoke_problem import SMOKE_NODES, build_smoke_problem, smoke_target
from solving.routes import SolverSetupError, check_solver_chain, make_solver

OPTIMAL = pyo.TerminationCondition.optimal


def test_minimum_effort_transfer_has_the_analytic_solution():
    # min int u^2 s.t. x' = u, x(0) = 0, x(1) = 1: u = 1, x = t, also after forward differences
    m = pyo.ConcreteModel()
    m.t = dae.ContinuousSet(bounds=(0, 1))
    m.x, m.u = pyo.Var(m.t), pyo.Var(m.t)
    m.dx = dae.DerivativeVar(m.x, wrt=m.t)
    m.ode = pyo.Constraint(m.t, rule=lambda m, t: pyo.Constraint.Skip if t == 1
                           else m.dx[t] == m.u[t])
    m.x[0].fix(0)
    m.x[1].fix(1)
    pyo.TransformationFactory("dae.finite_difference").apply_to(m, nfe=50, scheme="FORWARD")
    m.obj = pyo.Objective(expr=sum(m.u[t] ** 2 for t in list(m.t)[:-1]))
    res = make_solver().solve(m)
    assert res.solver.termination_condition == OPTIMAL
    assert len(m.t) == 51
    np.testing.assert_allclose([pyo.value(m.u[t]) for t in list(m.t)[:-1]], 1.0, atol=1e-7)
    np.testing.assert_allclose([pyo.value(m.x[t]) for t in m.t], list(m.t), atol=1e-7)


def test_activation_tracking_smoke_problem_solves_to_optimality():
    m = build_smoke_problem()
    res = make_solver().solve(m)
    assert res.solver.status == pyo.SolverStatus.ok
    assert res.solver.termination_condition == OPTIMAL
    t = list(m.t)
    assert len(t) == SMOKE_NODES + 1
    a = np.array([pyo.value(m.a[ti]) for ti in t])
    u = np.array([pyo.value(m.u[ti]) for ti in t])
    # the forward-difference dynamics hold to the study's constraint tolerance
    h = np.diff(t)
    residual = np.diff(a) / h - activation_rate(u[:-1], a[:-1], SLOW)
    assert np.max(np.abs(residual)) < 1e-6
    # and the fibre tracks its target (the effort weight costs a little accuracy)
    target = np.array([smoke_target(ti) for ti in t])
    assert np.sqrt(np.mean((a - target) ** 2)) < 0.02
    assert np.all((u >= -1e-8) & (u <= 1 + 1e-8))


def test_missing_pynumero_library_names_it_and_the_fix(tmp_path):
    with pytest.raises(SolverSetupError) as err:
        check_solver_chain(config_dir=tmp_path)
    msg = str(err.value)
    assert "libpynumero_ASL.so" in msg and str(tmp_path) in msg and "make setup" in msg


def test_missing_asl_package_names_the_debian_package():
    with pytest.raises(SolverSetupError) as err:
        check_solver_chain(asl_library="no_such_amplsolver_lib")
    assert "libamplsolver-dev" in str(err.value) and "apt-get install" in str(err.value)


def test_missing_cyipopt_is_reported_by_the_setup_check():
    # run the setup check in a fresh interpreter where `import cyipopt` fails
    code = ("import sys; sys.modules['cyipopt'] = None; "
            "from pipelines.runtime.check_setup import main; sys.exit(main())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ})
    assert proc.returncode == 1
    assert "cyipopt-wheels" in proc.stderr and "make setup" in proc.stderr


def test_setup_check_passes_here():
    proc = subprocess.run([sys.executable, "-m", "pipelines.runtime.check_setup"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "solver chain OK" in proc.stdout


def test_the_machine_description_names_the_ipopt_that_solves_each_route(tmp_path, monkeypatch, capfd):
    # CasADi bundles an Ipopt of its own: the description must name the one whose banner the
    # compiled route prints, not only cyipopt's
    import re

    import casadi as ca
    import cyipopt

    from pipelines.runtime import machine
    x = ca.SX.sym("x")
    ca.nlpsol("s", "ipopt", {"x": x, "f": (x - 1) ** 2}, {"ipopt.print_level": 5, "print_time": False})(x0=0)
    banner = re.search(r"This is Ipopt version (\d+\.\d+\.\d+)", capfd.readouterr().out)
    assert banner, "CasADi's Ipopt printed no banner"
    assert machine.casadi_ipopt_version() == banner.group(1)
    monkeypatch.setattr(machine, "MACHINE_STAMP", tmp_path / "machine.json")
    machine.machine_description.cache_clear()
    try:
        described = machine.machine_description()
    finally:
        machine.machine_description.cache_clear()
    assert f"Ipopt {banner.group(1)} (CasADi" in described
    assert f"Ipopt {'.'.join(map(str, cyipopt.IPOPT_VERSION))} (cyipopt" in described
    assert (tmp_path / "machine.json").is_file()  # stamped: the next process reads it
    # the stamp is reused only while this code and the packages it names are unchanged
    stamp = json.loads((tmp_path / "machine.json").read_text())
    (tmp_path / "machine.json").write_text(json.dumps({**stamp, "description": "an old description"}))
    machine.machine_description.cache_clear()
    try:
        assert machine.machine_description() == "an old description"
        edited = tmp_path / "machine.py"
        edited.write_text(Path(machine.__file__).read_text() + "\n# an edit\n")
        monkeypatch.setattr(machine, "__file__", str(edited))
        machine.machine_description.cache_clear()
        assert machine.machine_description() == described
    finally:
        machine.machine_description.cache_clear()
