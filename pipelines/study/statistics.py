"""From simulation results to the study's numbers: the per-simulation table, Table 1 (slow/fast
mean-activation ratio) and its two-way repeated-measures ANOVA with post hoc paired t-tests."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.recordings.conditions import CONDITIONS
from pipelines.processing.processed import trial_meta

SIMULATION_COLUMNS = [
    "sim_id", "task", "cyclist", "cadence_rpm", "torque_nm", "fibres", "cost", "seed", "status",
    "ipopt_iterations", "build_s", "solve_s", "objective", "phy_share", "meta_share",
    "mean_act_pf1", "mean_act_pf2", "pf1_type", "pf2_type", "mean_act_df", "metabolic_cost",
    "metabolic_cost_units", "ankle_angle_rmse_deg", "ankle_angle_r2", "ankle_torque_rmse_nm",
    "ankle_torque_r2", "wall_s", "computed_on", "computed_utc", "message", "traceback",
    "study_condition", "ankle_support", "reserve_share", "s_meta", "s_act", "w_meta", "w_act",
    "meta_term", "act_term", "muscles", "trial"]
#: the units of a result written before muscle sets (the study's: model.defaults.STUDY_MUSCLES)
STUDY_UNITS = [{"unit": "pf1", "slot": "pf1", "F0_n": 1.0}, {"unit": "pf2", "slot": "pf2", "F0_n": 1.0},
               {"unit": "df", "slot": None, "F0_n": 1.0}]
CONDITION_ORDER = [c.label for c in CONDITIONS]


def _mean_over_cycle(t: np.ndarray, x: np.ndarray) -> float:
    return float(np.trapezoid(x, t) / (t[-1] - t[0]))


def _fit(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    rmse = float(np.sqrt(np.mean((a - b) ** 2)))
    r2 = float(np.corrcoef(a, b)[0, 1] ** 2) if np.std(a) > 0 and np.std(b) > 0 else float("nan")
    return rmse, r2


def simulation_row(r: dict, processed: Path) -> dict:
    """One row of simulations.csv from a result's scalars and time series."""
    # the trial's metadata only: a trial whose grid is damaged still gets its row (and its error)
    meta = trial_meta(processed, r["trial"])
    row = {"sim_id": r["sim_id"], "task": r["task"], "cyclist": meta["subject"],
           "cadence_rpm": meta.get("cadence_rpm", 0.0), "torque_nm": meta.get("torque_nm", 0.0),
           "fibres": r["fibres"], "cost": r["cost"], "seed": r.get("seed"), "status": r["status"],
           "ipopt_iterations": r.get("iterations"), "build_s": r.get("timings", {}).get("build_s"),
           "solve_s": r.get("timings", {}).get("solve_s"), "objective": r.get("objective"),
           "phy_share": r.get("shares", {}).get("phy_share"),
           "meta_share": r.get("shares", {}).get("meta_share"),
           "pf1_type": r.get("pf1_type"), "pf2_type": r.get("pf2_type"), "wall_s": r.get("wall_s"),
           "computed_on": r.get("computed_on"), "computed_utc": r.get("computed_utc"),
           "message": r.get("message", ""), "traceback": r.get("traceback", ""),
           "muscles": r.get("muscles", "study"), "trial": r["trial"],
           **_support(r, meta), **_constants(r)}
    if r["status"] != "optimal":
        return row
    # every term the model reported (model.reporting: the objective and its scalar named
    # Expressions, a user's own among them), after the columns above
    row |= {f"term_{k}": v for k, v in r.get("terms", {}).items()
            if isinstance(v, (int, float)) and k not in row}
    s = pd.read_csv(r["series_file"])
    t = s.time_s.to_numpy()
    units = r.get("muscle_units") or STUDY_UNITS
    mean = {u["unit"]: _mean_over_cycle(t, s[f"{u['unit']}_activation"].to_numpy()) for u in units}
    row |= {f"mean_act_{u}": v for u, v in mean.items()}
    row |= population_activations(units, mean)
    pf_rate = sum(s[f"{u['unit']}_metabolic_rate_w"].to_numpy() for u in units if u["slot"])
    energy = float(np.trapezoid(pf_rate, t))
    if meta["task"] == "isometric":
        row["metabolic_cost"], row["metabolic_cost_units"] = energy / meta["model_mass_kg"], "J/kg"
    else:
        row["metabolic_cost"] = energy / (meta["model_mass_kg"] * meta["pedal_distance_m"])
        row["metabolic_cost_units"] = "J/kg/m"
    rmse, r2 = _fit(s.ankle_angle_rad.to_numpy(), s.ankle_angle_exp_rad.to_numpy())
    row["ankle_angle_rmse_deg"], row["ankle_angle_r2"] = float(np.degrees(rmse)), r2
    row["ankle_torque_rmse_nm"], row["ankle_torque_r2"] = _fit(
        s.ankle_muscle_torque_nm.to_numpy(), s.ankle_torque_exp_nm.to_numpy())
    return row


