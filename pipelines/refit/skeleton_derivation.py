"""Write the skeleton's equations of motion again: `python -m pipelines.refit.skeleton_derivation`.

Derives them with sympy (model.skeleton.symbolic_equations, Kane's method) and writes the Python
source that the model imports, `model/skeleton_equations.py` (atomically). Run it after an edit
of the derivation and commit the file; no other run needs sympy. `tests/test_skeleton_equations.py`
checks that the committed file equals the derivation.
"""
from __future__ import annotations

import argparse
import sys

from model.skeleton import GENERATED, generated_source
from pipelines.runtime.atomic import write_text_atomic


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.refit.skeleton_derivation", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.parse_args(argv)
    text = generated_source()
    if GENERATED.is_file() and GENERATED.read_text() == text:
        print(f"{GENERATED} is the derivation's already: unchanged")
        return 0
    write_text_atomic(GENERATED, text)
    print(f"wrote {GENERATED}: commit it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
