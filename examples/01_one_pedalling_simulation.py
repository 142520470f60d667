"""One pedalling simulation and its activation plot.

The problem: one virtual cyclist pedals at 100 rpm against 13 N m. How active are the slow and
the fast fibres of her medial gastrocnemius over the crank cycle, when the nervous system
minimises the study's mixed metabolic-activation cost (eq. 2.4)?

    python examples/01_one_pedalling_simulation.py [--processed data/processed] [--out paper/examples]
"""
import argparse
from pathlib import Path

import numpy as np

from model.ocp import build_problem
from solving.solution import solve
from pipelines.figures.style import fibre_colour, plt
from pipelines.processing.process import process_all
from pipelines.study.one_simulation import load_inputs
from pipelines.virtual_lab.record import record_cohort


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper/examples"))
    args = ap.parse_args()

    # %% The data: a processed trial (after `make reproduce`), or one virtual cyclist recorded and
    # processed now (a few seconds)
    TRIAL = "C01_100rpm_13Nm"
    if not (args.processed / "C01" / f"{TRIAL}.csv").is_file():
        record_cohort(args.out / "raw", args.out / "truth", seed=0, cyclists=["C01"])
        process_all(args.out / "raw", args.processed, cyclists=["C01"])

    # %% Declare: the study's problem for this trial, slow + fast plantarflexor units, eq. 2.4
    trial, cyclist = load_inputs(args.processed, TRIAL)
    m = build_problem(trial, cyclist, fibres="slow-fast", cost="meta", seed=0)

    # %% Solve: Ipopt from a random initial guess (seed 0); every number below is read from the
    # solved Pyomo model (r.series, r.terms)
    r = solve(m)
    print(f"{r.status} after {r.iterations} iterations; J = {r.objective:.4g}, "
          f"metabolic share of J_phy {r.shares['meta_share']:.2f}")

    # %% Plot: the units' activations over the crank cycle
    crank = np.degrees(trial.grid.crank_angle_rad.to_numpy()) % 360
    order = np.argsort(crank)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for unit, fibre in (("pf1", "slow"), ("pf2", "fast")):
        ax.plot(crank[order], r.series[f"{unit}_activation"].to_numpy()[order], color=fibre_colour(fibre),
                label=f"gasmed_r, {fibre} fibres ({unit})")
    ax.set(xlabel="crank angle (deg, 0 at top dead centre)", ylabel="activation", title=TRIAL)
    ax.legend(frameon=False)
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "01_activations.png", dpi=150, bbox_inches="tight")
    print(f"wrote {args.out / '01_activations.png'}")


if __name__ == "__main__":  # the workers and OpenSim's process import this file
    main()
