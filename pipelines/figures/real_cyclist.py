"""The trials outside the study's six conditions (the real cyclist of the OpenSim route, and any
other cadence and torque): `paper/figures/real_cyclist.png` (the report's section on them:
pipelines.report.real_cyclist). They run in the same batch (both fibre combinations x both
costs) and stay out of Table 1 and its statistics."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.processing.processed import load_trial


def non_study_trials(sims: pd.DataFrame) -> pd.DataFrame:
    return sims[(sims.task == "pedalling") & ~sims.study_condition.astype(bool)]


def trial_of(sim_id: str) -> str:
    return sim_id.rsplit("_", 2)[0]


def real_cyclist_figure(sims: pd.DataFrame, rows: dict, processed: Path, out_dir: Path) -> list[Path]:
    """Joint angles, pedal force, gasmed fibre velocity and the predicted activations over the
    crank cycle of each non-study trial (one column each)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pipelines.figures.style import fibre_colour, save_figure

    others = non_study_trials(sims)
    trials = sorted({trial_of(s) for s in others.sim_id})
    if not trials:
        return []
    fig, axes = plt.subplots(4, len(trials), figsize=(5.5 * len(trials), 11), squeeze=False, sharex=True)
    data = []
    for c, name in enumerate(trials):
        tr = load_trial(processed / name.split("_")[0] / f"{name}.csv")
        g, meta = tr.grid, tr.meta
        x = np.degrees(g.crank_angle_rad)
        ax = axes[0, c]
        ax.plot(x, np.degrees(g.knee_flexion_rad), color="C0", lw=2, label="knee flexion")
        ax.plot(x, np.degrees(g.ankle_dorsiflexion_rad), color="C1", lw=2, label="ankle dorsiflexion")
        ax.set_ylabel("angle (deg)")
        ax.set_title(f"{name}: {meta['cadence_rpm']:.0f} rpm, {meta['torque_nm']:.1f} N m "
                     f"(measured), {meta['model_mass_kg']:.1f} kg", loc="left", fontsize=9)
        ax = axes[1, c]
        for a, col in zip("xy", ("C2", "C3")):
            ax.plot(x, g[f"pedal_force_on_foot_{a}_N"], color=col, lw=2,
                    label=f"pedal force on foot, {a} ({'forward' if a == 'x' else 'up'})")
        ax.plot(x, g.load_ankle_dorsiflexion_Nm * 10, color="0.4", lw=1.2, ls="--",
                label="ankle torque x 10 (N m, inverse dynamics)")
        ax.set_ylabel("force (N)")
        ax = axes[2, c]
        _, v, _ = tr.plantarflexor_fibre()
        ax.plot(x, v, color="k", lw=2, label="gasmed_r fibre (recorded motion)")
        ax.axhline(0, color="0.7", lw=0.7)
        ax.set_ylabel("fibre velocity (m/s, + lengthening)")
        ax = axes[3, c]
        for _, r in others[others.sim_id.str.startswith(name + "_")].iterrows():
            if r.status != "optimal":
                continue
            s = pd.read_csv(rows[r.sim_id]["series_file"])
            for i, ftype in (("pf1", r.pf1_type), ("pf2", r.pf2_type)):
                ax.plot(x, s[f"{i}_activation"], color=fibre_colour(ftype),
                        ls="-" if r.cost == "meta" else ":", lw=1.8 if r.fibres == "slow-fast" else 1.0,
                        label=f"{r.fibres} {r.cost}: {i} ({ftype})")
                data.append(pd.DataFrame({"trial": name, "sim_id": r.sim_id, "unit": i,
                                          "fibre_type": ftype, "crank_angle_deg": x,
                                          "activation": s[f"{i}_activation"]}))
        ax.set_ylabel("activation")
        ax.set_xlabel("crank angle (deg; 0 = top dead centre)")
        ax.set_xticks(np.arange(0, 361, 90))
        for ax in axes[:, c]:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6.5, frameon=False)
    fig.suptitle("A real cyclist (OpenSim route): recorded motion and loads,\npredicted plantarflexor "
                 "activations\n(solid: min-metabolic-activation, dotted: min-activation)", fontsize=9)
    fig.tight_layout()
    table = pd.concat(data, ignore_index=True) if data else pd.DataFrame()
    return save_figure(fig, table, out_dir, "real_cyclist")
