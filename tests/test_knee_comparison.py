"""The report's section "The knee driven by its muscles" from tables made here: the knee reserve's
share, Table 1 in both legs, the factorial's table, how much each change moves each channel's
lag, and the goal's verdict (pipelines.report.knee_section)."""
import json

import numpy as np
import pandas as pd

from pipelines.report.knee_section import knee_section
from pipelines.study.knee_comparison import variants

VARIANTS = ("actuator-rigid", "actuator-compliant", "muscles", "muscles-compliant")
#: a channel's lag (deg) in each variant without delay; the delay takes 20 deg off every lag
LAG = {"actuator-rigid": 40.0, "actuator-compliant": 30.0, "muscles": 25.0, "muscles-compliant": 12.0}


def _factorial(goal_met: bool) -> pd.DataFrame:
    rows = []
    for channel, muscle in (("GasM", "gasmed_r"), ("SOL", "soleus_r"), ("VL", "vaslat_r")):
        for variant in VARIANTS:
            for delay in (0.0, 50.0):
                for cost in ("act", "meta"):
                    lag = LAG[variant] - (20.0 if delay else 0.0)
                    good = goal_met and variant == "muscles-compliant" and delay and cost == "meta"
                    used = not (channel == "VL" and variant.startswith("actuator"))
                    rows.append({"channel": channel, "muscle": muscle, "variant": variant, "delay_ms": delay,
                                 "cost": cost, "fibres": "slow-fast", "signal": "activation", "used": used,
                                 "sim_id": f"S01_{variant}_{cost}", "r_mean": 0.8 if good else 0.3,
                                 "lag_deg": lag, "predicted_peak_deg": 130.0 + lag if not good else 135.0,
                                 "emg_mean_peak_deg": 130.0 + (21.0 if delay else 0.0),
                                 "emg_mean_late_upstroke_share": 0.4,
                                 "predicted_late_upstroke_share": 0.1 if variant.startswith("actuator") else 0.2})
    return pd.DataFrame(rows)


def _write(tmp_path, goal_met: bool):
    results = tmp_path / "results"
    results.mkdir(parents=True, exist_ok=True)
    sims = pd.DataFrame([
        {"leg": leg, "sim_id": f"C01_{c}_{leg}_{cost}", "cyclist": "C01", "condition": c, "task": "pedalling",
         "fibres": "slow-fast", "cost": cost, "muscles": "leg" if leg == "muscles" else "study",
         "status": "optimal", "cadence_rpm": rpm, "torque_nm": 13.0, "study_condition": True, "ratio": 2.0,
         "ankle_support": "none", "ankle_reserve_share": 0.0,
         "knee_reserve_share": share if leg == "muscles" else np.nan, "velocity_at_peak_force_l0_s": -0.5,
         "first_recruited": None}
        for leg in ("study", "muscles") for cost in ("act", "meta")
        for c, rpm, share in (("60rpm_13Nm", 60.0, 0.01), ("140rpm_13Nm", 140.0, 0.08))])
    # a real cyclist outside Table 1, in both legs (its study's-leg run with another set too)
    real = pd.DataFrame([{**sims.iloc[0].to_dict(), "leg": leg, "sim_id": f"W01_{leg}_{muscles}", "cyclist": "W01",
                          "study_condition": False, "muscles": muscles, "ratio": ratio, "knee_reserve_share": share,
                          "ankle_support": "reserve", "cost": "meta"}
                         for leg, muscles, ratio, share in (("study", "study", 0.97, np.nan),
                                                            ("study", "triceps-surae", 0.5, np.nan),
                                                            ("muscles", "leg", 0.34, 0.04))])
    sims = pd.concat([sims, real], ignore_index=True)
    sims.to_csv(results / "knee_simulations.csv", index=False)
    pd.DataFrame([{"cost": cost, "cadence_rpm": rpm, "torque_nm": 13.0, "ratio_mean_study": r, "ratio_sd_study": 0.1,
                   "ratio_mean_muscles": r / 2, "ratio_sd_muscles": 0.1}
                  for cost in ("act", "meta") for rpm, r in ((60.0, 3.0), (140.0, 1.6))]
                 ).to_csv(results / "knee_table1.csv", index=False)
    _factorial(goal_met).to_csv(results / "knee_factorial.csv", index=False)
    (results / "knee_runs.json").write_text(json.dumps({"runs": {"muscles": {"knee": "muscles", "simulations": 4}},
                                                        "emg_cyclists": ["S01"]}))
    return results


