"""The options of the model every stage that simulates takes (`python -m pipelines.reproduce`,
`pipelines.study`, `pipelines.simulate`, `pipelines.robustness`), declared once: `add_model_options`
adds them to a stage's parser, `settings_from` turns them into the model's settings
(model.defaults.ModelSettings)."""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from typing import Any, Callable

from model.defaults import (DEFAULT_SETTINGS, KNEE_SUPPORTS, MUSCLE_SETS, RIGID_TENDON, TENDON_KINDS,
                            TENDON_STRAIN_AT_F0, ModelSettings, Tendon, muscle_set)


def _positive_strain(text: str) -> float:
    value = float(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"{text}: a tendon's strain at F0 is a fraction between 0 and 1 "
                                         f"(e.g. {TENDON_STRAIN_AT_F0:g}, i.e. {100 * TENDON_STRAIN_AT_F0:g} %)")
    return value


def add_model_options(ap: argparse.ArgumentParser) -> None:
    """--muscles: a named muscle set or a .toml file of one's own (model.muscle_sets); --tendon
    and --tendon-strain: the tendon (model.defaults.Tendon); --knee: what drives the knee
    (model.defaults.KNEE_SUPPORTS)."""
    ap.add_argument("--muscles", default="study", metavar="SET",
                    help=f"muscle set: {', '.join(MUSCLE_SETS)} or a .toml file of your own "
                         "(default: study; model/muscle_sets.py)")
    ap.add_argument("--tendon", default="rigid", choices=TENDON_KINDS,
                    help="rigid (the study's, the default) or compliant: one tendon per muscle, in "
                         "series with all of its fibre-type units (model.defaults.Tendon)")
    ap.add_argument("--tendon-strain", type=_positive_strain, default=TENDON_STRAIN_AT_F0, metavar="STRAIN",
                    help=f"a compliant tendon's strain at F0 (default {TENDON_STRAIN_AT_F0:g})")
    ap.add_argument("--knee", default="actuator", choices=KNEE_SUPPORTS,
                    help="actuator (the study's ideal knee torque at no cost, the default) or muscles: "
                         "the muscle set's knee muscles drive it, the actuator a penalised reserve "
                         "(use with --muscles leg)")


def settings_from(args: argparse.Namespace) -> ModelSettings:
    """The model's settings the options ask for: the defaults with the chosen muscle set and
    tendon and knee. Raises model.muscle_sets.MuscleSetError (naming the set or file and what to do) for a
    bad set."""
    tendon = Tendon(args.tendon, args.tendon_strain) if args.tendon == "compliant" else RIGID_TENDON
    return replace(DEFAULT_SETTINGS, muscles=muscle_set(args.muscles), tendon=tendon,
                   knee=getattr(args, "knee", "actuator"))


def add_sweep_options(ap: argparse.ArgumentParser) -> None:
    """The options of a stage that sweeps the processed trials through the study's cache
    (pipelines.robustness, pipelines.tendon): where the trials, outputs and cache are, the workers
    or a Dask scheduler, and the model's options."""
    from pathlib import Path
    from pipelines.runtime.executor import add_scheduler_option
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper"))
    ap.add_argument("--cache", type=Path, default=Path("data/simulations/cache"), help="the study's cache")
    ap.add_argument("--jobs", type=int, default=None, help="workers (default: all cores)")
    add_scheduler_option(ap)
    add_model_options(ap)


def sweep_settings(args: argparse.Namespace) -> ModelSettings | None:
    """For a stage that sweeps the processed trials (pipelines.robustness, pipelines.tendon): the
    model's settings the options ask for, if they are good and `args.processed` holds processed
    trials; None, having said on stderr what is wrong and what to do, otherwise."""
    from model.muscle_sets import MuscleSetError
    try:
        settings = settings_from(args)
    except MuscleSetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None
    if not any(args.processed.glob("*/*.csv")):
        print(f"error: {args.processed} holds no processed trials; run `python -m pipelines.reproduce` "
              "(or pipelines.processing.process) first", file=sys.stderr)
        return None
    return settings


def run_sweep(run: Callable[..., Any], *args, **kwargs) -> tuple[Any, int | None]:
    """(run(*args, **kwargs), None), or (None, the stage's exit status) after Ctrl-C (130: what
    finished stays cached) or an unreachable --scheduler (2), each said on stderr."""
    try:
        return run(*args, **kwargs), None
    except KeyboardInterrupt:
        print("interrupted: finished simulations stay cached", file=sys.stderr)
        return None, 130
    except ConnectionError as exc:  # pipelines.runtime.executor.SchedulerUnreachable: --scheduler is wrong
        print(f"error: {exc}", file=sys.stderr)
        return None, 2


def comparison_stage(prog: str, doc: str, run: Callable[..., dict], figure: Callable[..., list],
                     argv=None, extra: Callable[[argparse.Namespace], tuple] = lambda args: ()) -> int:
    """A stage that runs a comparison of whole studies through the study's cache (pipelines.tendon,
    pipelines.knee): the sweep options, `run(processed, out, cache, jobs, scheduler, settings,
    *extra(args))` returning its files ("paths"), tables and runs ("runs": each with "failed"),
    then `figure(result, out/figures)`; prints what it wrote and each run whose simulations did
    not all solve. Exit status 0, 1 (a simulation did not solve), 2 (bad options) or 130."""
    ap = argparse.ArgumentParser(prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_sweep_options(ap)
    args = ap.parse_args(argv)
    settings = sweep_settings(args)
    if settings is None:
        return 2
    res, status = run_sweep(run, args.processed, args.out, args.cache, args.jobs, args.scheduler, settings,
                            *extra(args))
    if res is None:
        return status
    for p in res["paths"] + figure(res, args.out / "figures"):
        print(f"wrote {p}")
    failed = {k: v["failed"] for k, v in res["runs"]["runs"].items() if v["failed"]}
    for name, n in failed.items():
        print(f"the {name} run: {n} simulations did not solve (its simulations.csv lists them)", file=sys.stderr)
    return 1 if failed else 0
