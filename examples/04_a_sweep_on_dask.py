"""A small sweep of one setting on Dask, with the slow/fast ratio plotted.

The problem: how does the weight of the metabolic part of eq. 2.4, w_meta (w_act = 1 - w_meta),
move the slow/fast ratio at 100 rpm? Each value is a job of the study's batch: solved on a Dask
LocalCluster (or a cluster of your own: make_executor(scheduler="tcp://host:8786")), cached
under a hash of everything it depends on, and read back from the cache on a rerun.

    python examples/04_a_sweep_on_dask.py [--processed data/processed] [--out paper/examples] [--quick]
"""
import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from model.defaults import DEFAULT_SETTINGS
from pipelines.figures.style import plt
from pipelines.processing.process import process_all
from pipelines.runtime.executor import make_executor
from pipelines.study.batch import run_batch
from pipelines.study.jobs import Job
from pipelines.virtual_lab.record import record_cohort


def settings(w):
    return replace(DEFAULT_SETTINGS, cost_constants=replace(DEFAULT_SETTINGS.cost_constants, w_meta=w, w_act=1 - w))


# %% Plot: slow / fast mean activation against w_meta
def ratio(row):
    s = pd.read_csv(row["series_file"])
    return np.trapezoid(s.pf1_activation, s.time_s) / np.trapezoid(s.pf2_activation, s.time_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper/examples"))
    ap.add_argument("--quick", action="store_true", help="two values (for the tests)")
    args = ap.parse_args()

    TRIAL = "C01_100rpm_13Nm"
    if not (args.processed / "C01" / f"{TRIAL}.csv").is_file():  # no `make reproduce` yet
        record_cohort(args.out / "raw", args.out / "truth", seed=0, cyclists=["C01"])
        process_all(args.out / "raw", args.processed, cyclists=["C01"])

    # %% Declare the jobs: one simulation per value of w_meta
    values = (0.5, 0.99) if args.quick else (0.5, 0.7, 0.9, 0.95, 0.99)

    jobs = [Job(f"w_meta={w}", "pedalling", TRIAL, "slow-fast", "meta", settings=settings(w)) for w in values]

    # %% Run them on a 2-worker Dask LocalCluster (the batch's own executor and cache)
    with make_executor(workers=2) as ex:
        rows, stats = run_batch(args.processed, args.out / "cache", jobs, executor=ex, progress=False)
    print(f"{stats['solved']} solved, {stats['cached']} from the cache")

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(values, [ratio(r) for r in rows], marker="o")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set(xlabel="w_meta (w_act = 1 - w_meta)", ylabel="slow / fast mean activation", title=TRIAL)
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "04_sweep.png", dpi=150, bbox_inches="tight")
    print(f"wrote {args.out / '04_sweep.png'}")


if __name__ == "__main__":  # the workers and OpenSim's process import this file
    main()
