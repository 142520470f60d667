"""The whole reproduction, end to end: `python -m pipelines.reproduce [--out paper]`.

Runs every stage that exists, in order, and prints the time each took. Stages so far: the
virtual lab (records the cohort into data/raw if it holds no recordings, and draws its figure),
processing (calibration, inverse kinematics and dynamics, muscle-tendon kinematics, one cycle per
trial on the collocation grid, validation against the lab's truth), figures 1 and 3, the batch of
simulations (parallel, cached), statistics, figures 2 and 4-7, Table 1, and paper/REPORT.md. The
real cyclists of reference_data/ (the seated sprint of wilkinson-seated-sprint, by the OpenSim
route; the standing cyclist of sit-stand-s01, from the lab's raw files, markers and a Spike2 file
with the crank and EMG) are processed beside the virtual cohort and reported apart ("A real
cyclist", and the measured EMG against the predicted activations). A stage that fails is reported and the
rest go on; the exit status is 0 only if every trial was processed, every simulation solved and
every figure was drawn (130 after Ctrl-C).
"""
from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

from model.defaults import ModelSettings
from model.muscle_sets import MuscleSetError
from pipelines import REPOSITORY
from pipelines.report.run_accounting import RunClock
from pipelines.runtime.executor import add_scheduler_option, executor_note, make_executor
from pipelines.runtime.stage_cache import Stage, stamp_path
from pipelines.study.model_options import add_model_options, settings_from
from pipelines.study.run import StudyResult

if TYPE_CHECKING:  # imported where a process is started: a rerun starts none
    from pipelines.runtime.own_process import OwnProcess


@dataclass(frozen=True)
class Options:
    """What the command line asked for, resolved (`options_from`)."""

    out: Path
    raw: Path
    truth: Path
    processed: Path
    real_cyclists: tuple[Path, ...]
    seed: int
    cache: Path
    jobs: int | None
    scheduler: str | None
    only: list[str] | None
    settings: ModelSettings
    allow: tuple[str, ...]
    benchmark: bool
    rotate_lab: bool


@dataclass
class RunLog:
    """What the stages found as they ran: the problems to report, the stages reused, the
    study's result and the figures drawn from it."""

    problems: list[str] = field(default_factory=list)
    reused: set[str] = field(default_factory=set)
    study: StudyResult | None = None
    figures: list[Path] = field(default_factory=list)
    failed_figures: dict[str, str] = field(default_factory=dict)
    result_figures_s: float = 0.0  # the result figures' drawing (or finding them current)
    real_cyclists: "RealCyclists | None" = None  # started before the stages (main)
    #: the real cyclists' process, kept open for figures drawn beside this one (`_draw`)
    beside: "OwnProcess | None" = None
    #: figures drawn beside, not yet stamped: (stage, its Future); `_finish_drawn` stamps them
    drawing: list[tuple[Stage, Future]] = field(default_factory=list)


StageFn = tuple[str, Callable[[Options, RunLog], None]]
#: the stage modules a stage runs (what they import is found by pipelines.runtime.stage_cache)
PROCESSING_CODE = ("pipelines.processing.process",)
#: what processes the real cyclists, in their own process (`_start_real_cyclists`)
PROCESS_REAL_CYCLISTS = "pipelines.processing.process:process_cyclist_folders"
REAL_CYCLISTS_CODE = ("pipelines.processing.process", "pipelines.processing.opensim_cyclist")
VELOCITY_CODE = ("pipelines.study.velocity_at_peak_force",)
VIRTUAL_LAB_CODE = ("pipelines.virtual_lab.record", "pipelines.figures.virtual_lab")
FIGURES_CODE = ("pipelines.figures.paper",)
RESULT_FIGURES_CODE = ("pipelines.figures.result_figures", "pipelines.figures.results", "pipelines.figures.real_cyclist")


