"""What driving the knee by its muscles changes (`python -m pipelines.knee`; `make knee`).

The study's leg drives the knee with an ideal actuator at no cost, so the knee asks nothing of a
muscle, and has no synergist or antagonist at the ankle or knee (its Discussion names this as
the limit of its comparisons with EMG). Here the knee is driven by the reference model's knee
muscles (model.defaults.LEG_MUSCLES: the triceps surae split into fibre-type units as the
triceps-surae set, tibialis anterior, the vasti, rectus femoris and the hamstrings, one mixed
unit each; ModelSettings.knee "muscles", the actuator kept as a penalised reserve). Each run is
the study's batch as `python -m pipelines.study` runs it (not the sensitivity study), with the
scaling rule applied from its own reference simulation to every muscle set, through the one
cache:

- the study's question asked again: the whole batch (six conditions, the isometric ramp, both
  costs and fibre combinations, the real cyclists) in the study's leg and in the leg driven by
  its muscles, OUT/knee/<variant>/ (simulations.csv, Table 1);
- the factorial on every cyclist with EMG: knee (actuator, muscles) x tendon (rigid, compliant)
  with the leg's muscles, both costs, both fibre combinations, each prediction held against the
  EMG with no delay and with the cited electromechanical delay (pipelines.study.emg_comparison).

Files in OUT/results/:
- knee_table1.csv: Table 1 of the study's leg and of the leg driven by its muscles, side by side;
- knee_simulations.csv: per simulation of those two runs, the slow/fast ratio, the knee and ankle
  reserves' shares of their joints' net torques, the isometric ramp's first recruited fibres and
  gasmed_r's fibre velocity at peak pedal force;
- knee_factorial.csv: the EMG comparison's rows of every factorial variant (knee, tendon, delay);
- knee_runs.json: each run's settings, s_meta and cost, and the digest of what the runs came from
  (`inputs_digest`), so that the report can say when they are no longer this checkout's.
The report's section "The knee driven by its muscles" reads them (pipelines.report.knee_section).
"""
from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd

from model.defaults import COMPLIANT_TENDON, DEFAULT_SETTINGS, LEG_MUSCLES, RIGID_TENDON, STUDY_MUSCLES, ModelSettings
from pipelines.processing.processed import trial_metas
from pipelines.runtime.atomic import write_atomic, write_text_atomic
from pipelines.study.emg_comparison import emg_comparison
from pipelines.study.robustness_sweeps import first_recruited
from pipelines.study.run import run_simulations, study_statistics
from pipelines.study.statistics import slow_fast_ratio
from pipelines.study.tendon_comparison import fibre_measures, inputs_digest

RESULTS = ("knee_table1.csv", "knee_simulations.csv", "knee_factorial.csv", "knee_runs.json")
#: the two legs the study's question is asked in
LEGS = ("study", "muscles")


def variants(settings: ModelSettings = DEFAULT_SETTINGS) -> dict[str, ModelSettings]:
    """Every run's settings: the study's leg ("study": its muscles, the ideal knee actuator) and
    the factorial's four (knee x tendon, all with the leg's muscles), named "<knee>-<tendon>";
    "muscles" is the leg driven by its muscles with the rigid tendon, the factorial's own."""
    leg = replace(settings, muscles=LEG_MUSCLES)
    return {"study": replace(settings, muscles=STUDY_MUSCLES, knee="actuator", tendon=RIGID_TENDON),
            "actuator-rigid": replace(leg, knee="actuator", tendon=RIGID_TENDON),
            "actuator-compliant": replace(leg, knee="actuator", tendon=COMPLIANT_TENDON),
            "muscles": replace(leg, knee="muscles", tendon=RIGID_TENDON),
            "muscles-compliant": replace(leg, knee="muscles", tendon=COMPLIANT_TENDON)}


def emg_cyclists(processed: Path) -> list[str]:
    """The cyclists with a trial whose EMG the processing kept."""
    return sorted({meta["subject"] for _, meta in trial_metas(processed) if meta.get("emg", {}).get("file")})


