"""The knee figure: what each of the study's simplifications does to each EMG channel. One column a
compared channel; (top) Pearson's r of the predicted activation (circles) and excitation
(triangles) with the mean envelope, (bottom) the prediction's lag behind it (deg of crank,
positive: late), for each factorial variant (knee: actuator or muscles, tendon: rigid or
compliant; the leg's muscles, slow-fast); colour the cost, filled without the electromechanical
delay, open with it. A muscle the optimum leaves unused is not drawn."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.figures.style import plt, save_figure
from pipelines.figures.tendon_figure import COST_COLOURS, COST_NAMES

#: the factorial's variants in the order drawn (pipelines.study.knee_comparison.variants)
VARIANT_ORDER = ("actuator-rigid", "actuator-compliant", "muscles", "muscles-compliant")
VARIANT_LABELS = {"actuator-rigid": "actuator\nrigid", "actuator-compliant": "actuator\ncompliant",
                  "muscles": "muscles\nrigid", "muscles-compliant": "muscles\ncompliant"}
SIGNAL_MARKERS = {"activation": "o", "excitation": "^"}


def knee_figure(factorial: pd.DataFrame, out_dir: Path) -> list[Path]:
    """The figure's files (PNG, PDF, CSV); none when no cyclist has EMG."""
    if factorial.empty:
        return []
    d = factorial[(factorial.fibres == "slow-fast") & factorial.used.astype(bool)]
    channels = list(dict.fromkeys(factorial.channel))
    delays = sorted(d.delay_ms.unique())
    fig, axes = plt.subplots(2, len(channels), figsize=(2.3 * len(channels) + 1, 5.5), sharex=True, sharey="row",
                             squeeze=False)
    x = {v: k for k, v in enumerate(VARIANT_ORDER)}
    offsets = np.linspace(-0.27, 0.27, 2 * len(delays) * len(SIGNAL_MARKERS))
    for c, channel in enumerate(channels):
        g = d[d.channel == channel]
        for k, ((cost, delay, signal), h) in enumerate(g.groupby(["cost", "delay_ms", "signal"])):
            xs = [x[v] + offsets[k % len(offsets)] for v in h.variant]
            filled = delay == delays[0]
            style = dict(marker=SIGNAL_MARKERS[signal], color=COST_COLOURS[cost], ls="none", ms=5,
                         mfc=COST_COLOURS[cost] if filled else "none")
            axes[0, c].plot(xs, h.r_mean, **style)
            axes[1, c].plot(xs, h.lag_deg, **style)
        axes[0, c].set_title(f"{channel} ({factorial[factorial.channel == channel].muscle.iloc[0]})", fontsize=9)
        axes[1, c].set_xticks(range(len(VARIANT_ORDER)), [VARIANT_LABELS[v] for v in VARIANT_ORDER], fontsize=7)
        axes[0, c].axhline(0.0, color="k", lw=0.6)
        axes[1, c].axhline(0.0, color="k", lw=0.6)
    axes[0, 0].set_ylabel("r with the mean envelope")
    axes[1, 0].set_ylabel("lag of the prediction (deg)")
    handles = [plt.Line2D([], [], color=COST_COLOURS[c], marker="s", ls="none", label=COST_NAMES[c]) for c in COST_NAMES]
    handles += [plt.Line2D([], [], color="grey", marker=m, ls="none", label=s) for s, m in SIGNAL_MARKERS.items()]
    handles += [plt.Line2D([], [], color="k", marker="s", ls="none", mfc=f, label=lab)
                for f, lab in (("k", "no delay"), ("none", f"{delays[-1]:g} ms delay"))]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    columns = ["variant", "knee", "tendon", "cost", "fibres", "signal", "delay_ms", "channel", "muscle",
               "r_mean", "lag_deg", "predicted_peak_deg", "emg_mean_peak_deg"]
    return save_figure(fig, d[columns], out_dir, "knee_emg")
