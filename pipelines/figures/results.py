"""Figures 2, 5, 6 and 7 from the batch's results (simulations.csv and the time series)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from model.leg import forward_kinematics
from pipelines.figures.result_figures import STUDY_FIGURES
from pipelines.figures.style import combination_colour, fibre_colour, grouped_bars, plt, save_figure
from pipelines.processing.processed import load_trial
from pipelines.processing.calibration import SubjectModel
from pipelines.study.statistics import CONDITION_ORDER


def _series(sims: pd.DataFrame, rows: dict) -> dict[str, pd.DataFrame]:
    return {sid: pd.read_csv(rows[sid]["series_file"]) for sid in sims.sim_id}


def _crank_deg(processed: Path, trial: str) -> np.ndarray:
    tr = load_trial(processed / trial.split("_")[0] / f"{trial}.csv")
    return np.degrees(tr.grid.crank_angle_rad.to_numpy())


def _crank_deg_of(processed: Path, trials) -> dict[str, np.ndarray]:
    """Crank angles (deg) of each trial, each processed trial read once (a figure's simulations
    share trials: Figure 5 has 72 simulations of 18 trials)."""
    return {trial: _crank_deg(processed, trial) for trial in dict.fromkeys(trials)}


def _ok(sims, **kw):
    d = sims[sims.status == "optimal"]
    for k, v in kw.items():
        d = d[d[k] == v]
    return d


def fig2(sims: pd.DataFrame, rows: dict, processed: Path, out_dir: Path) -> list[Path]:
    """Experimental vs simulated ankle angle and net ankle torque, mean of the cyclists, per
    condition (slow-fast, min-metabolic-activation simulations)."""
    d = _ok(sims, task="pedalling", fibres="slow-fast", cost="meta")
    recs = []
    for _, r in d.iterrows():
        s = pd.read_csv(rows[r.sim_id]["series_file"])
        trial = rows[r.sim_id]["trial"]
        recs.append(pd.DataFrame({"condition": r.condition, "cyclist": r.cyclist,
                                  "crank_angle_deg": _crank_deg(processed, trial),
                                  "ankle_angle_exp_deg": 90 - np.degrees(s.ankle_angle_exp_rad),
                                  "ankle_angle_sim_deg": 90 - np.degrees(s.ankle_angle_rad),
                                  "ankle_torque_exp_nm": -s.ankle_torque_exp_nm,
                                  "ankle_torque_sim_nm": -s.ankle_muscle_torque_nm}))
    data = pd.concat(recs, ignore_index=True)
    conds = [c for c in CONDITION_ORDER if c in set(data.condition)]
    fig, axes = plt.subplots(2, len(conds), figsize=(3 * len(conds), 6), sharey="row", squeeze=False)
    for k, c in enumerate(conds):
        g = data[data.condition == c]
        node = g.groupby("cyclist").cumcount()
        m = g.groupby(node).mean(numeric_only=True)
        for row, (exp, sim, label) in enumerate((("ankle_angle_exp_deg", "ankle_angle_sim_deg", "ankle angle (deg)"),
                                                 ("ankle_torque_exp_nm", "ankle_torque_sim_nm", "plantarflexor torque (N m)"))):
            ax = axes[row, k]
            ax.plot(m.crank_angle_deg, m[exp], color="0.2", lw=2, label="experiment")
            ax.plot(m.crank_angle_deg, m[sim], color="#CC79A7", lw=1.5, ls="--", label="simulation")
            rmse = np.sqrt(np.mean((g[exp] - g[sim]) ** 2))
            r2 = np.corrcoef(g[exp], g[sim])[0, 1] ** 2
            ax.text(0.03, 0.04, f"r$^2$ {r2:.3f}\nRMSE {rmse:.2f}", transform=ax.transAxes, fontsize=7)
            ax.grid(alpha=0.3)
            ax.set_xticks([0, 180, 360])
            if k == 0:
                ax.set_ylabel(label)
        axes[0, k].set_title(c.replace("_", " / "), fontsize=9)
        axes[1, k].set_xlabel("crank angle (deg)")
    axes[0, 0].legend(fontsize=7, frameon=False)
    fig.suptitle("Figure 2. Experimental and simulated ankle angle (90 = neutral, > 90 plantarflexed) "
                 "and net ankle torque (plantarflexion positive); mean of three cyclists", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, data, out_dir, "fig2")


#: crank angles (deg) of Figure 5's leg pictograms
PICTOGRAM_ANGLES = (0, 90, 180, 270)


def _pictograms(ax_row, processed: Path, trial: str, angles=PICTOGRAM_ANGLES) -> None:
    tr = load_trial(processed / trial.split("_")[0] / f"{trial}.csv")
    sm = SubjectModel.from_json((processed / trial.split("_")[0] / tr.meta["model_file"]).read_text())
    q = tr.arrays()[0]
    theta = np.degrees(tr.grid.crank_angle_rad.to_numpy())
    for ax, a in zip(ax_row, angles):
        k = int(np.argmin(np.abs(theta - a)))
        p = forward_kinematics(q[k], sm.leg)
        pts = np.array([p.origin["thigh"][0], p.origin["shank"][0], p.origin["foot"][0], p.spindle[0]])
        centre = pts[-1] - tr.meta["crank_length_m"] * np.array([np.sin(np.radians(theta[k])), np.cos(np.radians(theta[k])), 0])
        ax.plot(pts[:, 0], pts[:, 1], "-o", color="0.3", ms=2, lw=1.5)
        ax.plot([centre[0], pts[-1, 0]], [centre[1], pts[-1, 1]], color="0.6", lw=1.5)
        circ = np.linspace(0, 2 * np.pi, 60)
        L = tr.meta["crank_length_m"]
        ax.plot(centre[0] + L * np.cos(circ), centre[1] + L * np.sin(circ), color="0.85", lw=0.8)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.set_title(f"{a} deg", fontsize=7)


def fig5(sims: pd.DataFrame, rows: dict, processed: Path, out_dir: Path) -> list[Path]:
    """Plantarflexor fibre activations over the crank cycle, mean +/- s.d. of the cyclists."""
    from pipelines.study.statistics import population_series
    d = _ok(sims, task="pedalling")
    d = d[d.condition.isin(CONDITION_ORDER)]
    recs = []
    crank = _crank_deg_of(processed, (rows[sid]["trial"] for sid in d.sim_id))
    for _, r in d.iterrows():
        s = pd.read_csv(rows[r.sim_id]["series_file"])
        th = crank[rows[r.sim_id]["trial"]]
        population = population_series(s, rows[r.sim_id].get("muscle_units"))
        for unit, ftype in (("pf1", r.pf1_type), ("pf2", r.pf2_type)):
            recs.append(pd.DataFrame({"condition": r.condition, "cyclist": r.cyclist, "cost": r.cost,
                                      "fibres": r.fibres, "unit": unit, "fibre_type": ftype,
                                      "crank_angle_deg": th, "activation": population[unit]}))
    data = pd.concat(recs, ignore_index=True)
    conds = [c for c in CONDITION_ORDER if c in set(data.condition)]
    fig = plt.figure(figsize=(9, 2.0 * len(conds) + 1.4))
    gs = fig.add_gridspec(len(conds) + 1, 8, height_ratios=[0.7] + [1] * len(conds))
    # the same four poses above each cost's column (the trial read once)
    _pictograms([fig.add_subplot(gs[0, i]) for i in range(8)], processed,
                d[(d.condition == conds[0])].iloc[0].trial, PICTOGRAM_ANGLES * 2)
    for k, c in enumerate(conds):
        for j, cost in enumerate(("meta", "act")):
            ax = fig.add_subplot(gs[k + 1, 4 * j:4 * j + 4])
            g = data[(data.condition == c) & (data.cost == cost)]
            for (fibres, unit), h in g.groupby(["fibres", "unit"], sort=False):
                node = h.groupby("cyclist").cumcount()
                mean, sd = h.groupby(node).activation.mean(), h.groupby(node).activation.std()
                x = h.groupby(node).crank_angle_deg.mean()
                col = fibre_colour(h.fibre_type.iloc[0])
                ls = "-" if fibres == "slow-fast" else (":" if unit == "pf1" else "--")
                ax.plot(x, mean, color=col, ls=ls, lw=1.6, label=f"{fibres}: {unit} ({h.fibre_type.iloc[0]})")
                ax.fill_between(x, mean - sd, mean + sd, color=col, alpha=0.12, lw=0)
            ax.set_ylabel(c.replace("_", " / "), fontsize=8)
            ax.grid(alpha=0.3)
            ax.set_xticks(np.arange(0, 361, 90))
            if k == 0:
                ax.set_title({"meta": "min-metabolic-activation", "act": "min-activation"}[cost], fontsize=9)
            if k == len(conds) - 1:
                ax.set_xlabel("crank angle (deg)")
            if k == 0 and j == 0:
                handles, labels = ax.get_legend_handles_labels()
    # one legend for all panels, below them, so that no curve is hidden behind it
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=7, frameon=False)
    fig.suptitle("Figure 5. Plantarflexor fibre activations (mean $\\pm$ s.d. of three cyclists); "
                 "leg pictograms from the model's kinematics", fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return save_figure(fig, data, out_dir, "fig5")


#: Hatch of the second unit where both units have one fibre type (mixed-mixed), and of the
#: min-activation bars in Figure 7, so that bars are told apart without colour too.
SECOND_HATCH = "//"
COST_NAMES = {"meta": "min-metabolic-activation", "act": "min-activation"}


def _hatch(ax, hatched: list[bool]) -> None:
    """Hatch the bars of the hue levels flagged in `hatched` (one BarContainer per level:
    pipelines.figures.style.grouped_bars)."""
    from matplotlib.container import BarContainer
    for container, h in zip([c for c in ax.containers if isinstance(c, BarContainer)], hatched):
        for bar in container.patches:
            bar.set_hatch(SECOND_HATCH if h else "")
            bar.set_edgecolor("white")


def _legend_below(fig, series: list[str], palette: dict[str, str], hatched: list[bool]) -> None:
    """One legend for the figure, below the panels, so that it hides no bar."""
    from matplotlib.patches import Patch
    handles = [Patch(facecolor=palette[s], edgecolor="white", hatch=SECOND_HATCH if h else "", label=s)
               for s, h in zip(series, hatched)]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))


def _activation_long(sims: pd.DataFrame) -> pd.DataFrame:
    """One row per simulation and plantarflexor unit: mean activation, with its series label."""
    d = _ok(sims)
    d = d[d.task != "sensitivity"]
    long = pd.concat([d.assign(unit=u, fibre_type=d[f"{u}_type"], activation=d[f"mean_act_{u}"])
                      for u in ("pf1", "pf2")], ignore_index=True)
    long["series"] = long.fibres + ": " + long.unit + " (" + long.fibre_type + ")"
    return long


def _condition_order(conditions) -> list[str]:
    present = set(conditions)
    return [c for c in CONDITION_ORDER if c in present] + (["isometric"] if "isometric" in present else [])


def fig6(sims: pd.DataFrame, rows: dict, processed: Path, out_dir: Path) -> list[Path]:
    """Mean plantarflexor fibre activation per condition, bars = mean over cyclists, error bars
    = s.d. over cyclists."""
    long = _activation_long(sims)
    conds = _condition_order(long.condition)
    series = [s for s in ("slow-fast: pf1 (slow)", "slow-fast: pf2 (fast)", "mixed-mixed: pf1 (mixed)",
                          "mixed-mixed: pf2 (mixed)") if s in set(long.series)]
    series += sorted(set(long.series) - set(series))
    palette = {s: fibre_colour(s.rsplit("(", 1)[1].rstrip(")")) for s in series}
    hatched = [s.startswith("mixed-mixed: pf2") for s in series]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    for ax, cost in zip(axes, ("meta", "act")):
        g = long[long.cost == cost]
        grouped_bars(ax, g, "condition", "activation", "series", conds, series, palette)
        _hatch(ax, hatched)
        ax.set_title(f"({'ab'[list(axes).index(ax)]}) {COST_NAMES[cost]}", loc="left", fontsize=10)
        ax.set_xticks(range(len(conds)))
        ax.set_xticklabels([c.replace("_", "\n") for c in conds], fontsize=8)
        ax.set_xlabel("")
    axes[0].set_ylabel("mean activation over the cycle / task")
    fig.suptitle("Figure 6. Mean plantarflexor fibre activation (bars: mean of cyclists; "
                 "error bars: s.d. over cyclists)", fontsize=10)
    _legend_below(fig, series, palette, hatched)
    table = (long.groupby(["cost", "fibres", "unit", "fibre_type", "condition"]).activation
             .agg(activation_mean="mean", activation_sd="std", n="count").reset_index())
    return save_figure(fig, table, out_dir, "fig6")


def fig7(sims: pd.DataFrame, rows: dict, processed: Path, out_dir: Path) -> list[Path]:
    """Total plantarflexor metabolic cost per condition (pedalling, J/kg/m) and of the isometric
    task (J/kg), by fibre combination and cost; error bars = s.d. over cyclists."""
    d = _ok(sims)
    d = d[d.task != "sensitivity"].copy()
    d["series"] = d.fibres + ", " + d.cost.map(COST_NAMES).fillna(d.cost)
    series = [f"{f}, {COST_NAMES[c]}" for f in ("slow-fast", "mixed-mixed") for c in ("meta", "act")]
    series = [s for s in series if s in set(d.series)] + sorted(set(d.series) - set(series))
    palette = {s: combination_colour(s.split(",")[0]) for s in series}
    hatched = [s.endswith(COST_NAMES["act"]) for s in series]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [6, 1.4]})
    ped, iso = d[d.task == "pedalling"], d[d.task == "isometric"]
    for ax, data, order in ((axes[0], ped, _condition_order(ped.condition)), (axes[1], iso, ["isometric"])):
        if not len(data):
            ax.set_axis_off()
            continue
        grouped_bars(ax, data, "condition", "metabolic_cost", "series", order, series, palette)
        _hatch(ax, hatched)
        ax.set_xlabel("")
        ax.set_xticks(range(len(order)))
        ax.set_xticklabels([c.replace("_", "\n") for c in order], fontsize=8)
    axes[0].set_ylabel("plantarflexor metabolic cost (J kg$^{-1}$ m$^{-1}$)")
    axes[1].set_ylabel("isometric (J kg$^{-1}$)")
    fig.suptitle("Figure 7. Total metabolic cost of the plantarflexor fibres (bars: mean of cyclists; "
                 "error bars: s.d. over cyclists)", fontsize=10)
    _legend_below(fig, series, palette, hatched)
    table = (d.groupby(["cost", "fibres", "condition", "metabolic_cost_units"]).metabolic_cost
             .agg(metabolic_cost_mean="mean", metabolic_cost_sd="std", n="count").reset_index())
    return save_figure(fig, table, out_dir, "fig7")


RESULT_FIGURES = {"fig2": fig2, "fig5": fig5, "fig6": fig6, "fig7": fig7}


#: conditions the robustness figure picks out (slowest and fastest at 13 N m), with their colours
ROBUSTNESS_CONDITIONS = {"60rpm_13Nm": "#E69F00", "140rpm_13Nm": "#56B4E9"}
ROBUSTNESS_COST_STYLE = {"meta": "-", "act": "--"}


def robustness_figure(table: pd.DataFrame, out_dir: Path) -> list[Path]:
    """One panel per factor of the robustness sweeps: slow/fast ratio (mean over cyclists,
    band = s.d.) against the factor's value for both costs (solid min-metabolic-activation,
    dashed min-activation), 60/13 and 140/13 in colour and the other conditions in grey, the
    default value marked by a dotted line, and ratio 1 (no preference) as a black line. Open
    markers: values outside the study's constraint (a metabolic share below 0.7 in pedalling)."""
    from pipelines.study.findings import point_findings, value_label
    d = table[(table.condition != "isometric") & (table.status == "optimal")].copy()
    d["value_label"] = [value_label(v) for v in d.value]
    factors = list(dict.fromkeys(table.factor))
    adm = point_findings(table)
    adm["value_label"] = [value_label(v) for v in adm.value]
    ncol = min(3, max(1, len(factors)))
    nrow = math.ceil(len(factors) / ncol) if factors else 1
    fig, axes = plt.subplots(nrow, ncol, figsize=(max(9.0, 4.2 * ncol), 3.4 * nrow + 1.2), squeeze=False)
    stats = (d.groupby(["factor", "value_label", "cost", "condition"]).ratio
             .agg(ratio_mean="mean", ratio_sd="std", n="count").reset_index())
    for ax, factor in zip(axes.ravel(), factors):
        g = stats[stats.factor == factor]
        labels = list(dict.fromkeys(value_label(v) for v in table[table.factor == factor].value))
        try:
            xs = {lab: float(lab) for lab in labels}
        except ValueError:
            xs = {lab: float(k) for k, lab in enumerate(labels)}
            ax.set_xticks(list(xs.values()))
            ax.set_xticklabels(labels, rotation=20, fontsize=7)
        ok = adm[adm.factor == factor].set_index("value_label").admissible_pedalling.to_dict()
        for (cost, cond), h in g.groupby(["cost", "condition"]):
            h = h.assign(x=h.value_label.map(xs)).sort_values("x")
            colour = ROBUSTNESS_CONDITIONS.get(cond, "0.75")
            picked = cond in ROBUSTNESS_CONDITIONS
            ax.plot(h.x, h.ratio_mean, ls=ROBUSTNESS_COST_STYLE.get(cost, ":"), color=colour,
                    lw=1.8 if picked else 0.8, zorder=3 if picked else 2,
                    label=f"{cond.replace('_', ' ')}, {COST_NAMES.get(cost, cost)}" if picked else None)
            if picked:
                ax.fill_between(h.x, h.ratio_mean - h.ratio_sd.fillna(0), h.ratio_mean + h.ratio_sd.fillna(0),
                                color=colour, alpha=0.15, lw=0)
                filled = [bool(ok.get(lab, False)) for lab in h.value_label]
                ax.scatter(h.x, h.ratio_mean, s=18, zorder=4, edgecolors=colour,
                           facecolors=[colour if f else "white" for f in filled])
        ax.axhline(1.0, color="black", lw=0.8)
        for v in table[(table.factor == factor) & table.is_default.astype(bool)].value.unique():
            ax.axvline(xs[value_label(v)], color="0.3", ls=":", lw=1)
        ax.set_yscale("log")
        from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_title(factor, loc="left", fontsize=10)
        ax.set_xlabel(factor)
        ax.set_ylabel("slow/fast mean activation")
    for ax in axes.ravel()[len(factors):]:
        ax.set_axis_off()
    handles, names = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle("Robustness: slow/fast mean-activation ratio against each factor (mean of the cyclists, band "
                 "s.d.; grey: the other conditions)\ndotted: the default; open markers: a metabolic share below "
                 "0.7 in some pedalling simulation (outside the study's constraint)", fontsize=9)
    fig.tight_layout(rect=(0, 0.1, 1, 0.93))
    return save_figure(fig, stats, out_dir, "robustness")


