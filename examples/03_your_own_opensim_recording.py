"""Your own OpenSim-processed recording: process, simulate, plot against the recording.

The problem: a real cyclist's seated sprint, processed in OpenSim (IK .mot, external loads .mot
and the scaled .osim, named in a subject file): map it onto the study's leg, simulate one
steady crank cycle, and see how well the muscles reproduce the recorded ankle. The recording's
ankle demand exceeds the study's two plantarflexor units, so the processing gives the trial an
ideal ankle reserve (its share is reported). Point --cyclist at a folder of your own laid out
as reference_data/wilkinson-seated-sprint/.

    python examples/03_your_own_opensim_recording.py [--cyclist DIR] [--out paper/examples]
"""
import argparse
from pathlib import Path

import numpy as np

from model.ocp import build_problem
from solving.solution import solve
from pipelines.figures.style import plt
from pipelines.processing.process import process_cyclist_folder
from pipelines.recordings.reference_data import real_cyclist_dir
from pipelines.study.one_simulation import add_ankle_support, load_inputs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cyclist", type=Path, default=real_cyclist_dir())
    ap.add_argument("--out", type=Path, default=Path("paper/examples"))
    args = ap.parse_args()

    # %% Process: the OpenSim route (OpenSim runs in a process of its own), with every plausibility
    # check of the other routes; a refused trial says which file, what was measured and what to do
    report = process_cyclist_folder(args.cyclist, args.out / "processed")
    assert report.processed, report.failed
    name = report.processed[0]

    # %% Simulate: the study's problem for that cycle, with the ankle support processing chose
    trial, cyclist = load_inputs(args.out / "processed", name)
    m = build_problem(trial, cyclist, "slow-fast", "act", seed=0, ankle_support=trial.meta["ankle_support"])
    r = solve(m)
    add_ankle_support(r, m)
    print(f"{name}: {r.status}; ankle support {trial.meta['ankle_support']}, "
          f"reserve share {r.terms.get('reserve_share', 0.0):.2f}")

    # %% Plot: simulated against recorded ankle angle, and the muscles' (and reserve's) torque
    # against inverse dynamics
    s, crank = r.series, np.degrees(trial.grid.crank_angle_rad.to_numpy()) % 360
    order = np.argsort(crank)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.5))
    a.plot(crank[order], np.degrees(s.ankle_angle_exp_rad)[order], "k--", label="recorded")
    a.plot(crank[order], np.degrees(s.ankle_angle_rad)[order], label="simulated")
    a.set(xlabel="crank angle (deg)", ylabel="ankle dorsiflexion (deg)")
    b.plot(crank[order], s.ankle_torque_exp_nm[order], "k--", label="inverse dynamics")
    b.plot(crank[order], s.ankle_muscle_torque_nm[order], label="muscles")
    b.plot(crank[order], (s.ankle_muscle_torque_nm + s.ankle_reserve_torque_nm)[order], label="muscles + reserve")
    b.set(xlabel="crank angle (deg)", ylabel="ankle torque (N m)")
    for ax in (a, b):
        ax.legend(frameon=False, fontsize=8)
    fig.suptitle(f"{name}, slow-fast, min-activation")
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "03_opensim_recording.png", dpi=150, bbox_inches="tight")
    print(f"wrote {args.out / '03_opensim_recording.png'}")


if __name__ == "__main__":  # the workers and OpenSim's process import this file
    main()
