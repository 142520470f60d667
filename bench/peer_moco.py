"""Side-by-side with a peer tool: the isometric ramp in OpenSim Moco and in this project, in one
run on one machine: `python bench/peer_moco.py` -> paper/results/bench_peer.csv.

The peer problem is the project's isometric task reduced to what Moco needs to hold the ankle
against the same load: one degree of freedom (the ankle, a pin joint, no gravity; a light foot
so that inertia is negligible, as in the project at rest), the same three units (two
plantarflexor halves of gasmed_r with the slow and the fast fibre type, and tibialis anterior
with the mixed type) as DeGrooteFregly2016Muscle with rigid tendons and the project's F0, l0,
tendon slack length, pennation, V0 and activation/deactivation time constants (scaled to the
cyclist as in the project), a two-point path per unit whose length and moment arm at the
posture equal the project's fitted path, and the trial's ankle load as a prescribed torque.
The cost is the project's min-activation cost: s_phy (1/T) int sum a^2 dt + s_track (mean
squared ankle angle and speed error). Moco's curves (De Groote et al. 2016) replace the project's
force-length and force-velocity curves, and its activation dynamics differ (De Groote's (0.5 +
1.5 a) scaling), so the activations agree closely but not exactly. 50 mesh intervals; Moco's
trapezoidal transcription (the nearest to the project's forward differences), Ipopt tolerances
1e-6 as in the project; everything else Moco's defaults, including its limited-memory Hessian
(Moco differentiates OpenSim's model by finite differences, so `--moco-hessian exact` is far
slower: it had not finished after 6 minutes here).

Rows (tool, task, seconds, iterations, objective): moco (study.solve(), which includes Moco's
own set-up), project warm (the median per-simulation time in a process whose model of that
structure is built: `bench/simulation.py`'s warm_total), project first (build_model + route set-up
+ the first solve, in this process). The activations of the three units on the project's grid
go to bench_peer_activations.csv, and their RMS differences are printed.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TRIAL = "C01_isometric"
UNITS = ("pf1", "pf2", "df")


def project_runs(processed: Path, repeats: int) -> tuple[list[dict], "object"]:
    """The project's isometric simulation (slow-fast, min-activation): first (with build and
    set-up) and warm (median of `repeats`)."""
    from model.ocp import build_model, set_trial
    from solving.solution import solve
    from pipelines.study.one_simulation import load_inputs
    tr, sm = load_inputs(processed, TRIAL)
    t0 = time.perf_counter()
    m = build_model("slow-fast", "act", nodes=len(tr.grid) - 1)
    set_trial(m, tr, sm, seed=0)
    first = solve(m)
    t_first = time.perf_counter() - t0
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        set_trial(m, tr, sm, seed=0)
        r = solve(m)
        warm.append(time.perf_counter() - t0)
    for res in (first, r):
        if not res.ok:
            raise RuntimeError(f"project: {TRIAL}: {res.message}")
    rows = [{"tool": "project", "task": "isometric (warm process)", "seconds": statistics.median(warm),
             "iterations": r.iterations, "objective": r.objective},
            {"tool": "project", "task": "isometric (first in process: build, set-up, solve)",
             "seconds": t_first, "iterations": first.iterations, "objective": first.objective}]
    return rows, r


def moco_problem(tr, sm, m, hessian: str = "limited-memory"):
    """The MocoStudy of the reduced problem (see the module's docstring)."""
    import opensim as osim
    from model.ocp import numeric_units
    g = tr.grid
    T = float(tr.meta["duration_s"])
    c = m.cost_constants
    model = osim.Model()
    model.setName("isometric_ankle")
    model.setGravity(osim.Vec3(0, 0, 0))
    # a light foot: 0.1 kg, 1e-4 kg m^2 (its inertia is negligible against the muscle moments)
    foot = osim.Body("foot", 0.1, osim.Vec3(0), osim.Inertia(1e-4))
    model.addBody(foot)
    joint = osim.PinJoint("ankle", model.getGround(), osim.Vec3(0), osim.Vec3(0), foot, osim.Vec3(0), osim.Vec3(0))
    joint.updCoordinate().setName("angle")
    model.addJoint(joint)
    path_of = {"pf1": "gasmed_r", "pf2": "gasmed_r", "df": "tibant_r"}
    for u in numeric_units(m):
        length = float(g[f"{path_of[u.name]}_length_m"].iloc[0])
        arm = float(g[f"{path_of[u.name]}_moment_arm_ankle_dorsiflexion_m"].iloc[0])
        mus = osim.DeGrooteFregly2016Muscle()
        mus.setName(u.name)
        mus.set_max_isometric_force(u.mtu.F0)
        mus.set_optimal_fiber_length(u.mtu.l0)
        mus.set_tendon_slack_length(u.mtu.l_ts)
        mus.set_pennation_angle_at_optimal(u.mtu.alpha0)
        mus.set_max_contraction_velocity(u.fibre.V0)
        mus.set_activation_time_constant(u.fibre.tau_act)
        mus.set_deactivation_time_constant(u.fibre.tau_deact)
        mus.set_ignore_tendon_compliance(True)
        mus.set_min_control(0.0)
        # insertion at |r| along the foot's x axis, origin |L| away along -y (plantarflexor,
        # r < 0) or +y (dorsiflexor): at angle 0 the length is L and -dL/dq is r
        mus.addNewPathPoint("origin", model.updGround(), osim.Vec3(abs(arm), length if arm > 0 else -length, 0))
        mus.addNewPathPoint("insertion", foot, osim.Vec3(abs(arm), 0, 0))
        model.addForce(mus)
    load = osim.PiecewiseLinearFunction()
    for t, tau in zip(g["time_s"], g["load_ankle_dorsiflexion_Nm"]):
        load.addPoint(float(t), -float(tau))  # the muscles must supply the load's generalised force
    ext = osim.PrescribedForce("load", foot)
    ext.setTorqueFunctions(osim.Constant(0.0), osim.Constant(0.0), load)
    model.addForce(ext)
    model.finalizeConnections()

    study = osim.MocoStudy()
    problem = study.updProblem()
    problem.setModel(model)
    problem.setTimeBounds(0.0, T)
    problem.setStateInfo("/jointset/ankle/angle/value", [-0.5, 0.5], 0.0)
    problem.setStateInfo("/jointset/ankle/angle/speed", [-20.0, 20.0], 0.0)
    activation = osim.MocoSumSquaredStateGoal("activation", c.s_phy)
    activation.setPattern(".*activation")
    activation.setDivideByDuration(True)
    problem.addGoal(activation)
    ref = osim.TimeSeriesTable()
    ref.setColumnLabels(["/jointset/ankle/angle/value", "/jointset/ankle/angle/speed"])
    for t in g["time_s"]:
        ref.appendRow(float(t), osim.RowVector([0.0, 0.0]))
    ref.addTableMetaDataString("inDegrees", "no")
    tracking = osim.MocoStateTrackingGoal("tracking", c.s_track)
    tracking.setReference(osim.TableProcessor(ref))
    tracking.setDivideByDuration(True)
    problem.addGoal(tracking)
    solver = study.initCasADiSolver()
    solver.set_num_mesh_intervals(len(g) - 1)
    solver.set_transcription_scheme("trapezoidal")
    solver.set_optim_convergence_tolerance(1e-6)
    solver.set_optim_constraint_tolerance(1e-6)
    solver.set_verbosity(0)
    solver.set_optim_solver("ipopt")
    solver.set_optim_hessian_approximation(hessian)
    return study


def moco_run(processed: Path, out: Path, hessian: str) -> None:
    """Solve the Moco study and write its row and activations to `out` (.npz). Runs in its own
    process: OpenSim's Moco library carries its own CasADi, which clashes with the casadi
    package the project loads."""
    import json
    from model.ocp import build_model, set_trial
    from pipelines.study.one_simulation import load_inputs
    tr, sm = load_inputs(processed, TRIAL)
    m = build_model("slow-fast", "act", nodes=len(tr.grid) - 1)
    set_trial(m, tr, sm, seed=0)
    study = moco_problem(tr, sm, m, hessian)
    t0 = time.perf_counter()
    solution = study.solve()
    seconds = time.perf_counter() - t0
    if not solution.success():
        raise RuntimeError(f"moco: {solution.getStatus()}")
    row = {"tool": "moco", "task": "isometric", "seconds": seconds,
           "iterations": solution.getNumIterations(), "objective": solution.getObjective()}
    np.savez(out, row=json.dumps(row), time=np.array(solution.getTimeMat()).ravel(),
             **{u: np.array(solution.getStateMat(f"/forceset/{u}/activation")).ravel() for u in UNITS})


def moco_in_subprocess(processed: Path, tmp: Path, hessian: str) -> tuple[dict, dict]:
    import json
    import subprocess
    out = tmp / "moco.npz"
    # in the temporary folder, where Moco leaves its log and its "delete this to stop" file
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--processed", str(processed.resolve()),
                           "--moco-part", str(out), "--moco-hessian", hessian],
                          capture_output=True, text=True, cwd=tmp)
    if proc.returncode != 0:
        raise RuntimeError(f"the Moco run failed:\n{proc.stderr[-2000:]}")
    d = np.load(out)
    return json.loads(str(d["row"])), {"time": d["time"], **{u: d[u] for u in UNITS}}


