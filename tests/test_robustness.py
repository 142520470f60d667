"""The robustness study: the claims' tests on constructed tables, and a reduced sweep with real
solves on Dask (a LocalCluster, an existing cluster)."""
import json
import shutil
import sys
import types

import numpy as np
import pandas as pd
import pytest

from dask_cluster import cluster  # noqa: F401 - a fixture

from pipelines.study.findings import CLAIMS, point_findings, recruitment_order, sweep_fractions
from pipelines.study.robustness_sweeps import CSV_COLUMNS

CONDITIONS = [("60rpm_44Nm", 60, 44), ("60rpm_13Nm", 60, 13), ("80rpm_14Nm", 80, 14),
              ("100rpm_13Nm", 100, 13), ("120rpm_13Nm", 120, 13), ("140rpm_13Nm", 140, 13)]


def constructed(holds: bool, share: float = 0.9, value=0.9) -> pd.DataFrame:
    """Three cyclists at every condition and the isometric ramp, both costs, with ratios and
    metabolic costs made so that every claim holds (or every one fails)."""
    rows = []
    for cyc in ("C01", "C02", "C03"):
        for cond, cad, tq in CONDITIONS:
            meta_ratio = (3.0 - 2.5 * (cad - 60) / 80) if holds else (0.5 + 1.0 * (cad - 60) / 80)
            act_ratio = 0.85 if holds else 1.2
            for cost, ratio, cost_j in (("meta", meta_ratio, 0.05 if holds else 0.08), ("act", act_ratio, 0.07)):
                rows.append({"factor": "w_meta", "value": value, "is_default": value == 0.9, "cost": cost,
                             "condition": cond, "cyclist": cyc, "cadence_rpm": cad, "torque_nm": tq,
                             "ratio": ratio, "metabolic_cost": cost_j, "status": "optimal",
                             "metabolic_share": share if cost == "meta" else np.nan, "first_recruited": None})
    for cost, first in (("meta", "slow" if holds else "fast"), ("act", "fast" if holds else "slow")):
        rows.append({"factor": "w_meta", "value": value, "is_default": value == 0.9, "cost": cost,
                     "condition": "isometric", "cyclist": "C01", "cadence_rpm": 0, "torque_nm": 0, "ratio": 1.0,
                     "metabolic_cost": 1.0, "status": "optimal", "metabolic_share": share if cost == "meta" else np.nan,
                     "first_recruited": first})
    return pd.DataFrame(rows)


def test_every_claim_holds_on_a_table_made_to_hold_and_fails_on_one_made_to_fail():
    good, bad = point_findings(constructed(True)), point_findings(constructed(False))
    for c in CLAIMS:
        assert good[c.name].iloc[0] == True, c.name  # noqa: E712 (numpy bools)
        assert bad[c.name].iloc[0] == False, c.name  # noqa: E712
    # a table without the conditions a claim reads cannot decide it
    few = constructed(True)
    few = few[few.condition.isin(["60rpm_13Nm"])]
    verdicts = point_findings(few).iloc[0]
    assert verdicts["fast_at_high_speed"] is None and verdicts["shift_with_cadence"] is None


def test_values_outside_the_metabolic_share_constraint_are_not_counted():
    table = pd.concat([constructed(True, value=0.9), constructed(False, value=0.5, share=0.6),
                       constructed(False, value=0.99)], ignore_index=True)
    points = point_findings(table)
    assert points.set_index("value").admissible_pedalling.to_dict() == {0.9: True, 0.5: False, 0.99: True}
    fractions = sweep_fractions(points).set_index("claim")["w_meta"]
    assert set(fractions) == {"1/2"}   # 0.5 is left out: holds at 0.9, fails at 0.99


def test_recruitment_order():
    t = np.linspace(0, 1.5, 11)
    early, late = np.clip(t - 0.2, 0, 1), np.clip(t - 0.6, 0, 1)
    assert recruitment_order(t, early, late) == "slow"
    assert recruitment_order(t, late, early) == "fast"
    assert recruitment_order(t, early, early) == "both"
    assert recruitment_order(t, 0 * t, 0 * t) == "neither"