def _reused(log: RunLog, stage: str, record: dict) -> None:
    """A stage whose stamp matched: say so, and report again the problems it found when it ran."""
    log.reused.add(stage)
    print("  (up to date: inputs, code and options unchanged; outputs as written)")
    for line in record.get("lines", []):
        print(line)
    log.problems += record.get("problems", [])


def _virtual_lab_stage(args: Options) -> Stage:
    from pipelines.recordings.reference_data import reference_dir
    return Stage("virtual lab", stamp_path(args.out / "figures", "virtual_lab"),
                 inputs=[args.raw, args.truth, reference_dir()], code=VIRTUAL_LAB_CODE,
                 options={"seed": args.seed, "raw": str(args.raw), "truth": str(args.truth),
                          "figures": str(args.out / "figures")})


def _virtual_lab(args: Options, log: RunLog) -> None:
    """Record the cohort if data/raw needs it, and draw the lab's figures; reused when the
    recordings, the truth, the lab's code and the seed are those of the last run."""
    stage = _virtual_lab_stage(args)
    record = stage.up_to_date()
    if record is not None:
        return _reused(log, "virtual lab", record)
    stage.begin()
    from pipelines.virtual_lab.record import record_cohort, stale_lab_recordings
    stale = stale_lab_recordings(args.raw, args.seed)
    if stale:
        print(f"  {args.raw}: the virtual lab's recordings were {stale}: recording them again")
        record_cohort(args.raw, args.truth, seed=args.seed)
    elif any(args.raw.glob("*/*_subject.json")):
        print(f"  {args.raw} already holds recordings: not recording new ones")
    else:
        record_cohort(args.raw, args.truth, seed=args.seed)
    if any(args.truth.glob("*/*_truth.json")):
        _draw(log, stage, "pipelines.figures.virtual_lab:lab_figures", args.raw, args.truth, args.out / "figures")
    else:
        stage.done([])


def _draw(log: RunLog, stage: Stage, draw: str, *args) -> None:
    """A stage's figures, by the function `draw` names ("module:function", returning their
    paths) called with args: in the real cyclists' process while it is open (the figures need
    neither OpenSim nor CasADi, and that core would otherwise be idle while this process goes
    on), stamped by `_finish_drawn` after the batch; else here, now."""
    from pipelines.runtime.own_process import call
    if log.beside is not None and log.beside.open:
        try:
            log.drawing.append((stage, log.beside.submit(call, draw, *args)))
            print(f"  {stage.name}: drawn beside this process")
            return
        except Exception:  # noqa: BLE001 - that process is gone (e.g. OpenSim ended it): here
            log.beside.close()
    done: Future = Future()
    try:
        done.set_result(call(draw, *args))
    except Exception as exc:  # noqa: BLE001 - reported by _finish_figures, the rest go on
        done.set_exception(exc)
    _finish_figures(log, stage, done)


def _finish_drawn(log: RunLog) -> None:
    """Wait for the figures drawn beside (`_draw`), report and stamp them; then let the process
    that drew them end."""
    drawing, log.drawing = log.drawing, []
    for stage, future in drawing:
        _finish_figures(log, stage, future)
    if log.beside is not None:
        log.beside.close()


def _finish_figures(log: RunLog, stage: Stage, drawn: Future) -> None:
    """Say what a figure stage wrote and stamp it, or report why it failed (left unstamped)."""
    try:
        paths = drawn.result()
    except Exception as exc:  # noqa: BLE001 - a figure that fails is reported, the rest go on
        log.problems.append(f"figure {stage.name}: {type(exc).__name__}: {exc}")
        print(f"  figure {stage.name} failed: {type(exc).__name__}: {exc}")
        return
    for path in paths:
        print(f"  wrote {path}")
    stage.done(paths)


