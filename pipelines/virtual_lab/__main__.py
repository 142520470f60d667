"""`python -m pipelines.virtual_lab`: the virtual lab's recordings (pipelines.virtual_lab.record)."""
import sys

from pipelines.virtual_lab.record import main

if __name__ == "__main__":
    sys.exit(main())
