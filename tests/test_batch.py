"""The batch: caching and its invalidation, failures that do not stop it, and a reduced
end-to-end reproduction."""
import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

import pipelines.study.batch as batch
from pipelines.study.batch import cache_key, code_version, run_batch
from pipelines.study.jobs import Job, select, study_jobs


@pytest.fixture(scope="module")
def lab(virtual_lab):
    return virtual_lab[0]


def test_the_study_has_76_simulations_and_the_sensitivity_study():
    from pathlib import Path
    import tempfile
    # the job list depends only on the processed trials present: make a fake set of them
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        for c in ("C01", "C02", "C03"):
            (d / c).mkdir()
            for cond in ("60rpm_44Nm", "60rpm_13Nm", "80rpm_14Nm", "100rpm_13Nm", "120rpm_13Nm", "140rpm_13Nm"):
                (d / c / f"{c}_{cond}.csv").write_text("")
                (d / c / f"{c}_{cond}.json").write_text(json.dumps({"task": "pedalling", "subject": c, "trial": cond}))
        (d / "C01" / "C01_isometric.csv").write_text("")
        (d / "C01" / "C01_isometric.json").write_text(json.dumps({"task": "isometric", "subject": "C01", "trial": "isometric"}))
        jobs = study_jobs(d)
    tasks = pd.Series([j.task for j in jobs]).value_counts()
    assert tasks["pedalling"] == 72 and tasks["isometric"] == 4 and tasks["sensitivity"] == 6
    assert len({j.sim_id for j in jobs}) == len(jobs)
    assert len(select(jobs, ["C01", "60rpm_13Nm", "140rpm_13Nm"])) == 2 * 4 + 6
    with pytest.raises(ValueError, match="'C09' matches no simulation"):
        select(jobs, ["C09"])


@pytest.mark.slow
def test_cache_key_changes_with_what_the_result_depends_on(lab, monkeypatch):
    processed = lab / "processed"
    job = Job("x", "pedalling", "C01_60rpm_13Nm", "slow-fast", "meta", 0)
    v = code_version()
    k = cache_key(job, processed, v)
    assert cache_key(job, processed, v) == k
    assert cache_key(replace(job, seed=1), processed, v) != k
    assert cache_key(replace(job, cost="act"), processed, v) != k
    assert cache_key(job, processed, v + "changed") != k
    from model.defaults import DEFAULT_SETTINGS
    c = DEFAULT_SETTINGS.cost_constants
    for settings in (replace(DEFAULT_SETTINGS, cost_constants=replace(c, w_meta=0.8, w_act=0.2)),
                     replace(DEFAULT_SETTINGS, cost_constants=replace(c, s_meta=0.5)),
                     replace(DEFAULT_SETTINGS, curves=replace(DEFAULT_SETTINGS.curves, meta_ecc_floor=0.3)),
                     replace(DEFAULT_SETTINGS, peak_efficiency_slow=0.25)):
        assert cache_key(replace(job, settings=settings), processed, v) != k
    assert cache_key(replace(job, settings=replace(DEFAULT_SETTINGS)), processed, v) == k
    other = Job("y", "pedalling", "C01_80rpm_14Nm", "slow-fast", "meta", 0)
    assert cache_key(other, processed, v) != k


