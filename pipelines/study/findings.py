"""The study's qualitative claims as tests on a table of results, and the fraction of each
robustness sweep in which each holds (the report's section "Which findings hold":
pipelines.report.robustness_section).

The claims are the abstract's (Lai, Biewener & Wakeling 2018, J. R. Soc. Interface 15:20180541): "a metabolically informed cost function
predicts favoured recruitment of slower muscle fibres for slower and isometric tasks versus
recruitment that favours faster muscles fibres for higher velocity contractions", and "a less
expensive metabolic cost for these muscle contractions regardless of speed", with the
introduction's premise that minimising activation favours the faster fibres, against the size
principle. Each test reads the slow/fast mean-activation ratio (Table 1's quantity; mean over
the cyclists of a condition), the plantarflexor's metabolic cost, and in the isometric ramp the
order in which the fibres reach RECRUITMENT_THRESHOLD (as the report's isometric finding).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

#: activation at which a fibre counts as recruited in the isometric ramp (the report's and
#: Figure 4's reading: which fibre's activation rises above it first)
RECRUITMENT_THRESHOLD = 0.05
#: the study's constraint on the metabolic share of J_phy (study 2.6: "greater than 70% for all
#: simulations"); a sweep value at which any simulation falls below it is outside the study
MIN_METABOLIC_SHARE = 0.7
SLOW_CONDITIONS = ("60rpm_13Nm", "60rpm_44Nm")
FASTEST_CONDITION = "140rpm_13Nm"
#: mean crank torque below which a condition is one of the study's 13-14 N m series
LOW_TORQUE_NM = 30.0


def recruitment_order(t: np.ndarray, slow: np.ndarray, fast: np.ndarray,
                      threshold: float = RECRUITMENT_THRESHOLD) -> str:
    """Which fibre's activation first exceeds `threshold`: "slow", "fast", "both" (the same
    node) or "neither"."""
    def onset(a):
        above = np.flatnonzero(np.asarray(a) > threshold)
        return t[above[0]] if len(above) else np.inf
    s, f = onset(slow), onset(fast)
    if not (np.isfinite(s) or np.isfinite(f)):
        return "neither"
    return "both" if s == f else ("slow" if s < f else "fast")


def _means(d: pd.DataFrame, cost: str, column: str = "ratio") -> pd.Series:
    g = d[(d.cost == cost) & (d.condition != "isometric") & (d.status == "optimal")]
    return g.groupby("condition")[column].mean()


def _slow_at_slow_speed(d):
    m = _means(d, "meta")
    return None if not set(SLOW_CONDITIONS) <= set(m.index) else bool((m[list(SLOW_CONDITIONS)] > 1).all())


def _fast_at_high_speed(d):
    m = _means(d, "meta")
    return None if FASTEST_CONDITION not in m.index else bool(m[FASTEST_CONDITION] < 1)


def _shift_with_cadence(d):
    g = d[(d.cost == "meta") & (d.condition != "isometric") & (d.status == "optimal") & (d.torque_nm < LOW_TORQUE_NM)]
    m = g.groupby("cadence_rpm").ratio.mean()
    return None if len(m) < 3 else bool(np.polyfit(m.index.to_numpy(float), m.to_numpy(float), 1)[0] < 0)


def _act_not_ordered(d):
    m = _means(d, "act")
    return None if len(m) < 2 else bool((m < 1).all())


def _meta_cheaper(d):
    a, m = _means(d, "act", "metabolic_cost"), _means(d, "meta", "metabolic_cost")
    both = a.index.intersection(m.index)
    return None if len(both) < 2 else bool((m[both] < a[both]).all())


def _isometric_order(cost: str, wanted: set[str]):
    def test(d):
        g = d[(d.cost == cost) & (d.condition == "isometric") & (d.status == "optimal")]
        return None if not len(g) else bool(g.first_recruited.isin(wanted).all())
    return test


@dataclass(frozen=True)
class Claim:
    name: str
    statement: str          # the claim, as the abstract (or introduction) makes it
    test: str               # the test, in one line
    holds: Callable[[pd.DataFrame], bool | None]   # None: the table cannot decide it
    task: str = "pedalling"  # the simulations it reads, whose metabolic shares must be admissible


CLAIMS = [
    Claim("slow_at_slow_speed", "metabolic cost: slow fibres favoured at slow speeds",
          "min-metabolic-activation, mean ratio > 1 at 60 rpm (13 and 44 N m)", _slow_at_slow_speed),
    Claim("fast_at_high_speed", "metabolic cost: fast fibres favoured at high speed",
          f"min-metabolic-activation, mean ratio < 1 at {FASTEST_CONDITION}", _fast_at_high_speed),
    Claim("shift_with_cadence", "metabolic cost: recruitment shifts toward fast fibres as cadence rises",
          "min-metabolic-activation, least-squares slope of the mean ratio against cadence (13-14 N m) < 0",
          _shift_with_cadence),
    Claim("act_not_ordered", "min-activation: no slow-first (size-principle) recruitment",
          "min-activation, mean ratio < 1 at every condition", _act_not_ordered),
    Claim("meta_cheaper", "metabolic cost: lower metabolic cost regardless of speed",
          "plantarflexor metabolic cost (J/kg/m, mean over cyclists) lower under min-metabolic-activation "
          "than under min-activation at every condition", _meta_cheaper),
    Claim("isometric_meta_slow_first", "metabolic cost: slow fibres recruited first in the isometric ramp",
          f"isometric, min-metabolic-activation: slow fibres pass activation {RECRUITMENT_THRESHOLD} first",
          _isometric_order("meta", {"slow"}), "isometric"),
    Claim("isometric_act_not_slow_first", "min-activation: slow fibres not recruited first in the isometric ramp",
          f"isometric, min-activation: fast fibres pass activation {RECRUITMENT_THRESHOLD} first, or both at once",
          _isometric_order("act", {"fast", "both"}), "isometric"),
]


def _task(d: pd.DataFrame, task: str) -> pd.DataFrame:
    return d[(d.condition == "isometric") == (task == "isometric")]


def admissible(d: pd.DataFrame, task: str = "pedalling") -> bool:
    """Every min-metabolic-activation simulation of the task ("pedalling" or "isometric") at a
    sweep point solved with a metabolic share of at least MIN_METABOLIC_SHARE (the study's
    constraint). A claim counts a point only where the simulations it reads are admissible."""
    meta = _task(d[d.cost == "meta"], task)
    return bool(len(meta)) and bool((meta.status == "optimal").all()) and bool(
        (meta.metabolic_share >= MIN_METABOLIC_SHARE).all())


def point_findings(table: pd.DataFrame) -> pd.DataFrame:
    """One row per sweep point (factor, value): is_default, admissible, the lowest metabolic
    share, and each claim's verdict (True, False, or None if the point's rows cannot decide it)."""
    rows = []
    for (factor, value), d in table.groupby(["factor", "value"], sort=False):
        r = {"factor": factor, "value": value, "is_default": bool(d.is_default.any()),
             "failed": int((d.status != "optimal").sum())}
        for task in ("pedalling", "isometric"):
            meta = _task(d[(d.cost == "meta") & (d.status == "optimal")], task)
            r[f"admissible_{task}"] = admissible(d, task)
            r[f"min_share_{task}"] = meta.metabolic_share.min() if len(meta) else np.nan
            r[f"failed_{task}"] = int((_task(d, task).status != "optimal").sum())
        for c in CLAIMS:
            r[c.name] = c.holds(d)
        rows.append(r)
    return pd.DataFrame(rows)


def sweep_fractions(points: pd.DataFrame, constrained: bool = True) -> pd.DataFrame:
    """Per claim and factor: in how many of the factor's admissible values (all values if not
    `constrained`) the claim holds, of those that can decide it ("k/n"; "-" if none can)."""
    out = []
    for c in CLAIMS:
        r = {"claim": c.statement}
        for factor, g in points.groupby("factor", sort=False):
            counted = g[g[f"admissible_{c.task}"]] if constrained else g
            verdicts = [v for v in counted[c.name]
                        if v is not None and not (isinstance(v, float) and np.isnan(v))]
            r[factor] = f"{sum(bool(v) for v in verdicts)}/{len(verdicts)}" if verdicts else "-"
        out.append(r)
    return pd.DataFrame(out)


def value_label(v) -> str:
    """One label per sweep value whatever its type on the way (50, 50.0 and "50" are one value)."""
    try:
        return f"{float(v):g}"
    except (TypeError, ValueError):
        return str(v)
