"""A programming error or unusable input inside a solve is an "error" with its traceback, never a
"failed" solve (which means Ipopt did not converge and another seed may help)."""
import pytest

import solving.solution as results
from model.ocp import build_problem
from solving.solution import solve
from pipelines.study.one_simulation import load_inputs


@pytest.fixture(scope="module")
def problem(virtual_lab):
    tr, sm = load_inputs(virtual_lab[0] / "processed", "C01_isometric")
    return lambda: build_problem(tr, sm, "slow-fast", "act", seed=0)


def test_ipopt_not_converging_is_failed(problem):
    r = solve(problem(), {"max_iter": 3})
    assert r.status == "failed" and "Maximum number of iterations" in r.message and r.traceback == ""


def test_an_exception_while_solving_is_an_error_with_its_traceback(problem, monkeypatch):
    class Broken:
        config = type("C", (), {})()

        def solve(self, m, load_solutions=False):
            raise TypeError("unsupported operand (a bug)")

    monkeypatch.setattr("solving.routes.make_solver", lambda options=None: Broken())
    r = solve(problem(), route="reference")   # the compiled route's exceptions: test_compiled_route.py
    assert r.status == "error" and not r.ok
    assert r.message == "TypeError: unsupported operand (a bug)"
    assert "Traceback (most recent call last)" in r.traceback and "in solve" in r.traceback


def test_an_exception_while_reading_the_solution_is_an_error(problem, monkeypatch):
    def read_solution(m, cp=None):
        raise KeyError("no such column")

    monkeypatch.setattr(results, "read_solution", read_solution)
    r = solve(problem())
    assert r.status == "error" and "KeyError" in r.message and "in read_solution" in r.traceback
    assert r.series.empty


def test_the_simulate_command_exits_non_zero_on_an_error(virtual_lab, tmp_path, monkeypatch, capsys):
    from pipelines.simulate import main

    def read_solution(m, cp=None):
        raise KeyError("no such column")

    monkeypatch.setattr(results, "read_solution", read_solution)
    rc = main(["--trial", "C01_isometric", "--cost", "act", "--processed", str(virtual_lab[0] / "processed"),
               "--out", str(tmp_path)])
    assert rc != 0
    err = capsys.readouterr().err
    assert "KeyError" in err and "Traceback" in err


def test_the_report_lists_errors_with_their_traceback(tmp_path):
    import pandas as pd

    from model.defaults import DEFAULT_SETTINGS
    from pipelines.report.write import write_report
    from pipelines.study.run import StudyResult
    from pipelines.study.statistics import ratio_table, simulations_table, table1
    from test_statistics import _constructed_study

    rows = _constructed_study(tmp_path / "processed", 2.0)
    trace = 'Traceback (most recent call last):\n  File "ocp.py", line 1, in build\nKeyError: 415\n'
    rows.append({"sim_id": "S1_60rpm_13Nm_mixed-mixed_act", "task": "pedalling", "trial": "S1_60rpm_13Nm",
                 "fibres": "mixed-mixed", "cost": "act", "status": "error", "message": "KeyError: 415",
                 "traceback": trace})
    sims = simulations_table(rows, tmp_path / "processed")
    ratios = ratio_table(sims)
    study = StudyResult(sims=sims, rows={}, batch={"solved": 0, "cached": len(rows), "wall_s": 0.0, "workers": 1},
                        scaling={}, settings=DEFAULT_SETTINGS, ratios=ratios, table1=table1(ratios),
                        stats=pd.DataFrame())
    text = write_report(tmp_path / "paper", study, {"simulations": 1.0}, tmp_path / "processed").read_text()
    assert "0 failed to converge, 1 raised an error" in text
    assert "raised an error" in text and 'File "ocp.py", line 1, in build' in text
