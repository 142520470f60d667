"""The whole reproduction, end to end: `python -m pipelines.reproduce [--out paper]`.

Runs every stage that exists, in order, and prints the time each took. Stages so far: the
virtual lab (records the cohort into data/raw if it holds no recordings, and draws its figure),
processing (calibration, inverse kinematics and dynamics, muscle-tendon kinematics, one cycle per
trial on the collocation grid, validation against the lab's truth), figures 1 and 3, the batch of
simulations (parallel, cached), statistics, figures 2 and 4-7, Table 1, and paper/REPORT.md. The
real seated cyclist (reference_data/wilkinson-seated-sprint, the OpenSim route) is processed beside
the virtual cohort and reported apart ("A real cyclist"). A stage that fails is reported and the
rest go on; the exit status is 0 only if every trial was processed, every simulation solved and
every figure was drawn (130 after Ctrl-C).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

from pipelines import figures
from pipelines.check_setup import main as check_setup
from pipelines.executor import add_scheduler_option, executor_note

Stage = tuple[str, Callable[[argparse.Namespace], None]]


def _virtual_lab(args: argparse.Namespace) -> None:
    from pipelines.virtual_lab.__main__ import record_cohort, stale_lab_recordings
    from pipelines.virtual_lab.figure import lab_vs_real_figure, virtual_lab_figure
    stale = stale_lab_recordings(args.raw, args.seed)
    if stale:
        print(f"  {args.raw}: the virtual lab's recordings were {stale}: recording them again")
        record_cohort(args.raw, args.truth, seed=args.seed)
    elif any(args.raw.glob("*/*_subject.json")):
        print(f"  {args.raw} already holds recordings: not recording new ones")
    else:
        record_cohort(args.raw, args.truth, seed=args.seed)
    if any(args.truth.glob("*/*_truth.json")):
        for path in virtual_lab_figure(args.raw, args.truth, args.out / "figures"):
            print(f"  wrote {path}")
        for path in lab_vs_real_figure(args.truth, args.out / "figures"):
            print(f"  wrote {path}")


def _process(args: argparse.Namespace) -> None:
    from pipelines.process import main as process
    argv = ["--raw", str(args.raw), "--out", str(args.processed),
            "--validation", str(args.out / "results" / "pipeline_validation.csv")]
    if any(args.truth.glob("*/*_truth.json")):
        argv += ["--truth", str(args.truth)]
    argv += [x for check in args.allow for x in ("--allow", check)]
    argv += ["--rotate-lab"] if args.rotate_lab else []
    if process(argv) != 0:
        args.problems.append("processing: some trials failed (listed above)")
        print("  some trials failed (listed above); the rest goes on")
    if any(args.processed.glob("*/*.csv")):
        from pipelines.velocity_at_peak_force import write_velocity_table
        out = args.out / "results" / "velocity_at_peak_force.csv"
        write_velocity_table(args.processed, out)
        print(f"  wrote {out}")
    _real_cyclist(args)


def _real_cyclist(args: argparse.Namespace) -> None:
    """The real cyclist (reference_data/wilkinson-seated-sprint, OpenSim route) beside the cohort,
    unless --raw already holds a cyclist of that id."""
    import json
    folder = args.real_cyclist
    if folder is None:
        return
    subject = next(Path(folder).glob("*_subject.json"), None)
    if subject is None:
        print(f"  {folder}: no *_subject.json; the real cyclist is left out")
        return
    sid = json.loads(subject.read_text())["id"]
    if (args.raw / sid).is_dir():
        return
    from pipelines.process_opensim import process_cyclist_folder
    r = process_cyclist_folder(folder, args.processed)
    print(f"  the real cyclist {sid} ({folder}): {len(r.processed)} trials processed"
          + (f", {len(r.failed)} failed (above)" if r.failed else ""))
    if r.failed:
        args.problems.append(f"the real cyclist {sid}: {len(r.failed)} trials failed (listed above)")


def _figures(args: argparse.Namespace) -> None:
    for name in ("fig1", "fig3"):  # from the model and the processed data; the rest from the batch
        try:
            for path in figures.FIGURES[name](args.out / "figures", args.processed):
                print(f"  wrote {path}")
        except Exception as exc:  # noqa: BLE001 - a figure that cannot be drawn is reported
            args.problems.append(f"figure {name}: {type(exc).__name__}: {exc}")
            print(f"  figure {name} failed: {type(exc).__name__}: {exc}")


def _study(args: argparse.Namespace) -> None:
    from pipelines.study import run_study
    args.study = run_study(args.processed, args.out, args.cache, args.jobs, args.only,
                           scheduler=args.scheduler)
    sims = args.study["sims"]
    print(f"  {len(sims)} simulations: {args.study['batch']['solved']} solved, "
          f"{args.study['batch']['cached']} from the cache, {(sims.status != 'optimal').sum()} failed"
          f"{executor_note(args.study['batch'])}")
    for r in sims[sims.status == "error"].itertuples():  # tracebacks: paper/REPORT.md
        print(f"  error in {r.sim_id}: {r.message}")
    for name, why in args.study["failed_figures"].items():
        print(f"  figure {name} failed: {why}")
        args.problems.append(f"figure {name}: {why}")
    if (sims.status != "optimal").any():
        args.problems.append(f"simulations: {(sims.status != 'optimal').sum()} failed")


def _benchmark(args: argparse.Namespace) -> None:
    """bench/simulation.py in a process of its own: this one may hold OpenSim (the OpenSim route),
    whose libcasadi keeps casadi and so the compiled route out (model.solver.compiled_route_error)."""
    import subprocess
    from model.solver import without_foreign_casadi
    if (args.processed / "C01" / "C01_100rpm_13Nm.csv").is_file():
        bench = Path(__file__).resolve().parents[1] / "bench" / "simulation.py"
        subprocess.run([sys.executable, str(bench), "--processed", str(args.processed), "--out",
                        str(args.out / "results" / "bench_simulation.csv"), "--if-stale"],
                       check=True, env=without_foreign_casadi())


def _check_setup() -> int:
    """The solver chain, with the compiled route checked in a child process: this process runs
    the OpenSim route (processing), and OpenSim and casadi cannot share one process."""
    import subprocess
    from model.solver import default_route, without_foreign_casadi
    if default_route() == "compiled":
        rc = subprocess.run([sys.executable, "-m", "pipelines.check_setup", "--route", "compiled"],
                            env=without_foreign_casadi()).returncode
        if rc:
            return rc
    return check_setup(["--route", "reference"])


STAGES: list[Stage] = [("virtual lab", _virtual_lab), ("processing", _process),
                       ("figures", _figures), ("simulations", _study), ("benchmark", _benchmark)]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.reproduce", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("paper"),
                    help="folder for figures, tables, results and the report (default: paper)")
    ap.add_argument("--raw", type=Path, default=Path("data/raw"),
                    help="recordings (one folder per cyclist); the virtual lab fills it if empty")
    ap.add_argument("--truth", type=Path, default=Path("data/truth"),
                    help="the virtual lab's ground truth (only for validation)")
    ap.add_argument("--processed", type=Path, default=None,
                    help="processed trials (one folder per cyclist; default data/processed, or "
                    "OUT/processed with another --raw)")
    ap.add_argument("--real-cyclist", default=None,
                    help="an OpenSim-route cyclist folder run beside the cohort (default: the real "
                    "seated recording in reference_data/ with the default --raw; 'none' leaves it out)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the virtual lab")
    ap.add_argument("--cache", type=Path, default=Path("data/simulations/cache"),
                    help="cached simulation results")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    add_scheduler_option(ap)
    ap.add_argument("--only", nargs="*", default=None,
                    help="a subset of the batch: cyclist, condition, fibres, cost or task terms")
    ap.add_argument("--allow", action="append", default=[], metavar="CHECK",
                    help="override a plausibility check of the processing on purpose (repeatable; "
                    "the report lists it; docs/bad-input.md)")
    ap.add_argument("--rotate-lab", action="store_true",
                    help="rotate recordings whose lab frame is not x forward / y up into it")
    args = ap.parse_args(argv)
    default_raw = args.raw == Path("data/raw")
    if args.processed is None:  # another --raw must not mix with the cohort's processed trials
        args.processed = Path("data/processed") if default_raw else args.out / "processed"
    if args.real_cyclist is None and default_raw:
        from pipelines.reference_data import real_cyclist_dir
        args.real_cyclist = real_cyclist_dir()
    args.real_cyclist = None if str(args.real_cyclist).lower() == "none" else args.real_cyclist
    if _check_setup() != 0:
        return 1
    args.problems, args.study = [], None
    timings: list[tuple[str, float]] = []
    try:
        for name, run in STAGES:
            print(f"[{name}]")
            t0 = time.perf_counter()
            try:
                run(args)
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # noqa: BLE001 - a stage that fails is reported, the rest go on
                args.problems.append(f"stage {name}: {type(exc).__name__}: {exc}")
                print(f"  stage {name} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            timings.append((name, time.perf_counter() - t0))
        if args.study is not None:
            from pipelines.report import write_report
            try:
                report = write_report(args.out, args.study, dict(timings), args.processed,
                                      args.out / "results" / "pipeline_validation.csv")
                print(f"\nreport: {report}")
            except Exception as exc:  # noqa: BLE001
                args.problems.append(f"report: {type(exc).__name__}: {exc}")
    except KeyboardInterrupt:
        print("\ninterrupted: stopped the batch; finished simulations stay cached, nothing of "
              "the interrupted ones was kept", file=sys.stderr)
        return 130
    print("\ntime per stage:")
    for name, seconds in timings:
        print(f"  {name:<14s} {seconds:8.2f} s")
    print(f"  {'total':<14s} {sum(s for _, s in timings):8.2f} s")
    for p in args.problems:
        print(f"PROBLEM {p}", file=sys.stderr)
    return 1 if args.problems else 0


if __name__ == "__main__":
    sys.exit(main())
