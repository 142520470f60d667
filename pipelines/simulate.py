"""One simulation: `python -m pipelines.simulate --trial C01_60rpm_13Nm --fibres slow-fast --cost meta`
(`--muscles triceps-surae`, or a .toml of your own: model/muscle_sets.py; `--tendon compliant`).

Builds the optimal-control problem for a processed trial, solves it, and writes
`<out>/<trial>_<fibres>_<cost>_s<seed>.json` (scalars: status, Ipopt's message and iterations,
cost terms and shares, timings) and, if it solved, `.csv` (the time series). Files are written
to a temporary name and renamed; a failed solve writes only its JSON (status "failed"), and the
command exits 1.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from model.defaults import REFERENCE_SIMULATION, ModelSettings
from model.muscle_sets import MuscleSetError
from solving.routes import SOLVER_ROUTES
from pipelines.study.model_options import add_model_options, settings_from
from pipelines.study.jobs import reference_trial, sim_id
from pipelines.study.one_simulation import simulate
from pipelines.study.result_files import write_result


def by_the_scaling_rule(processed: Path, settings: ModelSettings, seed: int = 0) -> ModelSettings:
    """`settings` with s_meta by the scaling rule (model/cost_scaling.py), for a muscle set that
    declares none: its reference simulation (`reference_trial`) solved here under min-activation,
    as the reproduction does for such a set; says what it found."""
    from model.cost_scaling import scaled_settings
    trial, note = reference_trial(processed)
    ref = simulate(processed, trial, REFERENCE_SIMULATION[2], "act", seed, settings=settings)
    if not ref.ok:
        raise RuntimeError(f"the scaling rule's reference simulation ({note}) did not solve: {ref.message}; "
                           f"declare s_meta for the muscle set {settings.muscles.name!r}")
    derived = scaled_settings(settings, ref.terms)
    print(f"muscle set {settings.muscles.name!r} declares no s_meta: the scaling rule gives "
          f"{derived.cost_constants.s_meta:.6g} kg m/W from {note} (declare it in the set to fix it)")
    return derived


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.simulate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trial", required=True, help="processed trial, e.g. C01_60rpm_13Nm or C01_isometric")
    ap.add_argument("--fibres", default="slow-fast", choices=["slow-fast", "mixed-mixed"])
    ap.add_argument("--cost", default="meta", choices=["act", "meta"])
    ap.add_argument("--seed", type=int, default=0, help="seed of the random initial guess")
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("data/simulations"))
    add_model_options(ap)
    ap.add_argument("--max-iter", type=int, default=None, help="Ipopt's iteration limit")
    ap.add_argument("--solver-route", choices=SOLVER_ROUTES, default=None,
                    help="compiled (CasADi, the default) or reference (cyipopt); "
                         "OCP_SOLVER_ROUTE sets the default")
    args = ap.parse_args(argv)
    try:
        settings = settings_from(args)
        if args.cost != "act" and settings.resolved().cost_constants.s_meta is None:
            try:
                settings = by_the_scaling_rule(args.processed, settings, args.seed)
            except (ValueError, RuntimeError) as exc:  # no pedalling trial, or the reference failed
                raise MuscleSetError(str(exc)) from exc
        result = simulate(args.processed, args.trial, args.fibres, args.cost, args.seed,
                          {"max_iter": args.max_iter} if args.max_iter else None, args.solver_route,
                          settings=settings)
    except (FileNotFoundError, MuscleSetError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    stem = f"{sim_id(args.trial, args.fibres, args.cost, settings)}_s{args.seed}"
    path = write_result(result, args.out, stem, {"trial": args.trial, "fibres": args.fibres,
                                                 "cost": args.cost, "muscles": settings.muscles.name,
                                                 "tendon": settings.tendon.kind,
                                                 "tendon_strain_at_F0": settings.tendon.strain_at_F0})
    shares = ", ".join(f"{k} {v:.3f}" for k, v in result.shares.items())
    print(f"{stem}: {result.status} after {result.iterations} iterations, J = {result.objective:.6g} "
          f"({shares}); build {result.timings['build_s']:.2f} s, solve {result.timings['solve_s']:.2f} s -> {path}")
    if result.status == "error":
        print(f"  error: {result.message}\n{result.traceback}", file=sys.stderr)
    elif not result.ok:
        print(f"  Ipopt: {result.message}", file=sys.stderr)
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