def test_the_section_says_what_each_change_does_and_where_the_reserve_exceeds_its_bar(tmp_path):
    results = _write(tmp_path, goal_met=False)
    text = "\n".join(knee_section(results / "knee_simulations.csv", results / "knee_runs.json"))
    # the reserve: the 140 rpm runs give 8 %, over the 5 % bar
    assert "C01_140rpm_13Nm_muscles_act" in text and "2 of 5 simulations exceed 5 %" in text
    # Table 1 in both legs, in plain words: above 1 everywhere, from 3 at 60 rpm to 1.6 at 140 rpm
    assert "study's leg under min-metabolic-activation the ratio is above 1 in 2 of 2 conditions and goes from 3 at 60 rpm to 1.6 at 140 rpm" in text
    assert "goes from 1.5 at 60 rpm to 0.8 at 140 rpm" in text
    # each change alone against the reference (lag 40): knee muscles -15, tendon -10, delay -20, all -48
    line = next(ln for ln in text.splitlines() if ln.startswith("- GasM, min-activation"))
    for part in ("lag +40 deg in the reference", "knee muscles -15 deg", "compliant tendon -10 deg", "delay -20 deg",
                 "all three -48 deg"):
        assert part in line, (part, line)
    # VL has nothing to do with the actuator: it is named unused there, not compared
    assert "- VL, min-activation: unused in the reference" in text
    assert "no variant meets it for all three" in text
    # the real cyclist: the study's set in the study's leg beside the leg's, with its reserve's share
    assert "| W01 | meta | 0.97 | 0.34 | 4.0 % | reserve |" in text


def test_the_goal_is_met_only_where_every_channel_meets_both_measures(tmp_path):
    results = _write(tmp_path, goal_met=True)
    text = "\n".join(knee_section(results / "knee_simulations.csv", results / "knee_runs.json"))
    assert "met by muscles-compliant, 50 ms, min-metabolic-activation, slow-fast" in text
    assert "actuator-rigid, 0 ms" not in text.split("met by")[1].split(".")[0]


def test_the_factorial_is_the_studys_leg_beside_four_variants_of_knee_and_tendon():
    v = variants()
    assert v["study"].muscles.name == "study" and v["study"].knee == "actuator"
    assert {(s.knee, s.tendon.kind) for k, s in v.items() if k != "study"} == {
        ("actuator", "rigid"), ("actuator", "compliant"), ("muscles", "rigid"), ("muscles", "compliant")}
    assert all(s.muscles.name == "leg" for k, s in v.items() if k != "study")


def test_the_section_is_out_of_date_when_the_comparisons_own_code_is_not_this_checkouts(tmp_path):
    """The digest the runs file keeps covers the comparison's own module (and what it imports:
    the EMG comparison and its delay), not only the simulations' code and the trials: a digest
    of other comparison code is reported as out of date, naming `make knee`."""
    from pipelines.study.tendon_comparison import inputs_digest
    results = _write(tmp_path, goal_met=False)
    processed = tmp_path / "processed"
    (processed / "S01").mkdir(parents=True)
    (processed / "S01" / "S01_70rpm_19.5Nm.csv").write_text("time_s\n0\n")
    runs = results / "knee_runs.json"
    for module, stale in (("pipelines.study.knee_comparison", False), ("pipelines.study.tendon_comparison", True)):
        runs.write_text(json.dumps({"runs": {}, "emg_cyclists": ["S01"], "inputs": inputs_digest(processed, module)}))
        text = "\n".join(knee_section(results / "knee_simulations.csv", runs, processed))
        assert ("**Out of date:**" in text and "make knee" in text) == stale, module
