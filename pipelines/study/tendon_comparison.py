"""What a compliant tendon changes: the whole study run with a compliant tendon beside the rigid
one (`python -m pipelines.tendon`; `make tendon`).

Both runs are the study's batch as `python -m pipelines.study` runs it (six conditions, the
isometric ramp, both costs, both fibre combinations, the real cyclist with every named muscle
set; not the sensitivity study), each with the scaling rule applied from its own reference
simulation to every muscle set (model/cost_scaling.py; a set's declared s_meta where the rule
gives it), as the robustness sweeps run a point, through the one cache. Each run's simulations.csv and
Table 1 go to OUT/tendon/<rigid|compliant>/; the comparison goes to OUT/results/:

- tendon_table1.csv: Table 1 of each tendon side by side;
- tendon_comparison.csv: per simulation (slow-fast and mixed-mixed, both tendons), gasmed_r's
  fibres' peak shortening velocity and their velocity at the node of peak pedal force (l0/s, the
  cyclist's scaled l0), the plantarflexor's metabolic cost, the slow/fast ratio, and with a
  compliant tendon the tendon's share of the length changes in series with the fibres
  (`tendon_share`) and the largest |df_T| against its bound;
- tendon_claims.csv: each of the study's claims (pipelines.study.findings) under each tendon;
- tendon_runs.json: the strain at F0, the s_meta each run used, what each run cost, and the
  digest of what the runs came from (`inputs_digest`: the simulations' and this module's code and the processed
  trials), so that the report can say when they are no longer this checkout's.
The report's section "What a compliant tendon changes" reads them (pipelines.report.tendon_section).
"""
from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from model.defaults import COMPLIANT_TENDON, DEFAULT_SETTINGS, RIGID_TENDON, ModelSettings, reference_unit
from model.ocp import TENDON_FORCE_RATE_BOUNDS
from pipelines.processing.processed import load_trial
from pipelines.runtime.atomic import write_atomic, write_text_atomic
from pipelines.study.findings import CLAIMS
from pipelines.study.robustness_sweeps import first_recruited
from pipelines.study.run import run_simulations, study_statistics
from pipelines.study.statistics import slow_fast_ratio

#: the plantarflexor whose fibres are compared (the study's; in the triceps surae, its gasmed_r)
PLANTARFLEXOR = "gasmed_r"
RESULTS = ("tendon_table1.csv", "tendon_comparison.csv", "tendon_claims.csv", "tendon_runs.json")


def inputs_digest(processed: Path, comparison: str = __name__) -> str:
    """SHA-256 of what a comparison's files come from: the code a simulation runs
    (pipelines.study.batch.code_version), the comparison's own module (`comparison`, with what it
    imports: the EMG comparison, the statistics) and every file of the processed trials."""
    import hashlib
    from pipelines.study.batch import code_version
    from solving.provenance import code_digest, file_digests
    files = file_digests(sorted(Path(processed).glob("*/*")))
    blob = json.dumps({"code": code_version(), "comparison": code_digest([comparison]),
                       "trials": sorted((Path(k).relative_to(processed).as_posix(), v) for k, v in files.items())})
    return hashlib.sha256(blob.encode()).hexdigest()


def _pf_unit(row: dict) -> str:
    """The name of the plantarflexor's first fibre-type unit in a result."""
    units = row.get("muscle_units") or [{"unit": "pf1", "muscle": PLANTARFLEXOR, "slot": "pf1"}]
    return next(u["unit"] for u in units if u["muscle"] == PLANTARFLEXOR and u["slot"] == "pf1")


def fibre_measures(row: dict, processed: Path) -> dict:
    """One solved simulation's fibre and tendon measures, from its series and its trial."""
    s = pd.read_csv(row["series_file"])
    trial = load_trial(processed / row["trial"].split("_")[0] / f"{row['trial']}.csv")
    mtu = reference_unit(PLANTARFLEXOR).scaled(trial.meta["mtu_scale"])
    v = s[f"{_pf_unit(row)}_fibre_velocity_m_s"].to_numpy() / mtu.l0  # lengthening positive
    out = {"peak_shortening_l0_s": float(-v.min())}
    if trial.meta["task"] == "pedalling":
        _, _, _, force = trial.arrays()
        i = int(np.argmax(np.linalg.norm(force, axis=1)))
        out |= {"velocity_at_peak_force_l0_s": float(v[i]),
                "peak_force_crank_deg": float(np.degrees(trial.grid["crank_angle_rad"].iloc[i]) % 360.0)}
    column = f"{PLANTARFLEXOR}_tendon_length_m"
    if column in s:
        l_t = s[column].to_numpy()
        l_f = s[f"{_pf_unit(row)}_fibre_length_m"].to_numpy()
        along = np.sqrt(np.maximum(l_f ** 2 - mtu.thickness ** 2, 0.0))  # the fibre along the tendon
        moved_t, moved_f = np.abs(np.diff(l_t)).sum(), np.abs(np.diff(along)).sum()
        rate = np.abs(s[f"{PLANTARFLEXOR}_tendon_force_rate_per_s"].to_numpy())
        out |= {"tendon_share": float(moved_t / (moved_t + moved_f)) if moved_t + moved_f > 0 else np.nan,
                "tendon_strain_max": float(l_t.max() / mtu.l_ts - 1.0),
                "max_rate_over_bound": float(rate.max() / TENDON_FORCE_RATE_BOUNDS[1])}
    return out


