"""The tendon figure: what a compliant tendon changes, against cadence (the study's set,
slow-fast, mean over the cyclists at each 13-14 N m condition; 60 rpm / 44 N m as an open marker):
(a) the slow/fast activation ratio, (b) the plantarflexor fibres' peak shortening velocity, (c)
their velocity where the pedal force peaks, (d) the plantarflexor's metabolic cost. Rigid tendon
solid, compliant dashed; one colour per cost."""
from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
from matplotlib.ticker import FuncFormatter

from pipelines.figures.style import plt, save_figure

COST_NAMES = {"meta": "min-metabolic-activation", "act": "min-activation"}
COST_COLOURS = {"meta": "#E69F00", "act": "#56B4E9"}
TENDON_STYLE = {"rigid": "-", "compliant": "--"}
LOW_TORQUE_NM = 30.0
#: (column, title, log scale): ratios and costs span decades between the conditions
PANELS = (("ratio", "(a) slow / fast mean activation", True),
          ("peak_shortening_l0_s", "(b) peak fibre shortening velocity ($l_0$ s$^{-1}$; costs overlap)", False),
          ("velocity_at_peak_force_l0_s", "(c) fibre lengthening velocity at peak pedal force ($l_0$ s$^{-1}$)", False),
          ("metabolic_cost", "(d) plantarflexor metabolic cost (J kg$^{-1}$ m$^{-1}$)", True))


def _decade_label(y: float, _=None) -> str:
    """1, 2 and 5 times a power of ten, plainly; the other ticks unlabelled."""
    mantissa = y / 10 ** math.floor(math.log10(y)) if y > 0 else 0
    return f"{y:g}" if round(mantissa, 6) in (1.0, 2.0, 5.0) else ""


def tendon_figure(comparison: pd.DataFrame, out_dir: Path) -> list[Path]:
    d = comparison[(comparison.muscles == "study") & (comparison.fibres == "slow-fast")
                   & (comparison.task == "pedalling") & comparison.study_condition.astype(bool)
                   & (comparison.status == "optimal")]
    means = (d.groupby(["tendon", "cost", "cadence_rpm", "torque_nm"])[[p for p, _, _ in PANELS]]
             .mean().reset_index())
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), sharex=True)
    for ax, (column, title, log) in zip(axes.flat, PANELS):
        for (tendon, cost), g in means.groupby(["tendon", "cost"]):
            low = g[g.torque_nm < LOW_TORQUE_NM].sort_values("cadence_rpm")
            high = g[g.torque_nm >= LOW_TORQUE_NM]
            ax.plot(low.cadence_rpm, low[column], TENDON_STYLE[tendon], marker="o", color=COST_COLOURS[cost],
                    label=f"{COST_NAMES[cost]}, {tendon} tendon")
            ax.plot(high.cadence_rpm, high[column], "o" if tendon == "rigid" else "s", mfc="none",
                    color=COST_COLOURS[cost])
        if column == "ratio":
            ax.axhline(1.0, color="k", lw=0.8)
        if log:
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(FuncFormatter(_decade_label))
            ax.yaxis.set_minor_formatter(FuncFormatter(_decade_label))
        ax.set_title(title, fontsize=9)
    for ax in axes[1]:
        ax.set_xlabel("cadence (rpm); open markers 60 rpm / 44 N m")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return save_figure(fig, means, out_dir, "tendon")