def _processing_stage(args: Options) -> Stage:
    """Processing's inputs: the cohort's recordings, the lab's truth (validation) and the
    reference data (the reference model); its options as given. The real cyclists have a stage
    of their own (`_real_cyclists_stage`)."""
    from pipelines.recordings.reference_data import reference_dir
    return Stage("processing", stamp_path(args.processed, "processing"),
                 inputs=[args.raw, args.truth, reference_dir()], code=PROCESSING_CODE,
                 options={"raw": str(args.raw), "truth": str(args.truth), "processed": str(args.processed),
                          "out": str(args.out), "allow": sorted(args.allow), "rotate_lab": args.rotate_lab})


def _process(args: Options, log: RunLog) -> None:
    """Process the cohort's recordings, reused (nothing rewritten) when its stamp matches,
    reporting the trials that failed when it ran; then wait for the real cyclists (started
    before the virtual lab: `_start_real_cyclists`, or here if they were not) and write the
    velocity table of every processed trial."""
    real = log.real_cyclists or _start_real_cyclists(args)
    stage = _processing_stage(args)
    record = stage.up_to_date()
    try:
        if record is not None:
            _reused(log, "processing", record)
        else:
            _process_cohort(args, log, stage)
    finally:  # the real cyclists' folders are whole before anything reads data/processed
        real_reused = _finish_real_cyclists(log, real)
    if record is None or not real_reused:
        log.reused.discard("processing")
    velocity = _velocity_stage(args)
    if velocity.up_to_date() is None and any(args.processed.glob("*/*.csv")):
        from pipelines.study.velocity_at_peak_force import write_velocity_table
        velocity.begin()
        table = args.out / "results" / "velocity_at_peak_force.csv"
        write_velocity_table(args.processed, table)
        velocity.done([table])
        print(f"  wrote {table}")


def _process_cohort(args: Options, log: RunLog, stage: Stage) -> None:
    """Processing proper, of the recordings in --raw (pipelines.processing.process); stamps the
    stage with the trials that failed (name: why)."""
    import json
    from pipelines.processing.process import main as process
    stage.begin()
    problems_before = len(log.problems)
    validation = args.out / "results" / "pipeline_validation.csv"
    argv = ["--raw", str(args.raw), "--out", str(args.processed), "--validation", str(validation)]
    if any(args.truth.glob("*/*_truth.json")):
        argv += ["--truth", str(args.truth)]
    argv += [x for check in args.allow for x in ("--allow", check)]
    argv += ["--rotate-lab"] if args.rotate_lab else []
    if process(argv) != 0:
        log.problems.append("processing: some trials failed (listed above)")
        print("  some trials failed (listed above); the rest goes on")
    report = args.processed / "processing_report.json"
    failed = json.loads(report.read_text())["failed"] if report.is_file() else {}
    cohort = [args.processed / d.name for d in sorted(args.raw.iterdir()) if d.is_dir()] if args.raw.is_dir() else []
    # what a reuse reports again: the same problems, with the trials that failed and why
    stage.done([*cohort, report, validation],
               {"problems": log.problems[problems_before:],
                "lines": [f"  FAILED {name}: {why}" for name, why in failed.items()]})


def _velocity_stage(args: Options) -> Stage:
    return Stage("velocity table", stamp_path(args.processed, "velocity"), inputs=[args.processed],
                 code=VELOCITY_CODE, options={"out": str(args.out)})


@dataclass
class RealCyclists:
    """The real cyclists' processing, started beside the virtual lab and the cohort
    (`_start_real_cyclists`) and waited for by `_finish_real_cyclists`."""

    stage: Stage
    folders: list[tuple[str, Path]]   # (id, folder) of each cyclist processed
    outputs: list[Path]               # their folders in --processed
    record: dict | None = None        # the last run's record, when its stamp matched
    job: Future | None = None         # the Report of this run's, when it did not
    process: "OwnProcess | None" = None  # the process running it (kept open: `_draw`)


