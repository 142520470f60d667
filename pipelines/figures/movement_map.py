"""paper/figures/movement_map.png: the slow/fast ratio over the ankle's range and timing (one
colour map per cost and condition, mean over the cyclists, the ratio-1 contour drawn), the real
cyclists' measured range and phase and the submaximal literature's ranges marked; and the
ratio against the ankle range's cadence slope."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.colors import TwoSlopeNorm
from matplotlib.ticker import FormatStrFormatter

from pipelines.figures.style import plt, save_figure
from pipelines.study.movement_sweep import SUBMAXIMAL_RANGE_DEG

COSTS = {"act": "min-activation", "meta": "min-metabolic-activation"}


def movement_map_figure(table: pd.DataFrame, real_cyclists: list[dict], out_dir: Path) -> list[Path]:
    from pipelines.recordings.conditions import CONDITIONS
    order = [c.label for c in CONDITIONS]
    m = table[(table.sweep == "map") & (table.status == "optimal")]
    conditions = sorted(set(m.condition), key=lambda c: order.index(c) if c in order else len(order))
    slope = table[(table.sweep == "cadence_slope") & (table.status == "optimal")]
    ncol = len(conditions) + (1 if len(slope) else 0)
    fig, axes = plt.subplots(2, max(ncol, 1), figsize=(5.0 * max(ncol, 1), 9.0), squeeze=False,
                             layout="constrained")
    mean = m.groupby(["cost", "condition", "range_deg", "phase_deg"]).ratio.mean().reset_index()
    lr = np.log2(mean.ratio.clip(lower=1e-3))
    lim = max(1.0, float(np.nanmax(np.abs(lr)))) if len(lr) else 1.0
    norm = TwoSlopeNorm(vmin=-lim, vcenter=0.0, vmax=lim)
    image = None
    for row, (cost, title) in enumerate(COSTS.items()):
        for col, cond in enumerate(conditions):
            ax = axes[row, col]
            g = mean[(mean.cost == cost) & (mean.condition == cond)]
            if g.empty:
                ax.set_axis_off()
                continue
            grid = g.pivot(index="range_deg", columns="phase_deg", values="ratio")
            x, y = grid.columns.to_numpy(float), grid.index.to_numpy(float)
            z = np.log2(grid.to_numpy(float))
            image = ax.pcolormesh(x, y, z, cmap="RdBu_r", norm=norm, shading="nearest")
            if len(x) > 1 and len(y) > 1 and np.nanmin(z) < 0 < np.nanmax(z):
                ax.contour(x, y, z, levels=[0.0], colors="k", linewidths=1.5)
            for (i, r), (j, p) in ((a, b) for a in enumerate(y) for b in enumerate(x)):
                if np.isfinite(z[i, j]):
                    dark = abs(z[i, j]) > 0.6 * lim
                    ax.text(p, r, f"{2 ** z[i, j]:.2g}", ha="center", va="center", fontsize=7,
                            color="white" if dark else "black")
            ax.axhspan(*SUBMAXIMAL_RANGE_DEG, color="0.3", alpha=0.15, lw=0)
            for rc in real_cyclists:
                ax.plot(rc["phase_deg"], rc["range_deg"], marker="*", ms=13, color="gold", mec="k", zorder=5)
            ax.set_title(f"{title}, {cond.replace('rpm_', ' rpm / ').replace('Nm', ' N m')}", fontsize=9)
            ax.set_xlabel("ankle phase (deg of crank angle, later +)", fontsize=8)
            ax.set_ylabel("ankle range (deg)", fontsize=8)
            ax.grid(False)
        if len(slope):
            ax = axes[row, ncol - 1]
            s = slope[slope.cost == cost].groupby(["slope_deg", "condition"]).ratio.mean().reset_index()
            for cond, h in s.groupby("condition", sort=False):
                ax.plot(h.slope_deg, h.ratio, marker="o", label=cond.replace("rpm_", "/").replace("Nm", ""))
            ax.axhline(1.0, color="k", lw=0.8)
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(FormatStrFormatter("%.2g"))
            ax.yaxis.set_minor_formatter(FormatStrFormatter("%.2g"))
            ax.set_xlabel("ankle range slope (deg per 20 rpm above 60)", fontsize=8)
            ax.set_ylabel("slow / fast mean activation", fontsize=8)
            ax.set_title(f"{title}, every condition", fontsize=9)
            ax.legend(fontsize=7, frameon=False, ncol=2, title="rpm / N m", title_fontsize=7)
    if image is not None:
        bar = fig.colorbar(image, ax=axes[:, :len(conditions)].ravel().tolist(), shrink=0.5, location="bottom",
                           aspect=40)
        ticks = [t for t in (-4, -2, -1, 0, 1, 2, 4) if -lim <= t <= lim]
        bar.set_ticks(ticks)
        bar.set_ticklabels([f"{2 ** t:g}" for t in ticks])
        bar.set_label("slow / fast mean activation, mean over the cyclists (black line: 1)", fontsize=8)
    fig.suptitle("Where the findings appear: the ankle's range and timing (grey band: the submaximal "
                 "literature's ranges; star: the real cyclist's trial)", fontsize=10)
    data = m.groupby(["cost", "condition", "range_deg", "phase_deg"]).ratio.agg(
        ratio_mean="mean", ratio_sd="std", n="count").reset_index()
    return save_figure(fig, data, out_dir, "movement_map")

