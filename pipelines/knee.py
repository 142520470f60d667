"""`python -m pipelines.knee`: the study asked again in the leg driven by its muscles, and the
factorial on the cyclists with EMG (pipelines.study.knee_comparison), its tables and figure
(paper/results/knee_*.csv, paper/figures/knee_emg.png); the next `python -m pipelines.reproduce`
quotes them in the report's section "The knee driven by its muscles"."""
from __future__ import annotations

import argparse
import sys

from pipelines.figures.knee_emg import knee_figure
from pipelines.study.knee_comparison import __doc__ as COMPARISON_DOC, run_comparison
from pipelines.study.model_options import add_sweep_options, run_sweep, sweep_settings


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.knee", description=COMPARISON_DOC,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_sweep_options(ap)  # --muscles, --knee and --tendon are set by the comparison's variants
    args = ap.parse_args(argv)
    settings = sweep_settings(args)
    if settings is None:
        return 2
    res, status = run_sweep(run_comparison, args.processed, args.out, args.cache, args.jobs, args.scheduler,
                            settings)
    if res is None:
        return status
    paths = res["paths"] + knee_figure(res["factorial"], args.out / "figures")
    for p in paths:
        print(f"wrote {p}")
    failed = {k: v["failed"] for k, v in res["runs"]["runs"].items() if v["failed"]}
    for variant, n in failed.items():
        print(f"{variant}: {n} simulations did not solve (its simulations.csv lists them)", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
