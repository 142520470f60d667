"""Which process draws the study's result figures (pipelines.figures.results draws them): the
batch's workers, one task a figure, when they share this machine's files, or this process.
Nothing here imports matplotlib: the process that hands the figures to its workers need not
load it."""
from __future__ import annotations

from pathlib import Path

from pipelines.runtime.own_process import call

#: the figures drawn from the batch, by name (study_figures draws any subset of them)
STUDY_FIGURES = ("fig2", "fig5", "fig6", "fig7", "fig4", "real_cyclist", "emg")
#: the order workers take them in (`study_figures` with an executor): the slowest first, so that
#: no long one is left for the end (measured here: the real cyclists' two figures about 3 s,
#: Figure 5 and the EMG comparison's two about 2 s each, Figure 2 about 1 s, the rest under)
DRAWING_ORDER = ("real_cyclist", "fig5", "emg", "fig2", "fig6", "fig7", "fig4")
#: the function that draws them in a process, by name (imported where it runs: `call`)
DRAW = "pipelines.figures.results:draw_study_figures"


def study_figures(study, processed: Path, out: Path, names: tuple[str, ...] = STUDY_FIGURES,
                  executor=None) -> tuple[list[Path], dict]:
    """Figures 2 and 4-7, the real cyclists' and the EMG comparison's (those of them in `names`)
    from a study's result (pipelines.study.run.StudyResult); returns (paths written, {figure:
    why it failed}). With an executor that has workers running that share this machine's files
    (pipelines.runtime.executor: `local_workers`, more than one: the batch's, once its solves are
    done), each figure is drawn by one of them instead of one after another here; none is
    started for the figures alone (starting them costs more than drawing here)."""
    names = tuple(n for n in STUDY_FIGURES if n in names)
    if getattr(executor, "local_workers", 0) < 2 or len(names) < 2:
        return call(DRAW, study, processed, out, names)
    drawn: dict[str, list[Path]] = {}
    failed: dict[str, str] = {}
    tasks = {n: (DRAW, study, processed, out, (n,)) for n in sorted(names, key=DRAWING_ORDER.index)}
    for outcome in executor.run(call, tasks):
        if outcome.returned:
            drawn[outcome.key], failed_here = outcome.value
            failed |= failed_here
        else:  # raised outside a figure's own guard, or its worker died
            failed[outcome.key] = (outcome.error or outcome.crashed).strip().splitlines()[0]
    return [p for n in names for p in drawn.get(n, [])], failed
