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


# --- A fibre slot that holds several units (a muscle set): its population is F0-weighted --------
# pf1: two units of unequal F0, pf2: one unit, df (slot None): two units of its own.
SET_UNITS = [{"unit": "gasmed_pf1", "slot": "pf1", "F0_n": 3000.0},
             {"unit": "soleus_pf1", "slot": "pf1", "F0_n": 6000.0},
             {"unit": "soleus_pf2", "slot": "pf2", "F0_n": 2500.0},
             {"unit": "tibant", "slot": None, "F0_n": 1000.0},
             {"unit": "extdig", "slot": None, "F0_n": 3000.0}]
SET_ACTIVATION = {"gasmed_pf1": 0.2, "soleus_pf1": 0.5, "soleus_pf2": 0.7, "tibant": 0.1, "extdig": 0.3}
# by hand:
#   pf1 = (3000*0.2 + 6000*0.5) / (3000 + 6000) = (600 + 3000) / 9000 = 0.4   (plain mean 0.35)
#   pf2 = its one unit's value                                         = 0.7
#   df  = (1000*0.1 + 3000*0.3) / (1000 + 3000) = (100 + 900) / 4000   = 0.25  (plain mean 0.2)
SET_POPULATIONS = {"pf1": 0.4, "pf2": 0.7, "df": 0.25}


def test_a_slots_population_is_the_F0_weighted_mean_of_its_units():
    from pipelines.study.statistics import populations
    got = populations(SET_UNITS, SET_ACTIVATION.__getitem__)
    assert got == pytest.approx(SET_POPULATIONS, rel=1e-12)
    # one unit per population (the study's muscles, units=None): each unit's own value
    assert populations(None, {"pf1": 0.3, "pf2": 0.6, "df": 0.05}.__getitem__) == {"pf1": 0.3, "pf2": 0.6, "df": 0.05}
    # a slot with one unit of any F0 is that unit's value; "df" never joins a fibre slot
    one = [{"unit": "a", "slot": "pf1", "F0_n": 1234.0}, {"unit": "b", "slot": None, "F0_n": 50.0}]
    assert populations(one, {"a": 0.8, "b": 0.1}.__getitem__) == {"pf1": 0.8, "df": 0.1}


def test_population_series_and_activations_weight_a_slots_units_by_F0():
    from pipelines.study.statistics import population_activations, population_series
    s = pd.DataFrame({f"{u}_activation": np.full(5, a) for u, a in SET_ACTIVATION.items()})
    got = population_series(s, SET_UNITS)
    assert set(got) == {"pf1", "pf2", "df"}
    for g, v in SET_POPULATIONS.items():
        np.testing.assert_allclose(got[g], np.full(5, v), rtol=1e-12, err_msg=g)
    assert population_activations(SET_UNITS, dict(SET_ACTIVATION)) == pytest.approx(
        {"mean_act_pf1": 0.4, "mean_act_pf2": 0.7, "mean_act_df": 0.25}, rel=1e-12)


def test_simulation_row_of_a_muscle_set_weights_a_slots_units_by_F0(tmp_path):
    """A result row of a muscle set (its "muscle_units"), through simulations_table and
    ratio_table: the slot means are F0-weighted, each unit keeps its own column."""
    import json
    from pipelines.study.statistics import ratio_table, simulation_row, simulations_table
    (tmp_path / "S1").mkdir()
    meta = {"subject": "S1", "trial": "60rpm_13Nm", "task": "pedalling", "cadence_rpm": 60,
            "torque_nm": 13, "model_mass_kg": 60.0, "pedal_distance_m": 1.08, "duration_s": 1.0}
    (tmp_path / "S1" / "S1_60rpm_13Nm.json").write_text(json.dumps(meta))
    t = np.linspace(0, 1.0, 11)
    series = pd.DataFrame({"time_s": t, "ankle_angle_rad": np.sin(t), "ankle_angle_exp_rad": np.sin(t),
                           "ankle_muscle_torque_nm": np.cos(t), "ankle_torque_exp_nm": np.cos(t)})
    rate = {"gasmed_pf1": 10.0, "soleus_pf1": 20.0, "soleus_pf2": 30.0, "tibant": 500.0, "extdig": 500.0}
    for u, a in SET_ACTIVATION.items():
        series[f"{u}_activation"] = np.full(len(t), a)
        series[f"{u}_metabolic_rate_w"] = np.full(len(t), rate[u])
    f = tmp_path / "S1_60rpm_13Nm_meta.series.csv"
    series.to_csv(f, index=False)
    r = {"sim_id": "S1_60rpm_13Nm_slow-fast_meta", "task": "pedalling", "trial": "S1_60rpm_13Nm",
         "fibres": "slow-fast", "cost": "meta", "seed": 0, "status": "optimal", "iterations": 10,
         "timings": {"build_s": 1, "solve_s": 1}, "objective": 1.0,
         "shares": {"phy_share": 0.95, "meta_share": 0.8}, "pf1_type": "slow", "pf2_type": "fast",
         "muscles": "triceps-surae", "muscle_units": SET_UNITS, "series_file": str(f)}
    row = simulation_row(r, tmp_path)
    for u, a in SET_ACTIVATION.items():
        assert row[f"mean_act_{u}"] == pytest.approx(a, rel=1e-12), u
    assert row["mean_act_pf1"] == pytest.approx(0.4, rel=1e-12)
    assert row["mean_act_pf2"] == pytest.approx(0.7, rel=1e-12)
    assert row["mean_act_df"] == pytest.approx(0.25, rel=1e-12)
    # the plantarflexors' energy: their rates summed (not weighted), the dorsiflexors' left out:
    # (10 + 20 + 30) W * 1 s / (60 kg * 1.08 m) = 60 / 64.8 = 0.9259259259... J/kg/m
    assert row["metabolic_cost"] == pytest.approx(0.9259259259259259, rel=1e-12)
    sims = simulations_table([r], tmp_path)
    assert sims.loc[0, ["mean_act_pf1", "mean_act_pf2", "mean_act_df"]].tolist() == pytest.approx([0.4, 0.7, 0.25], rel=1e-12)
    assert {f"mean_act_{u}" for u in SET_ACTIVATION} <= set(sims.columns)
    # pf1 slow, pf2 fast: ratio = 0.4 / 0.7 = 0.5714285714... (a plain mean would give 0.35 / 0.7 = 0.5)
    assert ratio_table(sims).ratio.tolist() == pytest.approx([0.5714285714285714], rel=1e-12)


