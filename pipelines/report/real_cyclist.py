"""The report's section "A real cyclist": the trials outside the study's six conditions (the real
cyclist of the OpenSim route, and any other cadence and torque), per trial what the route
measured, the capacity check, tracking, slow/fast ratios under both costs, fibre velocities and
timings."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.figures.real_cyclist import non_study_trials, trial_of
from pipelines.processing.processed import load_trial


def _fmt(x, nd=3) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{nd}g}"


def real_cyclist_section(sims: pd.DataFrame, processed: Path, out: Path, stage_seconds: dict) -> list[str]:
    """The report's section: per non-study trial, what the route measured, the capacity check,
    tracking, slow/fast ratios under both costs, fibre velocities and timings."""
    others = non_study_trials(sims)
    if not len(others):
        return []
    L = ["## A real cyclist", "",
         "Trials outside the study's six conditions run in the same batch (both fibre combinations x "
         "both costs) and are reported here, apart from Table 1 and its statistics. The real seated "
         "sprint (Wilkinson, subject 01, trial c0101; Apache-2.0, reference_data/wilkinson-seated-sprint) "
         "comes in by the OpenSim route (docs/biomechanics-pipeline.md).", ""]
    for name in sorted({trial_of(s) for s in others.sim_id}):
        tr = load_trial(processed / name.split("_")[0] / f"{name}.csv")
        meta, g = tr.meta, others[others.sim_id.str.startswith(name + "_")]
        route = meta.get("opensim_route", {})
        L.append(f"**{name}** ({meta.get('route', 'markers')} route): measured {meta['cadence_rpm']:.1f} rpm and "
                 f"{meta['torque_nm']:.1f} N m mean crank torque ({meta.get('power_w', float('nan')):.0f} W), "
                 f"cycle {meta['cycle_index']} of the steady part; model mass {meta['model_mass_kg']:.1f} kg.")
        if route:
            idc = route.get("opensim_inverse_dynamics", {})
            L.append(f"- Route: {route['steady_cycles']} whole cycles in the steady part "
                     f"({route['steady_start_s']:.2f}-{route['steady_end_s']:.2f} s); crank circle fitted to the "
                     f"pedal's point of application, rms residual {1000 * route['crank_circle_rms_residual_m']:.1f} mm, "
                     f"crank length {1000 * meta['crank_length_m']:.0f} mm; crank torque from {route['crank_torque_from']}; "
                     f"height {route['height_m']:.2f} m (from the model).")
            if idc:
                L.append(f"- Inverse dynamics against OpenSim's InverseDynamicsTool on the scaled model (same "
                         f"coordinates and loads, this cycle): ankle RMSE {idc['ankle_dorsiflexion_rmse_nm']:.1f} N m "
                         f"(r^2 {idc['ankle_dorsiflexion_r2']:.3f}), knee RMSE {idc['knee_flexion_rmse_nm']:.1f} N m "
                         f"(r^2 {idc['knee_flexion_r2']:.3f}).")
            L.append(f"- Muscle paths: the reference fit scaled by {meta['mtu_scale']:.4f}; rms difference from the "
                     "scaled model's own path lengths at the recorded poses: " + ", ".join(
                         f"{k} {1000 * v:.1f} mm" for k, v in route["path_rmse_vs_scaled_model_m"].items()) + ".")
        for fib, c in meta.get("ankle_capacity", {}).items():
            if c["exceeded"]:
                L.append(f"- Ankle demand ({fib}): peak plantarflexor torque {c['peak_plantarflexor_demand_nm']:.0f} N m; "
                         f"beyond gasmed_r's capacity over {100 * c['fraction_of_cycle']:.0f} % of the cycle (crank "
                         f"angles {', '.join(f'{a:g}-{b:g}' for a, b in c['crank_angle_ranges_deg'])} deg), by up to "
                         f"{c['max_excess_nm']:.0f} N m (demand {c['demand_at_max_nm']:.0f}, capacity "
                         f"{c['capacity_at_max_nm']:.0f} N m at {c['crank_angle_at_max_deg']:.0f} deg); "
                         f"the excess is {100 * c['excess_share_of_demand']:.0f} % of the cycle's ankle torque, "
                         "the least a reserve must give.")
            else:
                L.append(f"- Ankle demand ({fib}): within the muscles' capacity.")
        L.append(f"- Ankle support used: {', '.join(sorted(set(g.ankle_support.astype(str))))}"
                 " (strength: the plantarflexor with the whole triceps surae's F0; reserve: an ideal, penalised "
                 "ankle torque); reserve share of the net ankle torque: "
                 + ", ".join(f"{r.fibres} {r.cost} {_fmt(r.reserve_share)}" for _, r in g.iterrows()) + ".")
        ok = g[g.status == "optimal"]
        L.append(f"- Tracking: ankle angle RMSE {_fmt(ok.ankle_angle_rmse_deg.min())}-{_fmt(ok.ankle_angle_rmse_deg.max())} deg; "
                 f"muscles' ankle torque against inverse dynamics r^2 {_fmt(ok.ankle_torque_r2.min(), 3)}-"
                 f"{_fmt(ok.ankle_torque_r2.max(), 3)} (the reserve, where used, gives the rest).")
        sf = ok[ok.fibres == "slow-fast"]
        L.append("- Slow/fast mean-activation ratio: " + "; ".join(
            f"{ {'meta': 'min-metabolic-activation', 'act': 'min-activation'}[r.cost]} {_fmt(r.mean_act_pf1 / r.mean_act_pf2)}"
            for _, r in sf.iterrows()) + ".")
        _, v, l0 = tr.plantarflexor_fibre()
        F = np.hypot(tr.grid.pedal_force_on_foot_x_N, tr.grid.pedal_force_on_foot_y_N).to_numpy()
        k = int(np.argmax(F))
        L.append(f"- gasmed_r fibre velocity (recorded motion): {v.min():.3f} to {v.max():.3f} m/s (lengthening "
                 f"positive), {v[k]:.3f} m/s at peak pedal force ({np.degrees(tr.grid.crank_angle_rad[k]):.0f} deg); "
                 f"peak shortening {-v.min() / l0:.1f} l0/s.")
        L.append(f"- Physiological share of J {_fmt(ok.phy_share.min())}-{_fmt(ok.phy_share.max())} (with a reserve, "
                 "J also holds its penalty); metabolic share of J_phy (min-metabolic-activation) "
                 f"{_fmt(ok[ok.cost == 'meta'].meta_share.min())}-{_fmt(ok[ok.cost == 'meta'].meta_share.max())}.")
        L.append(f"- Timings: build {ok.build_s.median():.2f} s, solve {ok.solve_s.median():.2f} s per simulation "
                 f"(median), Ipopt iterations {ok.ipopt_iterations.median():g}.")
        L.append("")
    if (out / "figures" / "real_cyclist.png").is_file():
        L += ["![A real cyclist](figures/real_cyclist.png)", ""]
    return L
