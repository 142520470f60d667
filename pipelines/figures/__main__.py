"""`python -m pipelines.figures`: a figure (pipelines.figures.paper)."""
import sys

from pipelines.figures.paper import main

if __name__ == "__main__":
    sys.exit(main())
