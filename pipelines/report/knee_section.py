"""The report's section "The knee driven by its muscles", from the comparison's files
(pipelines.study.knee_comparison: knee_simulations.csv and the files beside it)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from model.defaults import KNEE_RESERVE
from pipelines.report.sweep_runs import runs_and_staleness
from pipelines.study.statistics import CONDITION_ORDER, markdown_table

COSTS = {"meta": "min-metabolic-activation", "act": "min-activation"}
#: the factorial's reference, the study's simplifications all kept: its knee actuator, rigid tendon
#: and no delay between EMG and force
REFERENCE = ("actuator-rigid", 0.0)
#: each simplification undone alone, and all three, against REFERENCE: (label, variant, delay)
CHANGES = (("knee muscles", "muscles", False), ("compliant tendon", "actuator-compliant", False),
           ("delay", "actuator-rigid", True), ("all three", "muscles-compliant", True))
#: the goal the comparison is measured against (not a test, and nothing is tuned to reach it):
#: r with the mean envelope and the distance of the predicted peak from the envelope's
GOAL_R, GOAL_PEAK_DEG = 0.6, 20.0
GOAL_CHANNELS = ("GasM", "SOL", "VL")
#: the knee reserve's share of the net knee torque it may give (the issue's bar for "the muscles
#: drive the knee")
KNEE_RESERVE_BAR = 0.05


def _fmt(x, digits: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{digits}g}"


def _peak_distance(a: pd.Series, b: pd.Series) -> pd.Series:
    """Circular distance of two crank angles, deg (0-180)."""
    d = (a - b) % 360.0
    return np.minimum(d, 360.0 - d)


def _reserve_lines(sims: pd.DataFrame) -> list[str]:
    d = sims[(sims.leg == "muscles") & (sims.status == "optimal")]
    if not len(d):
        return []
    worst = d.loc[d.knee_reserve_share.idxmax()]
    over = d[d.knee_reserve_share > KNEE_RESERVE_BAR]
    groups = d.groupby(np.where(d.study_condition.astype(bool) | (d.task == "isometric"), "the cohort", d.cyclist))
    text = "; ".join(f"{k}: {100 * g.knee_reserve_share.median():.1f} % median, {100 * g.knee_reserve_share.max():.1f} % "
                     "at most" for k, g in groups)
    by_cost = "; ".join(f"{COSTS[c]} {100 * g.knee_reserve_share.max():.1f} % at most"
                        for c, g in d.groupby("cost"))
    return [f"**The knee reserve's share** of the net knee torque (int |tau_res| dt / int |tau_net| dt) in the leg "
            f"driven by its muscles: {text}; by cost, {by_cost}. The largest is {worst.sim_id} "
            f"({100 * worst.knee_reserve_share:.1f} %). "
            + (f"{len(over)} of {len(d)} simulations exceed {100 * KNEE_RESERVE_BAR:g} %: "
               + ", ".join(over.sim_id) + "." if len(over) else
               f"None of the {len(d)} simulations exceeds {100 * KNEE_RESERVE_BAR:g} %."), ""]


def _question_lines(t1: pd.DataFrame, sims: pd.DataFrame) -> list[str]:
    """Table 1 in both legs, and the study's question in plain words: does the metabolic cost still
    recruit slow fibres first, and how does the ratio change with cadence."""
    cols = ["cost", "cadence_rpm", "torque_nm", "ratio_mean_study", "ratio_sd_study", "ratio_mean_muscles",
            "ratio_sd_muscles"]
    L = ["Table 1 in the study's leg and in the leg driven by its muscles (slow/fast mean activation of the "
         "plantarflexors, mean and s.d. over the cyclists; in the leg, the triceps surae's F0-weighted fibre "
         "populations):", "", markdown_table(t1[[c for c in cols if c in t1]]), ""]
    words = []
    for leg, col in (("study's leg", "ratio_mean_study"), ("leg driven by its muscles", "ratio_mean_muscles")):
        for cost in ("meta", "act"):
            g = t1[(t1.cost == cost) & (t1.torque_nm < 30)].sort_values("cadence_rpm")
            if col not in g or not len(g):
                continue
            above = int((t1[t1.cost == cost][col] > 1).sum())
            words.append(f"in the {leg} under {COSTS[cost]} the ratio is above 1 in {above} of "
                         f"{int((t1.cost == cost).sum())} conditions and goes from {_fmt(g[col].iloc[0])} at "
                         f"{g.cadence_rpm.iloc[0]:g} rpm to {_fmt(g[col].iloc[-1])} at {g.cadence_rpm.iloc[-1]:g} rpm")
    iso = sims[(sims.task == "isometric") & (sims.fibres == "slow-fast") & (sims.status == "optimal")]
    first = "; ".join(f"{leg}, {COSTS[c]}: {', '.join(sorted(set(g.first_recruited.dropna())))}"
                      for (leg, c), g in iso.groupby(["leg", "cost"]))
    L += ["**In plain words:** " + "; ".join(words) + "." if words else "", ""]
    if first:
        L += [f"Isometric ramp, the fibres that pass activation 0.05 first: {first}.", ""]
    ped = sims[(sims.task == "pedalling") & sims.study_condition.astype(bool) & (sims.status == "optimal")
               & (sims.fibres == "slow-fast")]
    if "velocity_at_peak_force_l0_s" in ped and len(ped):
        v = ped.groupby(["condition", "leg", "cost"]).velocity_at_peak_force_l0_s.mean().unstack(["leg", "cost"])
        v = v.reindex([c for c in CONDITION_ORDER if c in v.index])
        v.columns = [f"{leg} {cost}" for leg, cost in v.columns]
        L += ["gasmed_r's fibre velocity at the node of peak pedal force (l0/s, lengthening positive, mean over "
              "the cyclists, slow-fast):", "", markdown_table(v.reset_index().round(3)), ""]
    return L


#: the factorial's variants in the order the table lists them
VARIANT_ORDER = ("actuator-rigid", "actuator-compliant", "muscles", "muscles-compliant")
#: a flat curve's share of the cycle's area in one quadrant
FLAT_SHARE = 0.25


def _beyond_the_study(sims: pd.DataFrame) -> list[str]:
    """The real cyclists (trials beyond the study's design, with or without EMG) in both legs: the
    slow/fast ratio (slow-fast) and, in the leg driven by its muscles, the knee reserve's share."""
    d = sims[(sims.task == "pedalling") & ~sims.study_condition.astype(bool) & (sims.status == "optimal")
             & (sims.fibres == "slow-fast")]
    if not len(d):
        return []
    rows = []
    for (cyclist, cost), g in d.groupby(["cyclist", "cost"]):
        study = g[(g.leg == "study") & (g.muscles == "study")]
        leg = g[g.leg == "muscles"]
        if not (len(study) and len(leg)):
            continue
        rows.append({"cyclist": cyclist, "cost": cost, "slow/fast, study's leg": _fmt(study.ratio.iloc[0]),
                     "slow/fast, knee's muscles": _fmt(leg.ratio.iloc[0]),
                     "knee reserve share": f"{100 * leg.knee_reserve_share.iloc[0]:.1f} %",
                     "ankle support": leg.ankle_support.iloc[0]})
    return ["The real cyclists (their own cadence and load, outside Table 1), in both legs:", "",
            markdown_table(pd.DataFrame(rows)), ""] if rows else []


def _factorial_table(f: pd.DataFrame) -> list[str]:
    d = f[(f.fibres == "slow-fast") & (f.signal == "activation")].copy()
    d["order"] = d.variant.map({v: k for k, v in enumerate(VARIANT_ORDER)})
    d = d.sort_values(["channel", "order", "delay_ms"], kind="stable")
    rows = []
    for (channel, variant, delay), g in d.groupby(["channel", "variant", "delay_ms"], sort=False):
        row = {"channel": channel, "variant": variant, "delay (ms)": f"{delay:g}"}
        for cost in ("act", "meta"):
            c = g[g.cost == cost]
            if not len(c):
                continue
            c = c.iloc[0]
            row[f"{cost}: r, lag, peak (deg)"] = (f"{_fmt(c.r_mean, 2)}, {c.lag_deg:+.0f}, {c.predicted_peak_deg:.0f}"
                                                  if c.used else "unused")
        row["EMG peak (deg)"] = f"{g.emg_mean_peak_deg.iloc[0]:.0f}"
        row["EMG late-upstroke share"] = _fmt(g.emg_mean_late_upstroke_share.iloc[0], 2)
        rows.append(row)
    return ["Every modelled channel in every variant (the leg's muscles, slow-fast, the predicted activation "
            "against the mean envelope; r, the prediction's lag behind the envelope, and its peak; the "
            "envelope shifted later by the delay where one is given):", "", markdown_table(pd.DataFrame(rows)), ""]


def _explained_lines(f: pd.DataFrame) -> list[str]:
    """Which simplification explains how much of each channel's lag and of the late-upstroke
    activity: each change alone and all three against the reference."""
    d = f[(f.fibres == "slow-fast") & (f.signal == "activation") & f.used.astype(bool)]
    key = d.set_index(["channel", "cost", "variant", "delay_ms"])
    delays = sorted(d.delay_ms.unique())
    out = []
    for (channel, cost), g in d.groupby(["channel", "cost"], sort=False):
        ref = (channel, cost, REFERENCE[0], delays[0])
        if ref not in key.index:
            out.append(f"- {channel}, {COSTS[cost]}: unused in the reference (the study's actuator leaves this "
                       "muscle nothing to do).")
            continue
        base = key.loc[ref]
        parts = []
        for label, variant, delayed in CHANGES:
            k = (channel, cost, variant, delays[-1] if delayed else delays[0])
            if k in key.index:
                x = key.loc[k]
                parts.append(f"{label} {x.lag_deg - base.lag_deg:+.0f} deg (r {_fmt(base.r_mean, 2)} -> "
                             f"{_fmt(x.r_mean, 2)}; late-upstroke share {_fmt(x.predicted_late_upstroke_share, 2)})")
        out.append(f"- {channel}, {COSTS[cost]}: lag {base.lag_deg:+.0f} deg in the reference (late-upstroke share "
                   f"{_fmt(base.predicted_late_upstroke_share, 2)} against the envelope's "
                   f"{_fmt(base.emg_mean_late_upstroke_share, 2)}); " + "; ".join(parts) + ".")
    for channel, g in d[d.delay_ms == delays[0]].groupby("channel", sort=False):
        emg = g.emg_mean_late_upstroke_share.iloc[0]
        if emg > FLAT_SHARE:
            best = g.loc[g.predicted_late_upstroke_share.idxmax()]
            share = best.predicted_late_upstroke_share
            verdict = ("no variant comes near it" if share < 0.5 * emg else
                       "a variant predicts as much" if share >= emg else "a variant predicts part of it")
            out.append(f"- {channel}'s envelope puts {_fmt(emg, 2)} of its area in the late upstroke (a flat curve "
                       f"{FLAT_SHARE:g}); the most any variant predicts there is {_fmt(share, 2)} ({best.variant}, "
                       f"{COSTS[best.cost]}): {verdict}.")
    return ["**Which simplification explains how much** (the change of the lag from the reference, the "
            "study's actuator, rigid tendon and no delay, by each change alone and by all three; the share of the "
            "curve's area above its minimum in the late upstroke, 270-360 deg, where the envelope of a burst there "
            "is well above the 0.25 of a flat curve):", "", *out, ""]


def _goal_lines(f: pd.DataFrame) -> list[str]:
    d = f[(f.signal == "activation") & f.used.astype(bool) & f.channel.isin(GOAL_CHANNELS)].copy()
    d["peak_off_deg"] = _peak_distance(d.predicted_peak_deg, d.emg_mean_peak_deg)
    met = d[(d.r_mean >= GOAL_R) & (d.peak_off_deg <= GOAL_PEAK_DEG)]
    lines = []
    for keys, g in d.groupby(["variant", "delay_ms", "cost", "fibres"]):
        ok = set(met.merge(g[["sim_id", "channel", "delay_ms"]]).channel)
        if ok >= set(GOAL_CHANNELS):
            lines.append(f"{keys[0]}, {keys[1]:g} ms, {COSTS[keys[2]]}, {keys[3]}")
    misses = []
    for channel in GOAL_CHANNELS:
        g = d[d.channel == channel]
        if not len(g):
            misses.append(f"{channel}: not modelled or unused in every variant")
            continue
        best = g.loc[g.r_mean.idxmax()]
        misses.append(f"{channel}: best r {_fmt(best.r_mean, 2)} ({best.variant}, {best.delay_ms:g} ms, {best.cost}), "
                      f"its peak {best.peak_off_deg:.0f} deg from the envelope's; "
                      f"{len(met[met.channel == channel])} of {len(g)} predictions meet both")
    return [f"**Against the goal** (GasM, SOL and VL each with r >= {GOAL_R:g} and a peak within {GOAL_PEAK_DEG:g} "
            "deg of the envelope's, in one variant whose every constant has a source or a stated reason; not a "
            "test, and nothing is tuned toward it): "
            + ("met by " + "; ".join(lines) + ". " if lines else "no variant meets it for all three. ")
            + "; ".join(misses) + ".", ""]


def knee_section(csv: Path, runs_json: Path | None = None, processed: Path | None = None) -> list[str]:
    """The section from the comparison's files; with `processed`, it says so when they were
    computed from other code or other processed trials than these (knee_runs.json's inputs)."""
    sims = pd.read_csv(csv)
    results = csv.parent
    runs, stale = runs_and_staleness(runs_json, processed, "knee",
                                      "pipelines.study.knee_comparison")
    L = ["## The knee driven by its muscles", "", *stale]
    r = runs.get("runs", {})
    L += ["The study's knee is an ideal actuator at no cost, and its Discussion names the lack of synergists and "
          "antagonists at the ankle and knee as what restricted its comparisons with EMG. Here the reference "
          "model's knee muscles drive the knee (the vasti, rectus femoris and the hamstrings, one mixed unit each, "
          "their paths fitted over the hip's and knee's angles; the triceps surae split into fibre-type units; the "
          f"ideal actuator kept as a reserve penalised in the ankle's form, {KNEE_RESERVE.optimal_torque:g} N m "
          "optimal torque: docs/modelling-choices.md says why; `python -m pipelines.knee`). Runs: "
          + "; ".join(f"{k} ({v.get('knee')} knee, {v.get('tendon')} tendon, {v.get('muscles')} muscles): "
                      f"{v.get('simulations')} simulations, {v.get('failed')} not solved, s_meta "
                      f"{_fmt(v.get('s_meta'), 6)} kg m/W" for k, v in r.items()) + ".", ""]
    failed = sims[sims.status != "optimal"]
    if len(failed):
        L += ["Not solved: " + ", ".join(failed.leg + " " + failed.sim_id) + ".", ""]
    L += _reserve_lines(sims)
    t1_csv = results / "knee_table1.csv"
    if t1_csv.is_file():
        L += _question_lines(pd.read_csv(t1_csv), sims)
    L += _beyond_the_study(sims)
    f_csv = results / "knee_factorial.csv"
    if f_csv.is_file() and f_csv.stat().st_size > 1:
        f = pd.read_csv(f_csv)
        L += [f"The factorial on the cyclists with EMG ({', '.join(runs.get('emg_cyclists', []))}): knee (actuator, "
              "muscles) x tendon (rigid, compliant) x delay between EMG and force (none, and the cited one: "
              "docs/modelling-choices.md), both costs, both fibre combinations, the leg's muscles in every "
              "variant (with the actuator, the knee muscles have nothing to do). The CSV has the excitations "
              "and the mixed-mixed fibres too.", ""]
        L += _factorial_table(f) + _explained_lines(f) + _goal_lines(f)
    if (results.parent / "figures" / "knee_emg.png").is_file():
        L += ["![What each simplification does to each EMG channel](figures/knee_emg.png)", ""]
    return L
