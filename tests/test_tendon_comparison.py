"""The tendon comparison's report section, claims and figure, on a comparison table made here
(pipelines.study.tendon_comparison, pipelines.report.tendon_section, pipelines.figures.tendon_figure);
its measures on a solved model are checked in tests/test_tendon.py."""
from __future__ import annotations

import json

import pandas as pd

from pipelines.figures.tendon_figure import tendon_figure
from pipelines.report.tendon_section import tendon_section
from pipelines.study.tendon_comparison import claims_table

CONDITIONS = [(60, 13), (60, 44), (80, 14), (100, 13), (120, 13), (140, 13)]


def comparison() -> pd.DataFrame:
    """Three cyclists, both tendons and costs: under min-metabolic-activation the ratio falls with
    cadence below 1 at 140 rpm with the rigid tendon but stays above 1 with the compliant one."""
    rows = []
    for tendon in ("rigid", "compliant"):
        for cyclist in ("C01", "C02", "C03"):
            for cost in ("act", "meta"):
                for cadence, torque in CONDITIONS:
                    ratio = (3.0 - cadence / 60 if tendon == "rigid" else 3.5 - cadence / 80) if cost == "meta" else 0.8
                    rows.append({"tendon": tendon, "sim_id": f"{cyclist}_{cadence}rpm_{torque}Nm_slow-fast_{cost}",
                                 "cyclist": cyclist, "condition": f"{cadence}rpm_{torque}Nm", "task": "pedalling",
                                 "fibres": "slow-fast", "cost": cost, "muscles": "study", "status": "optimal",
                                 "cadence_rpm": cadence, "torque_nm": torque, "ratio": ratio,
                                 "metabolic_cost": (0.05 if cost == "meta" else 0.06) * (0.8 if tendon == "compliant" else 1),
                                 "metabolic_share": 0.9, "study_condition": True,
                                 "peak_shortening_l0_s": cadence / 40 * (0.97 if tendon == "compliant" else 1),
                                 "velocity_at_peak_force_l0_s": cadence / 90, "first_recruited": None,
                                 "tendon_share": 0.12 if tendon == "compliant" else None,
                                 "max_rate_over_bound": 0.1 if tendon == "compliant" else None})
                rows.append({"tendon": tendon, "sim_id": f"{cyclist}_isometric_slow-fast_{cost}", "cyclist": cyclist,
                             "condition": "isometric", "task": "isometric", "fibres": "slow-fast", "cost": cost,
                             "muscles": "study", "status": "optimal", "cadence_rpm": 0, "torque_nm": 0, "ratio": 1.5,
                             "metabolic_cost": 1.0, "metabolic_share": 0.9, "study_condition": False,
                             "first_recruited": "slow" if cost == "meta" else "both",
                             "max_rate_over_bound": 0.2 if tendon == "compliant" else None})
    # a real cyclist's sprint whose tendon reaches the rate bound
    rows.append({**rows[0], "tendon": "compliant", "sim_id": "W01_sprint_slow-fast_meta_compliant-tendon",
                 "cyclist": "W01", "condition": "118rpm_44Nm", "study_condition": False, "max_rate_over_bound": 1.0})
    return pd.DataFrame(rows)


def test_the_claims_are_judged_under_each_tendon():
    claims = claims_table(comparison()).set_index("claim")
    fast = "metabolic cost: fast fibres favoured at high speed"
    assert claims.loc[fast, "rigid"] == "holds"  # 3 - 140/60 < 1
    assert claims.loc[fast, "compliant"] == "does not hold"  # 3.5 - 140/80 > 1
    assert claims.loc["metabolic cost: slow fibres recruited first in the isometric ramp"].tolist()[1:] == ["holds", "holds"]


def test_the_report_section_says_what_changed_and_where_the_bound_binds(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    d = comparison()
    d.to_csv(results / "tendon_comparison.csv", index=False)
    claims_table(d).to_csv(results / "tendon_claims.csv", index=False)
    (results / "tendon_runs.json").write_text(json.dumps({"strain_at_F0": 0.049, "runs": {
        "rigid": {"s_meta": 0.029, "simulations": 84, "failed": 0},
        "compliant": {"s_meta": 0.031, "simulations": 84, "failed": 0}}}))
    text = "\n".join(tendon_section(results / "tendon_comparison.csv", results / "tendon_runs.json"))
    print(text)
    assert "## What a compliant tendon changes" in text
    assert "4.9 % strain at F0" in text
    assert "\"metabolic cost: fast fibres favoured at high speed\" does not hold (rigid: holds)" in text
    assert "peak shortening velocity changes by -3 to -3 %" in text
    assert "W01_sprint_slow-fast_meta_compliant-tendon" in text and "not a tendon's verdict" in text
    assert "compliant tendon, meta: slow" in text
    paths = tendon_figure(d, tmp_path / "figures")
    assert [p.suffix for p in paths] == [".png", ".pdf", ".csv"] and all(p.stat().st_size > 0 for p in paths)


def test_the_section_says_when_its_results_are_not_this_checkouts(tmp_path):
    from pipelines.study.tendon_comparison import inputs_digest
    processed, results = tmp_path / "processed", tmp_path / "results"
    (processed / "C01").mkdir(parents=True)
    (processed / "C01" / "C01_60rpm_13Nm.csv").write_text("time_s\n0\n")
    results.mkdir()
    comparison().to_csv(results / "tendon_comparison.csv", index=False)
    runs = results / "tendon_runs.json"
    runs.write_text(json.dumps({"strain_at_F0": 0.049, "runs": {}, "inputs": inputs_digest(processed)}))
    current = "\n".join(tendon_section(results / "tendon_comparison.csv", runs, processed))
    assert "Out of date" not in current
    # a processed trial edited since: the section says so
    (processed / "C01" / "C01_60rpm_13Nm.csv").write_text("time_s\n0\n1\n")
    stale = "\n".join(tendon_section(results / "tendon_comparison.csv", runs, processed))
    assert "**Out of date:**" in stale and "make tendon" in stale