def compare(project, moco: dict) -> "object":
    """The activations on the project's grid and their RMS differences."""
    import pandas as pd
    s = project.series
    out = pd.DataFrame({"time_s": s.time_s})
    for u in UNITS:
        out[f"project_{u}"] = s[f"{u}_activation"]
        out[f"moco_{u}"] = np.interp(s.time_s, moco["time"], moco[u])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processed", type=Path, default=Path("data/processed"))
    ap.add_argument("--out", type=Path, default=Path("paper/results/bench_peer.csv"))
    ap.add_argument("--repeats", type=int, default=5, help="project simulations in the warm process")
    ap.add_argument("--moco-hessian", choices=["exact", "limited-memory"], default="limited-memory")
    ap.add_argument("--moco-part", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.moco_part:
        moco_run(args.processed, args.moco_part, args.moco_hessian)
        return 0
    import tempfile
    import pandas as pd
    from pipelines.runtime.atomic import write_atomic
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    rows, project = project_runs(args.processed, args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        moco_row, moco = moco_in_subprocess(args.processed, Path(tmp), args.moco_hessian)
    rows.append(moco_row)
    df = pd.DataFrame(rows)
    acts = compare(project, moco)
    print(df.to_string(index=False))
    for u in UNITS:
        rms = math.sqrt(float(np.mean((acts[f"project_{u}"] - acts[f"moco_{u}"]) ** 2)))
        print(f"{u}: activation RMS difference project - moco {rms:.4f} "
              f"(peak project {acts[f'project_{u}'].max():.3f}, moco {acts[f'moco_{u}'].max():.3f})")
    print(peer_summary(df))
    write_atomic(args.out, lambda p: df.to_csv(p, index=False, float_format="%.6g"))
    act_path = args.out.with_name("bench_peer_activations.csv")
    write_atomic(act_path, lambda p: acts.to_csv(p, index=False, float_format="%.6g"))
    print(f"wrote {args.out} and {act_path}")
    return 0


def peer_summary(df) -> str:
    """One sentence for the report from bench_peer.csv's rows (a DataFrame or a path)."""
    import pandas as pd
    if not isinstance(df, pd.DataFrame):
        df = pd.read_csv(df)
    moco = df[df.tool == "moco"].iloc[0]
    warm = df[(df.tool == "project") & df.task.str.contains("warm")].iloc[0]
    first = df[(df.tool == "project") & df.task.str.contains("first")].iloc[0]
    return (f"Isometric ramp, 50 intervals, same machine and run: OpenSim Moco {moco.seconds:.2f} s "
            f"({int(moco.iterations)} iterations), this project {warm.seconds:.2f} s per simulation in a "
            f"warm process ({int(warm.iterations)} iterations; {moco.seconds / warm.seconds:.1f}x faster) "
            f"and {first.seconds:.2f} s for the first in a process including build and set-up "
            f"({moco.seconds / first.seconds:.1f}x).")


if __name__ == "__main__":
    sys.exit(main())
