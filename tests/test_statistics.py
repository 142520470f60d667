"""The statistics on constructed data with known answers."""
import numpy as np
import pandas as pd
import pytest

from pipelines.study.statistics import anova_and_posthoc, table1


def _data(cost_effect: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(6):
        subject = rng.normal(0, 0.3)
        for cost in ("act", "meta"):
            for k, cond in enumerate(["60rpm_44Nm", "60rpm_13Nm", "80rpm_14Nm"]):
                ratio = 1 + subject + (cost_effect if cost == "meta" else 0) + rng.normal(0, 0.05)
                rows.append({"cyclist": f"S{s}", "cost": cost, "condition": cond, "ratio": ratio,
                             "cadence_rpm": [60, 60, 80][k], "torque_nm": [44, 13, 14][k]})
    return pd.DataFrame(rows)


def test_anova_finds_a_cost_effect_that_is_there_and_no_condition_effect():
    res = anova_and_posthoc(_data(cost_effect=1.0))
    a = res[res.test == "rm_anova"].set_index("effect")
    print(res.round(4).to_string())
    assert a.loc["cost", "p_value"] < 1e-6 and a.loc["condition", "p_value"] > 0.01
    # the cost contrast is significant in every condition, the condition contrasts are not
    t = res[res.test == "paired_t"]
    assert (t[t.effect.str.startswith("act vs meta")].p_value < 1e-4).all()


def test_anova_f_statistic_matches_a_hand_computation():
    # one within factor of two levels: the RM-ANOVA F equals the squared paired t
    d = _data(cost_effect=0.2, seed=3)
    d = d[d.condition == "60rpm_13Nm"].assign(condition="only")
    from statsmodels.stats.anova import AnovaRM
    F = AnovaRM(d, depvar="ratio", subject="cyclist", within=["cost"]).fit().anova_table["F Value"].iloc[0]
    w = d.pivot(index="cyclist", columns="cost", values="ratio")
    diff = w.meta - w.act
    t = diff.mean() / (diff.std(ddof=1) / np.sqrt(len(diff)))
    assert F == pytest.approx(t**2, rel=1e-9)


def test_the_anova_is_within_subject():
    """Cyclists that differ far more from each other than the costs differ within each of
    them: a small cost effect that only a repeated-measures ANOVA finds. Expected values from
    outside the code: its degrees of freedom for 6 cyclists x 2 costs x 3 conditions, and its
    cost F as the squared paired t of each cyclist's mean difference over the conditions."""
    from scipy import stats as sps
    rng = np.random.default_rng(7)
    rows = []
    conditions = ["60rpm_44Nm", "60rpm_13Nm", "80rpm_14Nm"]
    for s in range(6):
        subject = rng.normal(0, 1.0)
        for cost in ("act", "meta"):
            for cond in conditions:
                rows.append({"cyclist": f"S{s}", "cost": cost, "condition": cond,
                             "ratio": 2 + subject + (0.1 if cost == "meta" else 0) + rng.normal(0, 0.03)})
    d = pd.DataFrame(rows)
    # a between-subject test of the same data misses the effect (the construction is sound)
    assert sps.f_oneway(d[d.cost == "act"].ratio, d[d.cost == "meta"].ratio).pvalue > 0.5
    res = anova_and_posthoc(d)
    a = res[res.test == "rm_anova"].set_index("effect")
    assert a.df.to_dict() == {"cost": "1, 5", "condition": "2, 10", "cost:condition": "2, 10"}
    diff = d.pivot_table(index="cyclist", columns="cost", values="ratio", aggfunc="mean")
    diff = diff.meta - diff.act
    t = diff.mean() / (diff.std(ddof=1) / np.sqrt(len(diff)))
    assert a.loc["cost", "statistic"] == pytest.approx(t**2, rel=1e-9)
    assert a.loc["cost", "p_value"] < 1e-3


def test_table1_means_and_sds():
    d = _data(cost_effect=0.5)
    t = table1(d)
    row = t[(t.cost == "meta") & (t.cadence_rpm == 80)].iloc[0]
    sel = d[(d.cost == "meta") & (d.condition == "80rpm_14Nm")].ratio
    assert row.ratio_mean == pytest.approx(sel.mean()) and row.ratio_sd == pytest.approx(sel.std(ddof=1))
    assert row.n == 6


def _constructed_study(root, slow_over_fast: float):
    """Processed trials and batch results (as `run_batch` returns them) for 3 cyclists x 2
    conditions x 2 costs of slow-fast pedalling, in which the slow unit's activation is
    `slow_over_fast` times the fast unit's mean activation (the fast one varies over the cycle);
    in cyclist S2's results the units are listed the other way round (pf1 fast, pf2 slow)."""
    import json
    rows = []
    nodes = 51
    for cyclist in ("S1", "S2", "S3"):
        (root / cyclist).mkdir(parents=True)
        for cadence, torque in ((60, 13), (140, 13)):
            trial = f"{cyclist}_{cadence}rpm_{torque}Nm"
            T = 60 / cadence
            meta = {"subject": cyclist, "trial": f"{cadence}rpm_{torque}Nm", "task": "pedalling",
                    "cadence_rpm": cadence, "torque_nm": torque, "model_mass_kg": 60.0,
                    "pedal_distance_m": 1.08, "duration_s": T}
            (root / cyclist / f"{trial}.json").write_text(json.dumps(meta))
            (root / cyclist / f"{trial}.csv").write_text("time_s\n0\n")
            t = np.linspace(0, T, nodes)
            for cost in ("act", "meta"):
                fast = 0.15 + 0.1 * np.sin(2 * np.pi * t / T)       # mean over the cycle 0.15
                slow = np.full(nodes, slow_over_fast * 0.15)
                units = {"pf1": slow, "pf2": fast} if cyclist != "S2" else {"pf1": fast, "pf2": slow}
                series = pd.DataFrame({"time_s": t, "ankle_angle_rad": np.sin(t), "ankle_angle_exp_rad": np.sin(t),
                                       "ankle_muscle_torque_nm": np.cos(t), "ankle_torque_exp_nm": np.cos(t),
                                       "df_activation": np.full(nodes, 0.05)})
                for u, a in units.items():
                    series[f"{u}_activation"] = a
                    series[f"{u}_metabolic_rate_w"] = 100 * a
                f = root / f"{trial}_{cost}.series.csv"
                series.to_csv(f, index=False)
                rows.append({"sim_id": f"{trial}_slow-fast_{cost}", "task": "pedalling", "trial": trial,
                             "fibres": "slow-fast", "cost": cost, "seed": 0, "status": "optimal",
                             "iterations": 10, "timings": {"build_s": 1, "solve_s": 1}, "objective": 1.0,
                             "shares": {"phy_share": 0.95, "meta_share": 0.8},
                             "pf1_type": "slow" if cyclist != "S2" else "fast",
                             "pf2_type": "fast" if cyclist != "S2" else "slow", "series_file": str(f)})
    return rows


@pytest.mark.parametrize("slow_over_fast", [2.0, 0.5])
def test_table1_from_constructed_results_with_a_known_ratio(tmp_path, slow_over_fast):
    # the code the study runs (pipelines.study.run.run_study): simulations_table -> ratio_table -> table1
    from pipelines.study.statistics import ratio_table, simulations_table
    rows = _constructed_study(tmp_path, slow_over_fast)
    sims = simulations_table(rows, tmp_path)
    ratios = ratio_table(sims)
    assert len(ratios) == 12
    np.testing.assert_allclose(ratios.ratio, slow_over_fast, rtol=1e-12)
    t = table1(ratios)
    print(t.to_string())
    assert len(t) == 4 and (t.n == 3).all()
    np.testing.assert_allclose(t.ratio_mean, slow_over_fast, rtol=1e-12)
    np.testing.assert_allclose(t.ratio_sd, 0.0, atol=1e-12)
    assert list(zip(t.cost, t.cadence_rpm)) == [("act", 60), ("act", 140), ("meta", 60), ("meta", 140)]


def test_ratio_table_refuses_slow_fast_rows_without_one_slow_and_one_fast(tmp_path):
    from pipelines.study.statistics import ratio_table, simulations_table
    rows = _constructed_study(tmp_path, 2.0)
    rows[0]["pf2_type"] = "slow"
    with pytest.raises(ValueError, match="not one slow and one fast"):
        ratio_table(simulations_table(rows, tmp_path))
