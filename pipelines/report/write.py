"""paper/REPORT.md: the reproduction's findings in the study's terms, from the results alone."""
from __future__ import annotations

from functools import partial

import time
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from pipelines import REPOSITORY
from pipelines.runtime.atomic import write_text_atomic
from pipelines.runtime.machine import machine_description
from pipelines.report.run_accounting import RunClock, account, accounting_lines, keep_or_load, solved_rows
from pipelines.report.velocity_section import report_lines
from pipelines.study.run import StudyResult
from pipelines.study.statistics import CONDITION_ORDER, markdown_table


def _fmt(x, nd=3):
    return "n/a" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{nd}g}"


def _onsets(fig4: pd.DataFrame, threshold: float = 0.05) -> list[str]:
    out = []
    for cost, g in fig4[fig4.fibres == "slow-fast"].groupby("cost", sort=False):
        onset = {}
        for ftype, h in g.groupby("fibre_type"):
            above = h[h.activation > threshold]
            onset[ftype] = above.time_s.iloc[0] if len(above) else np.inf
        first = min(onset, key=onset.get)
        desc = ", ".join(f"{k} at {v:.2f} s" if np.isfinite(v) else f"{k} never"
                         for k, v in sorted(onset.items(), key=lambda kv: kv[1]))
        tie = abs(onset.get("slow", np.inf) - onset.get("fast", np.inf)) < 1e-9
        out.append(f"- {cost}: activation above {threshold} first reached by "
                   f"{'both at once' if tie else first + ' fibres'} ({desc})")
    return out


