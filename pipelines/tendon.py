"""`python -m pipelines.tendon`: the whole study with a compliant tendon beside the rigid one
(pipelines.study.tendon_comparison), its tables and figure (paper/results/tendon_*.csv,
paper/figures/tendon.png); the next `python -m pipelines.reproduce` quotes them in the report's
section "What a compliant tendon changes"."""
from __future__ import annotations

import sys

from pipelines.figures.tendon_figure import tendon_figure
from pipelines.study.model_options import comparison_stage
from pipelines.study.tendon_comparison import __doc__ as COMPARISON_DOC, run_comparison


def main(argv=None) -> int:
    # --tendon-strain: the compliant tendon's strain at F0; --tendon is ignored
    return comparison_stage("python -m pipelines.tendon", COMPARISON_DOC, run_comparison,
                            lambda res, folder: tendon_figure(res["comparison"], folder), argv,
                            extra=lambda args: (args.tendon_strain,))


if __name__ == "__main__":
    sys.exit(main())