def _real_cyclists_stage(args: Options, folders: list[tuple[str, Path]]) -> Stage:
    """The real cyclists' inputs: their folders and the reference data (the reference model);
    their outputs are their folders in --processed."""
    from pipelines.recordings.reference_data import reference_dir
    return Stage("real cyclists", stamp_path(args.processed, "real_cyclists"),
                 inputs=[reference_dir(), *(f for _, f in folders)], code=REAL_CYCLISTS_CODE,
                 options={"processed": str(args.processed), "allow": sorted(args.allow),
                          "rotate_lab": args.rotate_lab, "cyclists": [[i, str(f)] for i, f in folders]})


def _start_real_cyclists(args: Options) -> RealCyclists:
    """The real cyclists (reference_data/: the OpenSim route's seated sprint, the raw files of a
    standing cyclist), one after the other in a process of their own (the first runs OpenSim),
    each unless --raw already holds a cyclist of its id; nothing runs when their stamp matches.
    They read nothing the virtual lab or the cohort's processing writes, so they start before
    both and use the core those leave idle."""
    import json
    folders = []
    for folder in args.real_cyclists:
        subject = next(Path(folder).glob("*_subject.json"), None)
        if subject is None:
            print(f"  {folder}: no *_subject.json; that real cyclist is left out")
            continue
        sid = json.loads(subject.read_text())["id"]
        if not (args.raw / sid).is_dir():
            folders.append((sid, Path(folder)))
    stage = _real_cyclists_stage(args, folders)
    outputs = [args.processed / sid for sid, _ in folders]
    record = stage.up_to_date()
    if record is not None or not folders:
        return RealCyclists(stage, folders, outputs, record or {})
    from pipelines.processing.pipeline_settings import Options as ProcessingOptions
    from pipelines.runtime.own_process import OwnProcess, call
    stage.begin()
    options = ProcessingOptions(allow=frozenset(args.allow), rotate_lab=args.rotate_lab)
    process = OwnProcess()
    # by name: processing and SciPy (a second of CPU) are imported there, not first here, where
    # the virtual lab then starts at once beside it
    return RealCyclists(stage, folders, outputs, process=process, job=process.submit(
        call, PROCESS_REAL_CYCLISTS, [f for _, f in folders], args.processed, options))


def _finish_real_cyclists(log: RunLog, started: RealCyclists) -> bool:
    """Wait for the real cyclists, say what became of each (and report again what a reused
    run found), and stamp their stage; whether it was reused."""
    if started.job is None:
        if started.folders:
            print("  the real cyclists: up to date")
        for line in started.record.get("lines", []):
            print(line)
        log.problems += started.record.get("problems", [])
        return True
    from concurrent.futures.process import BrokenProcessPool
    folders = started.folders
    crashed = False
    try:
        report = started.job.result()
        processed, failed = list(report.processed), dict(report.failed)
    except Exception as exc:  # noqa: BLE001 - as process_subject reports a cyclist's unexpected fault
        crashed = isinstance(exc, BrokenProcessPool)  # their process died: nothing of theirs to keep
        processed = []
        failed = {f"{sid} (all trials)": f"{folder}: unexpected {type(exc).__name__}: {exc}" for sid, folder in folders}
        for name, why in failed.items():
            print(f"FAILED {name}: {why}", file=sys.stderr)
    lines, problems = [f"  FAILED {name}: {why}" for name, why in failed.items()], []
    for sid, folder in folders:
        n = sum(p.split("_")[0] == sid for p in processed)
        bad = [k for k in failed if k.split("_")[0].split(" ")[0] == sid]
        line = (f"  the real cyclist {sid} ({folder}): {n} trials processed"
                + (f", {len(bad)} failed (above)" if bad else ""))
        print(line)
        lines.append(line)
        if bad:
            problems.append(f"the real cyclist {sid}: {len(bad)} trials failed (listed above)")
    log.problems += problems
    if not crashed:  # a dead process is not what their files gave: the next run tries again
        started.stage.done(started.outputs, {"problems": problems, "lines": lines})
    return False


