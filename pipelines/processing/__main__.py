"""`python -m pipelines.processing`: processing (pipelines.processing.process)."""
import sys

from pipelines.processing.process import main

if __name__ == "__main__":
    sys.exit(main())
