"""One simulation: the problem for a processed trial built (in this process's model of its
structure), solved and written. The batch's workers run `simulate` (pipelines.study.batch.JOB_CODE:
what this module imports is the code a cached result depends on, so it holds the simulation and
nothing else); the command `python -m pipelines.simulate` is pipelines/simulate.py, and a
result's files are written by pipelines.study.result_files.
"""
from __future__ import annotations

from pathlib import Path

from model.defaults import DEFAULT_SETTINGS, ModelSettings
from model.ocp import build_model, set_fibres, set_trial
from solving.solution import Result, solve
from model.defaults import STUDY_MUSCLES
from model.muscle_sets import MuscleSet
from pipelines.processing.processed import ProcessedTrial, load_trial
from pipelines.processing.calibration import SubjectModel

#: Built models of this process, one per structure (number of fibre types, the cost (the two
#: built-in ones are one: model.ocp.cost_act), nodes, the settings and ankle support as
#: model.declaration.structure_key_settings): a simulation only puts its fibres, cost constants
#: (which select the built-in cost), ankle support and trial into the model (model.ocp.set_fibres,
#: set_cost_constants, set_ankle_support, set_trial), and the compiled route's solver, made with the model, is
#: reused with it (batch workers solve many trials per process). Least recently used first.
_MODELS: dict = {}
#: built models a process keeps: a robustness sweep visits many settings, each its own structure
#: (about 50-100 MB each with its compiled solver); the batch's jobs come grouped by settings, so
#: a model evicted here is rarely needed again
MAX_MODELS = 6


def model_for(fibres, cost, nodes: int, ankle_support: str = "none",
              settings: ModelSettings = DEFAULT_SETTINGS):
    """The process's model of this structure (built at first use) with these fibres in it; the
    settings' muscle set is part of the structure."""
    from model.defaults import FIBRE_COMBINATIONS
    from model.declaration import structure_key_settings
    from model.ocp import COSTS, constants_for, set_ankle_support, set_cost_constants
    n = len(FIBRE_COMBINATIONS[fibres] if isinstance(fibres, str) else tuple(fibres))
    built_in = cost in COSTS or cost in COSTS.values()  # one structure (model.ocp.cost_act)
    key = (n, "built-in" if built_in else cost, nodes, *structure_key_settings(settings, built_in, ankle_support))
    m = _MODELS.pop(key, None)
    if m is None:
        m = build_model(fibres, cost, nodes, ankle_support=ankle_support, settings=settings)
    _MODELS[key] = m  # most recently used last
    while len(_MODELS) > MAX_MODELS:
        _MODELS.pop(next(iter(_MODELS)))
    set_fibres(m, fibres)
    set_cost_constants(m, constants_for(settings, cost))
    set_ankle_support(m, ankle_support)
    return m


def load_inputs(processed: Path, trial: str):
    subject = trial.split("_")[0]
    folder = processed / subject
    tr = load_trial(folder / f"{trial}.csv")
    model = SubjectModel.from_json((folder / tr.meta["model_file"]).read_text())
    return tr, model


def ankle_support_for(trial: ProcessedTrial, fibres: str | tuple,
                      muscles: MuscleSet = STUDY_MUSCLES) -> str:
    """The ankle support of a simulation of the trial with these fibres and muscles: "none" for
    the study's trials and wherever the muscles can give the demand (pipelines.processing.ankle_capacity.capacity_check), else the
    trial's `ankle_support_if_exceeded`, set when it was processed ("reserve" for a real
    cyclist's; pipelines.processing.outputs.add_ankle_checks)."""
    from pipelines.processing.ankle_capacity import capacity_check
    meta = trial.meta
    if meta.get("study_condition", False):
        return "none"
    if not capacity_check(trial, fibres, muscles=muscles)["exceeded"]:
        return "none"
    return meta.get("ankle_support_if_exceeded", meta.get("ankle_support", "none"))


def simulate(processed: Path, trial: str, fibres: str, cost: str, seed: int = 0,
             options: dict | None = None, route: str | None = None,
             ankle_support: str | None = None,
             settings: ModelSettings = DEFAULT_SETTINGS) -> Result:
    """One simulation in this process's model of its structure (`model_for`). `ankle_support`:
    None: as the capacity check of the trial with these fibres and the settings' muscles decides
    ("none" for the study's trials: `ankle_support_for`). `settings`: the model's
    constants and muscles (model.defaults.ModelSettings)."""
    import time
    tr, subject_model = load_inputs(processed, trial)
    support = ankle_support or ankle_support_for(tr, fibres, settings.muscles)
    t0 = time.perf_counter()
    m = model_for(fibres, cost, len(tr.grid) - 1, support, settings)
    t1 = time.perf_counter()
    set_trial(m, tr, subject_model, seed)
    m.build_seconds = time.perf_counter() - t0
    result = solve(m, options, route)
    result.timings |= {"model_s": t1 - t0, **m.trial_timings}
    add_ankle_support(result, m)
    add_knee_support(result, m)
    return result


def reserve_share(series, reserve: str, muscles: str) -> float:
    """A reserve's share of a joint's net torque over the cycle, int |tau_res| dt /
    int |tau_mus + tau_res| dt, from the reported series' columns of the two torques (N m)."""
    import numpy as np
    tau, t = series[reserve].to_numpy(), series["time_s"].to_numpy()
    net = series[muscles].to_numpy() + tau
    return float(np.trapezoid(np.abs(tau), t) / np.trapezoid(np.abs(net), t))


def add_knee_support(result: Result, m) -> None:
    """What drove the knee (model.defaults.KNEE_SUPPORTS) and, with its muscles, the share of the
    net knee torque its penalised ideal actuator still gave (`reserve_share`). The study's
    runs record nothing here, so their results are as before."""
    if m.knee == "actuator":
        return
    result.terms["knee_support"] = m.knee
    if result.ok:
        result.terms["knee_reserve_share"] = reserve_share(result.series, "knee_actuator_nm",
                                                           "knee_muscle_torque_nm")


def add_ankle_support(result: Result, m) -> None:
    """The ankle support the problem used and, with a reserve, its share of the net ankle
    torque (`reserve_share`)."""
    result.terms["ankle_support"] = m.ankle_support
    if result.ok and m.ankle_support == "reserve":
        result.terms["reserve_share"] = reserve_share(result.series, "ankle_reserve_torque_nm",
                                                      "ankle_muscle_torque_nm")
