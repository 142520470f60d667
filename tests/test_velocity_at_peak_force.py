"""gasmed_r's fibre velocity at the node of peak pedal force."""
import json

import numpy as np
import pandas as pd
import pytest

from model.defaults import GASMED
from model.muscle_tendon_unit import fibre_velocity
from pipelines.report.velocity_section import report_lines
from pipelines.study.velocity_at_peak_force import velocity_table


def _write_trial(folder, subject, trial, peak_node, n=50):
    theta = np.linspace(0, 2 * np.pi, n, endpoint=False)
    force = np.zeros((n, 3))
    force[:, 1] = -100.0 - 50.0 * np.cos(theta - theta[peak_node])  # largest magnitude at peak_node
    l_mt = np.full(n, GASMED.l_ts + GASMED.l0)
    v_mt = 0.01 * np.arange(n)
    grid = {"crank_angle_rad": theta, "gasmed_r_length_m": l_mt, "gasmed_r_velocity_m_s": v_mt}
    from model.leg import COORDINATES
    for c in COORDINATES:
        unit = "m" if c.startswith("hip_t") else "rad"
        grid[f"{c}_{unit}"] = grid[f"{c}_dot_{unit}_s"] = grid[f"{c}_ddot_{unit}_s2"] = np.zeros(n)
    for a, k in zip("xyz", range(3)):
        grid[f"pedal_force_on_foot_{a}_N"] = force[:, k]
    (folder / subject).mkdir(parents=True, exist_ok=True)
    pd.DataFrame(grid).to_csv(folder / subject / f"{subject}_{trial}.csv", index=False)
    meta = {"subject": subject, "trial": trial, "task": "pedalling", "mtu_scale": 1.0}
    (folder / subject / f"{subject}_{trial}.json").write_text(json.dumps(meta))
    return l_mt[peak_node], v_mt[peak_node], np.degrees(theta[peak_node])


def test_velocity_is_read_at_the_node_of_peak_pedal_force(tmp_path):
    l, v, angle = _write_trial(tmp_path, "C01", "120rpm_13Nm", peak_node=12)
    _write_trial(tmp_path, "C01", "60rpm_44Nm", peak_node=30)
    _write_trial(tmp_path, "W01", "118rpm_60Nm", peak_node=5)  # not one of the study's
    t = velocity_table(tmp_path)
    # the study's conditions in the study's order, then the rest
    assert list(t.condition) == ["60rpm_44Nm", "120rpm_13Nm", "118rpm_60Nm"]
    row = t[t.condition == "120rpm_13Nm"].iloc[0]
    assert row.crank_angle_deg == pytest.approx(angle)
    assert row.peak_pedal_force_n == pytest.approx(150.0)
    assert row.gasmed_mtu_velocity_m_s == pytest.approx(v)
    assert row.gasmed_fibre_velocity_m_s == pytest.approx(fibre_velocity(l, v, GASMED))
    assert row.gasmed_fibre_velocity_l0_s == pytest.approx(fibre_velocity(l, v, GASMED) / GASMED.l0)
    lines = report_lines(t)
    assert len(lines) == 2 + 3 and lines[2].startswith("| 60rpm / 44Nm | 1 |")
