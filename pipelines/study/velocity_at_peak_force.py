"""The plantarflexor's fibre velocity where the pedal force peaks, per processed trial.

Whether gasmed_r's fibres shorten or lengthen while the pedal force is high decides much of the
fibre-type question: a real seated cyclist's gasmed muscle-tendon unit shortens there.
For each processed pedalling trial (data/processed, any cyclist, virtual or real) this takes the
collocation node where the magnitude of the pedal's force on the foot is greatest and reports, at
that node, the crank angle, the force, gasmed_r's muscle-tendon velocity and its fibre velocity
(rigid tendon: cos(pennation) times the muscle-tendon velocity), lengthening positive, in m/s and in
optimal fibre lengths per second. Node resolution: 360 / nodes degrees of crank angle.

`python -m pipelines.study.velocity_at_peak_force --processed data/processed --out paper/results/velocity_at_peak_force.csv`
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.runtime.atomic import write_atomic
from pipelines.recordings.conditions import CONDITIONS
from pipelines.processing.processed import ProcessedTrial, load_processed

COLUMNS = ["cyclist", "condition", "crank_angle_deg", "peak_pedal_force_n", "gasmed_mtu_velocity_m_s",
           "gasmed_fibre_velocity_m_s", "gasmed_fibre_velocity_l0_s"]


def velocity_at_peak_force(trial: ProcessedTrial) -> dict:
    """One row (COLUMNS) for a processed pedalling trial."""
    _, _, _, force = trial.arrays()
    i = int(np.argmax(np.linalg.norm(force, axis=1)))
    _, v_fibre, l0 = trial.plantarflexor_fibre()
    g = trial.grid
    return {"cyclist": trial.meta["subject"], "condition": trial.meta["trial"],
            "crank_angle_deg": float(np.degrees(g["crank_angle_rad"].iloc[i]) % 360.0),
            "peak_pedal_force_n": float(np.linalg.norm(force[i])),
            "gasmed_mtu_velocity_m_s": float(g["gasmed_r_velocity_m_s"].iloc[i]),
            "gasmed_fibre_velocity_m_s": float(v_fibre[i]),
            "gasmed_fibre_velocity_l0_s": float(v_fibre[i] / l0)}


def velocity_table(processed: Path) -> pd.DataFrame:
    """Every processed pedalling trial under `processed`, one row each (COLUMNS): the study's
    conditions in the study's order, then any other trials by name."""
    rows = [velocity_at_peak_force(t) for t in load_processed(processed) if t.is_pedalling]
    table = pd.DataFrame(rows, columns=COLUMNS)
    order = {c.label: i for i, c in enumerate(CONDITIONS)}
    rank = table.condition.map(lambda c: order.get(c, len(order)))
    return (table.assign(_rank=rank).sort_values(["_rank", "condition", "cyclist"], kind="stable")
            .drop(columns="_rank").reset_index(drop=True))


def write_velocity_table(processed: Path, out: Path) -> pd.DataFrame:
    table = velocity_table(processed)
    write_atomic(out, lambda p: table.to_csv(p, index=False, float_format="%.6g"))
    return table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.study.velocity_at_peak_force", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper/results/velocity_at_peak_force.csv"))
    args = ap.parse_args(argv)
    table = write_velocity_table(args.processed, args.out)
    print(table.to_string(index=False))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