def populations(units: list[dict] | None, value_of) -> dict:
    """Per fibre slot (pf1, pf2) and "df" (the muscles not split): the F0-weighted mean of
    `value_of(unit name)` over that population's units, i.e. the value of its force-weighted
    whole; with one unit (the study's muscles), that unit's own value. `units`: a result's
    "muscle_units" (None: the study's)."""
    groups: dict[str, list[dict]] = {}
    for u in units or STUDY_UNITS:
        groups.setdefault(u["slot"] or "df", []).append(u)
    return {g: (value_of(us[0]["unit"]) if len(us) == 1 else
                sum(u["F0_n"] * value_of(u["unit"]) for u in us) / sum(u["F0_n"] for u in us))
            for g, us in groups.items()}


def population_series(s: pd.DataFrame, units: list[dict] | None, quantity: str = "activation") -> dict[str, np.ndarray]:
    """A result's `quantity` series of each population (`populations`)."""
    return populations(units, lambda u: s[f"{u}_{quantity}"].to_numpy())


def population_activations(units: list[dict], mean: dict[str, float]) -> dict[str, float]:
    """mean_act_pf1, mean_act_pf2 and mean_act_df: each population's mean activation
    (`populations` of the units' mean activations)."""
    return {f"mean_act_{g}": v for g, v in populations(units, mean.__getitem__).items()}


def _constants(r: dict) -> dict:
    """The eq. 2.4 constants the simulation ran with (its job's settings) and its two unweighted
    terms there (model.ocp.add_cost_integrals; for either cost)."""
    # a min-activation run does not read them (model.cost_scaling.settings_for_cost): NaN there
    c = (r.get("settings") or {}).get("cost_constants", {}) if r.get("cost") != "act" else {}
    t = r.get("terms", {})
    return {k: c.get(k, np.nan) for k in ("s_meta", "s_act", "w_meta", "w_act")} | {
        k: t.get(k, np.nan) for k in ("meta_term", "act_term")}


def _support(r: dict, meta: dict) -> dict:
    """Is the trial one of the study's conditions (Table 1)? Which ankle support did the run use
    ("none", "reserve", "strength"), and the reserve's share of the net ankle torque."""
    from pipelines.recordings.conditions import CONDITIONS_BY_LABEL
    support = r.get("terms", {}).get("ankle_support", meta.get("ankle_support", "none"))
    share = r.get("terms", {}).get("reserve_share", 0.0 if support != "reserve" else np.nan)
    study = meta.get("study_condition", meta.get("trial") in CONDITIONS_BY_LABEL)
    return {"study_condition": bool(study and meta["task"] == "pedalling"), "ankle_support": support,
            "reserve_share": share}


def simulations_table(rows: list[dict], processed: Path) -> pd.DataFrame:
    df = pd.DataFrame([simulation_row(r, processed) for r in rows])
    for c in SIMULATION_COLUMNS:
        if c not in df:
            df[c] = np.nan
    df["condition"] = [f"{c:g}rpm_{t:g}Nm" if task != "isometric" else "isometric"
                       for c, t, task in zip(df.cadence_rpm, df.torque_nm, df.task)]
    # each unit's mean activation where a muscle set has more units than the study's
    per_unit = [c for c in df.columns if c.startswith("mean_act_") and c not in SIMULATION_COLUMNS]
    return df[SIMULATION_COLUMNS + ["condition"] + per_unit + [c for c in df.columns if c.startswith("term_")]]


def ratio_table(sims: pd.DataFrame) -> pd.DataFrame:
    """Per cyclist, condition and cost: slow / fast mean activation (slow-fast pedalling).

    Only the study's six conditions: other trials are reported apart. Which unit is slow is read from each row's pf1_type / pf2_type, not assumed; a slow-fast row
    whose units are not one slow and one fast is an error."""
    d = sims[(sims.task == "pedalling") & (sims.fibres == "slow-fast") & (sims.status == "optimal")
             & sims.study_condition.astype(bool)].copy()
    pf1_slow = (d.pf1_type == "slow") & (d.pf2_type == "fast")
    pf2_slow = (d.pf1_type == "fast") & (d.pf2_type == "slow")
    if not (pf1_slow | pf2_slow).all():
        bad = d.sim_id[~(pf1_slow | pf2_slow)].tolist()
        raise ValueError(f"{bad}: slow-fast simulations whose units are not one slow and one fast "
                         "(pf1_type, pf2_type); rerun them")
    d["ratio"] = slow_fast_ratio(d)
    return d[["cyclist", "condition", "cadence_rpm", "torque_nm", "cost", "ratio"]]


