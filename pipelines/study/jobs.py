"""What the study simulates: one job per simulation, and the scaling rule's reference jobs.

The study's design: 3 cyclists x 6 conditions x 2 fibre combinations x 2 costs (72 pedalling), the
isometric task x 2 x 2 (4), and the sensitivity study of section 4 (one property at a time
differing between the two plantarflexor fibres, all else mixed; one cyclist, 60 rpm / 13 N m, both
costs). The trials beyond that design (a real cyclist's recording) run with every other named
muscle set that suits the knee too. `study_plan` gathers a run's jobs and references
(pipelines.study.run runs them); pipelines.study.batch runs any list of jobs, cached.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from model.defaults import (DEFAULT_SETTINGS, FAST, FIBRE_COMBINATIONS, MIXED, MUSCLE_SETS, REFERENCE_SIMULATION,
                            SLOW, STUDY_MUSCLES, TENDON_STRAIN_AT_F0, ModelSettings)
from model.cost_scaling import settings_for_cost
from model.fibres import FibreType
from model.muscle_sets import drives_the_knee
from pipelines.processing.processed import trial_metas

SENSITIVITY_TRIAL = ("C01", "60rpm_13Nm")


def _variant(prop: str) -> tuple[FibreType, FibreType]:
    """Two mixed fibres that differ only in `prop`, taking the slow and fast values."""
    fields = {"V0": ("V0",), "curvature": ("k",), "time_constants": ("tau_act", "tau_deact")}[prop]
    a = replace(MIXED, name=f"mixed-slow-{prop}", **{f: getattr(SLOW, f) for f in fields})
    b = replace(MIXED, name=f"mixed-fast-{prop}", **{f: getattr(FAST, f) for f in fields})
    return a, b


SENSITIVITY = {f"sens-{p}": _variant(p) for p in ("V0", "curvature", "time_constants")}


@dataclass(frozen=True)
class Job:
    sim_id: str
    task: str            # pedalling, isometric, sensitivity
    trial: str           # processed trial name, e.g. C01_60rpm_13Nm
    fibres: str          # slow-fast, mixed-mixed, or a sensitivity variant
    cost: str            # act, meta
    seed: int = 0
    settings: ModelSettings = DEFAULT_SETTINGS  # cost constants, curves, peak efficiencies

    @property
    def fibre_types(self) -> tuple[FibreType, ...]:
        return FIBRE_COMBINATIONS.get(self.fibres) or SENSITIVITY[self.fibres]

    @property
    def muscles(self) -> str:
        return self.settings.muscles.name


def variant_suffix(settings: ModelSettings) -> str:
    """What names a simulation's variant after trial_fibres_cost: the muscle set's name unless it
    is the study's, and "compliant-tendon" (with its strain at F0 unless the default's) for a
    compliant tendon; "" for the study's."""
    suffix = "" if settings.muscles == STUDY_MUSCLES else f"_{settings.muscles.name}"
    if settings.tendon.compliant:
        default = settings.tendon.strain_at_F0 == TENDON_STRAIN_AT_F0
        suffix += "_compliant-tendon" + ("" if default else f"-{settings.tendon.strain_at_F0:g}")
    return suffix


def sim_id(trial: str, fibres: str, cost: str, settings: ModelSettings) -> str:
    """trial_fibres_cost and the variant's suffix (`variant_suffix`)."""
    return f"{trial}_{fibres}_{cost}{variant_suffix(settings)}"


def beyond_the_study(meta: dict) -> bool:
    """A pedalling trial outside the study's design (a real cyclist's recording): simulated with
    every named muscle set beside the batch's own (pipelines.study.run.run_simulations)."""
    return meta["task"] == "pedalling" and not meta.get("study_condition", False)


