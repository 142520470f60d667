"""The report's lines on gasmed_r's velocity at each trial's peak pedal force
(pipelines.study.velocity_at_peak_force), per condition."""
from __future__ import annotations

import pandas as pd


def report_lines(table: pd.DataFrame) -> list[str]:
    """Markdown lines for the report: per condition, mean and range over cyclists of gasmed_r's
    fibre and muscle-tendon velocity at peak pedal force (lengthening positive)."""
    if table.empty:
        return []
    lines = ["| condition | cyclists | crank angle (deg) | fibre velocity (m/s) | fibre velocity (l0/s) "
             "| muscle-tendon velocity (m/s) |", "|---|---|---|---|---|---|"]

    def cell(s: pd.Series) -> str:
        return f"{s.mean():+.3f} ({s.min():+.3f} to {s.max():+.3f})"

    for cond, g in table.groupby("condition", sort=False):
        lines.append(f"| {cond.replace('_', ' / ')} | {len(g)} | {g.crank_angle_deg.mean():.0f} | "
                     f"{cell(g.gasmed_fibre_velocity_m_s)} | {cell(g.gasmed_fibre_velocity_l0_s)} | "
                     f"{cell(g.gasmed_mtu_velocity_m_s)} |")
    return lines
