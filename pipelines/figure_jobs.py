"""The study's result figures (Figures 2 and 4-7, the real cyclist's) as one side job that
draws them on both cores: half in the side process, half in a forked copy of it
(pipelines.side_jobs.in_two). Both halves start with matplotlib imported and warmed up by the
figures the side process drew before the batch, so the main line, which computes the
statistics meanwhile, never imports matplotlib."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import pandas as pd

from pipelines.side_jobs import in_two


def draw_study_figures(sims: pd.DataFrame, by_id: dict, processed: Path, out: Path,
                       halves: tuple[Sequence[str], Sequence[str]] | None = None) -> tuple[list[Path], dict]:
    """pipelines.study.run.study_figures for every study figure: (paths written, {figure: why it
    failed}). `halves` (the forked copy's figures, this process's): drawn at once on two cores;
    None draws them all here, one after the other (one core, or a process with threads)."""
    from pipelines.study.run import STUDY_FIGURES, study_figures
    if halves is None:
        return study_figures(sims, by_id, processed, out)
    # imported before the fork, so that the copy has them too (if the side process has not
    # drawn yet: a rerun in which only the results changed)
    import pipelines.figures.paper, pipelines.figures.real_cyclist, pipelines.figures.results  # noqa: F401, E401
    import matplotlib.backends.backend_pdf  # noqa: F401
    beside, here = (tuple(h) for h in halves)
    here += tuple(n for n in STUDY_FIGURES if n not in beside + here)  # none left out
    (more, more_failed), (figures, failed) = in_two(
        lambda: study_figures(sims, by_id, processed, out, beside),
        lambda: study_figures(sims, by_id, processed, out, here),
        # the copy itself failed (study_figures reports a figure's own failure): all its figures
        lambda why: ([], {n: why for n in beside}))
    figures = figures + more
    failed = {n: (failed | more_failed)[n] for n in STUDY_FIGURES if n in failed or n in more_failed}
    return figures, failed