def reference_trial(processed: Path) -> tuple[str, str]:
    """The trial of the scaling rule's reference simulation (model.defaults.REFERENCE_SIMULATION)
    and why it is that one: C01's 60rpm_13Nm when present, otherwise the first slow-fast pedalling
    trial at the lowest cadence (then lowest torque, then name). Raises if there is no pedalling
    trial at all."""
    cyclist, condition, _ = REFERENCE_SIMULATION
    wanted = f"{cyclist}_{condition}"
    if (processed / cyclist / f"{wanted}.csv").is_file():
        return wanted, f"{wanted}, the project's reference simulation (model.defaults.REFERENCE_SIMULATION)"
    found = []
    for csv, meta in trial_metas(processed):
        if meta.get("task") == "pedalling":
            found.append((float(meta.get("cadence_rpm", 0.0)), float(meta.get("torque_nm", 0.0)), csv.stem))
    if not found:
        raise ValueError(f"{processed}: no processed pedalling trial, so the scaling rule has no "
                         "reference simulation; process at least one pedalling trial")
    cadence, _, trial = min(found)
    return trial, (f"{trial} ({wanted} is not among the processed trials: the first pedalling trial at "
                   f"the lowest cadence, {cadence:g} rpm)")


def study_jobs(processed: Path, sensitivity: bool = True, seed: int = 0,
               settings: ModelSettings = DEFAULT_SETTINGS, only_beyond_study: bool = False) -> list[Job]:
    """Every simulation of the study for the processed trials present, with these settings (a
    min-activation job without the eq. 2.4 constants: model.cost_scaling.settings_for_cost);
    `only_beyond_study`: only the trials outside the study's design (`beyond_the_study`)."""
    jobs = []
    for csv, meta in trial_metas(processed):
        trial = csv.stem
        task = meta["task"]
        if only_beyond_study and not beyond_the_study(meta):
            continue
        for fibres in FIBRE_COMBINATIONS:
            for cost in ("act", "meta"):
                jobs.append(Job(sim_id(trial, fibres, cost, settings), task, trial, fibres, cost, seed,
                                settings_for_cost(settings, cost)))
        if sensitivity and (meta["subject"], meta["trial"]) == SENSITIVITY_TRIAL:
            for variant in SENSITIVITY:
                for cost in ("act", "meta"):
                    jobs.append(Job(sim_id(trial, variant, cost, settings), "sensitivity", trial, variant, cost, seed,
                                    settings_for_cost(settings, cost)))
    return jobs



def _fields(j: Job) -> dict[str, str]:
    cyclist, condition = j.trial.split("_", 1)
    return {"cyclist": cyclist, "condition": condition, "fibres": j.fibres, "cost": j.cost, "task": j.task,
            "muscles": j.muscles}


def select(jobs: list[Job], only: list[str] | None) -> list[Job]:
    """The jobs that --only names: each term is a cyclist, a condition label (or 'isometric'), a
    fibre combination, a cost or a task; terms of one kind are alternatives, kinds combine, so
    `--only C01 60rpm_13Nm 140rpm_13Nm` is cyclist C01 at either condition. An unknown term is an
    error that lists the known ones."""
    if not only:
        return jobs
    known: dict[str, set[str]] = {}
    for j in jobs:
        for kind, value in _fields(j).items():
            known.setdefault(kind, set()).add(value)
    wanted: dict[str, set[str]] = {}
    for term in only:
        kinds = [k for k, values in known.items() if term in values]
        if not kinds:
            raise ValueError(f"--only {term!r} matches no simulation; known: " + "; ".join(
                f"{k}: {', '.join(sorted(v))}" for k, v in known.items()))
        for k in kinds:
            wanted.setdefault(k, set()).add(term)
    return [j for j in jobs if all(_fields(j)[k] in v for k, v in wanted.items())]


def reference_job(trial: str, settings: ModelSettings, seed: int = 0) -> Job:
    """The scaling rule's reference simulation: `trial`, slow-fast, min-activation, with
    `settings` (only their curves and peak efficiencies matter: they fix the metabolic term at
    that optimum; model/cost_scaling.py)."""
    fibres = REFERENCE_SIMULATION[2]
    return Job(sim_id(trial, fibres, "act", settings) + "_scaling-reference", "pedalling", trial, fibres,
               "act", seed, settings_for_cost(settings, "act"))


