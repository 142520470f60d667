import numpy as np
import pytest


def central_derivatives(f, x, h):
    """First and second central differences of f at x with step h."""
    return (f(x + h) - f(x - h)) / (2 * h), (f(x + h) - 2 * f(x) + f(x - h)) / h**2


def one_sided_derivatives(f, x0, h, side):
    """First and second derivatives of f at x0 from one side only (side=+1 right, -1 left),
    second-order accurate, using points x0, x0 +/- h, ..., so a kink or a jump in curvature at x0
    shows up as a difference between the two sides."""
    x = x0 + side * h * np.arange(4)
    y = np.array([f(xi) for xi in x])
    d1 = side * (-3 * y[0] + 4 * y[1] - y[2]) / (2 * h)
    d2 = (2 * y[0] - 5 * y[1] + 4 * y[2] - y[3]) / h**2
    return d1, d2


def assert_c2_at(f, x0, h=1e-4, rtol=2e-3, atol=1e-6):
    """f, f' and f'' from the left and the right of x0 agree."""
    l1, l2 = one_sided_derivatives(f, x0, h, -1)
    r1, r2 = one_sided_derivatives(f, x0, h, +1)
    assert f(x0 - 1e-12) == pytest.approx(f(x0 + 1e-12), abs=1e-9)
    assert l1 == pytest.approx(r1, rel=rtol, abs=atol), f"first derivative jumps: {l1} vs {r1}"
    assert l2 == pytest.approx(r2, rel=rtol, abs=atol), f"second derivative jumps: {l2} vs {r2}"
    return (l1 + r1) / 2, (l2 + r2) / 2


def nl_value_and_derivatives(expr_of, x0):
    """Value, first and second derivative of expr_of(x) at x0 as Ipopt sees them: the Pyomo
    expression is written to an NL model and evaluated by the AMPL Solver Library (PyNumero)."""
    import pyomo.environ as pyo
    from pyomo.contrib.pynumero.interfaces.pyomo_nlp import PyomoNLP

    from solving.routes import check_solver_chain

    check_solver_chain()
    m = pyo.ConcreteModel()
    m.x = pyo.Var(initialize=x0)
    m.obj = pyo.Objective(expr=expr_of(m.x))
    nlp = PyomoNLP(m)
    nlp.set_primals(np.array([x0], dtype=float))
    value = nlp.evaluate_objective()
    grad = nlp.evaluate_grad_objective()[0]
    nlp.set_duals(np.zeros(nlp.n_constraints()))
    hess = nlp.evaluate_hessian_lag().toarray()[0, 0]
    return value, grad, hess


@pytest.fixture(scope="session")
def virtual_lab(tmp_path_factory):
    """The virtual lab's cohort (seed 0), recorded and processed once per test session:
    (root, processing report); root holds raw/, truth/ and processed/."""
    from pipelines.processing.process import process_all
    from pipelines.virtual_lab.record import record_cohort

    root = tmp_path_factory.mktemp("virtual_lab")
    record_cohort(root / "raw", root / "truth", seed=0, verbose=False)
    report = process_all(root / "raw", root / "processed", truth=root / "truth")
    return root, report


@pytest.fixture(scope="session")
def in_opensim():
    """in_opensim(fn, *args): fn(*args) in a process of its own that may import OpenSim (its
    bundled libcasadi clashes with casadi's, which this process loads: the compiled route).
    One spawned interpreter for the whole session; fn must be importable (a module-level
    function). Skips where the opensim extra is not installed."""
    import importlib.util
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    if importlib.util.find_spec("opensim") is None:
        pytest.skip("the opensim extra is not installed here")
    from concurrent.futures.process import BrokenProcessPool

    from pipelines.runtime.own_process import _mark  # work there that asks for a process of its own runs there
    pools = []

    def run(fn, *args):
        if not pools:
            pools.append(ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=_mark))
        try:
            return pools[0].submit(fn, *args).result()
        except BrokenProcessPool:  # the process died: the next call gets a new one
            pools.pop().shutdown(wait=False)
            raise

    yield run
    for pool in pools:
        pool.shutdown()


# --- The repository stands alone -----------------------------------------------------------------
# Every file the project opens while the tests run (in this process and in forked workers) is
# checked: a path beside the repository (for example the shared folder that a developer's checkout has
# but a user's clone does not) fails the test that opened it. Tests that point $REFERENCE_DATA
# elsewhere on purpose do so under tmp_path, which is not beside the repository.
import os  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
_OUTSIDE_LOG = Path(os.environ.setdefault(
    "OUTSIDE_READS_LOG", str(Path(os.environ.get("TMPDIR", "/tmp")) / f"outside-reads-{os.getpid()}.log")))


def _beside_repo(path) -> bool:
    try:
        p = Path(os.fsdecode(path)).absolute()
    except (TypeError, ValueError):
        return False
    return p.is_relative_to(REPO.parent) and not p.is_relative_to(REPO)


def _audit(event, args):
    if event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)) and _beside_repo(args[0]):
        with open(_OUTSIDE_LOG, "a") as f:  # the log itself lives in TMPDIR, not beside the repo
            f.write(f"{os.fsdecode(args[0])}\n")


sys.addaudithook(_audit)


@pytest.fixture(autouse=True)
def _no_reads_outside_the_repository():
    _OUTSIDE_LOG.unlink(missing_ok=True)
    yield
    if _OUTSIDE_LOG.is_file():
        paths = sorted(set(_OUTSIDE_LOG.read_text().split()))
        _OUTSIDE_LOG.unlink()
        pytest.fail(f"opened files outside the repository {REPO}: {paths}; the project's data must "
                    "live in it (reference_data/) or come from a folder the user names")


def pytest_collection_modifyitems(items):
    """Tests that run OpenSim (through the in_opensim fixture) are marked `opensim`, and `slow`
    too: the interpreter OpenSim needs of its own takes seconds to start."""
    for item in items:
        if "in_opensim" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.opensim)
            item.add_marker(pytest.mark.slow)