def comparison_rows(tendon: str, sims: pd.DataFrame, rows: list[dict], processed: Path) -> pd.DataFrame:
    """tendon_comparison.csv's rows of one run."""
    by_id = {r["sim_id"]: r for r in rows}
    sims = sims.assign(ratio=slow_fast_ratio(sims))
    out = []
    for r in sims.itertuples():
        base = {"tendon": tendon, "sim_id": r.sim_id, "cyclist": r.cyclist, "condition": r.condition,
                "task": r.task, "fibres": r.fibres, "cost": r.cost, "muscles": r.muscles, "status": r.status,
                "cadence_rpm": r.cadence_rpm, "torque_nm": r.torque_nm, "ratio": r.ratio,
                "metabolic_cost": r.metabolic_cost, "metabolic_cost_units": r.metabolic_cost_units,
                "metabolic_share": r.meta_share, "study_condition": r.study_condition}
        row = by_id[r.sim_id]
        if r.status == "optimal":
            base |= fibre_measures(row, processed) | {"first_recruited": first_recruited(row | {"task": r.task})}
        out.append(base)
    return pd.DataFrame(out)


def claims_table(comparison: pd.DataFrame) -> pd.DataFrame:
    """Each claim (pipelines.study.findings.CLAIMS) under each tendon, on the study's set and
    conditions, slow-fast, as the robustness sweeps test them."""
    d = comparison[(comparison.muscles == "study") & (comparison.fibres == "slow-fast")
                   & (comparison.study_condition | (comparison.task == "isometric"))]
    out = []
    for c in CLAIMS:
        row = {"claim": c.statement, "test": c.test}
        for tendon, g in d.groupby("tendon", sort=False):
            verdict = c.holds(g)
            row[tendon] = "-" if verdict is None else ("holds" if verdict else "does not hold")
        out.append(row)
    return pd.DataFrame(out)


def run_comparison(processed: Path, out: Path, cache: Path, workers: int | None = None,
                   scheduler: str | None = None, settings: ModelSettings = DEFAULT_SETTINGS,
                   strain: float = COMPLIANT_TENDON.strain_at_F0, progress: bool = True) -> dict:
    """Both runs and the comparison's files (RESULTS under OUT/results); returns their paths and
    the tables."""
    tendons = {"rigid": replace(settings, tendon=RIGID_TENDON),
               "compliant": replace(settings, tendon=replace(COMPLIANT_TENDON, strain_at_F0=strain))}
    tables, parts, runs = {}, [], {"strain_at_F0": strain, "runs": {}, "inputs": inputs_digest(processed)}
    for name, s in tendons.items():
        t0 = time.perf_counter()
        folder = out / "tendon" / name
        sims, rows, batch, scaling = run_simulations(processed, folder, cache, workers, sensitivity=False,
                                                     progress=progress, settings=s, scheduler=scheduler,
                                                     rule_for_every_set=True)
        tables[name] = study_statistics(sims, folder)["table1"]
        parts.append(comparison_rows(name, sims, rows, processed))
        runs["runs"][name] = {"wall_s": time.perf_counter() - t0, "solved": batch.get("solved"),
                              "cached": batch.get("cached"), "failed": int((sims.status != "optimal").sum()),
                              "simulations": len(sims), "s_meta": scaling.get("used_s_meta"),
                              "declared_s_meta": scaling.get("declared_s_meta")}
    comparison = pd.concat(parts, ignore_index=True)
    t1 = tables["rigid"].merge(tables["compliant"], on=["cost", "cadence_rpm", "torque_nm"], how="outer",
                               suffixes=("_rigid", "_compliant"))
    results = out / "results"
    paths = [results / f for f in RESULTS]
    for path, df in zip(paths, (t1, comparison, claims_table(comparison))):
        write_atomic(path, lambda p, df=df: df.to_csv(p, index=False, float_format="%.6g"))
    runs["computed_utc"] = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    write_text_atomic(paths[3], json.dumps(runs, indent=1, default=str) + "\n")
    return {"paths": paths, "comparison": comparison, "table1": t1, "runs": runs}
