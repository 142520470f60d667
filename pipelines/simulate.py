"""`python -m pipelines.simulate`: one simulation (pipelines.study.simulate)."""
import sys

from pipelines.study.simulate import main

if __name__ == "__main__":
    sys.exit(main())