@pytest.mark.slow
def test_second_run_uses_the_cache_and_a_failure_does_not_stop_the_batch(lab, tmp_path):
    processed = tmp_path / "processed"
    import shutil
    shutil.copytree(lab / "processed", processed)
    # break one trial: a non-finite pedal force makes its problem impossible to hand to Ipopt
    # (PyNumero raises), an error, not a failure to converge
    bad = processed / "C02" / "C02_80rpm_14Nm.csv"
    g = pd.read_csv(bad)
    g.loc[10, "pedal_force_on_foot_y_N"] = np.nan
    g.to_csv(bad, index=False)
    jobs = [Job("good", "pedalling", "C01_60rpm_13Nm", "slow-fast", "act"),
            Job("bad", "pedalling", "C02_80rpm_14Nm", "slow-fast", "act")]
    rows, st = run_batch(processed, tmp_path / "cache", jobs, workers=2, progress=False)
    status = {r["sim_id"]: r for r in rows}
    assert st["solved"] == 2
    assert status["good"]["status"] == "optimal"
    assert status["bad"]["status"] == "error"
    assert len(status["bad"]["attempts"]) == 1  # not retried as if Ipopt had failed
    assert "Traceback (most recent call last)" in status["bad"]["traceback"]
    assert not (tmp_path / "cache" / f"{status['bad']['cache_key']}.json").exists()  # an error is no result
    rows2, st2 = run_batch(processed, tmp_path / "cache", jobs, workers=2, progress=False)
    # the solved one comes from the cache; an error is reported, never cached, so the next run
    # tries it again (after the user has fixed the trial or the code)
    assert st2["solved"] == 1 and st2["cached"] == 1
    assert [r["objective"] for r in rows2 if r["sim_id"] == "good"] == [status["good"]["objective"]]
    assert {r["sim_id"]: r["status"] for r in rows2} == {"good": "optimal", "bad": "error"}


@pytest.mark.slow
def test_reduced_reproduction_end_to_end(lab, tmp_path):
    from pipelines.reproduce import main
    out = tmp_path / "paper"
    rc = main(["--raw", str(lab / "raw"), "--truth", str(lab / "truth"), "--processed", str(tmp_path / "processed"),
               "--out", str(out), "--cache", str(tmp_path / "cache"), "--jobs", "2",
               "--only", "C01", "60rpm_13Nm", "140rpm_13Nm"])
    assert rc == 0
    sims = pd.read_csv(out / "results" / "simulations.csv")
    assert len(sims) == 2 * 4 + 6 and (sims.status == "optimal").all()
    assert (sims.phy_share > 0.9).all() and (sims[sims.cost == "meta"].meta_share > 0.7).all()
    t1 = pd.read_csv(out / "tables" / "table1.csv")
    assert list(t1.columns) == ["cost", "cadence_rpm", "torque_nm", "ratio_mean", "ratio_sd", "n"] and len(t1) == 4
    # the ratios, recomputed from the cached time series: slow unit's mean activation over the
    # fast unit's (trapezoid over the cycle), whichever of pf1 and pf2 each result says is slow
    expected = {}
    for f in (tmp_path / "cache").glob("*.json"):
        r = json.loads(f.read_text())
        if r["task"] != "pedalling" or r["fibres"] != "slow-fast":
            continue
        s = pd.read_csv(f.with_suffix(".csv"))
        mean = {r[f"{u}_type"]: np.trapezoid(s[f"{u}_activation"], s.time_s) / np.ptp(s.time_s) for u in ("pf1", "pf2")}
        expected[(r["cost"], round(60 / np.ptp(s.time_s)))] = mean["slow"] / mean["fast"]
    print(t1.to_string(), expected)
    assert len(expected) == 4
    for row in t1.itertuples():
        assert row.n == 1 and row.ratio_mean == pytest.approx(expected[(row.cost, row.cadence_rpm)], rel=1e-5)
        assert np.isfinite(row.ratio_mean) and row.ratio_mean > 0
        if row.cost == "act":
            # min-activation costs the two units alike; they differ only in force-velocity and
            # time constants, so neither is left nearly idle (measured 1.00-1.05)
            assert 0.5 < row.ratio_mean < 2.0
    report = (out / "REPORT.md").read_text()
    assert "## Findings" in report and "figures/fig5.png" in report
    # no real cyclists, so no process beside this one: every stage's time counts its figures
    assert "| figures | " in report and "drawn beside" not in report
    for f in ("fig1", "fig2", "fig3", "fig5", "fig6", "fig7", "virtual_lab"):
        assert (out / "figures" / f"{f}.png").is_file(), f


# --- execution: dead workers and Ctrl-C ----------------------------------------------------------