def slow_fast_ratio(d: pd.DataFrame) -> pd.Series:
    """Slow / fast mean activation of each row of a simulations table, which unit is slow read
    from pf1_type / pf2_type; NaN where a row's units are not one slow and one fast, or where it
    has no activations (it did not solve)."""
    pf1_slow = (d.pf1_type == "slow") & (d.pf2_type == "fast")
    pf2_slow = (d.pf1_type == "fast") & (d.pf2_type == "slow")
    slow = d.mean_act_pf1.where(pf1_slow, d.mean_act_pf2)
    fast = d.mean_act_pf2.where(pf1_slow, d.mean_act_pf1)
    ratio = slow / fast
    return ratio.where(pf1_slow | pf2_slow)


def table1(ratios: pd.DataFrame) -> pd.DataFrame:
    g = ratios.groupby(["cost", "condition"], sort=False)
    t = g.ratio.agg(ratio_mean="mean", ratio_sd="std", n="count").reset_index()
    t = t.merge(ratios.drop_duplicates("condition")[["condition", "cadence_rpm", "torque_nm"]], on="condition")
    t["order"] = t.condition.map(CONDITION_ORDER.index)
    return t.sort_values(["cost", "order"])[["cost", "cadence_rpm", "torque_nm", "ratio_mean", "ratio_sd", "n"]]


def anova_and_posthoc(ratios: pd.DataFrame, dv: str = "ratio") -> pd.DataFrame:
    """Two-way repeated-measures ANOVA (cost x condition, statsmodels AnovaRM), then paired
    t-tests (scipy): cost within each condition, and each pair of conditions within each cost;
    Holm-adjusted p-values alongside the raw ones."""
    # SciPy (in _paired_t) and statsmodels here, not at the top: a cached rerun needs neither
    from statsmodels.stats.anova import AnovaRM
    from statsmodels.stats.multitest import multipletests

    complete = ratios.groupby("cyclist").filter(lambda g: len(g) == ratios.cost.nunique() * ratios.condition.nunique())
    rows = []
    if complete.cyclist.nunique() >= 2:
        res = AnovaRM(complete, depvar=dv, subject="cyclist", within=["cost", "condition"]).fit()
        for effect, r in res.anova_table.iterrows():
            rows.append({"test": "rm_anova", "effect": effect, "statistic": r["F Value"],
                         "df": f"{r['Num DF']:g}, {r['Den DF']:g}", "p_value": r["Pr > F"]})
    wide = complete.pivot_table(index="cyclist", columns=["cost", "condition"], values=dv)
    posthoc = []
    conditions = [c for c in CONDITION_ORDER if c in complete.condition.unique()]
    costs = sorted(complete.cost.unique())
    if len(costs) == 2:
        for c in conditions:
            a, b = wide[(costs[0], c)], wide[(costs[1], c)]
            statistic, p_value = _paired_t(a, b)
            posthoc.append({"test": "paired_t", "effect": f"{costs[0]} vs {costs[1]} at {c}",
                            "statistic": statistic, "df": f"{len(a) - 1}", "p_value": p_value})
    for cost in costs:
        for c1, c2 in itertools.combinations(conditions, 2):
            statistic, p_value = _paired_t(wide[(cost, c1)], wide[(cost, c2)])
            posthoc.append({"test": "paired_t", "effect": f"{cost}: {c1} vs {c2}",
                            "statistic": statistic, "df": f"{len(wide) - 1}", "p_value": p_value})
    if posthoc:
        p = [r["p_value"] for r in posthoc]
        ok = [i for i, v in enumerate(p) if np.isfinite(v)]
        adj = np.full(len(p), np.nan)
        if ok:
            adj[ok] = multipletests([p[i] for i in ok], method="holm")[1]
        for r, a in zip(posthoc, adj):
            r["p_holm"] = a
    return pd.DataFrame(rows + posthoc)


def _paired_t(a: pd.Series, b: pd.Series) -> tuple[float, float]:
    """scipy's paired t-test of a against b: (t, p); NaN for both with fewer than two cyclists,
    where it is undefined (scipy would say so by dividing by zero)."""
    if len(a) < 2:
        return float("nan"), float("nan")
    from scipy import stats
    t = stats.ttest_rel(a, b)
    return t.statistic, t.pvalue


def markdown_table(df: pd.DataFrame, floatfmt: str = "{:.3g}") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(floatfmt.format(v) if isinstance(v, float) else str(v) for v in r) + " |")
    return "\n".join(lines) + "\n"
