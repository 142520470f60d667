"""Can the model's muscles give the ankle torque a trial asks for? Checked before solving.

The demand is the inverse-dynamics ankle torque of the processed cycle. The capacity at each node
is what the optimal-control problem's units can give at the recorded joint angles and velocities
with rigid tendons: every unit of the muscle set (model.muscle_sets; each fibre population with
its own force-velocity curve, its share of its muscle's F0 or the strength setting's F0) fully
active, the plantarflexors' torques (those that extend the ankle) for plantarflexion and the
dorsiflexors' for dorsiflexion; passive forces included. Where the demand lies beyond, the
skeleton dynamics cannot be met by the muscles: the trial needs a reserve or more muscle.
"""
from __future__ import annotations

import numpy as np

from model.defaults import FIBRE_COMBINATIONS, STUDY_MUSCLES
from model.force import tendon_force
from model.muscle_paths import load_paths
from model.muscle_sets import MuscleSet
from pipelines.processing.processed import ProcessedTrial

ANGLES = ("knee_flexion", "ankle_dorsiflexion")


def ankle_capacity(trial: ProcessedTrial, fibres: str | tuple, plantarflexor_F0: float | None = None,
                   muscles: MuscleSet = STUDY_MUSCLES) -> tuple[np.ndarray, np.ndarray]:
    """(largest plantarflexor torque (<= 0), largest dorsiflexor torque (>= 0)) per node, N m,
    in the sign convention of the generalised forces (dorsiflexion positive). Each unit's
    muscle-tendon kinematics from its fitted path at the trial's angles and rates, as the
    optimal-control problem computes them."""
    from model.units import problem_units
    g = trial.grid
    scale = trial.meta["mtu_scale"]
    q = {c: g[f"{c}_rad"].to_numpy() for c in ANGLES}
    qd = {c: g[f"{c}_dot_rad_s"].to_numpy() for c in ANGLES}
    fibre_list = FIBRE_COMBINATIONS[fibres] if isinstance(fibres, str) else tuple(fibres)
    units = problem_units(fibre_list, scale, plantarflexor_F0, muscles)
    pf, df = np.zeros(len(g)), np.zeros(len(g))
    for u in units:
        if "ankle_dorsiflexion" not in load_paths()[u.path].coordinates:
            continue  # gives no ankle torque (a knee muscle of the leg's set)
        path = load_paths()[u.path].scaled(scale)
        l_mt, v_mt = path.length(q), path.lengthening_velocity(q, qd)
        r = path.moment_arm("ankle_dorsiflexion", q)
        torque = r * np.asarray(tendon_force(1.0, l_mt, v_mt, u.mtu, u.fibre), float)
        pf += np.minimum(torque, 0.0)
        df += np.maximum(torque, 0.0)
    return pf, df


def capacity_check(trial: ProcessedTrial, fibres: str | tuple, plantarflexor_F0: float | None = None,
                   muscles: MuscleSet = STUDY_MUSCLES) -> dict:
    """Where and by how much the ankle demand exceeds the capacity: the fraction of the cycle,
    the largest excess (N m), the demand and capacity there, and the crank-angle ranges (deg)."""
    demand = trial.grid["load_ankle_dorsiflexion_Nm"].to_numpy()
    pf, df = ankle_capacity(trial, fibres, plantarflexor_F0, muscles)
    excess = np.maximum(pf - demand, 0.0) + np.maximum(demand - df, 0.0)
    over = excess > 0
    k = int(np.argmax(excess))
    crank = np.degrees(trial.grid["crank_angle_rad"].to_numpy())
    ranges, start = [], None
    for i, flag in enumerate(over):
        if flag and start is None:
            start = i
        if start is not None and (not flag or i == len(over) - 1):
            end = i if flag else i - 1
            ranges.append([round(float(crank[start]), 1), round(float(crank[end]), 1)])
            start = None
    # the cycle's nodes are equally spaced in time; the last repeats the first
    fraction = float(over[:-1].mean())
    t = trial.grid["time_s"].to_numpy()
    # the least share of the net ankle torque a reserve must give (muscles at capacity wherever
    # the demand is beyond it), to read the simulated reserve share against
    excess_share = float(np.trapezoid(excess, t) / max(np.trapezoid(np.abs(demand), t), 1e-12))
    return {"fibres": fibres if isinstance(fibres, str) else "-".join(f.name for f in fibres),
            "muscles": muscles.name, "exceeded": bool(over.any()), "fraction_of_cycle": fraction,
            "excess_share_of_demand": excess_share,
            "max_excess_nm": float(excess[k]), "demand_at_max_nm": float(demand[k]),
            "capacity_at_max_nm": float(pf[k] if demand[k] < 0 else df[k]),
            "crank_angle_at_max_deg": float(crank[k]), "crank_angle_ranges_deg": ranges,
            "peak_plantarflexor_demand_nm": float(-demand.min())}


def check_all(trial: ProcessedTrial, muscles: MuscleSet = STUDY_MUSCLES) -> dict[str, dict]:
    """The check for both of the study's fibre combinations."""
    return {f: capacity_check(trial, f, muscles=muscles) for f in FIBRE_COMBINATIONS}