@pytest.fixture(params=["local-dask", "scheduler"])
def run_quick(request):
    """The reduced sweep (w_meta, two values, C01 60 rpm / 13 N m) on a 2-worker Dask
    LocalCluster, and through `python -m pipelines.robustness --scheduler` against a scheduler
    and a worker this test starts (tests/dask_cluster.py)."""
    def run(processed, out, cache, inputs):
        from pipelines.robustness import main
        where = (["--scheduler", request.getfixturevalue("cluster")[0]] if request.param == "scheduler"
                 else ["--jobs", "2"])
        rc = main(["--processed", str(processed), "--out", str(out), "--cache", str(cache), "--inputs",
                   str(inputs), "--factors", "w_meta", "--quick", *where])
        assert rc == 0
        return json.loads((out / "results" / "robustness_runs.json").read_text())
    return run


@pytest.fixture(scope="module")
def sweep_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("robustness_cache")


@pytest.mark.slow
def test_a_reduced_sweep_through_the_executor(virtual_lab, run_quick, tmp_path):
    from pipelines.report.robustness_section import findings_section
    processed = virtual_lab[0] / "processed"
    # a cache of its own for each executor: every one solves
    runs = run_quick(processed, tmp_path / "paper", tmp_path / "cache", tmp_path / "inputs")
    csv = tmp_path / "paper" / "results" / "robustness.csv"
    table = pd.read_csv(csv)
    assert list(table.columns) == CSV_COLUMNS
    assert (table.status == "optimal").all() and np.isfinite(table.ratio).all()
    from model.defaults import DEFAULT_COST_CONSTANTS
    W_DEFAULT = DEFAULT_COST_CONSTANTS.w_meta
    assert sorted(table.value.unique()) == [W_DEFAULT, 0.99] and set(table.cost) == {"act", "meta"}
    assert set(table.cyclist) == {"C01"} and set(table.condition) == {"60rpm_13Nm"}
    # w_meta cannot change the min-activation optimum: the default's act result at both values
    act = table[table.cost == "act"]
    assert len(act) == 2 and act.cache_key.nunique() == 1 and act.act_from_default.tolist().count(True) == 1
    meta = table[table.cost == "meta"].set_index("value")
    assert meta.w_meta.to_dict() == {W_DEFAULT: W_DEFAULT, 0.99: 0.99}
    assert meta.s_meta.nunique() == 1          # the rule does not depend on the weights
    assert meta.metabolic_share[0.99] > meta.metabolic_share[W_DEFAULT]
    assert (tmp_path / "paper" / "figures" / "robustness.png").is_file()
    # the two metabolic solves (the act one is the scaling rule's reference: same simulation)
    assert runs["sweeps"]["w_meta"]["solved"] >= 2 and runs["quick"]
    text = "\n".join(findings_section(csv, tmp_path / "paper" / "results" / "robustness_runs.json"))
    assert "Which findings hold" in text and "reduced sweep" in text


@pytest.mark.slow
def test_an_input_factor_runs_on_the_prepared_trials(virtual_lab, sweep_cache, tmp_path, monkeypatch):
    """The input factors come from pipelines.study.robustness_inputs: a
    stand-in that copies the trials unchanged checks the wiring (the default value uses the
    study's own trials, the other value the prepared folder; both costs are solved at each)."""
    from pipelines.study.robustness_sweeps import run_robustness
    processed = virtual_lab[0] / "processed"
    made = []

    def prepare_inputs(factor, value, root, seed=0):
        folder = root / f"{factor}={value}"
        if not folder.is_dir():
            shutil.copytree(processed, folder)
        made.append(folder)
        return folder

    fake = types.SimpleNamespace(INPUT_FACTORS={"knee_range_deg": (81.0, 90.0)},
                                 INPUT_DEFAULTS={"knee_range_deg": 81.0}, prepare_inputs=prepare_inputs)
    monkeypatch.setitem(sys.modules, "pipelines.study.robustness_inputs", fake)
    import pipelines.study
    import pipelines.study.robustness_sweeps as rb
    monkeypatch.setattr(pipelines.study, "robustness_inputs", fake, raising=False)
    monkeypatch.setattr(rb, "inputs_module_present", lambda: True)
    res = run_robustness(processed, tmp_path / "paper", sweep_cache, tmp_path / "inputs", ["knee_range_deg"],
                         workers=1, quick=True, progress=False)
    t = res["table"]
    assert made == [tmp_path / "inputs" / "knee_range_deg=90.0"]
    assert t.groupby("value").cost.apply(sorted).to_dict() == {81.0: ["act", "meta"], 90.0: ["act", "meta"]}
    assert not t.act_from_default.any() and t.is_default.tolist().count(True) == 2
    # unchanged trials give the same results (same cache keys)
    assert t.groupby("cost").cache_key.nunique().to_dict() == {"act": 1, "meta": 1}
