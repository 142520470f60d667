"""The skeleton's equations as committed generated source: equal to the sympy derivation they
come from (`python -m pipelines.refit.skeleton_derivation` writes them), and used without sympy."""
import pytest
import numpy as np

from model import skeleton


@pytest.mark.slow
def test_the_generated_equations_equal_the_symbolic_derivation():
    import sympy as sp
    M, f = skeleton.symbolic_equations()
    names = skeleton.ARGS + skeleton.PARAMS
    rng = np.random.default_rng(1)
    values = dict(zip(names, rng.uniform(-1.0, 1.0, len(names))))
    subs = {sp.Symbol(n): v for n, v in values.items()}
    M_gen, f_gen = skeleton.derive().terms(*values.values())  # the committed file's
    np.testing.assert_allclose(M_gen, [float(M[i, j].subs(subs)) for i in range(2) for j in range(2)], rtol=1e-12)
    np.testing.assert_allclose(f_gen, [float(f[r].subs(subs)) for r in range(2)], rtol=1e-12)


def test_no_sympy_is_imported_to_use_the_equations():
    import subprocess
    import sys
    code = ("import sys; from model.skeleton import derive; derive(); "
            "import model.ocp, solving.solution; print('sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
