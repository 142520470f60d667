"""Check that the tests can fail: `python tests/mutations.py [name ...]` (not collected by pytest).

For each mutation (or the ones named): copy the repository to a scratch folder (without data/ and
paper/), make the one change, run the tests that guard that part there with `pytest -x`, and
print (and append to mutations.jsonl in the temporary folder) whether they failed and which test
failed first. Every mutation here should make its tests fail; docs/testing.md lists the results.
Set PYOMO_CONFIG_DIR as for the tests. The solved-problem runs take 15-35 s each.
"""
import json, os, shutil, subprocess, sys, tempfile, time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1]
SCRATCH = Path(tempfile.gettempdir())
PHYS = "tests/test_solution_physics.py"
STATS = "tests/test_statistics.py"
EDITS = "tests/test_edits_reach_the_answer.py"
TENDON = "tests/test_tendon.py"
M = [
 ("ratio-swap", "pipelines/study/statistics.py", '    ratio = slow / fast', '    ratio = fast / slow', ["tests/test_statistics.py"]),
 ("ratio-mean-as-max", "pipelines/study/statistics.py", "return float(np.trapezoid(x, t) / (t[-1] - t[0]))", "return float(np.max(x))", ["tests/test_statistics.py"]),
 ("ratio-pf1-over-df", "pipelines/study/statistics.py", 'fast = d.mean_act_pf2.where(pf1_slow, d.mean_act_pf1)', 'fast = d.mean_act_df', ["tests/test_statistics.py"]),
 ("pf-all-slow-metabolic", "model/ocp.py", "m.a[i, t], m.v_norm[i, t], unit[i].mtu, unit[i].fibre, m.metabolic_scaling, curves)",
     "m.a[i, t], m.v_norm[i, t], unit[i].mtu, FIBRE_COMBINATIONS['slow-fast'][0] if i.startswith('pf') else unit[i].fibre, m.metabolic_scaling, curves)", [PHYS]),
 ("metabolic-ignores-activation", "model/ocp.py", "m.E_dot = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: metabolic_rate(\n        m.a[i, t],",
     "m.E_dot = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: metabolic_rate(\n        1.0,", [PHYS]),
 ("pf-dorsiflexor-time-constants", "model/ocp.py", "activation_rate(m.e[i, t], m.a[i, t], unit[i].fibre, curves))",
     "activation_rate(m.e[i, t], m.a[i, t], DORSIFLEXOR_FIBRE if i.startswith('pf') else unit[i].fibre, curves))", [PHYS]),
 ("pf-forces-all-slow", "model/ocp.py", "m.a[i, t], m.l_mt[i, t], m.v_mt[i, t], unit[i].mtu, unit[i].fibre, curves, *tendon(i, t))",
     "m.a[i, t], m.l_mt[i, t], m.v_mt[i, t], unit[i].mtu, unit['pf1'].fibre if i.startswith('pf') else unit[i].fibre, curves, *tendon(i, t))", [PHYS]),
 ("pf-full-F0-each", "model/units.py", "units.append(Unit(name, mtu.with_force(mtu.F0 * share), f, mus.name, slot))",
  "units.append(Unit(name, mtu, f, mus.name, slot))", [PHYS]),
 ("every-muscle-gasmeds-architecture", "model/units.py", "mtu = reference_unit(mus.name).scaled(mtu_scale)",
  "mtu = reference_unit('gasmed_r' if mus.split else mus.name).scaled(mtu_scale)", [PHYS]),
 ("dorsiflexor-fast", "model/defaults.py", "DORSIFLEXOR_FIBRE = MIXED", "DORSIFLEXOR_FIBRE = FAST", [PHYS]),
 ("mtu-velocity-sign", "model/ocp.py", "m.v_mt = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: -sum(",
     "m.v_mt = pyo.Expression(m.UNITS, m.t, rule=lambda m, i, t: sum(", [PHYS]),
 ("muscle-torque-sign", "model/ocp.py", "m.tau_mus = pyo.Expression(m.JOINTS, m.t, rule=lambda m, j, t: sum(",
     "m.tau_mus = pyo.Expression(m.JOINTS, m.t, rule=lambda m, j, t: -sum(", [PHYS]),
 ("last-node-untracked", "model/ocp.py", "        for t in m.nodes for j in JOINTS) / len(m.nodes))", "        for t in m.interior for j in JOINTS) / len(m.interior))", [PHYS]),
 ("anova-between-subject", "pipelines/study/statistics.py", '        res = AnovaRM(complete, depvar=dv, subject="cyclist", within=["cost", "condition"]).fit()\n',
     '        import statsmodels.formula.api as smf, statsmodels.api as sm; _t = sm.stats.anova_lm(smf.ols(f"{dv} ~ C(cost) * C(condition)", complete).fit(), typ=2).drop("Residual"); _t = _t.assign(**{"F Value": _t.F, "Num DF": _t.df, "Den DF": float(len(complete) - 6), "Pr > F": _t["PR(>F)"]}); _t.index = ["cost", "condition", "cost:condition"]; res = type("R", (), {"anova_table": _t})()\n',
     ["tests/test_statistics.py"]),
 ("population-plain-mean", "pipelines/study/statistics.py", 'sum(u["F0_n"] * value_of(u["unit"]) for u in us) / sum(u["F0_n"] for u in us))',
     'sum(value_of(u["unit"]) for u in us) / len(us))',
     [STATS + "::test_a_slots_population_is_the_F0_weighted_mean_of_its_units", STATS + "::test_population_series_and_activations_weight_a_slots_units_by_F0",
      STATS + "::test_simulation_row_of_a_muscle_set_weights_a_slots_units_by_F0"]),
 ("posthoc-unpaired", "pipelines/study/statistics.py", "    t = stats.ttest_rel(a, b)\n", "    t = stats.ttest_ind(a, b)\n",
     [STATS + "::test_posthoc_t_tests_are_paired_over_cyclists"]),
 ("fv-lengthening-plateau-1.5", "model/defaults.py", "    fv_ecc_max: float = 1.8", "    fv_ecc_max: float = 1.5", ["tests/test_curves.py::test_the_lengthening_branch_is_the_cited_one"]),
 ("cost-integrals-rectangles", "model/ocp.py", "    return sum(w[t] * f(i, t) for i in m.UNITS for t in m.nodes)", "    return sum(m.h * f(i, t) for i in m.UNITS for t in m.nodes)",
     [PHYS + "::test_the_reported_cost_integrals_are_the_trapezoid_of_the_reported_series"]),
 ("foot-inertia-zero", "model/skeleton.py", "*leg.shank.inertia, *leg.foot.inertia]", "*leg.shank.inertia, 0.0, 0.0, 0.0]", ["tests/test_ocp.py::test_skeletal_equations_reproduce_inverse_dynamics"]),
 ("shank-inertia-zero", "model/skeleton.py", "*leg.shank.inertia, *leg.foot.inertia]", "0.0, 0.0, 0.0, *leg.foot.inertia]", ["tests/test_ocp.py::test_skeletal_equations_reproduce_inverse_dynamics"]),
 ("mixed-rate-linear-s", "model/metabolics.py", "        c_slow, c_fast = self.s_slow * self.V0_slow, self.s_fast * self.V0_fast\n        return c_slow + w * (c_fast - c_slow)",
     "        return (self.s_slow + w * (self.s_fast - self.s_slow)) * V0", ["tests/test_metabolics.py", "tests/test_figures.py", PHYS]),
 ("efficiency-target-slow-0.32", "model/defaults.py", "PEAK_EFFICIENCY_SLOW = 0.30", "PEAK_EFFICIENCY_SLOW = 0.32", ["tests/test_metabolics.py"]),
 ("passive-kPE-5", "model/defaults.py", "kPE: float = 4.0", "kPE: float = 5.0", ["tests/test_curves.py"]),
 ("passive-no-offset", "model/curves.py", "    c = exp(p.kPE * (p.l_min - 1.0) / p.e0)\n", "    c = 1.0\n", ["tests/test_curves.py"]),
 ("activation-time-constants-swapped", "model/activation.py", "(s / fibre.tau_act + (1.0 - s) / fibre.tau_deact)", "(s / fibre.tau_deact + (1.0 - s) / fibre.tau_act)", ["tests/test_activation.py"]),
 ("fibre-velocity-no-cos", "model/muscle_tendon_unit.py", "return cos_pennation(l_mt, mtu, l_t) * (v_mt if v_t is None else v_mt - v_t)", "return (v_mt if v_t is None else v_mt - v_t)", ["tests/test_curves.py"]),
 ("path-moment-arm-sign", "model/muscle_paths.py", "            return -self.scale * horner(terms, self._args(q))", "            return self.scale * horner(terms, self._args(q))", ["tests/test_muscle_paths.py"]),
 ("path-coefficient-1pct", "model/muscle_paths.py", "coefficients=tuple(d[\"coefficients\"]),", "coefficients=tuple(c * 1.01 if k == 0 else c for k, c in enumerate(d[\"coefficients\"])),", ["tests/test_muscle_paths.py"]),
 ("isometric-peak-0.7", "pipelines/processing/pipeline_settings.py", "ISOMETRIC_PEAK_FRACTION = 0.8", "ISOMETRIC_PEAK_FRACTION = 0.7", ["tests/test_processing.py::test_isometric_task_needs_80_percent_of_F0"]),
 ("isometric-lever-y", "pipelines/processing/isometric.py", "/ model.leg.spindle[0]", "/ abs(model.leg.spindle[1])", ["tests/test_processing.py::test_isometric_task_needs_80_percent_of_F0"]),
 ("solve-exception-as-failed", "solving/solution.py", 'status, message, iterations, trace = "error", f"{type(exc).__name__}: {exc}", 0, tb.format_exc()\n    solve_s',
     'status, message, iterations, trace = "failed", f"{type(exc).__name__}: {exc}", 0, tb.format_exc()\n    solve_s', ["tests/test_errors.py", "tests/test_batch.py::test_second_run_uses_the_cache_and_a_failure_does_not_stop_the_batch"]),
 ("batch-retries-errors", "pipelines/study/batch.py", 'if result.status != "failed":', "if result.ok:", ["tests/test_batch.py::test_a_solver_failure_is_retried_and_an_error_is_not"]),
 ("batch-build-exception-uncaught", "pipelines/study/batch.py", "        except Exception as exc:  # building the problem raised: an error, not a solver failure\n            result = error_result(exc, seed)\n",
     "        except ZeroDivisionError:\n            raise\n", ["tests/test_batch.py::test_a_solver_failure_is_retried_and_an_error_is_not"]),
 ("report-drops-tracebacks", "pipelines/report/write.py", 'L += [f"- {r.sim_id}: {r.message}", "", "```", str(r.traceback or "(no traceback)").rstrip(), "```", ""]',
     'L += [f"- {r.sim_id}: {r.message}"]', ["tests/test_errors.py::test_the_report_lists_errors_with_their_traceback"]),
 ("ratio-swap-end-to-end", "pipelines/study/statistics.py", '    ratio = slow / fast', '    ratio = fast / slow', ["tests/test_batch.py::test_reduced_reproduction_end_to_end"]),
 ("muscle-torque-sign-torque-tests", "model/ocp.py", "m.tau_mus = pyo.Expression(m.JOINTS, m.t, rule=lambda m, j, t: sum(",
     "m.tau_mus = pyo.Expression(m.JOINTS, m.t, rule=lambda m, j, t: -sum(", [PHYS + "::test_muscle_ankle_torque_equals_inverse_dynamics_of_the_simulated_motion"]),
 ("stage-ignores-its-code", "pipelines/runtime/stage_cache.py", 's.get("key") != self.key() or s.get("code") != self.code_digests()',
     's.get("key") != self.key()', ["tests/test_stage_cache.py::test_its_code_changed_reruns"]),
 ("stage-misses-new-code-files", "pipelines/runtime/stage_cache.py", 's.get("code") != self.code_digests()',
     'any(not Path(self.root, p).is_file() or sha256_file(Path(self.root, p)) != d for p, d in s.get("code", {}).items())',
     ["tests/test_stage_cache.py::test_a_data_file_added_beside_its_code_reruns"]),
 ("stage-ignores-its-outputs", "pipelines/runtime/stage_cache.py", '        for path, digest in s.get("outputs", {}).items():',
     '        for path, digest in {}.items():', ["tests/test_stage_cache.py::test_a_stamp_written_before_its_outputs_are_whole_is_not_taken"]),
 ("stage-key-without-options", "pipelines/runtime/stage_cache.py", '"stage": self.name, "options": self.options,', '"stage": self.name,', ["tests/test_stage_cache.py::test_its_options_changed_reruns"]),
 ("stage-code-without-lazy-imports", "solving/provenance.py", "    for node in ast.walk(tree):", "    for node in tree.body:", ["tests/test_stage_cache.py::test_its_code_changed_reruns"]),
 ("reuse-forgets-its-problems", "pipelines/reproduce.py", '    log.problems += record.get("problems", [])', '    pass', ["tests/test_stage_cache.py::test_a_reused_processing_stage_reports_its_failed_trials"]),
 ("setup-stamp-ignores-pynumero", "pipelines/runtime/check_setup.py", 'parts += [str(pyomo_config_dir()), _stat(lib), ctypes.util.find_library("amplsolver")]',
     'parts += [ctypes.util.find_library("amplsolver")]', ["tests/test_stage_cache.py::test_a_piece_missing_after_a_passed_check_is_named"]),
 ("cache-temp-files-cleaned-beside-another-run", "solving/provenance.py", "            yield alone\n", "            yield True\n",
     ["tests/test_dask.py::test_two_runs_writing_one_key_leave_a_whole_pair"]),
 ("results-key-without-code", "pipelines/study/batch.py", '"code": version}', '"code": ""}',
     [EDITS + "::test_a_rerun_re_solves_exactly_the_simulations_an_edit_changes"]),
 ("results-code-without-imports-in-functions", "solving/provenance.py", "    for node in ast.walk(tree):", "    for node in tree.body:",
     [EDITS + "::test_the_job_code_is_found_from_the_imports"]),
 ("code-without-the-solving-package", "solving/provenance.py", 'PROJECT_PACKAGES = ("model", "solving", "pipelines")',
  'PROJECT_PACKAGES = ("model", "pipelines")', [f"{EDITS}::test_the_job_code_is_found_from_the_imports"]),
 ("code-without-the-data-beside-modules", "solving/provenance.py",
     "            out.update(p for p in d.glob(\"*\") if p.is_file() and p.suffix in DATA_SUFFIXES)\n", "            pass\n",
     [EDITS + "::test_an_edit_of_each_kind_of_file_the_job_reads_is_a_new_key"]),
 ("code-without-the-files-it-names", "solving/provenance.py", "    out = set(seen.values()) | named\n", "    out = set(seen.values())\n",
     [EDITS + "::test_the_job_code_is_found_from_the_imports"]),
 ("cache-key-written-twice", "pipelines/study/batch.py", '            if not (cache / f"{key}.json").is_file():\n', "            if True:\n",
     ["tests/test_dask.py::test_two_runs_writing_one_key_leave_a_whole_pair"]),
 ("heartbeat-cut-off-at-close", "pipelines/runtime/dask_worker.py", "        self._periodic.callback = heartbeat\n", "        pass\n",
     ["tests/test_dask.py::test_a_closing_worker_waits_for_its_heartbeat"]),
 ("dask-workers-get-ctrl-c", "pipelines/runtime/dask_worker.py", "            os.setpgrp()\n            signal.signal(signal.SIGINT, signal.SIG_IGN)\n", "            pass\n",
     ["tests/test_batch.py::test_ctrl_c_stops_the_batch_at_once_and_caches_only_finished_solves"]),
 ("tendon-c3-0.25", "model/defaults.py", "    c3: float = 0.2\n", "    c3: float = 0.25\n", [TENDON + "::test_the_tendon_curve_is_opensims"]),
 ("tendon-kT-half-strain", "model/defaults.py", "(1.0 + self.strain_at_F0 - self.c2)", "(1.0 + 0.5 * self.strain_at_F0 - self.c2)", [TENDON + "::test_the_tendon_curve_is_opensims"]),
 ("tendon-pennation-ignores-tendon", "model/muscle_tendon_unit.py", "    return (l_mt - (mtu.l_ts if l_t is None else l_t)) / fibre_length(l_mt, mtu, l_t)",
     "    return (l_mt - mtu.l_ts) / fibre_length(l_mt, mtu)", [TENDON + "::test_the_static_equilibrium_is_opensims"]),
 ("tendon-velocity-sign", "model/muscle_tendon_unit.py", "(v_mt if v_t is None else v_mt - v_t)", "(v_mt if v_t is None else v_mt + v_t)",
     [PHYS + "::test_fibre_velocity_is_the_rate_of_change_of_fibre_length[C01_140rpm_13Nm-slow-fast-meta-study-compliant]"]),
 ("tendon-equilibrium-one-unit", "model/ocp.py", "m.F[u.name, t] for u in m.units if u.path == p) / F0[p]", "m.F[u.name, t] for u in m.units if u.path == p and u.slot != 'pf2') / F0[p]",
     [PHYS + "::test_a_compliant_tendon_is_its_curve_and_its_units_are_in_equilibrium_with_it"]),
 ("tendon-stays-at-slack-length", "model/ocp.py", "m.l_T = pyo.Expression(m.TENDONS, m.t, rule=lambda m, p, t: l_ts[p] * tendon_length_from_force(\n        m.f_T[p, t], tendon)",
     "m.l_T = pyo.Expression(m.TENDONS, m.t, rule=lambda m, p, t: l_ts[p] * (1.0 + 0.0 * m.f_T[p, t])",
     [TENDON + "::test_in_the_isometric_ramp_the_fibres_shorten_as_the_force_rises"]),
 ("tendon-fibre-length-rigid", "model/ocp.py", "        m.l_mt[i, t], unit[i].mtu, tendon(i, t)[0]), doc=\"fibre length, m\")",
     "        m.l_mt[i, t], unit[i].mtu, None), doc=\"fibre length, m\")",
     [PHYS + "::test_fibre_length_and_velocity_follow_from_the_joint_angles[C01_140rpm_13Nm-slow-fast-meta-study-compliant]"]),
 ("dask-crash-not-retried", "pipelines/runtime/executor.py", "            if attempts <= self.crash_retries:\n                return None\n            return Outcome(key, crashed=f\"the Dask", "            return Outcome(key, crashed=f\"the Dask",
     ["tests/test_dask.py::test_dead_workers_and_errors_on_a_local_cluster"]),
]