def _kill_first_try(job, processed, key):
    """batch.run_job, but the worker running job "victim" is killed on its first try (the flag
    file lives beside the processed trials: workers are fresh processes, not forks, so they see
    only what the task and the file system tell them)."""
    import os
    import signal
    from pipelines.study.batch import run_job  # the real one: workers do not share the parent's patches
    flag = processed.parent / "killed"
    if job.sim_id == "victim" and not flag.exists():
        flag.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return run_job(job, processed, key)


@pytest.mark.slow
def test_a_killed_worker_in_the_batch_is_retried_and_its_result_cached(lab, tmp_path, monkeypatch):
    """A real solve whose worker is killed on its first try: solved on the second, cached once."""
    import shutil
    processed = tmp_path / "processed"
    shutil.copytree(lab / "processed" / "C01", processed / "C01")
    monkeypatch.setattr(batch, "run_job", _kill_first_try)   # the function the workers are sent
    jobs = [Job("victim", "isometric", "C01_isometric", "slow-fast", "act"),
            Job("other", "isometric", "C01_isometric", "mixed-mixed", "act")]
    rows, st = run_batch(processed, tmp_path / "cache", jobs, workers=2, progress=False)
    by = {r["sim_id"]: r for r in rows}
    assert (tmp_path / "killed").exists() and st["outcomes"] == {"solved": 2}
    assert by["victim"]["status"] == "optimal" and by["victim"]["worker_attempts"] == 2
    assert by["other"]["status"] == "optimal" and by["other"]["worker_attempts"] == 1
    assert not list((tmp_path / "cache").glob("*.crash.txt"))