def _figure_stage(args: Options, name: str) -> Stage:
    inputs = {"fig1": [], "fig3": [args.processed]}[name]
    return Stage(name, stamp_path(args.out / "figures", name), inputs=inputs, code=FIGURES_CODE,
                 options={"figures": str(args.out / "figures"), "processed": str(args.processed)})


def _figures(args: Options, log: RunLog) -> None:
    """Figure 1 (the model's curves) and Figure 3 (the processed trials), each reused when its
    stamp matches, else drawn (`_draw`: beside this process while the real cyclists' is open).
    The rest come from the batch."""
    fresh = 0
    for name in ("fig1", "fig3"):
        stage = _figure_stage(args, name)
        if stage.up_to_date() is not None:
            print(f"  {name} up to date")
            fresh += 1
            continue
        stage.begin()
        _draw(log, stage, f"pipelines.figures.paper:{name}", args.out / "figures", args.processed)
    if fresh == 2:
        log.reused.add("figures")


def _study(args: Options, log: RunLog) -> None:
    """The study (pipelines.study.run.run_study: the batch, cached per simulation, and its
    tables), then figures 2 and 4-7 and the real cyclist's, reused when what they draw
    (`results_digest`: simulations.csv but its timings, the results' time series), the processed
    trials and the figures' code are unchanged."""
    from pipelines.study.run import run_study
    with make_executor(args.jobs, args.scheduler) as ex:  # the batch's workers then draw the figures
        study = run_study(args.processed, args.out, args.cache, args.jobs, args.only,
                          settings=args.settings, scheduler=args.scheduler, executor=ex)
        _summarise_batch(study, log)
        log.study = study
        t0 = time.perf_counter()
        log.figures, log.failed_figures, figures_reused = _result_figures(args, study, ex)
        log.result_figures_s = time.perf_counter() - t0
    if study.batch["solved"] == 0 and study.statistics_reused and figures_reused:  # nothing solved, nothing redrawn
        log.reused.add("simulations")
    for name, why in log.failed_figures.items():
        print(f"  figure {name} failed: {why}")
        log.problems.append(f"figure {name}: {why}")


def _summarise_batch(study: StudyResult, log: RunLog) -> None:
    """The batch's line of the stage's output, its errors, and a problem if any failed."""
    sims, batch = study.sims, study.batch
    extra = batch["solved"] + batch["cached"] - len(sims)  # the scaling rule's references of other sets
    print(f"  {len(sims)} simulations" + (f" and {extra} scaling-rule reference{'s' * (extra > 1)}" if extra > 0 else "")
          + f": {batch['solved']} solved, {batch['cached']} from the cache, "
          f"{(sims.status != 'optimal').sum()} failed{executor_note(batch)}")
    for r in sims[sims.status == "error"].itertuples():  # tracebacks: paper/REPORT.md
        print(f"  error in {r.sim_id}: {r.message}")
    if (sims.status != "optimal").any():
        log.problems.append(f"simulations: {(sims.status != 'optimal').sum()} failed")


#: the columns of simulations.csv that say how long and where a result was computed, not what
#: it is (no figure draws them)
TIMING_COLUMNS = ("build_s", "solve_s", "wall_s", "computed_on", "computed_utc")


def results_digest(study: StudyResult) -> str:
    """SHA-256 of what the result figures draw: the simulations table but its TIMING_COLUMNS, and
    each simulation's series by its bytes (not by its file's name, the cache key). So the results
    taken again from the cache after an edit is undone, or solved again to the same bits, leave
    the figures as they were drawn."""
    import hashlib
    h = hashlib.sha256()
    sims = study.sims.drop(columns=[c for c in TIMING_COLUMNS if c in study.sims.columns])
    h.update(sims.to_csv(index=False, float_format="%.6g").encode())
    for sid in sorted(study.rows):
        series = study.rows[sid].get("series_file")
        h.update(f"\0{sid}\0".encode())
        if series and Path(series).is_file():
            h.update(hashlib.sha256(Path(series).read_bytes()).digest())
    return h.hexdigest()


