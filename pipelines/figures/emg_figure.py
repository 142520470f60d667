"""The predicted activations against the measured EMG: `paper/figures/emg_<trial>.png` for each
processed trial with EMG, and for one whose spindle came from the crank angle the fit against the
foot markers (`crank_fit_<trial>.png`) (the comparison itself: pipelines.study.emg_comparison; the report's
section: pipelines.report.emg_section).

Top row, one panel per channel whose muscle a simulation models: the EMG envelope over the crank
cycle (the mean of the trial's whole cycles with its s.d., the simulated cycle, and the mean
shifted later by the electromechanical delay), and each simulation's F0-weighted activation of
that muscle, every curve divided by its own peak. Bottom row: the other channels' envelopes, for
context. Channels left out as carrying no muscle's signal are named in the title, not drawn.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.processing.processed import trial_meta
from pipelines.study.emg_comparison import EMG_DELAY_S, compared_channels, delayed, muscle_activation

#: line colour per (muscle set, cost); line style per fibre combination
SET_COST_COLOURS = {("study", "meta"): "C3", ("study", "act"): "C1",
                    ("triceps-surae", "meta"): "C0", ("triceps-surae", "act"): "C9"}
FIBRE_STYLES = {"slow-fast": "-", "mixed-mixed": "--"}


def emg_figures(comparison: pd.DataFrame, sims: pd.DataFrame, rows: dict, processed: Path,
                out_dir: Path) -> list[Path]:
    """One figure per trial of the comparison table (pipelines.study.emg_comparison)."""
    paths = []
    for trial in sorted(set(comparison.trial)) if len(comparison) else []:
        paths += emg_figure(trial, comparison[comparison.trial == trial], sims, rows, processed, out_dir)
        if "crank_from_angle_file" in trial_meta(processed, trial):
            paths += crank_fit_figure(trial, processed, out_dir)
    return paths


def emg_figure(trial: str, comparison: pd.DataFrame, sims: pd.DataFrame, rows: dict,
               processed: Path, out_dir: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pipelines.figures.style import save_figure
    meta = trial_meta(processed, trial)
    emg = meta["emg"]
    table = pd.read_csv(Path(processed) / trial.split("_")[0] / emg["file"])
    x = np.degrees(table.crank_angle_rad.to_numpy())
    channels = compared_channels(emg)
    compared = [c for c in channels if c in set(comparison.channel)]
    context = [c for c in channels if c not in compared]
    if "delay_ms" in comparison:
        comparison = comparison[comparison.delay_ms == 0]  # one curve per simulation
    shift = EMG_DELAY_S / float(table.time_s.iloc[-1])
    cols = max(len(compared), len(context), 1)
    fig, axes = plt.subplots(2, cols, figsize=(4.2 * cols, 7.2), squeeze=False, sharex=True)
    data = []

    def envelope(ax, channel: str) -> None:
        m, sd = table[f"{channel}_mean"], table[f"{channel}_sd"]
        ax.fill_between(x, m - sd, m + sd, color="0.85", lw=0)
        ax.plot(x, m, color="k", lw=2, label=f"EMG {channel}, mean of {emg['cycles']} cycles (s.d.)")
        ax.plot(x, table[f"{channel}_cycle"], color="k", lw=0.8, ls=":", label="EMG, the simulated cycle")
        data.append(pd.DataFrame({"trial": trial, "curve": f"EMG {channel} mean", "crank_angle_deg": x,
                                  "value": m, "sd": sd}))

    for c, channel in enumerate(compared):
        ax = axes[0, c]
        envelope(ax, channel)
        later = delayed(table[f"{channel}_mean"].to_numpy(), shift)
        ax.plot(x, later, color="0.35", lw=1.2, ls="--",
                label=f"the EMG mean {1000 * EMG_DELAY_S:.0f} ms later (electromechanical delay)")
        data.append(pd.DataFrame({"trial": trial, "curve": f"EMG {channel} mean, {1000 * EMG_DELAY_S:.0f} ms later",
                                  "crank_angle_deg": x, "value": later, "sd": np.nan}))
        muscle = channels[channel]
        mine = comparison[(comparison.channel == channel) & (comparison.signal == "activation")]
        for sim_id, used in zip(mine.sim_id, mine.used):
            r = sims[sims.sim_id == sim_id].iloc[0]
            series = pd.read_csv(rows[sim_id]["series_file"])
            a = muscle_activation(series, rows[sim_id]["muscle_units"], muscle)
            s = series.time_s.to_numpy() / series.time_s.to_numpy()[-1]
            xa = np.interp(s, table.cycle_fraction.to_numpy(), x)
            if not used:  # an unused muscle's curve is noise about zero: not magnified by its peak
                continue
            ax.plot(xa, a / a.max(), color=SET_COST_COLOURS.get((r.muscles, r.cost), "0.5"),
                    ls=FIBRE_STYLES.get(r.fibres, "-"), lw=1.4, label=f"{r.muscles} {r.cost} {r.fibres}")
            data.append(pd.DataFrame({"trial": trial, "curve": f"{sim_id} {muscle}", "crank_angle_deg": xa,
                                      "value": a / a.max(), "sd": np.nan}))
        unused = [f"{r.muscles} {r.cost} {r.fibres}" for r in mine.itertuples() if not r.used]
        ax.set_title(f"{channel} against {muscle} (F0-weighted activation)" + (
            "\nunused (peak under 0.01): " + ",\n    ".join(unused) if unused else ""), fontsize=8, loc="left")
        ax.set_ylabel("each curve / its peak")
    for c, channel in enumerate(context):
        envelope(axes[1, c], channel)
        axes[1, c].set_title(f"{channel} ({channels[channel]}, not in the model)", fontsize=9, loc="left")
    handles = {}
    for ax in axes.flat:
        if not ax.has_data():
            ax.set_visible(False)
            continue
        ax.set_xticks(np.arange(0, 361, 90))
        ax.set_xlim(0, 360)
        ax.grid(alpha=0.3)
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label if not label.startswith("EMG ") or "simulated" in label else "EMG, mean over the cycles (s.d. grey)", h)
    fig.legend(list(handles.values()), list(handles), fontsize=7, frameon=False, loc="upper right",
               bbox_to_anchor=(0.995, 0.9))
    for ax in axes[1]:
        ax.set_xlabel("crank angle (deg; 0 = top dead centre)")
    left_out = "; ".join(f"{c} ({', '.join(v['reasons'])})" for c, v in emg.get("left_out", {}).items())
    fig.suptitle(f"{trial}: measured EMG envelopes and the predicted activations over the crank cycle "
                 "(each divided by its own peak; nothing fitted to the EMG)\nline colour: muscle set and "
                 "cost; solid: slow-fast, dashed: mixed-mixed" + (
                     f"\nleft out, carrying no muscle's signal: {left_out}" if left_out else ""), fontsize=9)
    fig.tight_layout(rect=(0, 0, 1 - 0.8 / cols if len(compared) >= cols else 1, 0.92 if left_out else 0.94))
    return save_figure(fig, pd.concat(data, ignore_index=True), out_dir, f"emg_{trial}")


def crank_fit_figure(trial: str, processed: Path, out_dir: Path) -> list[Path]:
    """`paper/figures/crank_fit_<trial>.png`: the foot markers' paths in the crank's plane (lab x
    forward, y up), the spindle computed from the crank angle, the stated crank's circle about the
    fitted centre, and the route's numbers."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pipelines.figures.style import save_figure
    meta = trial_meta(processed, trial)
    c = meta["crank_from_angle"]
    table = pd.read_csv(Path(processed) / trial.split("_")[0] / meta["crank_from_angle_file"])
    names = sorted({col.rsplit("_", 2)[0] for col in table.columns if col.endswith("_x_m")})
    fig, ax = plt.subplots(figsize=(6.2, 5.6))
    spindle = [n for n in names if n.upper() == n]  # the computed marker (upper case in the set)
    for n in names:
        x, y = 1000 * table[f"{n}_x_m"], 1000 * table[f"{n}_y_m"]
        if n in spindle:
            ax.plot(x, y, color="k", lw=1.6, label=f"{n}: computed from the crank angle")
        else:
            ax.plot(x, y, color="0.6", lw=0.6)
            ax.annotate(n, (x.iloc[0], y.iloc[0]), fontsize=7, color="0.4")
    cx, cy = 1000 * c["crank_centre_m"][0], 1000 * c["crank_centre_m"][1]
    a = np.linspace(0, 2 * np.pi, 361)
    L = 1000 * c["crank_length_m"]
    ax.plot(cx + L * np.sin(a), cy + L * np.cos(a), color="C3", ls="--", lw=1.2,
            label=f"the stated {L:.1f} mm crank about the fitted centre")
    ax.plot(cx, cy, "+", color="C3", ms=12, mew=2)
    ax.set_aspect("equal")
    ax.set_xlabel("lab x, forward (mm)")
    ax.set_ylabel("lab y, up (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False, loc="upper left")
    ax.set_title(f"{trial}: the spindle from the crank angle against the foot markers (grey)\n"
                 f"clocks {c['offset_s']:+.3f} s apart; spindle {1000 * c['fit_rms_m']:.1f} mm RMS off the "
                 f"circle; the foot's circle {1000 * c['foot_circle_radius_m']:.1f} mm", fontsize=8, loc="left")
    fig.tight_layout()
    return save_figure(fig, table, out_dir, f"crank_fit_{trial}")
