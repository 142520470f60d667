"""`python -m pipelines.robustness`: the robustness sweeps (pipelines.study.robustness)."""
import sys

from pipelines.study.robustness import main

if __name__ == "__main__":
    sys.exit(main())