def simulation_rows(leg: str, sims: pd.DataFrame, rows: list[dict], processed: Path) -> pd.DataFrame:
    """knee_simulations.csv's rows of one leg's run."""
    by_id = {r["sim_id"]: r for r in rows}
    sims = sims.assign(ratio=slow_fast_ratio(sims))
    out = []
    for r in sims.itertuples():
        row = by_id[r.sim_id]
        base = {"leg": leg, "sim_id": r.sim_id, "cyclist": r.cyclist, "condition": r.condition, "task": r.task,
                "fibres": r.fibres, "cost": r.cost, "muscles": r.muscles, "status": r.status,
                "cadence_rpm": r.cadence_rpm, "torque_nm": r.torque_nm, "study_condition": r.study_condition,
                "ratio": r.ratio, "ankle_support": r.ankle_support, "ankle_reserve_share": r.reserve_share,
                "knee_reserve_share": row.get("terms", {}).get("knee_reserve_share", float("nan")),
                "meta_share": r.meta_share, "phy_share": r.phy_share}
        if r.status == "optimal":
            base |= {k: v for k, v in fibre_measures(row, processed).items() if k.startswith(("velocity", "peak"))}
            base["first_recruited"] = first_recruited(row | {"task": r.task})
        out.append(base)
    return pd.DataFrame(out)


def factorial_rows(name: str, settings: ModelSettings, sims: pd.DataFrame, rows: list[dict],
                   processed: Path) -> pd.DataFrame:
    """knee_factorial.csv's rows of one variant: its EMG comparison (every channel, signal and
    delay) with the variant's knee and tendon."""
    table = emg_comparison(sims, {r["sim_id"]: r for r in rows}, processed)
    if table.empty:
        return table
    by_id = {r["sim_id"]: r for r in rows}
    share = [by_id[s].get("terms", {}).get("knee_reserve_share", float("nan")) for s in table.sim_id]
    return table.assign(variant=name, knee=settings.knee, tendon=settings.tendon.kind, knee_reserve_share=share)


def run_comparison(processed: Path, out: Path, cache: Path, workers: int | None = None,
                   scheduler: str | None = None, settings: ModelSettings = DEFAULT_SETTINGS,
                   progress: bool = True) -> dict:
    """Every run and the comparison's files (RESULTS under OUT/results); returns their paths and
    the tables."""
    cyclists = emg_cyclists(processed)
    tables, legs, factorial = {}, [], []
    runs = {"runs": {}, "emg_cyclists": cyclists, "inputs": inputs_digest(processed, __name__)}
    for name, s in variants(settings).items():
        whole = name in LEGS
        if not whole and not cyclists:
            continue
        t0 = time.perf_counter()
        folder = out / "knee" / name
        sims, rows, batch, scaling = run_simulations(processed, folder, cache, workers, None if whole else cyclists,
                                                     sensitivity=False, progress=progress, settings=s,
                                                     scheduler=scheduler, rule_for_every_set=True)
        if whole:
            tables[name] = study_statistics(sims, folder)["table1"]
            legs.append(simulation_rows(name, sims, rows, processed))
        mine = sims[sims.cyclist.isin(cyclists) & (sims.muscles == s.muscles.name)]
        if name != "study":
            factorial.append(factorial_rows(name, s, mine, rows, processed))
        runs["runs"][name] = {"knee": s.knee, "tendon": s.tendon.kind, "muscles": s.muscles.name,
                              "wall_s": time.perf_counter() - t0, "solved": batch.get("solved"),
                              "cached": batch.get("cached"), "failed": int((sims.status != "optimal").sum()),
                              "simulations": len(sims), "s_meta": scaling.get("used_s_meta")}
    t1 = tables["study"].merge(tables["muscles"], on=["cost", "cadence_rpm", "torque_nm"], how="outer",
                               suffixes=("_study", "_muscles"))
    frames = (t1, pd.concat(legs, ignore_index=True),
              pd.concat(factorial, ignore_index=True) if factorial else pd.DataFrame())
    paths = [out / "results" / f for f in RESULTS]
    for path, df in zip(paths, frames):
        write_atomic(path, lambda p, df=df: df.to_csv(p, index=False, float_format="%.6g"))
    runs["computed_utc"] = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    write_text_atomic(paths[3], json.dumps(runs, indent=1, default=str) + "\n")
    return {"paths": paths, "table1": t1, "simulations": frames[1], "factorial": frames[2], "runs": runs}