@pytest.mark.slow
def test_stale_crash_and_temporary_files_are_cleaned(lab, tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    job = Job("iso", "isometric", "C01_isometric", "slow-fast", "act")
    key = cache_key(job, lab / "processed", code_version())
    (cache / f"{key}.crash.txt").write_text("old crash")
    (cache / f".{key}.abc.tmp.json").write_text("{half")
    rows, _ = run_batch(lab / "processed", cache, [job], workers=1, progress=False)
    assert rows[0]["status"] == "optimal"
    assert not list(cache.glob("*.crash.txt")) and not list(cache.glob(".*"))


def _interrupted_batch():
    """bench/interrupted_batch.py, the program the benchmark's ctrl_c_to_exit row times."""
    import importlib.util
    import sys
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "bench" / "interrupted_batch.py"
    spec = importlib.util.spec_from_file_location("interrupted_batch", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_ctrl_c_stops_the_batch_at_once_and_caches_only_finished_solves(lab, tmp_path):
    """Ctrl-C while the first result is cached and the second solve is under way (a real solve on
    the reference route, held by its job until its worker is killed, so the outcome does not
    depend on how fast the machine is): what the run leaves, not how fast it goes. The time from
    the signal to the exit is a row of the benchmark (ctrl_c_to_exit, bench/simulation.py); the
    run's waits are bounded (interrupted_batch.READY_TIMEOUT_S, EXIT_TIMEOUT_S) only so that a
    hang fails the test instead of hanging the suite."""
    ib = _interrupted_batch()
    cache = tmp_path / "cache"
    r = ib.interrupt_a_batch(lab / "processed", cache, tmp_path / "marks")
    assert r.seconds is not None, ("the run did not exit after Ctrl-C", r.returncode, r.out, r.err)
    assert r.returncode == 130 and "interrupted" in r.out, (r.returncode, r.out, r.err)
    cached = ib.results(cache)
    assert {f.name for f in cached} == r.cached_before and len(cached) == 1  # nothing of the interrupted solve
    assert r.started == {ib.JOBS[0][0], ib.JOBS[1][0]}                    # queued solves did not start
    for f in cached:
        res = json.loads(f.read_text())
        assert res["sim_id"] == ib.JOBS[0][0] and res["status"] == "optimal"
        assert (cache / f"{f.stem}.csv").is_file()
    assert not list(cache.glob(".*")) and not list(cache.glob("*.crash.txt"))
    # no traceback or log flood from the workers; the one note allowed is the resource tracker's,
    # which removes the semaphore of the killed worker (Pyomo's multiprocessing lock) and says so
    noise = [ln for ln in r.err.splitlines() if ln.strip() and "resource_tracker" not in ln]
    assert not noise, r.err
    assert not r.workers_left, f"workers {r.workers_left} still running"
    # the Ctrl-C reached only the run (whatever the workers would print then depends on timing)
    assert not r.workers_signalled, f"workers {r.workers_signalled} got the terminal's Ctrl-C"


def _fake_result(status, seed):
    import pandas as pd
    from solving.result import Result
    return Result(status=status, message=f"{status} (constructed)", iterations=1, seed=seed, objective=1.0,
                  terms={}, shares={}, timings={}, series=pd.DataFrame())


def test_a_solver_failure_is_retried_and_an_error_is_not(lab, tmp_path, monkeypatch):
    import pipelines.study.one_simulation as simulate_module
    job = Job("x", "pedalling", "C01_60rpm_13Nm", "slow-fast", "act", 0)
    calls = []

    def failing(processed, trial, fibres, cost, seed, options=None, settings=None):
        calls.append(seed)
        return _fake_result("failed", seed)

    monkeypatch.setattr(simulate_module, "simulate", failing)
    r, extra = batch.run_job(job, lab / "processed", "k1")
    assert r.status == "failed" and calls == [0, *batch.RETRY_SEEDS] and len(extra["attempts"]) == 3

    def raising(processed, trial, fibres, cost, seed, options=None, settings=None):
        calls.append(seed)
        raise ZeroDivisionError("a bug while building the problem")

    calls.clear()
    monkeypatch.setattr(simulate_module, "simulate", raising)
    r, extra = batch.run_job(job, lab / "processed", "k2")
    assert r.status == "error" and calls == [0]
    assert r.message == "ZeroDivisionError: a bug while building the problem"
    assert "Traceback" in r.traceback and "in raising" in r.traceback


def test_two_batches_report_as_one():
    from pipelines.study.batch import merge_batch_stats
    first = {"solved": 2, "cached": 0, "wall_s": 1.0, "outcomes": {"solved": 2}, "executor": "DaskExecutor",
             "startup_s": 0.5, "solved_keys": ["a", "r"], "job_keys": ["r", "a"]}
    second = {"solved": 1, "cached": 2, "wall_s": 2.0, "outcomes": {"failed": 1}, "executor": "DaskExecutor",
              "startup_s": None, "solved_keys": ["m"], "job_keys": ["a", "m", "c"]}
    merged = merge_batch_stats(first, second)
    # "a" was solved by the first, "c" comes from the cache; the reference "r" is not a job
    assert (merged["solved"], merged["cached"]) == (3, 1)
    assert merged["outcomes"] == {"solved": 2, "failed": 1} and merged["wall_s"] == 3.0
    assert merged["startup_s"] == 0.5


def test_the_batch_orders_its_jobs_by_structure_without_pyomo():
    """The batch's parent lists and orders its jobs by their muscle units (model.units) without
    importing Pyomo, which only the workers that build a model need (half a second of the
    parent's time): the triceps surae's structure, the most units, first."""
    import subprocess
    import sys
    from pathlib import Path
    code = ("import sys\n"
            "from dataclasses import replace\n"
            "from model.defaults import DEFAULT_SETTINGS, MUSCLE_SETS\n"
            "from pipelines.study.batch import order_by_structure, muscle_units\n"
            "from pipelines.study.jobs import Job\n"
            "tri = replace(DEFAULT_SETTINGS, muscles=MUSCLE_SETS['triceps-surae'])\n"
            "jobs = [Job('a', 'pedalling', 'C01_60rpm_13Nm', 'slow-fast', 'meta'),\n"
            "        Job('b', 'pedalling', 'C01_60rpm_13Nm', 'slow-fast', 'meta', settings=tri),\n"
            "        Job('c', 'pedalling', 'C01_80rpm_14Nm', 'slow-fast', 'act')]\n"
            "print(' '.join(j.sim_id for j in order_by_structure(jobs)), len(muscle_units(jobs[1])),\n"
            "      'pyomo' in ' '.join(sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1],
                         capture_output=True, text=True, check=True).stdout.split()
    assert out == ["b", "a", "c", "7", "False"]
