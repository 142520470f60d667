"""Benchmark of pedalling and isometric simulations in a warm process: `python bench/simulation.py`.

Per task, one model is built (`build`: Pyomo declaration, once per structure) and set up for its
route (`setup`: for the compiled route, the conversion to CasADi and Ipopt's solver, or loading
the solver another process saved), then several trials are simulated in it, each as `parameter
update` (the trial's Params and a random initial guess), `solve` (Ipopt) and `results` (time
series and cost terms). The median over those simulations of update + solve + results is the
stage `warm_total`. Then (unless `--no-ctrl-c`) the task `batch`, stage `ctrl_c_to_exit`: the
seconds from Ctrl-C (SIGINT to the process group) to the exit of a batch on a Dask LocalCluster
whose first result is cached and whose second solve is under way (bench/interrupted_batch.py, the
program tests/test_batch.py interrupts to check what it leaves; about 8 s here with its start-up).
Writes paper/results/bench_simulation.csv (task, stage, seconds, ipopt_iterations; per-simulation
stages are medians, with their iteration counts; then, unless `--no-conversion`, the study's
structure converted and its solver made at 50, 100 and 200 nodes: `conversion`) and prints the
machine's load, since on a
shared machine every time is inflated by it. Needs processed trials (python -m
pipelines.processing).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TRIALS = {"pedalling": ["C01_100rpm_13Nm", "C02_60rpm_44Nm", "C03_120rpm_13Nm", "C01_80rpm_14Nm"],
          "isometric": ["C01_isometric", "C02_isometric", "C03_isometric"]}
#: the benchmarked tasks: (task, trials, muscle set, tendon); the pedalling trials with the whole
#: triceps surae too (7 units instead of 3), with the leg's knee muscles driving the knee (15
#: units), and with a compliant tendon (a state per muscle)
TASKS = [("pedalling", "pedalling", "study", "rigid"), ("isometric", "isometric", "study", "rigid"),
         ("pedalling triceps-surae", "pedalling", "triceps-surae", "rigid"),
         ("pedalling leg", "pedalling", "leg", "rigid"),
         ("pedalling compliant-tendon", "pedalling", "study", "compliant")]


def bench(processed: Path, task: str, trials: list[str], repeats: int, route: str | None,
          muscles: str = "study", tendon: str = "rigid") -> list[dict]:
    from model.ocp import build_model, set_trial
    from solving.solution import compiled, solve
    from pipelines.study.one_simulation import load_inputs
    inputs = [load_inputs(processed, t) for t in trials if (processed / t.split("_")[0] / f"{t}.csv").is_file()]
    if not inputs:
        raise FileNotFoundError(f"{processed}: none of the trials {trials}; run python -m pipelines.processing")
    from dataclasses import replace
    from model.defaults import COMPLIANT_TENDON, DEFAULT_SETTINGS, MUSCLE_SETS, RIGID_TENDON
    from model.muscle_sets import drives_the_knee
    t0 = time.perf_counter()
    m = build_model("slow-fast", "meta", nodes=len(inputs[0][0].grid) - 1,
                    settings=replace(DEFAULT_SETTINGS, muscles=MUSCLE_SETS[muscles],
                                     tendon=COMPLIANT_TENDON if tendon == "compliant" else RIGID_TENDON,
                                     knee="muscles" if drives_the_knee(MUSCLE_SETS[muscles]) else "actuator"))
    build = time.perf_counter() - t0
    set_trial(m, *inputs[0], seed=0)
    t0 = time.perf_counter()
    from solving.routes import compiled_route_error, default_route
    route = route or default_route()
    if route == "compiled" and compiled_route_error():
        print(f"  the compiled route cannot load in this process ({compiled_route_error()}): "
              "timing the reference route")
        route = "reference"
    if route == "compiled":
        cp = compiled(m)
        how = "loaded" if cp.loaded_from_disk else "made"
    else:
        how = "none (the reference route writes its NL file in every solve)"
    setup = time.perf_counter() - t0
    sims = []
    for k in range(repeats):
        tr, sm = inputs[k % len(inputs)]
        t0 = time.perf_counter()
        set_trial(m, tr, sm, seed=0)
        t1 = time.perf_counter()
        r = solve(m, route=route)
        if not r.ok:
            raise RuntimeError(f"{tr.name}: {r.message}")
        t2 = time.perf_counter()
        sims.append({"update": t1 - t0, "solve": r.timings["solve_s"], "results": r.timings["results_s"],
                     "total": t2 - t0, "iterations": r.iterations})
    med = lambda key: statistics.median(s[key] for s in sims)  # noqa: E731
    it = int(statistics.median(s["iterations"] for s in sims))
    print(f"{task}: {len(sims)} simulations of {len(inputs)} trials, route {route or 'default'}; "
          f"solver set-up {how}; per simulation min {min(s['total'] for s in sims):.3f} s, "
          f"median {med('total'):.3f} s, {1000 * med('solve') / max(it, 1):.1f} ms per Ipopt iteration")
    return [{"task": task, "stage": "build", "seconds": build, "ipopt_iterations": ""},
            {"task": task, "stage": "setup", "seconds": setup, "ipopt_iterations": ""},
            {"task": task, "stage": "parameter update", "seconds": med("update"), "ipopt_iterations": ""},
            {"task": task, "stage": "solve", "seconds": med("solve"), "ipopt_iterations": it},
            {"task": task, "stage": "results", "seconds": med("results"), "ipopt_iterations": ""},
            {"task": task, "stage": "warm_total", "seconds": med("total"), "ipopt_iterations": it}]


#: intervals at which a structure's conversion to CasADi and its Ipopt solver's creation are
#: timed: the study's 50, and twice and four times as many (the robustness sweep's nodes)
CONVERSION_NODES = (50, 100, 200)


def conversion(nodes: tuple[int, ...] = CONVERSION_NODES) -> list[dict]:
    """The study's structure (slow-fast, the metabolic cost) built at each number of intervals,
    converted to CasADi and its Ipopt solver made, with no saved conversion to load (a process's
    first simulation of a structure): the task `structure at N nodes`, stages `build` (Pyomo's
    declaration and discretisation), `convert` and `solver creation`."""
    from model.ocp import build_model
    from solving.compiled_route import compile_model
    rows = []
    for n in nodes:
        t0 = time.perf_counter()
        m = build_model("slow-fast", "meta", nodes=n)
        build = time.perf_counter() - t0
        cp = compile_model(m, cache_dir=None)
        stages = {"build": build, "convert": cp.seconds["convert_s"], "solver creation": cp.seconds["solver_s"]}
        print(f"structure at {n} nodes: " + ", ".join(f"{k} {v:.2f} s" for k, v in stages.items()))
        rows += [{"task": f"structure at {n} nodes", "stage": k, "seconds": v, "ipopt_iterations": ""}
                 for k, v in stages.items()]
    return rows


def ctrl_c_to_exit(processed: Path) -> list[dict]:
    """The row `ctrl_c_to_exit`: one interrupted batch (bench/interrupted_batch.py)."""
    import tempfile
    from bench.interrupted_batch import interrupt_a_batch, trials
    missing = [t for t in trials() if not (processed / t.split("_")[0] / f"{t}.csv").is_file()]
    if missing:
        raise FileNotFoundError(f"{processed}: no trials {missing}; run python -m pipelines.processing")
    with tempfile.TemporaryDirectory(prefix="bench-ctrl-c-") as d:
        r = interrupt_a_batch(processed, Path(d) / "cache", Path(d) / "marks")
    if r.seconds is None or r.returncode != 130 or r.workers_left:
        raise RuntimeError(f"the interrupted batch did not stop as it should (exit status {r.returncode}, "
                           f"workers left {r.workers_left}): {r.err}")
    print(f"batch: Ctrl-C with one result cached and the second solve under way; exited "
          f"{r.seconds:.2f} s after the signal")
    return [{"task": "batch", "stage": "ctrl_c_to_exit", "seconds": r.seconds, "ipopt_iterations": ""}]


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper/results/bench_simulation.csv"))
    ap.add_argument("--repeats", type=int, default=5, help="simulations per task")
    ap.add_argument("--solver-route", choices=["compiled", "reference"], default=None)
    ap.add_argument("--no-ctrl-c", dest="ctrl_c", action="store_false",
                    help="leave out the row ctrl_c_to_exit (an interrupted batch, about 8 s here)")
    ap.add_argument("--no-conversion", dest="conversion", action="store_false",
                    help="leave out the rows of a structure's conversion at 50, 100 and 200 nodes")
    ap.add_argument("--if-stale", action="store_true",
                    help="do nothing if --out was written by this code from these trials (a cached rerun)")
    return ap


def current(argv=None) -> bool:
    """True when --out was written by this code from these trials (what --if-stale skips on);
    cheap, so `pipelines.reproduce` asks before starting a process for the benchmark."""
    return _current(_parser().parse_args(argv))


def _current(args) -> bool:
    key_file = args.out.with_suffix(".key")
    return args.out.is_file() and key_file.is_file() and key_file.read_text() == inputs_key(args)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    import pandas as pd
    from pipelines.runtime.atomic import write_atomic, write_text_atomic
    if args.if_stale and _current(args):
        print(f"{args.out} is current (same code and trials): not measured again")
        return 0
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    rows = []
    for task, trials, muscles, tendon in TASKS:
        rows += bench(args.processed, task, TRIALS[trials], args.repeats, args.solver_route, muscles, tendon)
    if args.conversion:
        rows += conversion()
    if args.ctrl_c:
        rows += ctrl_c_to_exit(args.processed)
    df = pd.DataFrame(rows)
    print(df.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    write_atomic(args.out, lambda p: df.to_csv(p, index=False, float_format="%.4f"))
    write_text_atomic(args.out.with_suffix(".key"), inputs_key(args))
    print(f"wrote {args.out}")
    return 0


#: the project modules the benchmark runs (what they import is found: solving.provenance)
BENCH_CODE = ("model.ocp", "solving.solution", "solving.routes", "pipelines.study.one_simulation")


def inputs_key(args) -> str:
    """SHA-256 of the code the benchmark runs (BENCH_CODE and all it imports, with the data they
    read: solving.provenance), this file, the options and the benchmarked trials' files; with the
    Ctrl-C row, also the interrupted batch's program, the batch and its executor, and its trials."""
    import hashlib
    import json
    from solving.provenance import code_digest, file_digests
    here = Path(__file__).resolve()
    modules, scripts = BENCH_CODE, [here]
    trials = [t for ts in TRIALS.values() for t in ts]
    if args.ctrl_c:
        from bench.interrupted_batch import trials as batch_trials
        modules += ("pipelines.study.batch",)
        scripts.append(here.parent / "interrupted_batch.py")
        trials += batch_trials()
    files = [args.processed / t.split("_")[0] / f"{t}.{ext}" for t in trials for ext in ("csv", "json")]
    blob = json.dumps({"options": [args.repeats, args.solver_route, args.ctrl_c], "code": code_digest(modules),
                       "scripts": sorted(file_digests(scripts).values()),
                       "trials": sorted(file_digests(files).values())})
    return hashlib.sha256(blob.encode()).hexdigest()


if __name__ == "__main__":
    sys.exit(main())
