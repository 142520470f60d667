"""The study's figures: `python -m pipelines.figures fig1 fig3 [--out paper/figures]
[--processed data/processed]`.

Figure 1: force, mechanical power, metabolic rate and efficiency of the fibre types against
normalised fibre velocity, from the model's curves alone. Figure 3: plantarflexor fibre length
and velocity over the crank cycle, from the processed trials' muscle-tendon kinematics.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from model.curves import force_velocity
from model.defaults import FAST, MIXED, SLOW
from model.fibres import FibreType
from model.metabolics import efficiency, normalised_metabolic_rate, normalised_power
from pipelines.recordings.conditions import CONDITIONS
from pipelines.figures.style import fibre_colour, plt, save_figure
from pipelines.processing.processed import load_processed

DEFAULT_OUT = Path("paper/figures")
DEFAULT_PROCESSED = Path("data/processed")
#: Velocity range of Figure 1 (v/V0, shortening positive); a little lengthening is shown so
#: the smooth join at v = 0 is visible.
FIG1_V_RANGE = (-0.25, 1.0)
#: Lower limit of the power panel: lengthening power of a fully active fibre is large and
#: negative and would flatten the shortening curves, so that panel is clipped there.
FIG1_POWER_YMIN = -1.0
FIG1_POINTS = 301


def fig1_data(fibres: Sequence[FibreType] = (SLOW, MIXED, FAST)) -> pd.DataFrame:
    """Tidy table behind Figure 1, one row per fibre type and velocity."""
    v = np.linspace(*FIG1_V_RANGE, FIG1_POINTS)
    shortening = v > 0
    rows = []
    for f in fibres:
        eta = np.full_like(v, np.nan)
        eta[shortening] = efficiency(v[shortening], f)
        rows.append(pd.DataFrame({
            "fibre_type": f.name,
            "v_over_V0": v,
            "force_over_F0": force_velocity(v, f.k),
            "power_over_F0_l0_per_s": normalised_power(v, f),
            "metabolic_rate_over_F0_l0_per_s": normalised_metabolic_rate(v, f),
            "efficiency": eta,
        }))
    return pd.concat(rows, ignore_index=True)


def fig1(out_dir: Path = DEFAULT_OUT, processed: Path | None = None) -> list[Path]:
    data = fig1_data()
    panels = [
        ("force_over_F0", "(a) force, $F/F_0$"),
        ("power_over_F0_l0_per_s", "(b) mechanical power, $P/(F_0 l_0)$ (s$^{-1}$)"),
        ("metabolic_rate_over_F0_l0_per_s", "(c) metabolic rate, $\\dot E/(F_0 l_0)$ (s$^{-1}$)\nmixed = mean of slow and fast"),
        ("efficiency", "(d) mechanical efficiency, $P/\\dot E$"),
    ]
    fig, axes = plt.subplots(2, 2, figsize=(9, 7), sharex=True)
    for ax, (col, title) in zip(axes.flat, panels):
        for name, d in data.groupby("fibre_type", sort=False):
            ax.plot(d["v_over_V0"], d[col], color=fibre_colour(name), label=name, lw=2)
        ax.axvline(0, color="0.7", lw=0.8)
        ax.axhline(0, color="0.7", lw=0.8)
        ax.set_title(title, fontsize=10, loc="left")
        if col.startswith("power"):
            ax.set_ylim(bottom=FIG1_POWER_YMIN)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("fibre velocity $v/V_0$ (shortening positive)")
    axes[0, 0].legend(title="fibre type", frameon=False)
    fig.suptitle("Figure 1. Properties of the fibre types (fully active, at $l_0$)")
    fig.tight_layout()
    return save_figure(fig, data, out_dir, "fig1")


def fig3_data(processed: Path) -> pd.DataFrame:
    """Tidy table behind Figure 3: per cyclist, condition and grid node, the plantarflexor
    fibre's normalised length, velocity (m/s, lengthening positive) and v/V0 of each type."""
    rows = []
    for trial in load_processed(processed):
        if not trial.is_pedalling or not trial.meta.get("study_condition", True):
            continue  # the study's conditions (the real cyclist has its own figure)
        l, v, l0 = trial.plantarflexor_fibre()
        d = pd.DataFrame({"cyclist": trial.meta["subject"], "condition": trial.meta["trial"],
                          "cadence_rpm": trial.meta["cadence_rpm"],
                          "crank_angle_deg": np.degrees(trial.grid["crank_angle_rad"].to_numpy()),
                          "fibre_length_over_l0": l / l0, "fibre_velocity_m_s": v})
        for f in (SLOW, FAST):
            d[f"v_over_V0_{f.name}"] = v / (f.V0 * l0)
        rows.append(d)
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()


