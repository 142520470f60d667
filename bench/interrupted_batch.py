"""A small batch interrupted as Ctrl-C interrupts one: shared by bench/simulation.py (its row
`ctrl_c_to_exit`, the seconds from the signal to the exit) and by tests/test_batch.py (what the
interrupted run left behind), so that both run the same program.

`python bench/interrupted_batch.py PROCESSED CACHE MARKS` runs six pedalling solves of C01-C03 on
a Dask LocalCluster of one worker; `interrupt_a_batch(processed, cache, marks)` starts it in a
process of its own, waits until the first result is cached and the second solve is under way,
sends SIGINT to its process group (as Ctrl-C in a terminal does) and waits for it to exit.

The workers note in MARKS their process ids (`worker-<pid>`, with their process group and
whether they ignore SIGINT) and each job they start (`started-<sim id>`). Every job after the
first holds on to its result until its worker is killed: a solve that is still under way when
the signal comes, however fast the machine, so that what the interrupted run leaves does not
depend on timing (a solve that happened to finish just before the signal would be cached, and
rightly) and the time measured is that of a run whose worker is busy."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: the batch: (sim id, trial, fibres, cost); one structure, so the one worker builds one model
JOBS = [("j0", "C01_60rpm_13Nm", "slow-fast", "act"), ("j1", "C01_100rpm_13Nm", "slow-fast", "act"),
        ("j2", "C01_140rpm_13Nm", "slow-fast", "act"), ("j3", "C01_80rpm_14Nm", "slow-fast", "act"),
        ("j4", "C02_60rpm_13Nm", "slow-fast", "act"), ("j5", "C03_60rpm_13Nm", "slow-fast", "act")]
#: seconds to wait for the first result and the second solve (start-up of the cluster and a
#: model's first solve): a bound against a hang only, generous for a machine busy with other work
READY_TIMEOUT_S = 300
#: seconds to wait for the run (and its workers, which share its output pipes) to exit after the
#: signal: a bound against a hang only (it takes a few seconds; the benchmark measures it)
EXIT_TIMEOUT_S = 120
#: seconds a job after the first holds its result at most, if nothing kills its worker
HOLD_S = 600


def trials() -> list[str]:
    """The processed trials the batch reads."""
    return [t for _, t, _, _ in JOBS]


def job_holding_its_result(job, processed, key):
    """pipelines.study.batch.run_job, noting its worker and its start in $INTERRUPT_MARKS; every
    job after the first then holds its result (see the module's docstring)."""
    from pipelines.study.batch import run_job
    marks = Path(os.environ["INTERRUPT_MARKS"])
    # whether Ctrl-C in the run's terminal reaches this worker: its process group, its SIGINT
    (marks / f"worker-{os.getpid()}").write_text(json.dumps(
        {"pgid": os.getpgrp(), "sigint_ignored": signal.getsignal(signal.SIGINT) == signal.SIG_IGN}))
    (marks / f"started-{job.sim_id}").touch()
    out = run_job(job, processed, key)
    if job.sim_id != JOBS[0][0]:
        until = time.monotonic() + HOLD_S
        while time.monotonic() < until:
            time.sleep(0.1)
    return out


def main(processed: Path, cache: Path, marks: Path) -> int:
    import pipelines.study.batch as batch
    from pipelines.study.batch import run_batch
    from pipelines.study.jobs import Job
    # as a program started from a terminal: a process started in the background by a
    # non-interactive shell inherits SIGINT ignored, and Python then never raises KeyboardInterrupt
    signal.signal(signal.SIGINT, signal.default_int_handler)
    os.environ["INTERRUPT_MARKS"] = str(marks)
    batch.run_job = job_holding_its_result   # the function the workers are sent
    jobs = [Job(sim_id, "pedalling", trial, fibres, cost) for sim_id, trial, fibres, cost in JOBS]
    try:
        run_batch(processed, cache, jobs, workers=1, progress=False)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        return 130
    print("finished", flush=True)
    return 0


@dataclass
class Interrupted:
    """What `interrupt_a_batch` saw."""

    returncode: int | None                 # None: still running EXIT_TIMEOUT_S after the signal
    out: str
    err: str
    seconds: float | None                  # from the signal to the exit of the run and its workers
    cached_before: set[str]                # the results cached when the signal was sent
    started: set[str] = field(default_factory=set)       # sim ids of the jobs the workers started
    workers_left: list[int] = field(default_factory=list)  # worker processes alive after the exit
    #: workers that the Ctrl-C reached: in the run's process group, not ignoring SIGINT
    workers_signalled: list[int] = field(default_factory=list)


def results(cache: Path) -> list[Path]:
    """Whole results in `cache` (pathlib's * also matches a writer's hidden temporary file)."""
    return [f for f in cache.glob("*.json") if not f.name.startswith(".")]


def _started(marks: Path) -> set[str]:
    return {p.name.removeprefix("started-") for p in marks.glob("started-*")}


def _signalled(marks: Path, pgid: int) -> list[int]:
    workers = {int(w.name.removeprefix("worker-")): json.loads(w.read_text()) for w in marks.glob("worker-*")}
    return sorted(pid for pid, w in workers.items() if w["pgid"] == pgid and not w["sigint_ignored"])


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return "State:\tZ" not in Path(f"/proc/{pid}/status").read_text()
    except (ProcessLookupError, FileNotFoundError):
        return False


def interrupt_a_batch(processed: Path, cache: Path, marks: Path) -> Interrupted:
    """Run the batch in a process of its own (on the reference route: a model's first solve in
    seconds, with no solver to compile), send it SIGINT once the first result is cached and the
    second solve under way, and wait for it to exit. Raises RuntimeError if the run ended or hung
    before that point. Whatever is left running at the end (the run, its workers) is killed."""
    cache.mkdir(parents=True, exist_ok=True)
    marks.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(REPO), OCP_SOLVER_ROUTE="reference")
    p = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), str(processed), str(cache), str(marks)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    first, second = JOBS[0][0], JOBS[1][0]
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        # one worker: the second job starts as the first ends, while the run records the first's
        # outcome (the second holds on, so nothing else is cached meanwhile)
        while second not in _started(marks) or not results(cache):
            crashes = [f.read_text() for f in cache.glob("*.crash.txt")]
            if crashes:
                _kill(p, marks)
                raise RuntimeError(f"the batch cached no result of {first}: {crashes}")
            if p.poll() is not None or time.monotonic() > deadline:
                rc = p.poll()
                _kill(p, marks)
                out, err = p.communicate()
                how = (f"ended (exit status {rc})" if rc is not None else f"was still waiting {READY_TIMEOUT_S} s "
                       f"after it started (started: {sorted(_started(marks))}, cached: {len(results(cache))})")
                raise RuntimeError(f"the batch {how} before {first} was cached and {second} under way:\n{out}\n{err}")
            time.sleep(0.05)
        cached_before = {f.name for f in results(cache)}
        t0 = time.monotonic()
        os.killpg(p.pid, signal.SIGINT)  # as Ctrl-C in a terminal: to the whole foreground group
        try:
            out, err = p.communicate(timeout=EXIT_TIMEOUT_S)
            seconds = time.monotonic() - t0
        except subprocess.TimeoutExpired:  # the run, or a worker holding its output pipes, is still up
            rc, left = p.poll(), _workers_alive(marks)
            _kill(p, marks)
            out, err = p.communicate()
            return Interrupted(rc, out, err + f"\n(still running {EXIT_TIMEOUT_S} s after SIGINT)", None,
                               cached_before, _started(marks), left, _signalled(marks, p.pid))
        return Interrupted(p.returncode, out, err, seconds, cached_before, _started(marks),
                           _workers_alive(marks), _signalled(marks, p.pid))
    finally:
        _kill(p, marks)


def _workers_alive(marks: Path) -> list[int]:
    return [pid for pid in (int(w.name.removeprefix("worker-")) for w in marks.glob("worker-*")) if _alive(pid)]


def _kill(p: subprocess.Popen, marks: Path) -> None:
    """Kill what is left of the run: its workers (which left its process group) and its group."""
    for pid in _workers_alive(marks):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()


if __name__ == "__main__":  # the workers import this file too (fresh processes): run the batch once
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])))
