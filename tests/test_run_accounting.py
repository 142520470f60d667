"""The run's own accounting (pipelines.report.run_accounting): the floor is Ipopt's CPU per
worker, the overhead what the run measured of itself, and a run that solved nothing keeps the
accounting of the run that computed its results."""
import pytest

import json

from pipelines.report.run_accounting import (ACCOUNTING_FILE, RunClock, account, accounting_lines,
                                             keep_or_load, per_worker, solved_rows)


def _row(key, worker, cpu, setup):
    return {"cache_key": key, "worker": worker,
            "timings": {"ipopt_cpu_s": cpu, "setup_s": setup, "build_s": 0.5, "solve_s": 9.0}}


ROWS = [_row("a", "w1", 1.0, 2.0), _row("b", "w1", 3.0, 0.0), _row("c", "w2", 2.0, 1.0),
        _row("c", "w2", 2.0, 1.0)]  # two jobs of one key are one simulation


def test_the_floor_is_ipopt_cpu_per_worker_and_the_overhead_adds_up_to_the_wall_time():
    workers = per_worker(ROWS)
    assert workers == {"w1": {"ipopt_cpu_s": 4.0, "setup_s": 2.0, "build_s": 1.0, "simulations": 2},
                       "w2": {"ipopt_cpu_s": 2.0, "setup_s": 1.0, "build_s": 0.5, "simulations": 1}}
    clock = RunClock(0.0, {"virtual lab": 1.5, "processing": 2.0, "figures (drawn beside)": 0.5,
                           "simulations": 10.0}, result_figures_s=1.0, setup_check_s=0.1)
    acc = account(clock, ROWS, startup_s=0.8, report_s=0.3, wall_s=20.0)
    assert acc["solved"] == 3 and acc["floor_s"] == pytest.approx(3.0)  # (4 + 2) / 2 workers
    assert acc["ratio"] == pytest.approx(20.0 / 3.0)
    assert acc["overhead_s"]["conversion and solver creation"] == pytest.approx(1.5)
    assert acc["overhead_s"]["model builds"] == pytest.approx(0.75)
    assert acc["overhead_s"]["figures 1 and 3"] == 0.5 and acc["overhead_s"]["starting the workers"] == 0.8
    assert acc["floor_s"] + sum(acc["overhead_s"].values()) + acc["other_s"] == pytest.approx(20.0)


def test_a_run_that_solved_nothing_reports_the_run_that_computed_the_results(tmp_path):
    assert keep_or_load(tmp_path, None) is None
    acc = account(RunClock(0.0), ROWS, None, 0.2, 12.0)
    assert keep_or_load(tmp_path, acc) == acc and (tmp_path / ACCOUNTING_FILE).is_file()
    kept = keep_or_load(tmp_path, None)
    assert kept["wall_s"] == 12.0
    text = " ".join(accounting_lines(kept, 0.4, solved_now=False))
    assert "12.0 s for 3 solves" in text and "This run solved nothing and took 0.4 s" in text
    assert "This run solved nothing" not in " ".join(accounting_lines(kept, 12.0, solved_now=True))


def test_every_result_the_run_solved_is_counted_also_those_outside_the_study(tmp_path):
    """A scaling rule's reference of another muscle set is solved by the run but is none of the
    study's rows: its result is read from the cache."""
    (tmp_path / "z.json").write_text(json.dumps(_row("z", "w2", 5.0, 2.0)))
    rows = solved_rows(["a", "z"], tmp_path, ROWS)
    assert [r["cache_key"] for r in rows] == ["a", "z"]  # "a" is not cached here: the study's row
    assert per_worker(rows)["w2"]["ipopt_cpu_s"] == 5.0