def draw_study_figures(study, processed: Path, out: Path,
                       names: tuple[str, ...] = STUDY_FIGURES) -> tuple[list[Path], dict]:
    """The study's result figures (pipelines.figures.result_figures.study_figures) drawn in this
    process, one after another."""
    sims, by_id = study.sims, study.rows
    figures, failed_figures = [], {}
    # the study's figures show its conditions; a batch without them (an OpenSim-route-only --raw)
    # has its trials in simulations.csv and the report's "A real cyclist" section instead
    study_figures = RESULT_FIGURES if sims.study_condition.astype(bool).any() else {}
    for name, make in study_figures.items():
        if name not in names:
            continue
        try:
            figures += make(sims, by_id, processed, out / "figures")
        except Exception as exc:  # a figure that cannot be drawn is reported, the rest go on
            failed_figures[name] = f"{type(exc).__name__}: {exc}"
    if "fig4" in names and (sims.task == "isometric").any():  # an OpenSim-route-only --raw has none
        try:
            from pipelines.figures.paper import fig4
            figures += fig4(out / "figures", processed, rows=by_id)
        except Exception as exc:
            failed_figures["fig4"] = f"{type(exc).__name__}: {exc}"
    try:  # trials outside the study's conditions (the real cyclist), reported apart
        from pipelines.figures.real_cyclist import real_cyclist_figure
        if "real_cyclist" in names:
            figures += real_cyclist_figure(sims, by_id, processed, out / "figures")
    except Exception as exc:
        failed_figures["real_cyclist"] = f"{type(exc).__name__}: {exc}"
    try:  # the predicted activations against a cyclist's measured EMG
        from pipelines.figures.emg_figure import emg_figures
        if "emg" in names:
            figures += emg_figures(study.emg, sims, by_id, processed, out / "figures")
    except Exception as exc:
        failed_figures["emg"] = f"{type(exc).__name__}: {exc}"
    return figures, failed_figures