def fig3(out_dir: Path = DEFAULT_OUT, processed: Path | None = None) -> list[Path]:
    data = fig3_data(processed or DEFAULT_PROCESSED)
    if data.empty:  # no trial of the study's conditions (an OpenSim-route-only --raw)
        print("  figure 3 not drawn: no trial of the study's conditions")
        return []
    order = [c.label for c in CONDITIONS]
    conditions = sorted(set(data.condition), key=lambda c: order.index(c) if c in order else len(order))
    colours = dict(zip(conditions, plt.cm.viridis(np.linspace(0, 0.9, len(conditions)))))
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    panels = [(axes[0, 0], "fibre_length_over_l0", "(a) fibre length $l/l_0$"),
              (axes[1, 0], "fibre_velocity_m_s", "(a) fibre velocity (m s$^{-1}$)"),
              (axes[0, 1], "v_over_V0_fast", "(b) fast fibres, $v/V_0$"),
              (axes[1, 1], "v_over_V0_slow", "(b) slow fibres, $v/V_0$")]
    for ax, col, title in panels:
        for cond in conditions:
            g = data[data.condition == cond]
            # cyclists' cycles share the grid (node k at the same fraction of the cycle)
            node = g.groupby("cyclist").cumcount()
            mean = g.groupby(node)[col].mean()
            sd = g.groupby(node)[col].std()
            x = g.groupby(node)["crank_angle_deg"].mean()
            ax.plot(x, mean, color=colours[cond], lw=1.8, label=cond.replace("_", " / "),
                    ls="--" if cond.startswith("60rpm_44") else "-")
            ax.fill_between(x, mean - sd, mean + sd, color=colours[cond], alpha=0.12, lw=0)
        ax.axhline(0, color="0.7", lw=0.7)
        ax.set_title(title, loc="left", fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("crank angle (deg; 0 = top dead centre)")
        ax.set_xticks(np.arange(0, 361, 90))
    axes[0, 0].legend(fontsize=7, ncol=2, frameon=False)
    fig.suptitle("Figure 3. Plantarflexor fibre kinematics (mean $\\pm$ s.d. of three cyclists; "
                 "positive = lengthening)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, data, out_dir, "fig3")


def _isometric_trial(processed: Path) -> str:
    """The first processed trial (by path) that is not pedalling, found from the trials'
    metadata alone (reading every trial's grid cost more than the rest of Figure 4's data)."""
    from pipelines.processing.processed import trial_metas
    for csv, meta in trial_metas(processed):
        if meta.get("task") != "pedalling":
            return csv.stem
    raise FileNotFoundError(f"{processed}: no processed isometric trial; run python -m pipelines.processing")


class MissingResult(LookupError):
    """A figure needs a simulation the batch has not solved; names it and the command that does."""


def fig4_data(processed: Path, rows: dict | None) -> pd.DataFrame:
    """Isometric-task activations of the two plantarflexor fibres, both combinations and costs,
    read from the batch's results (`rows`, by sim_id: pipelines.study.run). A figure never
    solves: a missing result is a MissingResult that names the simulation and the command."""
    from model.defaults import FIBRE_COMBINATIONS
    from pipelines.study.statistics import population_series
    trial = _isometric_trial(processed)
    out = []
    for cost in ("meta", "act"):
        for combo, types in FIBRE_COMBINATIONS.items():
            # the batch's run of this trial, combination and cost, whatever its muscle set
            found = [r for r in (rows or {}).values() if (r.get("trial"), r.get("fibres"), r.get("cost")) ==
                     (trial, combo, cost) and r.get("status") == "optimal" and "scaling-reference" not in r["sim_id"]]
            if not found:
                raise MissingResult(
                    f"Figure 4 needs the simulation {trial}_{combo}_{cost}, which the batch's results do not "
                    f"hold solved; make it with `python -m pipelines.reproduce` (or `python -m pipelines.study "
                    f"--only isometric`)")
            series, units = pd.read_csv(found[0]["series_file"]), found[0].get("muscle_units")
            act, exc = population_series(series, units), population_series(series, units, "excitation")
            for k, f in enumerate(types):
                out.append(pd.DataFrame({"cost": cost, "fibres": combo, "unit": f"pf{k + 1}",
                                         "fibre_type": f.name, "time_s": series.time_s,
                                         "activation": act[f"pf{k + 1}"], "excitation": exc[f"pf{k + 1}"]}))
    return pd.concat(out, ignore_index=True)


def fig4(out_dir: Path = DEFAULT_OUT, processed: Path | None = None, rows: dict | None = None) -> list[Path]:
    data = fig4_data(processed or DEFAULT_PROCESSED, rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    titles = {"meta": "(a) min-metabolic-activation", "act": "(b) min-activation"}
    for ax, cost in zip(axes, ("meta", "act")):
        for (combo, unit), g in data[data.cost == cost].groupby(["fibres", "unit"], sort=False):
            ftype = g.fibre_type.iloc[0]
            ls = "-" if combo == "slow-fast" else (":" if unit == "pf1" else "--")
            ax.plot(g.time_s, g.activation, color=fibre_colour(ftype), ls=ls, lw=2,
                    label=f"{combo}: {unit} ({ftype})")
        ax.set_title(titles[cost], loc="left", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("activation")
    axes[0].legend(fontsize=8, frameon=False, loc="upper left")
    fig.suptitle("Figure 4. Plantarflexor fibre activations in the simulated isometric ramp", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, data, out_dir, "fig4")


#: the figures drawn without simulation results (fig4 reads the batch's: pipelines.figures.results)
FIGURES: dict[str, Callable[..., list[Path]]] = {"fig1": fig1, "fig3": fig3}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.figures", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("figures", nargs="*", default=list(FIGURES), choices=[*FIGURES, "virtual_lab"],
                    help="which figures (default: all of the paper's that need no simulation "
                    "results); virtual_lab: one lab cyclist's six conditions, from --raw and --truth")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    ap.add_argument("--processed", type=Path, default=DEFAULT_PROCESSED,
                    help="processed trials (figures 3 and later)")
    ap.add_argument("--raw", type=Path, default=Path("data/raw"), help="the virtual lab's recordings")
    ap.add_argument("--truth", type=Path, default=Path("data/truth"), help="the virtual lab's truth")
    args = ap.parse_args(argv)
    for name in args.figures:
        if name == "virtual_lab":
            from pipelines.figures.virtual_lab import virtual_lab_figure
            paths = virtual_lab_figure(args.raw, args.truth, args.out)
        else:
            paths = FIGURES[name](args.out, args.processed)
        for path in paths:
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