def _peer_summary(csv: Path) -> str:
    """bench/peer_moco.py's sentence (bench/ is scripts, not a package: loaded by path)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("bench_peer_moco", REPOSITORY / "bench" / "peer_moco.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.peer_summary(csv)


def computation_lines(sims: pd.DataFrame) -> list[str]:
    """What the results cost when they were computed, summed from the results themselves (each
    cached result keeps its own times and machine), so a rerun from the cache reports the same."""
    if "wall_s" not in sims or sims.wall_s.isna().all():
        return []
    d = sims[sims.wall_s.notna()]
    L = [f"Computation behind these results (summed over the {len(d)} simulations as they were "
         f"computed, retries included): {d.wall_s.sum():.1f} s of worker time; model build "
         f"{d.build_s.sum():.1f} s, Ipopt {d.solve_s.sum():.1f} s; median {d.wall_s.median():.2f} s per "
         "simulation."]
    if d.computed_utc.notna().any():
        L.append(f"Computed {d.computed_utc.min()} to {d.computed_utc.max()} UTC on: " + "; ".join(
            f"{m} ({n} simulations)" for m, n in d.computed_on.value_counts().items()) + ".")
    return L


def rule_lines(info: dict) -> list[str]:
    """One muscle set's scaling rule as this run found it: the reference's terms, the rule's
    s_meta, and the one the simulations used (declared, or the rule's where none is)."""
    from model.cost_scaling import is_the_rules
    rule, used, declared = info["s_meta"], info.get("used_s_meta"), info.get("declared_s_meta")
    L = [f"- `{info.get('muscles', 'study')}`: reference {info['note']}, {info['fibres']}, min-activation, "
         f"seed {info['seed']}: M = {_fmt(info['meta_term'], 7)} W/(kg m), A = {_fmt(info['act_term'], 7)}; "
         f"the rule gives s_meta = {_fmt(rule, 6)} kg m/W."]
    if declared is None:
        L.append(f"  The set declares no s_meta: its simulations used the rule's, {_fmt(used, 6)}.")
    elif is_the_rules(declared, rule):
        L.append(f"  Its simulations used the declared s_meta = {_fmt(declared, 6)} (model.defaults), "
                 "the rule's value.")
    else:
        L.append(f"  Its simulations used the declared s_meta = {_fmt(declared, 6)} (model.defaults), "
                 f"which is no longer the rule's ({100 * (declared / rule - 1):+.2g} %): the model or the "
                 f"reference trial changed since it was written. To follow the rule, declare s_meta = "
                 f"{_fmt(rule, 6)} for the set.")
    return L


def scaling_rule_lines(scaling: dict | None, sims: pd.DataFrame) -> list[str]:
    """The study's constants of eq. 2.4, the scaling rule (model/cost_scaling.py) applied again
    to this run's reference simulations, and the metabolic shares of J_phy they gave."""
    if not scaling:
        return []
    L = ["", "## The scaling rule (eq. 2.4)", "",
         "s_act = 1 and s_meta chosen so that the two unweighted terms of eq. 2.4 are equal, s_meta M = s_act A "
         "(M = (1/T) int E_dot dt / (m dx), A = (1/T) int sum a^2 dt), at one reference simulation solved under "
         "the min-activation cost, whose terms do not depend on s_meta; then fixed for every simulation "
         "(docs/modelling-choices.md, \"The scaling rule\"). Each muscle set declares the s_meta the rule "
         "gave it (model.defaults), so a problem built with the defaults is the study's; every run applies "
         "the rule again to its reference simulation:", ""]
    for info in [scaling, *scaling.get("other_sets", {}).values()]:
        L += rule_lines(info)
    L.append(f"- Constants of every simulation: s_act = {_fmt(scaling['s_act'])}, w_meta = {_fmt(scaling['w_meta'])}, "
             f"w_act = {_fmt(scaling['w_act'])} (model.defaults.CostConstants).")
    meta = sims[(sims.cost == "meta") & (sims.status == "optimal")]
    for task, g in meta.groupby("task"):
        low = g[g.meta_share < 0.7]
        L.append(f"- Metabolic share of J_phy, {task} (min-metabolic-activation): {_fmt(g.meta_share.min(), 3)} to "
                 f"{_fmt(g.meta_share.max(), 3)}; below the study's 0.7 in {len(low)} of {len(g)}"
                 + (f" ({', '.join(low.sim_id)})" if 0 < len(low) <= 8 else "") + ".")
    return L + [""]


def _muscle_set_lines(settings) -> list[str]:
    """Which muscles the study's simulations had (model.defaults.MUSCLE_SETS; --muscles)."""
    if settings is None:
        return []
    s = settings.muscles
    line = (f"Muscle set: `{s.name}`" + (f" ({s.description})" if s.description else "") + ": " +
            ", ".join(m.name + (f" as {' + '.join(m.unit_names())}" if m.split else f" ({m.fibre})")
                      for m in s.muscles) + ".")
    if s.name != "study":
        line += (" Table 1 and the figures read each fibre population over its split muscles "
                 "(mean_act_pf1, mean_act_pf2: the units' mean activations weighted by their F0).")
    return [line]


def _in_study(sims: pd.DataFrame) -> pd.Series:
    """The study's conditions and tasks; other trials (the real cyclist) have their own section."""
    return sims.study_condition.astype(bool) | (sims.task != "pedalling")


def _solved(sims: pd.DataFrame) -> pd.DataFrame:
    return sims[sims.status == "optimal"]


def _study_pedalling(sims: pd.DataFrame) -> pd.DataFrame:
    ok = _solved(sims)
    return ok[(ok.task == "pedalling") & _in_study(sims)[ok.index]]


def header_section(study: StudyResult) -> list[str]:
    """The title, when and where, and what was simulated with which muscles."""
    sims = study.sims
    outside = (~_in_study(sims)).sum()
    return ["# Reproduction report: metabolic cost and motor-unit recruitment",
            "", f"Generated {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} by `python -m pipelines.reproduce` "
            f"on {machine_description()}.", "",
            f"Simulations: {len(sims)} ({(sims.task == 'pedalling').sum()} pedalling, "
            f"{(sims.task == 'isometric').sum()} isometric, {(sims.task == 'sensitivity').sum()} sensitivity); "
            f"{len(_solved(sims))} solved to Ipopt's optimum, {(sims.status == 'failed').sum()} failed to converge, "
            f"{(sims.status == 'error').sum()} raised an error"
            f"{f'; {outside} of them outside the study conditions (section A real cyclist)' if outside else ''}. "
            "The study's text counts 64 "
            "(five conditions), but it describes and tabulates six, so all six were run.", "",
            *_muscle_set_lines(study.settings), ""]


def _ratio_findings(t1: pd.DataFrame) -> list[str]:
    """Table 1 read: the ratio's range per cost, and its trend with cadence under the metabolic cost."""
    if not len(t1):
        return []
    L = []
    for cost, g in t1.groupby("cost", sort=False):
        above = (g.ratio_mean > 1).sum()
        L.append(f"- **{ {'meta': 'min-metabolic-activation', 'act': 'min-activation'}.get(cost, cost)}**: "
                 f"slow/fast mean-activation ratio {_fmt(g.ratio_mean.min())} to {_fmt(g.ratio_mean.max())} "
                 f"across the six conditions; above 1 (slow fibres preferred) in {above} of {len(g)}.")
    by_cad = t1[(t1.cost == "meta") & (t1.torque_nm < 30)].sort_values("cadence_rpm")
    if len(by_cad) > 1:
        trend = np.polyfit(by_cad.cadence_rpm, by_cad.ratio_mean, 1)[0]
        L.append(f"- Under the metabolic cost at 13-14 N m the ratio changes by {_fmt(trend * 20)} per 20 rpm "
                 f"(least-squares slope over {by_cad.cadence_rpm.min():g}-{by_cad.cadence_rpm.max():g} rpm).")
    return L


def _statistics_findings(stats: pd.DataFrame) -> list[str]:
    """The repeated-measures ANOVA and the post hoc tests of cost within condition."""
    if not len(stats):
        return []
    L = [f"- Repeated-measures ANOVA, {r.effect}: F({r.df}) = {_fmt(r.statistic)}, p = {_fmt(r.p_value)}."
         for _, r in stats[stats.test == "rm_anova"].iterrows()]
    t = stats[(stats.test == "paired_t") & stats.effect.str.contains(" vs ") & stats.effect.str.startswith("act vs meta")]
    sig = t[t.p_value < 0.05]
    L.append(f"- Post hoc paired t-tests, cost within condition: p < 0.05 in {len(sig)} of {len(t)} "
             f"conditions (uncorrected; Holm-adjusted p-values in the table).")
    return L


def _metabolic_findings(sims: pd.DataFrame, out: Path) -> list[str]:
    """The isometric ramp's recruitment order (Figure 4's data), and the metabolic cost of each
    cost's optimum, isometric and pedalling."""
    L = []
    fig4 = out / "figures" / "fig4.csv"
    if fig4.is_file():
        L += ["- Isometric ramp (slow-fast):"] + ["  " + s for s in _onsets(pd.read_csv(fig4))]
    ok = _solved(sims)
    iso = ok[ok.task == "isometric"]
    if len(iso):
        m = iso.pivot_table(index="fibres", columns="cost", values="metabolic_cost")
        L.append("- Isometric metabolic cost of the plantarflexor fibres (J/kg): " + "; ".join(
            f"{f}: {' / '.join(f'{c} {_fmt(v)}' for c, v in row.items())}" for f, row in m.iterrows()))
    ped = _study_pedalling(sims)
    if len(ped):
        mc = ped.pivot_table(index=["cyclist", "condition", "fibres"], columns="cost", values="metabolic_cost")
        if {"act", "meta"} <= set(mc.columns):
            d = (mc.meta - mc.act) / mc.act
            L.append(f"- Pedalling metabolic cost, min-metabolic-activation relative to min-activation: "
                     f"{_fmt(100 * d.mean())} % on average (range {_fmt(100 * d.min())} to {_fmt(100 * d.max())} %).")
    return L


def _velocity_findings(out: Path) -> list[str]:
    """The fibres' peak shortening velocities (Figure 3's data) and gasmed_r's velocity at peak
    pedal force."""
    L = []
    fig3 = out / "figures" / "fig3.csv"
    if fig3.is_file():
        f3 = pd.read_csv(fig3)
        for cond in ("60rpm_13Nm", "140rpm_13Nm"):
            g = f3[f3.condition == cond]
            if len(g):
                L.append(f"- Peak fibre shortening velocity at {cond.replace('_', ' / ')}: "
                         f"{_fmt(-g.fibre_velocity_m_s.min())} m/s (fastest over the cyclists' cycles), "
                         f"{_fmt(-g.v_over_V0_fast.min())} V0 of fast and {_fmt(-g.v_over_V0_slow.min())} V0 of slow fibres.")
    vel = out / "results" / "velocity_at_peak_force.csv"
    if vel.is_file():
        v = pd.read_csv(vel)
        v = v[v.condition.isin(CONDITION_ORDER)]   # the study's conditions (the real cyclist: below)
        if len(v):
            L += ["", "gasmed_r velocity at each trial's peak pedal force (mean and range over the "
                  "cyclists; lengthening positive): the fibres' velocity while they are most active "
                  "decides which fibre type is cheap.", ""] + report_lines(v)
    return L


def _sensitivity_findings(sims: pd.DataFrame) -> list[str]:
    sens = _solved(sims)
    sens = sens[sens.task == "sensitivity"]
    if not len(sens):
        return []
    return ["", "**Sensitivity** (C01, 60 rpm / 13 N m; two mixed fibres differing only in the named "
            "property, pf1 with the slow value and pf2 with the fast one): ratio pf1/pf2 of mean activation:", ""
            ] + [f"- {r.fibres.removeprefix('sens-')}, {r.cost}: {_fmt(r.mean_act_pf1 / r.mean_act_pf2)}"
                 for _, r in sens.iterrows()]


def findings_section(study: StudyResult, out: Path) -> list[str]:
    """The study's findings as this run found them."""
    return (["## Findings", ""] + _ratio_findings(study.table1) + _statistics_findings(study.stats)
            + _metabolic_findings(study.sims, out) + _velocity_findings(out) + _sensitivity_findings(study.sims))


def table1_section(study: StudyResult) -> list[str]:
    t1, stats = study.table1, study.stats
    return ["", "## Table 1. Slow/fast mean-activation ratio (mean, s.d. over cyclists)", "",
            markdown_table(t1) if len(t1) else "(no data)", "", "Statistics:", "",
            markdown_table(stats) if len(stats) else "(no data)"]


def _section_from_file(csv: Path, title: str, make: Callable[[Path, Path], list[str]], runs_json: Path) -> list[str]:
    """A section read from a sweep's CSV, if that sweep has run; a damaged CSV costs only its section."""
    if not csv.is_file():
        return []
    try:
        return make(csv, runs_json)
    except Exception as exc:  # noqa: BLE001
        return [f"## {title}", "", f"{csv} could not be read: {type(exc).__name__}: {exc}", ""]


def sweeps_sections(out: Path, processed: Path | None = None) -> list[str]:
    """The movement map's, the robustness sweeps', the tendon comparison's and the knee
    comparison's sections (`python -m pipelines.robustness [--map]`, `python -m pipelines.tendon`,
    `python -m pipelines.knee`; make map, make robustness, make tendon, make knee), where they
    have run."""
    from pipelines.report.movement_map_section import map_section
    from pipelines.report.robustness_section import findings_section as robustness_section
    from pipelines.report.knee_section import knee_section
    from pipelines.report.tendon_section import tendon_section
    results = out / "results"
    return (_section_from_file(results / "movement_map.csv", "Where the findings appear", map_section,
                               results / "movement_map_runs.json")
            + _section_from_file(results / "robustness.csv", "Which findings hold", robustness_section,
                                 results / "robustness_runs.json")
            + _section_from_file(results / "tendon_comparison.csv", "What a compliant tendon changes",
                                 partial(tendon_section, processed=processed), results / "tendon_runs.json")
            + _section_from_file(results / "knee_simulations.csv", "The knee driven by its muscles",
                                 partial(knee_section, processed=processed), results / "knee_runs.json"))


def no_isometric_note(sims: pd.DataFrame) -> list[str]:
    if (sims.task == "isometric").any():
        return []
    return ["No isometric task: it runs on the study's cyclist C01 of the virtual cohort, which this "
            "batch does not hold (an OpenSim-route cyclist has no static trial to place it).", ""]


FIGURE_CAPTIONS = (("fig1", "Fibre-type properties"), ("virtual_lab", "The virtual lab's recordings"),
                   ("fig2", "Tracking"), ("fig3", "Fibre kinematics"), ("fig4", "Isometric ramp"),
                   ("fig5", "Activations over the crank cycle"), ("fig6", "Mean activations"),
                   ("fig7", "Metabolic cost"))


def figures_section(out: Path) -> list[str]:
    L = ["## Figures", ""]
    for name, caption in FIGURE_CAPTIONS:
        if (out / "figures" / f"{name}.png").is_file():
            L += [f"![{caption}](figures/{name}.png)", ""]
    return L


def quality_section(sims: pd.DataFrame) -> list[str]:
    """Tracking, the shares of the cost's parts (the study's constraints) and Ipopt's effort."""
    L = ["## Tracking, cost shares, solver", ""]
    ped = _study_pedalling(sims)
    if len(ped):
        L.append(f"- Ankle angle: mean r^2 {_fmt(ped.ankle_angle_r2.mean(), 4)}, mean RMSE "
                 f"{_fmt(ped.ankle_angle_rmse_deg.mean())} deg; net ankle torque (muscles vs inverse "
                 f"dynamics): mean r^2 {_fmt(ped.ankle_torque_r2.mean(), 4)}, mean RMSE {_fmt(ped.ankle_torque_rmse_nm.mean())} N m.")
    ok = _solved(sims)
    if len(ok):
        ok = ok[_in_study(sims)[ok.index]]  # the real cyclist's shares are in its section
        low_phy = ok[ok.phy_share <= 0.9]
        meta = ok[ok.cost == "meta"]
        low_meta = meta[meta.meta_share <= 0.7]
        L.append(f"- Physiological share of J: {_fmt(ok.phy_share.min(), 4)} to {_fmt(ok.phy_share.max(), 4)} "
                 f"({len(low_phy)} simulations at or below 0.9{': ' + ', '.join(low_phy.sim_id) if len(low_phy) else ''}).")
        L.append(f"- Metabolic share of J_phy (min-metabolic-activation): {_fmt(meta.meta_share.min(), 4)} to "
                 f"{_fmt(meta.meta_share.max(), 4)} ({len(low_meta)} at or below 0.7"
                 f"{': ' + ', '.join(low_meta.sim_id) if len(low_meta) else ''}).")
        L.append(f"- Ipopt iterations: median {ok.ipopt_iterations.median():g}, max {ok.ipopt_iterations.max():g}; "
                 f"build {ok.build_s.median():.2f} s and solve {ok.solve_s.median():.2f} s per simulation (median).")
    return L


def failures_section(sims: pd.DataFrame, failed_figures: dict[str, str]) -> list[str]:
    """Every simulation that did not solve (errors with their tracebacks) and every figure that
    could not be drawn."""
    failed = sims[sims.status != "optimal"]
    errors, failed = failed[failed.status == "error"], failed[failed.status != "error"]
    L = []
    if len(failed):
        L += ["", "**Failed simulations**", ""] + [f"- {r.sim_id}: {r.message}" for _, r in failed.iterrows()]
    if len(errors):  # exceptions, not convergence failures: each with where it was raised
        L += ["", "**Simulations that raised an error** (not retried; a bug or unusable input)", ""]
        for _, r in errors.iterrows():
            L += [f"- {r.sim_id}: {r.message}", "", "```", str(r.traceback or "(no traceback)").rstrip(), "```", ""]
    if failed_figures:
        L += ["", "**Figures that could not be drawn**", ""] + [f"- {k}: {v}" for k, v in failed_figures.items()]
    return L


def validation_section(validation: Path | None) -> list[str]:
    if not (validation and validation.is_file()):
        return []
    v = pd.read_csv(validation)
    return ["", "Biomechanics pipeline against the virtual lab's truth (max over trials): "
            f"knee angle RMSE {_fmt(v.knee_angle_rmse_deg.max())} deg, ankle angle {_fmt(v.ankle_angle_rmse_deg.max())} deg, "
            f"ankle torque RMSE {_fmt(v.ankle_torque_rmse_nm.max())} N m (r^2 at least {_fmt(v.ankle_torque_r2.min(), 4)})."]


def timings_section(study: StudyResult, stage_seconds: dict[str, float], out: Path,
                    accounting: list[str] = ()) -> list[str]:
    """This run's stage times, the accounting of the run that computed the results
    (pipelines.report.run_accounting), what the results cost when they were computed, and the
    benchmarks where they have run."""
    batch = study.batch
    L = ["", "## Timings", "", "| stage | seconds |", "|---|---|"]
    L += [f"| {k} | {v:.1f} |" for k, v in stage_seconds.items()]
    L += [f"| total | {sum(stage_seconds.values()):.1f} |", "",
          f"This run's batch: {batch['solved']} solved and {batch['cached']} reused from "
          f"the cache on {batch['workers']} worker processes.", ""]
    L += [*accounting, ""] if accounting else []
    L += computation_lines(study.sims)
    L += ["", "The study took about 15 minutes per optimisation (MATLAB + OpenSim + Ipopt)."]
    bench = out / "results" / "bench_simulation.csv"
    if bench.is_file():
        L += ["", "Benchmark (`python bench/simulation.py`):", "", markdown_table(pd.read_csv(bench).fillna(""))]
    peer = out / "results" / "bench_peer.csv"
    if peer.is_file():  # python bench/peer_moco.py (not part of the reproduction: Moco takes 10-45 s)
        L += ["", "Peer benchmark (`python bench/peer_moco.py`): " + _peer_summary(peer)]
    return L


def modelling_choices_section() -> list[str]:
    return ["", "## Modelling choices", "",
            "Every curve, constant and choice: [docs/modelling-choices.md](../docs/modelling-choices.md); the "
            "virtual lab: [docs/virtual-lab.md](../docs/virtual-lab.md); the biomechanics pipeline: "
            "[docs/biomechanics-pipeline.md](../docs/biomechanics-pipeline.md)."]


def write_report(out: Path, study: StudyResult, stage_seconds: dict[str, float], processed: Path,
                 validation: Path | None = None, failed_figures: dict[str, str] | None = None,
                 clock: RunClock | None = None) -> Path:
    """paper/REPORT.md from a study's result (pipelines.study.run.StudyResult), the stages' times,
    the processed trials and the pipeline's validation, one section after another. With the run's
    `clock`, its accounting (pipelines.report.run_accounting) once the other sections are
    composed: written beside the results when this run solved anything."""
    t0 = time.perf_counter()
    from pipelines.processing.summary import summary_lines
    from pipelines.report.emg_section import emg_section
    from pipelines.report.real_cyclist_section import real_cyclist_section
    sims = study.sims
    L = (header_section(study) + findings_section(study, out) + table1_section(study)
         + scaling_rule_lines(study.scaling, sims) + real_cyclist_section(sims, processed, out, stage_seconds)
         + emg_section(study.emg, processed, out) + sweeps_sections(out, processed) + no_isometric_note(sims) + figures_section(out) + quality_section(sims)
         + failures_section(sims, failed_figures or {}) + validation_section(validation)
         + summary_lines(processed))
    accounting = _accounting(study, out, clock, time.perf_counter() - t0) if clock is not None else []
    L += timings_section(study, stage_seconds, out, accounting) + modelling_choices_section()
    path = out / "REPORT.md"
    write_text_atomic(path, "\n".join(L) + "\n")
    return path


def _accounting(study: StudyResult, out: Path, clock: RunClock, report_s: float) -> list[str]:
    """The accounting of this run if it solved anything (kept beside the results), else of the
    run that computed them: the report's lines."""
    solved = set(study.batch.get("solved_keys", []))
    wall = time.perf_counter() - clock.started
    acc = None
    if solved:
        rows = solved_rows(sorted(solved), clock.cache, list(study.rows.values()))
        acc = account(clock, rows, study.batch.get("startup_s"), report_s, wall)
    return accounting_lines(keep_or_load(out / "results", acc), wall, bool(solved))
