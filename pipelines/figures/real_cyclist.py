"""The trials outside the study's six conditions (the real cyclist of the OpenSim route, and any
other cadence and torque): `paper/figures/real_cyclist.png` (the report's section on them:
pipelines.report.real_cyclist_section). They run in the same batch (both fibre combinations x both
costs) and stay out of Table 1 and its statistics."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.processing.processed import load_trial


def non_study_trials(sims: pd.DataFrame) -> pd.DataFrame:
    return sims[(sims.task == "pedalling") & ~sims.study_condition.astype(bool)]


def with_muscles(rows: pd.DataFrame, muscles: str) -> pd.DataFrame:
    """The rows simulated with that muscle set (model.defaults.MUSCLE_SETS)."""
    return rows[rows.muscles.fillna("study") == muscles]


def main_set(rows: pd.DataFrame) -> str:
    """The set the figure's and report's single-plantarflexor parts show: the study's if it ran."""
    sets = set(rows.muscles.fillna("study"))
    return "study" if "study" in sets or not sets else sorted(sets)[0]


def real_cyclist_figure(sims: pd.DataFrame, rows: dict, processed: Path, out_dir: Path) -> list[Path]:
    """Joint angles, pedal force, gasmed fibre velocity and the predicted activations over the
    crank cycle of each non-study trial (one column each)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pipelines.figures.style import fibre_colour, save_figure

    others = non_study_trials(sims)
    trials = sorted(set(others.trial))
    if not trials:
        return []
    others = with_muscles(others, main_set(others))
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
        for _, r in others[others.trial == name].iterrows():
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
    paths = save_figure(fig, table, out_dir, "real_cyclist")
    for muscles in sorted(set(non_study_trials(sims).muscles.fillna("study")) - {"study"}):
        paths += muscle_set_figure(sims, rows, muscles, processed, out_dir)
    return paths


def muscle_set_figure(sims: pd.DataFrame, rows: dict, muscles: str, processed: Path,
                      out_dir: Path) -> list[Path]:
    """paper/figures/real_cyclist_<set>.png: each split muscle's fibre-type activations over the
    crank cycle of the non-study trials simulated with that set (a row per muscle, a column per
    trial and fibre combination; solid min-metabolic-activation, dotted min-activation), and
    the ankle torque: inverse dynamics, the muscles' and the reserve's where it was used."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pipelines.figures.style import fibre_colour, save_figure

    runs = with_muscles(non_study_trials(sims), muscles)
    runs = runs[runs.status == "optimal"]
    if not len(runs):
        return []
    units = rows[runs.sim_id.iloc[0]]["muscle_units"]
    split = list(dict.fromkeys(u["muscle"] for u in units if u["slot"]))
    cols = [(t, f) for t in sorted(set(runs.trial)) for f in sorted(set(runs.fibres), reverse=True)]
    fig, axes = plt.subplots(len(split) + 1, len(cols), figsize=(4.6 * len(cols), 2.3 * (len(split) + 1)),
                             squeeze=False, sharex=True)
    data = []
    for c, (trial, fibres) in enumerate(cols):
        for _, r in runs[(runs.trial == trial) & (runs.fibres == fibres)].iterrows():
            s = pd.read_csv(rows[r.sim_id]["series_file"])
            x = np.degrees(load_trial(processed / trial.split("_")[0] / f"{trial}.csv").grid.crank_angle_rad.to_numpy())
            ls = "-" if r.cost == "meta" else ":"
            for k, muscle in enumerate(split):
                ax = axes[k, c]
                for u in (u for u in rows[r.sim_id]["muscle_units"] if u["muscle"] == muscle):
                    a = s[f"{u['unit']}_activation"].to_numpy()
                    ax.plot(x, a, color=fibre_colour(u["fibre"]), ls=ls, lw=1.6,
                            label=f"{r.cost}: {u['slot']} ({u['fibre']})")
                    data.append(pd.DataFrame({"trial": trial, "sim_id": r.sim_id, "muscle": muscle,
                                              "unit": u["unit"], "fibre_type": u["fibre"], "cost": r.cost,
                                              "crank_angle_deg": x, "activation": a}))
                ax.set_ylim(-0.02, 1.02)
                ax.set_ylabel(f"{muscle}\nactivation")
            ax = axes[-1, c]
            ax.plot(x, s.ankle_muscle_torque_nm, color="k", ls=ls, lw=1.6, label=f"{r.cost}: muscles")
            if (s.ankle_reserve_torque_nm.abs() > 0).any():
                ax.plot(x, s.ankle_reserve_torque_nm, color="C3", ls=ls, lw=1.2, label=f"{r.cost}: reserve")
            if r.cost == "act":
                ax.plot(x, s.ankle_torque_exp_nm, color="0.6", lw=3, alpha=0.6, label="inverse dynamics", zorder=0)
        axes[0, c].set_title(f"{trial}, {fibres}", loc="left", fontsize=9)
        axes[-1, c].set_ylabel("ankle torque (N m,\n+ dorsiflexion)")
        axes[-1, c].set_xlabel("crank angle (deg; 0 = top dead centre)")
        axes[-1, c].set_xticks(np.arange(0, 361, 90))
        for ax in axes[:, c]:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, frameon=False)
    fig.suptitle(f"A real cyclist with the {muscles} muscle set: each muscle's fibre-type activations "
                 "(solid: min-metabolic-activation, dotted: min-activation)", fontsize=9)
    fig.tight_layout()
    table = pd.concat(data, ignore_index=True) if data else pd.DataFrame()
    return save_figure(fig, table, out_dir, f"real_cyclist_{muscles}")

