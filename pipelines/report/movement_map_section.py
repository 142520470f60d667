"""The report's section "Where the findings appear": the movement map's cells (pipelines.study.movement_sweep)
read for the study's findings, from movement_map.csv and its runs."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.study.movement_sweep import SUBMAXIMAL_RANGE_DEG


def _cells(table: pd.DataFrame) -> pd.DataFrame:
    """Per (range, phase) cell of the map: the mean ratio over the cyclists of each cost and
    condition, as columns act_60rpm_13Nm, meta_140rpm_13Nm, ..."""
    m = table[(table.sweep == "map") & (table.status == "optimal")]
    g = m.groupby(["range_deg", "phase_deg", "cost", "condition"]).ratio.mean().reset_index()
    g["key"] = g.cost + "_" + g.condition
    return g.pivot_table(index=["range_deg", "phase_deg"], columns="key", values="ratio").reset_index()


def _region(cells: pd.DataFrame, holds: pd.Series) -> str:
    c = cells[holds]
    if not len(c):
        return f"none of the {len(cells)} cells"
    per_range = "; ".join(f"{r:g} deg at phases {', '.join(f'{p:+g}' for p in sorted(g.phase_deg))}"
                          for r, g in c.groupby("range_deg"))
    return f"{len(c)} of {len(cells)} cells: ankle range {per_range}"


def _nearest(cells: pd.DataFrame, range_deg: float, phase_deg: float) -> pd.Series:
    """The map's cell nearest a range and phase, each in steps of the map's own spacing."""
    step = {c: float(np.min(np.diff(np.unique(cells[c])))) if cells[c].nunique() > 1 else 1.0
            for c in ("range_deg", "phase_deg")}
    d = ((cells.range_deg - range_deg) / step["range_deg"]) ** 2 + ((cells.phase_deg - phase_deg) / step["phase_deg"]) ** 2
    return cells.loc[d.idxmin()]


def map_section(csv: Path, runs_json: Path | None = None) -> list[str]:
    """The REPORT's "Where the findings appear" from movement_map.csv (and its runs)."""
    table = pd.read_csv(csv)
    runs = json.loads(runs_json.read_text()) if runs_json and Path(runs_json).is_file() else {}
    L = ["## Where the findings appear", "",
         "The virtual cohort recorded with every cyclist's ankle range and the ankle pattern's timing "
         "(a shift of the measured shape in crank angle, later positive) set, and simulated at 60 and "
         "140 rpm / 13 N m, slow-fast, both costs, each variant with the scaling rule from its own "
         "reference simulation (`python -m pipelines.robustness --map`; settings: "
         "docs/modelling-choices.md). Ratio: slow / fast mean activation, mean over the cyclists; "
         "figure: `figures/movement_map.png`.", ""]
    ok = table.status == "optimal"
    L.append(f"- Solves: {int(ok.sum())} of {len(table)} optimal ({100 * ok.mean():.1f} %)"
             + (f"; wall time {runs['wall_s']:.0f} s (lab variants {runs['inputs_s']:.0f} s, simulations "
                f"{runs['simulations_s']:.0f} s; {runs.get('solved', 0)} solved, {runs.get('cached', 0)} "
                "from the cache)" if runs else "") + ".")
    cells = _cells(table)
    need = {"meta_60rpm_13Nm", "meta_140rpm_13Nm", "act_60rpm_13Nm", "act_140rpm_13Nm"}
    if len(cells) and need <= set(cells.columns):
        slow_first = cells.meta_60rpm_13Nm > 1
        switch = slow_first & (cells.meta_140rpm_13Nm < 1)
        lower = cells.meta_140rpm_13Nm < cells.meta_60rpm_13Nm
        act_not = (cells.act_60rpm_13Nm <= 1)
        only_meta = slow_first & act_not
        L += [f"- Slow fibres first at 60 rpm under the metabolic cost (ratio above 1): {_region(cells, slow_first)}.",
              f"- The study's cadence switch, slow-first at 60 rpm and fast-first at 140 rpm under the "
              f"metabolic cost: {_region(cells, switch)}.",
              f"- The ratio at least lower at 140 than at 60 rpm under the metabolic cost: {_region(cells, lower)}.",
              f"- Only the metabolic cost slow-first at 60 rpm (the min-activation ratio at most 1 there): "
              f"{_region(cells, only_meta)}.",
              f"- The min-activation ratio over the map: {cells.act_60rpm_13Nm.min():.2f} to "
              f"{cells.act_60rpm_13Nm.max():.2f} at 60 rpm, {cells.act_140rpm_13Nm.min():.2f} to "
              f"{cells.act_140rpm_13Nm.max():.2f} at 140 rpm; the metabolic ratio "
              f"{cells.meta_60rpm_13Nm.min():.2f} to {cells.meta_60rpm_13Nm.max():.2f} and "
              f"{cells.meta_140rpm_13Nm.min():.2f} to {cells.meta_140rpm_13Nm.max():.2f}."]
        lo, hi = SUBMAXIMAL_RANGE_DEG
        sub = _nearest(cells, (lo + hi) / 2, 0.0)
        L.append(f"- The submaximal literature's ankle ranges ({lo:g}-{hi:g} deg, Ericson et al. 1988; Yum et al. "
                 f"2021) at the measured shape's timing sit at the cell {sub.range_deg:g} deg / "
                 f"{sub.phase_deg:+g} deg: metabolic {sub.meta_60rpm_13Nm:.2f} at 60 and "
                 f"{sub.meta_140rpm_13Nm:.2f} at 140 rpm, min-activation {sub.act_60rpm_13Nm:.2f} and "
                 f"{sub.act_140rpm_13Nm:.2f}.")
        for rc in runs.get("real_cyclists", []):
            near = _nearest(cells, rc["range_deg"], rc["phase_deg"])
            L.append(f"- The real cyclist's trial {rc['trial']} (the OpenSim route, {rc['cadence_rpm']:.0f} rpm, "
                     f"{rc['torque_nm']:.0f} N m) measures an ankle range of {rc['range_deg']:.1f} deg and a "
                     f"phase of {rc['phase_deg']:+.1f} deg (the same definitions); its nearest cell, "
                     f"{near.range_deg:g} deg / {near.phase_deg:+g} deg: metabolic {near.meta_60rpm_13Nm:.2f} "
                     f"at 60 and {near.meta_140rpm_13Nm:.2f} at 140 rpm, min-activation "
                     f"{near.act_60rpm_13Nm:.2f} and {near.act_140rpm_13Nm:.2f}.")
    s = table[(table.sweep == "cadence_slope") & ok]
    if len(s):
        g = s.groupby(["slope_deg", "cost", "condition"]).ratio.mean().unstack("condition")
        parts = []
        for (slope, cost), r in g.iterrows():
            if "60rpm_13Nm" in r and "140rpm_13Nm" in r:
                parts.append(f"{slope:+g} deg/20 rpm, {cost}: {r['60rpm_13Nm']:.2f} at 60 and "
                             f"{r['140rpm_13Nm']:.2f} at 140 rpm")
        L.append("- The ankle range's cadence slope (every condition; 0 is the study's cohort): "
                 + "; ".join(parts) + ".")
    meas = table[(table.sweep == "map") & ok]
    if len(meas):
        err_r = (meas.measured_range_deg - meas.range_deg).abs().max()
        err_p = ((meas.measured_phase_deg - meas.phase_deg + 180) % 360 - 180).abs().max()
        L.append(f"- The variants' processed trials measure within {err_r:.1f} deg of their range and "
                 f"{err_p:.1f} deg of their phase (the grid's 7.2 deg of crank angle per node).")
    return L + [""]
