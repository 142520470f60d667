"""A cost term of your own, compared with the study's two costs on the same trial.

The problem: would a fatigue-like cost, the integral of activation cubed, recruit the slow and
fast fibres as the study's min-activation (eq. 2.3) or its min-metabolic-activation cost
(eq. 2.4) does? A cost is any function of the Pyomo model that returns J_phy; a scalar named
Expression on the model is reported as a term (`r.terms`) with no other file edited.

    python examples/02_a_cost_of_your_own.py [--processed data/processed] [--out paper/examples]
"""
import argparse
from pathlib import Path

import numpy as np
import pyomo.environ as pyo

from model.ocp import build_problem
from solving.solution import solve
from pipelines.figures.style import fibre_colour, plt
from pipelines.processing.process import process_all
from pipelines.study.one_simulation import load_inputs
from pipelines.virtual_lab.record import record_cohort


# %% Declare the cost: (1/T) sum_i int a_i^3 dt, left rectangles over the collocation intervals
def fatigue(m):
    m.J_fatigue = pyo.Expression(expr=sum(m.h * m.a[i, t] ** 3 for i in m.UNITS for t in m.interior) / m.T)
    return m.J_fatigue


# %% Compare: each unit's mean activation over the cycle, and the slow/fast ratio
def mean_activation(r, unit):
    s = r.series
    return np.trapezoid(s[f"{unit}_activation"], s.time_s) / s.time_s.iloc[-1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper/examples"))
    args = ap.parse_args()

    TRIAL = "C01_60rpm_13Nm"
    if not (args.processed / "C01" / f"{TRIAL}.csv").is_file():  # no `make reproduce` yet
        record_cohort(args.out / "raw", args.out / "truth", seed=0, cyclists=["C01"])
        process_all(args.out / "raw", args.processed, cyclists=["C01"])

    # %% Solve the same trial under the three costs
    trial, cyclist = load_inputs(args.processed, TRIAL)
    results = {name: solve(build_problem(trial, cyclist, "slow-fast", cost, seed=0))
               for name, cost in (("min-activation", "act"), ("min-metabolic-activation", "meta"),
                                  ("fatigue (yours)", fatigue))}
    print(f"J_fatigue at its own optimum: {results['fatigue (yours)'].terms['J_fatigue']:.4g}")

    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    for k, (name, r) in enumerate(results.items()):
        slow, fast = mean_activation(r, "pf1"), mean_activation(r, "pf2")
        ax.bar(k - 0.2, slow, 0.4, color=fibre_colour("slow"), label="slow" if k == 0 else None)
        ax.bar(k + 0.2, fast, 0.4, color=fibre_colour("fast"), label="fast" if k == 0 else None)
        ax.text(k, max(slow, fast) * 1.05, f"slow/fast {slow / fast:.2f}", ha="center", fontsize=8)
        print(f"{name}: {r.status}, slow/fast mean activation {slow / fast:.3f}")
    ax.set_xticks(range(len(results)), list(results))
    ax.set(ylabel="mean activation over the cycle", title=TRIAL)
    ax.legend(frameon=False)
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "02_costs.png", dpi=150, bbox_inches="tight")
    print(f"wrote {args.out / '02_costs.png'}")


if __name__ == "__main__":  # the workers and OpenSim's process import this file
    main()