def _result_figures(args: Options, study: StudyResult, executor=None) -> tuple[list[Path], dict[str, str], bool]:
    """The figures of the study's results (drawn on `executor`'s workers where they share this
    machine's files: pipelines.figures.result_figures.study_figures), or those the last run drew from
    the same results: (paths, {figure: why it failed}, reused)."""
    stage = Stage("result figures", stamp_path(args.out / "figures", "results"), inputs=[args.processed],
                  code=RESULT_FIGURES_CODE, options={"out": str(args.out), "processed": str(args.processed),
                                                     "results": results_digest(study)})
    record = stage.up_to_date()
    if record is not None:
        print("  result figures up to date")
        return [Path(p) for p in record["figures"]], {}, True
    stage.begin()
    from pipelines.figures.result_figures import study_figures
    figures, failed = study_figures(study, args.processed, args.out, executor=executor)
    if not failed:  # a figure that failed is tried again next time
        stage.done(figures, {"figures": [str(p) for p in figures]})
    return figures, failed, False


def _benchmark(args: Options, log: RunLog) -> None:
    """bench/simulation.py, a script of its own (it times a warm process)."""
    import importlib.util
    import subprocess
    if (args.processed / "C01" / "C01_100rpm_13Nm.csv").is_file():
        bench = REPOSITORY / "bench" / "simulation.py"
        argv = ["--processed", str(args.processed), "--out", str(args.out / "results" / "bench_simulation.csv")]
        spec = importlib.util.spec_from_file_location("bench_simulation", bench)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)  # its top level imports nothing heavy
        if module.current(argv):  # asked here: a process costs more than the answer
            log.reused.add("benchmark")
            print(f"  {argv[-1]} is current (same code and trials): not measured again")
            return
        subprocess.run([sys.executable, str(bench), *argv, "--if-stale"], check=True)


def _check_setup() -> int:
    """The solver chain (pipelines.runtime.check_setup), in milliseconds when nothing it
    depends on changed since it last passed."""
    from pipelines.runtime.check_setup import main as check_setup
    return check_setup(["--if-stale"])


STAGES: list[StageFn] = [("virtual lab", _virtual_lab), ("processing", _process),
                       ("figures", _figures), ("simulations", _study)]
#: with --benchmark: bench/simulation.py after the study (not part of the study itself; the
#: report quotes paper/results/bench_simulation.csv whenever it exists)
BENCHMARK_STAGE: StageFn = ("benchmark", _benchmark)


