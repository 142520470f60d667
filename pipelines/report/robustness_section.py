"""The report's section "Which findings hold": the study's claims tested at every value of the
robustness sweeps (pipelines.study.findings), from robustness.csv and the sweeps' timings."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.study.findings import CLAIMS, MIN_METABOLIC_SHARE, point_findings, sweep_fractions, value_label
from pipelines.study.statistics import markdown_table


def _outside(r: pd.Series, task: str) -> str:
    """'value (k failed, share x)' for a point outside the constraint."""
    why = []
    if r[f"failed_{task}"]:
        why.append(f"{r[f'failed_{task}']} failed")
    if np.isfinite(r[f"min_share_{task}"]):
        why.append(f"share {r[f'min_share_{task}']:.2f}")
    return f"{value_label(r['value'])} ({', '.join(why) or 'no simulations'})"


def findings_section(csv: Path, runs_json: Path | None = None) -> list[str]:
    """The REPORT's "Which findings hold" from robustness.csv (and the sweeps' timings)."""
    table = pd.read_csv(csv)
    if not len(table):
        return ["## Which findings hold", "", f"{csv} holds no results.", ""]
    runs = json.loads(runs_json.read_text()) if runs_json and runs_json.is_file() else {}
    points = point_findings(table)
    L = ["## Which findings hold", "",
         "One-factor-at-a-time sweeps about the defaults (`python -m pipelines.robustness`; values and "
         "sources: docs/modelling-choices.md, \"The robustness study\"). At each value: the three cyclists' "
         "six conditions and the isometric ramp, slow-fast, both costs, with the scaling rule applied from "
         "that value's own reference simulation. w_meta cannot change the min-activation optimum nor "
         "what is reported from it, so its sweep reuses the default's min-activation results "
         "(`act_from_default` in robustness.csv); the peak efficiencies and the lengthening floor change "
         "the metabolic cost reported for the min-activation optimum, so theirs run again.", ""]
    if runs.get("quick"):
        L += ["**This is a reduced sweep (`--quick`): one cyclist, one condition; most claims cannot be "
              "decided from it.**", ""]
    L += ["Tests (one line each; ratio = slow/fast mean activation, mean over cyclists):", ""]
    L += [f"- *{c.statement}*: {c.test}." for c in CLAIMS]
    L += ["", f"A value at which any min-metabolic-activation simulation of the task a claim reads (pedalling, "
          f"or the isometric ramp) has a metabolic share below {MIN_METABOLIC_SHARE} of J_phy, or failed to "
          "converge, is outside the study's constraint and not counted for that claim.", ""]
    L += [f"Note: {n}." for n in runs.get("notes", [])] + ([""] if runs.get("notes") else [])
    for factor, g in points.groupby("factor", sort=False):
        parts = []
        for task in ("pedalling", "isometric"):
            ok = [value_label(v) for v in g[g[f"admissible_{task}"]].value]
            out = [_outside(r, task) for _, r in g[~g[f"admissible_{task}"]].iterrows()]
            parts.append(f"{task} admissible at {', '.join(ok) or 'none'}"
                         + (f", outside the constraint at {', '.join(out)}" if out else ""))
        defaults = ", ".join(value_label(v) for v in g[g.is_default].value) or "not in the sweep"
        L.append(f"- {factor} (default {defaults}): " + "; ".join(parts) + ".")
    L += ["", "Fraction of each sweep's admissible values in which the claim holds:", "",
          markdown_table(sweep_fractions(points)), "",
          "The same, counting every value that solved, inside the share constraint or not (for the isometric "
          "claims, which no value of these sweeps brings inside it):", "",
          markdown_table(sweep_fractions(points, constrained=False)), ""]
    if runs.get("sweeps"):
        L += ["| sweep | values | simulations (solved / cached) | wall time (s) | workers | dominated by |",
              "|---|---|---|---|---|---|"]
        for f, r in runs["sweeps"].items():
            L.append(f"| {f} | {r.get('values')} | {r.get('solved', 0)} / {r.get('cached', 0)} | "
                     f"{r.get('wall_s', float('nan')):.1f} | {r.get('workers')} | {r.get('dominated_by', '')} "
                     f"(summed over the results: Ipopt {r.get('solve_s_sum', 0):.0f} s, model builds "
                     f"{r.get('build_s_sum', 0):.0f} s; inputs {r.get('inputs_s', 0):.0f} s, scaling rule "
                     f"{r.get('scaling_rule_s', 0):.0f} s) |")
        total = sum(r.get("wall_s", 0.0) for r in runs["sweeps"].values())
        workers = sorted({r.get("workers") for r in runs["sweeps"].values()}, key=str)
        L += ["", f"All sweeps: {total:.1f} s wall time (the sum of the rows above; workers: "
              f"{', '.join(map(str, workers))}) on {runs.get('machine', '')}; the last run "
              f"({runs.get('computed_utc', '')} UTC) took {runs.get('wall_s', float('nan')):.1f} s.", ""]
    if (Path(csv).parent.parent / "figures" / "robustness.png").is_file():
        L += ["![Robustness](figures/robustness.png)", ""]
    return L
