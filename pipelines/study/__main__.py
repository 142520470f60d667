"""`python -m pipelines.study`: the batch and its statistics (pipelines.study.run)."""
import sys

from pipelines.study.run import main

if __name__ == "__main__":
    sys.exit(main())