def options_from(ns: argparse.Namespace) -> Options:
    """The command line's options resolved: the model's settings (raises MuscleSetError for a bad
    --muscles), the processed folder (another --raw must not mix with the cohort's processed
    trials) and the real cyclists (the reference data's with the default --raw; 'none' leaves them
    out)."""
    default_raw = ns.raw == Path("data/raw")
    processed = ns.processed or (Path("data/processed") if default_raw else ns.out / "processed")
    real = list(ns.real_cyclist or [])
    if not real and default_raw:
        from pipelines.recordings.reference_data import real_cyclist_dirs
        real = list(real_cyclist_dirs())
    real = tuple(Path(r) for r in real if str(r).lower() != "none")
    return Options(out=ns.out, raw=ns.raw, truth=ns.truth, processed=processed, real_cyclists=real,
                   seed=ns.seed, cache=ns.cache, jobs=ns.jobs, scheduler=ns.scheduler, only=ns.only,
                   settings=settings_from(ns), allow=tuple(ns.allow), benchmark=ns.benchmark,
                   rotate_lab=ns.rotate_lab)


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
    ap.add_argument("--real-cyclist", action="append", default=None, metavar="FOLDER",
                    help="a cyclist's folder (subject file and recordings) run beside the cohort; "
                    "repeatable (default: the real recordings in reference_data/ with the default "
                    "--raw; 'none' leaves them out)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the virtual lab")
    ap.add_argument("--cache", type=Path, default=Path("data/simulations/cache"),
                    help="cached simulation results")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    add_scheduler_option(ap)
    ap.add_argument("--only", nargs="*", default=None,
                    help="a subset of the batch: cyclist, condition, fibres, cost or task terms")
    add_model_options(ap)
    ap.add_argument("--allow", action="append", default=[], metavar="CHECK",
                    help="override a plausibility check of the processing on purpose (repeatable; "
                    "the report lists it; docs/bad-input.md)")
    ap.add_argument("--benchmark", action="store_true",
                    help="also time simulations in a warm process (bench/simulation.py -> "
                    "paper/results/bench_simulation.csv, quoted by the report)")
    ap.add_argument("--rotate-lab", action="store_true",
                    help="rotate recordings whose lab frame is not x forward / y up into it")
    try:
        args = options_from(ap.parse_args(argv))
    except MuscleSetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    if _check_setup() != 0:
        return 1
    log = RunLog()
    setup_check_s = time.perf_counter() - started
    timings: list[tuple[str, float]] = []
    try:  # they read nothing the virtual lab writes: they run beside it
        log.real_cyclists = _start_real_cyclists(args)
        log.beside = log.real_cyclists.process
    except Exception:  # noqa: BLE001 - tried again, and reported, by the processing stage
        pass
    try:
        for name, run in STAGES + ([BENCHMARK_STAGE] if args.benchmark else []):
            print(f"[{name}]")
            t0, drawing = time.perf_counter(), len(log.drawing)
            try:
                run(args, log)
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # noqa: BLE001 - a stage that fails is reported, the rest go on
                log.problems.append(f"stage {name}: {type(exc).__name__}: {exc}")
                print(f"  stage {name} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            # a stage whose figures went beside does not count their time: the table says so
            beside = "drawn beside" if name == "figures" else "figures drawn beside"
            label = name if len(log.drawing) == drawing else f"{name} ({beside})"
            timings.append((label, time.perf_counter() - t0))
        _finish_drawn(log)
        if log.study is not None:
            from pipelines.report.write import write_report
            try:
                clock = RunClock(started, dict(timings), log.result_figures_s, setup_check_s, args.cache)
                report = write_report(args.out, log.study, dict(timings), args.processed,
                                      args.out / "results" / "pipeline_validation.csv", log.failed_figures, clock)
                print(f"\nreport: {report}")
            except Exception as exc:  # noqa: BLE001
                log.problems.append(f"report: {type(exc).__name__}: {exc}")
    except KeyboardInterrupt:
        if log.beside is not None:
            log.beside.close(cancel=True)
        print("\ninterrupted: stopped the batch; finished simulations stay cached, nothing of "
              "the interrupted ones was kept", file=sys.stderr)
        return 130
    print("\ntime per stage:")
    width = max(len(name) for name, _ in [*timings, ("total", 0)])
    for name, seconds in timings:
        print(f"  {name:<{width}s} {seconds:8.2f} s" + ("  (up to date)" if name in log.reused else ""))
    print(f"  {'total':<{width}s} {sum(s for _, s in timings):8.2f} s")
    if log.study is not None and log.study.batch.get("solved"):
        from pipelines.report.run_accounting import load_accounting, summary
        acc = load_accounting(args.out / "results")
        if acc is not None:
            print(f"  accounting: {summary(acc)} ({args.out / 'REPORT.md'}, Timings)")
    for p in log.problems:
        print(f"PROBLEM {p}", file=sys.stderr)
    return 1 if log.problems else 0


if __name__ == "__main__":
    sys.exit(main())
