"""`python -m pipelines.knee`: the study asked again in the leg driven by its muscles, and the
factorial on the cyclists with EMG (pipelines.study.knee_comparison), its tables and figure
(paper/results/knee_*.csv, paper/figures/knee_emg.png); the next `python -m pipelines.reproduce`
quotes them in the report's section "The knee driven by its muscles"."""
from __future__ import annotations

import sys

from pipelines.figures.knee_emg import knee_figure
from pipelines.study.knee_comparison import __doc__ as COMPARISON_DOC, run_comparison
from pipelines.study.model_options import comparison_stage


def main(argv=None) -> int:
    # --muscles, --knee and --tendon are set by the comparison's variants
    return comparison_stage("python -m pipelines.knee", COMPARISON_DOC, run_comparison,
                            lambda res, folder: knee_figure(res["factorial"], folder), argv)


if __name__ == "__main__":
    sys.exit(main())
