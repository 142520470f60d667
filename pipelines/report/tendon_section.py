"""The report's section "What a compliant tendon changes", from the comparison's files
(pipelines.study.tendon_comparison: tendon_comparison.csv and the tables beside it)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.report.sweep_runs import runs_and_staleness
from pipelines.study.statistics import CONDITION_ORDER, markdown_table

COSTS = {"meta": "min-metabolic-activation", "act": "min-activation"}
#: a simulation whose largest |df_T| is within this fraction of the bound counts as reaching it
AT_BOUND = 0.999


def _fmt(x: float, digits: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{digits}g}"


def _by_condition(d: pd.DataFrame, column: str) -> pd.DataFrame:
    """Mean over the cyclists per condition (the study's order) and tendon."""
    t = d.groupby(["condition", "tendon"])[column].mean().unstack("tendon")
    return t.reindex([c for c in CONDITION_ORDER if c in t.index])


def _change(d: pd.DataFrame, column: str) -> tuple[float, float]:
    """The range over conditions of (compliant / rigid - 1) of a condition's mean, in %."""
    t = _by_condition(d, column)
    rel = 100 * (t.compliant / t.rigid - 1)
    return float(rel.min()), float(rel.max())


def _plain_words(ped: pd.DataFrame) -> list[str]:
    """What the study's discussion expected of a tendon, against what the runs give: the fibres'
    speeds at fast cadences, and the metabolic cost between the costs."""
    out = []
    for cost in ("meta", "act"):
        g = ped[ped.cost == cost]
        if not len(g):
            continue
        lo, hi = _change(g, "peak_shortening_l0_s")
        clo, chi = _change(g, "metabolic_cost")
        out.append(f"{COSTS[cost]}: the peak shortening velocity changes by {lo:+.0f} to {hi:+.0f} % and the "
                   f"plantarflexor's metabolic cost by {clo:+.0f} to {chi:+.0f} % with the compliant tendon")
    cheaper = []
    for tendon in ("rigid", "compliant"):
        m = _by_condition(ped[ped.cost == "meta"], "metabolic_cost")[tendon]
        a = _by_condition(ped[ped.cost == "act"], "metabolic_cost")[tendon]
        rel = 100 * (1 - m / a)
        if len(rel.dropna()):
            cheaper.append(f"{rel.min():.0f}-{rel.max():.0f} % with the {tendon} tendon")
    text = ("**Against the study's expectations** (that a tendon would let the fibres work at lower speeds, "
            "so the high fibre speeds at fast cadences might not be representative, and would change the "
            "metabolic cost little between the costs): " + "; ".join(out) + ".")
    if cheaper:
        text += (" The metabolic optimum's plantarflexor cost is below the min-activation optimum's by "
                 + " and ".join(cheaper) + ".")
    return [text, ""]


def _beyond_the_study(comparison: pd.DataFrame) -> list[str]:
    """The trials outside the study's design (the real cyclists), per muscle set, fibres and cost:
    the slow/fast ratio and the fibres' peak shortening velocity under each tendon."""
    d = comparison[(comparison.task == "pedalling") & ~comparison.study_condition.astype(bool)
                   & (comparison.status == "optimal")]
    if not len(d):
        return []
    rows = []
    for (trial, muscles, fibres, cost), g in d.groupby([d.cyclist + "_" + d.condition,
                                                       "muscles", "fibres", "cost"], sort=True):
        by = g.set_index("tendon")
        if not {"rigid", "compliant"} <= set(by.index):
            continue
        rows.append({"trial": trial, "muscles": muscles, "fibres": fibres, "cost": cost,
                     "slow/fast": f"{_fmt(by.ratio['rigid'])} -> {_fmt(by.ratio['compliant'])}",
                     "peak shortening (l0/s)": f"{_fmt(by.peak_shortening_l0_s['rigid'])} -> "
                                               f"{_fmt(by.peak_shortening_l0_s['compliant'])}",
                     "rate bound reached": "yes" if by.max_rate_over_bound["compliant"] >= AT_BOUND else "no"})
    if not rows:
        return []
    return ["The trials beyond the study's design (the real cyclists), rigid -> compliant:", "",
            markdown_table(pd.DataFrame(rows)), ""]


def tendon_section(csv: Path, runs_json: Path | None = None, processed: Path | None = None) -> list[str]:
    """The section from the comparison's files; with `processed`, it says so when they were
    computed from other code or other processed trials than these (tendon_runs.json's inputs)."""
    comparison = pd.read_csv(csv)
    results = csv.parent
    runs, stale = runs_and_staleness(runs_json, processed, "tendon",
                                      "pipelines.study.tendon_comparison")
    L = ["## What a compliant tendon changes", "", *stale]
    if not set(comparison.tendon) >= {"rigid", "compliant"}:
        return L + [f"{csv} holds only the {', '.join(sorted(set(comparison.tendon)))} tendon's runs.", ""]
    strain = runs.get("strain_at_F0")
    r = runs.get("runs", {})
    L += ["The study made every tendon rigid and named that its main limitation. Here the whole study "
          "(six conditions and the isometric ramp, three cyclists, both costs, both fibre combinations, "
          "the real cyclists with both muscle sets) was run again with a compliant tendon: every muscle "
          "has one tendon in series with all of its fibre-type units, with OpenSim's "
          "DeGrooteFregly2016Muscle force-length curve"
          + (f" at {100 * strain:g} % strain at F0" if strain else "")
          + " (`python -m pipelines.tendon`; docs/modelling-choices.md, \"The tendon\"). Each run applies the "
          "scaling rule from its own reference simulation (the declared s_meta where the rule gives it): s_meta "
          + ", ".join(f"{k} {_fmt(v.get('s_meta'), 6)} kg m/W" for k, v in r.items()) + ". "
          + "Simulations: " + "; ".join(f"{v.get('simulations')} with the {k} tendon, {v.get('failed')} not solved"
                                        for k, v in r.items()) + ".", ""]
    failed = comparison[comparison.status != "optimal"]
    if len(failed):
        L += ["Not solved: " + ", ".join(failed.tendon + " " + failed.sim_id) + ".", ""]
    claims_csv = results / "tendon_claims.csv"
    if claims_csv.is_file():
        claims = pd.read_csv(claims_csv)
        same = claims[claims.rigid == claims.compliant]
        changed = claims[claims.rigid != claims.compliant]
        L += ["The study's claims (the study's muscles, slow-fast, as \"Which findings hold\" tests them):", "",
              markdown_table(claims[["claim", "rigid", "compliant"]]), ""]
        L += ["**In plain words:** "
              + (("with a compliant tendon " + "; ".join(
                  f"\"{c.claim}\" {c.compliant} (rigid: {c.rigid})" for c in changed.itertuples()) + ". ")
                 if len(changed) else "no claim changes its verdict with a compliant tendon. ")
              + f"{len(same)} of {len(claims)} verdicts are the same under both tendons.", ""]
    t1_csv = results / "tendon_table1.csv"
    if t1_csv.is_file():
        t1 = pd.read_csv(t1_csv)
        cols = ["cost", "cadence_rpm", "torque_nm", "ratio_mean_rigid", "ratio_sd_rigid",
                "ratio_mean_compliant", "ratio_sd_compliant"]
        L += ["Table 1 under each tendon (slow/fast mean activation, mean and s.d. over the cyclists):", "",
              markdown_table(t1[[c for c in cols if c in t1]]), ""]
    d = comparison[(comparison.muscles == "study") & (comparison.fibres == "slow-fast")
                   & (comparison.status == "optimal")]
    ped = d[d.study_condition.astype(bool) & (d.task == "pedalling")]
    rows, slower = [], {}
    for cost in ("meta", "act"):
        g = ped[ped.cost == cost]
        if not len(g):
            continue
        t = {c: _by_condition(g, c) for c in ("peak_shortening_l0_s", "velocity_at_peak_force_l0_s",
                                             "metabolic_cost", "tendon_share")}
        peak = t["peak_shortening_l0_s"]
        slower[cost] = (int((peak.compliant < peak.rigid).sum()), len(peak))

        def pair(c, cond):
            return f"{_fmt(t[c].loc[cond, 'rigid'])} -> {_fmt(t[c].loc[cond, 'compliant'])}"

        for cond in peak.index:
            rows.append({"cost": cost, "condition": cond,
                         "peak shortening (l0/s)": pair("peak_shortening_l0_s", cond),
                         "velocity at peak force (l0/s)": pair("velocity_at_peak_force_l0_s", cond),
                         "pf metabolic cost (J/kg/m)": pair("metabolic_cost", cond),
                         "tendon share": _fmt(t["tendon_share"].loc[cond, "compliant"], 2)})
    if rows:
        L += ["gasmed_r's fibres, rigid -> compliant (mean over the cyclists; velocity lengthening positive, "
              "in the cyclist's scaled l0 per second, at the node of peak pedal force), the plantarflexor's "
              "metabolic cost, and the compliant tendon's share of the length changes in series with the "
              "fibres, sum |dl_T| / (sum |dl_T| + sum |d(l cos alpha)|) over the cycle:", "",
              markdown_table(pd.DataFrame(rows)), ""]
        text = "; ".join(f"under {COSTS[c]} the fibres' peak shortening velocity is lower with the compliant "
                         f"tendon at {k} of {n} conditions" for c, (k, n) in slower.items())
        L += [text[:1].upper() + text[1:] + ".", ""] + _plain_words(ped)
    iso = d[d.task == "isometric"]
    if len(iso):
        L += ["Isometric ramp, the fibre that passes activation 0.05 first: " + "; ".join(
            f"{t} tendon, {c}: {', '.join(sorted(set(g.first_recruited.dropna())))}"
            for (t, c), g in iso.groupby(["tendon", "cost"])) + ".", ""]
    L += _beyond_the_study(comparison)
    if "max_rate_over_bound" in comparison:
        bound = comparison[comparison.max_rate_over_bound >= AT_BOUND]
        L += [("The tendon force's rate reached its bound (model.ocp.TENDON_FORCE_RATE_BOUNDS) in "
               + ", ".join(sorted(set(bound.sim_id))) + ": there the optimum depends on that numerical "
               "bound, and those results are not a tendon's verdict.") if len(bound) else
              "No solution reached the bound on the tendon force's rate (model.ocp.TENDON_FORCE_RATE_BOUNDS).", ""]
    if (results.parent / "figures" / "tendon.png").is_file():
        L += ["![What a compliant tendon changes](figures/tendon.png)", ""]
    return L