def run(name, path, old, new, tests):
    # a folder of their own: what the tests' tools keep in the temporary folder (Dask's scratch
    # space, pytest's base) is then not beside the copy, which the stands-alone check refuses
    dst = SCRATCH / "mutation-copies" / f"mut-{name}"
    shutil.rmtree(dst, ignore_errors=True)
    top = lambda d, names: [n for n in names if n in (".git", "__pycache__", ".pytest_cache") or (Path(d) == SRC and n in ("data", "paper"))]
    shutil.copytree(SRC, dst, ignore=top)
    f = dst / path
    text = f.read_text()
    if text.count(old) != 1:
        raise SystemExit(f"mutation {name}: its pattern is not found exactly once in {path}; update it")
    f.write_text(text.replace(old, new))
    env = {**os.environ, "PYTHONPATH": str(dst)}
    t0 = time.time()
    p = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                       cwd=dst, env=env, capture_output=True, text=True)
    out = p.stdout.strip().splitlines()
    failed = [l for l in out if l.startswith(("FAILED", "ERROR"))]
    chk = subprocess.run([sys.executable, "-c", "import model; print(model.__file__)"], cwd=dst, env=env, capture_output=True, text=True).stdout.strip()
    rec = {"name": name, "file": path, "tests": tests, "returncode": p.returncode, "first_failure": failed[:2],
           "summary": out[-1] if out else "", "seconds": round(time.time() - t0, 1), "model_from": chk}
    shutil.rmtree(dst, ignore_errors=True)
    return rec

if __name__ == "__main__":
    only = sys.argv[1:]
    survived = []
    with open(SCRATCH / "mutations.jsonl", "a") as log:
        for m in M:
            if only and m[0] not in only:
                continue
            rec = run(*m)
            print(json.dumps(rec), flush=True)
            log.write(json.dumps(rec) + "\n"); log.flush()
            if rec["returncode"] == 0:
                survived.append(rec["name"])
    if survived:
        print("mutations no test caught:", ", ".join(survived))
    sys.exit(1 if survived else 0)