def test_posthoc_t_tests_are_paired_over_cyclists():
    """Four cyclists whose ratios are 1, 2, 3, 4 apart (a spread far larger than any contrast),
    with small, consistent differences within each cyclist: paired t-tests find them, unpaired
    ones do not. Expected t and df by hand: t = mean(d) / (sd(d) / sqrt(n)), df = n - 1 = 3,
    d = (first level) - (second level) for each cyclist."""
    from scipy import stats as sps
    offset = np.array([1.0, 2.0, 3.0, 4.0])
    ratio = {("act", "60rpm_13Nm"): offset,
             ("meta", "60rpm_13Nm"): offset + [0.1, 0.2, 0.1, 0.2],
             ("act", "140rpm_13Nm"): offset + [0.2, 0.4, 0.2, 0.4],
             ("meta", "140rpm_13Nm"): offset + [0.3, 0.7, 0.3, 0.7]}
    rows = [{"cyclist": f"S{i + 1}", "condition": cond, "cadence_rpm": int(cond.split("rpm")[0]),
             "torque_nm": 13, "cost": cost, "ratio": v[i]}
            for (cost, cond), v in ratio.items() for i in range(4)]
    d = pd.DataFrame(rows)[["cyclist", "condition", "cadence_rpm", "torque_nm", "cost", "ratio"]]
    # by hand, n = 4, df = 3; every d below is of the form m + (-e, +e, -e, +e), so
    # sd(d) = sqrt(4 e^2 / 3) = 2e / sqrt(3), se = sd / 2 = e / sqrt(3), t = m sqrt(3) / e:
    #   act vs meta at 60 rpm:  d = -(0.1, 0.2, 0.1, 0.2): m = -0.15, e = 0.05 -> t = -3 sqrt(3) = -5.196152422706632
    #   act vs meta at 140 rpm: d = -(0.1, 0.3, 0.1, 0.3): m = -0.2,  e = 0.1  -> t = -2 sqrt(3) = -3.4641016151377544
    #   act: 60 vs 140 rpm:     d = -(0.2, 0.4, 0.2, 0.4): m = -0.3,  e = 0.1  -> t = -3 sqrt(3) = -5.196152422706632
    #   meta: 60 vs 140 rpm:    d = -(0.2, 0.5, 0.2, 0.5): m = -0.35, e = 0.15 -> t = -7 / sqrt(3) = -4.041451884327381
    expected = {"act vs meta at 60rpm_13Nm": -5.196152422706632,
                "act vs meta at 140rpm_13Nm": -3.4641016151377544,
                "act: 60rpm_13Nm vs 140rpm_13Nm": -5.196152422706632,
                "meta: 60rpm_13Nm vs 140rpm_13Nm": -4.041451884327381}
    # the construction is sound: an unpaired test of the same numbers sees no difference (|t| < 0.5)
    for (c1, k1), (c2, k2) in [(("act", "60rpm_13Nm"), ("meta", "60rpm_13Nm")),
                               (("act", "140rpm_13Nm"), ("meta", "140rpm_13Nm")),
                               (("act", "60rpm_13Nm"), ("act", "140rpm_13Nm")),
                               (("meta", "60rpm_13Nm"), ("meta", "140rpm_13Nm"))]:
        assert abs(sps.ttest_ind(ratio[c1, k1], ratio[c2, k2]).statistic) < 0.5
    res = anova_and_posthoc(d)
    print(res.round(4).to_string())
    t = res[res.test == "paired_t"].set_index("effect")
    assert sorted(t.index) == sorted(expected)
    for effect, t_hand in expected.items():
        assert t.loc[effect, "statistic"] == pytest.approx(t_hand, rel=1e-9), effect
        assert t.loc[effect, "df"] == "3", effect
        # two-sided p from the hand t (e.g. 0.0138 for |t| = 5.196, df 3)
        assert t.loc[effect, "p_value"] == pytest.approx(2 * sps.t.sf(abs(t_hand), 3), rel=1e-9), effect
    assert (t.p_value < 0.05).all()  # unpaired: p > 0.7 for every contrast


def test_posthoc_with_one_cyclist_gives_no_test_and_no_warning():
    """One cyclist: a paired t-test is undefined (no spread of differences), so every post-hoc
    row says NaN, as SciPy's would, without SciPy's divide-by-zero warning; no ANOVA row."""
    import warnings
    rows = [{"cyclist": "S1", "condition": cond, "cost": cost, "ratio": r}
            for (cost, cond), r in {("act", "60rpm_13Nm"): 1.0, ("meta", "60rpm_13Nm"): 2.0,
                                    ("act", "140rpm_13Nm"): 1.1, ("meta", "140rpm_13Nm"): 0.5}.items()]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table = anova_and_posthoc(pd.DataFrame(rows))
    assert set(table.test) == {"paired_t"} and len(table) == 4
    assert table[["statistic", "p_value", "p_holm"]].isna().all().all()
    assert set(table.df) == {"0"}