def other_muscle_sets(settings: ModelSettings) -> list[ModelSettings]:
    """The settings with each named muscle set other than their own (model.defaults.MUSCLE_SETS)
    that suits their knee: a set of knee muscles (model.muscle_sets.drives_the_knee) where the
    knee is driven by muscles, the others where it has the study's ideal actuator (whose knee
    muscles would be idle). The trials beyond the study's design run with these too
    (`beyond_the_study`)."""
    muscles_drive = settings.knee == "muscles"
    return [replace(settings, muscles=s) for s in MUSCLE_SETS.values()
            if s != settings.muscles and drives_the_knee(s) == muscles_drive]


def batch_jobs(processed: Path, sensitivity: bool, settings: ModelSettings,
               others: list[ModelSettings]) -> list[Job]:
    """The study's jobs with `settings`, and those of the trials beyond its design with each of
    `others`."""
    jobs = study_jobs(processed, sensitivity, settings=settings)
    for s in others:
        jobs += study_jobs(processed, False, settings=s, only_beyond_study=True)
    return jobs


@dataclass(frozen=True)
class StudyPlan:
    """One run's simulations (`study_plan`): the settings of each muscle set they use (`sets`,
    the study's first), their jobs, and each set's scaling-rule reference (`references`, all on
    `reference`, the trial `reference_trial` chose; `note` says why that one). `undeclared`: the
    sets whose s_meta the rule gives before their metabolic jobs can run (`rule_first`, then
    `ruled`)."""

    processed: Path
    sensitivity: bool
    only: tuple[str, ...] | None
    sets: tuple[ModelSettings, ...]
    jobs: tuple[Job, ...]
    references: tuple[Job, ...]
    reference: str
    note: str
    undeclared: tuple[ModelSettings, ...] = ()

    def rule_first(self) -> list[Job]:
        """What runs before the rule is known: the undeclared sets' references (in their order)
        and the jobs that read no eq. 2.4 constant (min-activation)."""
        refs = [r for s, r in zip(self.sets, self.references) if any(s == u for u in self.undeclared)]
        return [*refs, *(j for j in self.jobs if j.cost == "act")]

    def ruled(self, ruled: list[ModelSettings]) -> StudyPlan:
        """The plan with each undeclared set's settings replaced by the rule's (`ruled`, in
        `undeclared`'s order), its jobs and references made again with them."""
        sets = [next((r for u, r in zip(self.undeclared, ruled) if u == s), s) for s in self.sets]
        jobs = select(batch_jobs(self.processed, self.sensitivity, sets[0], sets[1:]), self.only)
        return replace(self, sets=tuple(sets), jobs=tuple(jobs), undeclared=(),
                       references=tuple(reference_job(self.reference, s) for s in sets))


def study_plan(processed: Path, settings: ModelSettings = DEFAULT_SETTINGS, sensitivity: bool = True,
               only: list[str] | None = None, rule_for_every_set: bool = False) -> StudyPlan:
    """The run's jobs with `settings` (`batch_jobs`, the trials beyond the study's design with
    each of `other_muscle_sets` too, those `only` names: `select`), the sets they use, and the
    scaling rule's reference of each. A set that declares no s_meta (model.muscle_sets) is
    undeclared: it gets the rule's; with `rule_for_every_set`, so does every set, its declared
    s_meta kept only where the rule gives it (as the robustness sweeps run a point)."""
    candidates = other_muscle_sets(settings)
    jobs = select(batch_jobs(processed, sensitivity, settings, candidates), only)
    sets = [settings, *(s for s in candidates if any(j.settings.muscles == s.muscles for j in jobs))]
    trial, note = reference_trial(processed)
    undeclared = [s for s in sets if rule_for_every_set or s.resolved().cost_constants.s_meta is None]
    return StudyPlan(Path(processed), sensitivity, tuple(only) if only else None, tuple(sets), tuple(jobs),
                     tuple(reference_job(trial, s) for s in sets), trial, note, tuple(undeclared))
