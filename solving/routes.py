"""The solver chain: Pyomo -> PyNumero's ASL library -> cyipopt -> Ipopt.

`check_solver_chain()` tests each link in order and raises `SolverSetupError` naming the first
missing piece and the command that installs it; `make_solver()` returns a ready
`SolverFactory('cyipopt')` with the project's default Ipopt options.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import importlib
import os
from pathlib import Path
from typing import Any

PROJECT_ROOT = Path(__file__).resolve().parents[1]
#: Where `make setup` builds PyNumero's library; `PYOMO_CONFIG_DIR` overrides it.
PROJECT_PYOMO_DIR = PROJECT_ROOT / ".pyomo"
SETUP_COMMAND = "make setup"
#: Where the compiled route keeps its serialised solvers (solving.compiled_route), one file per model
#: structure; under data/, which git ignores. OCP_COMPILED_DIR overrides it.
COMPILED_DIR = Path(os.environ.get("OCP_COMPILED_DIR", PROJECT_ROOT / "data" / "compiled"))
#: The build PyNumero needs: Debian's ASL headers and library.
PYNUMERO_BUILD_COMMAND = (
    "PYOMO_CONFIG_DIR={dir} python -m pyomo.contrib.pynumero.build "
    "-DASL_INCLUDE_DIR=/usr/include/ampl-netlib-solvers "
    "-DASL_LIBRARY=/usr/lib/x86_64-linux-gnu/libamplsolver.so -DBUILD_AMPLASL_IF_NEEDED=OFF")

#: Ipopt settings shared by every solve. tol/constr_viol_tol: the study's constraint tolerance.
DEFAULT_IPOPT_OPTIONS: dict[str, Any] = {
    "tol": 1e-6,
    "constr_viol_tol": 1e-6,
    "max_iter": 3000,
    "honor_original_bounds": "yes",
    "print_level": 0,
    "sb": "yes",
}


#: The two routes from the Pyomo model to Ipopt (solving.solution.solve): "compiled" converts the
#: model to CasADi once per structure (solving.compiled_route); "reference" is Pyomo's cyipopt
#: interface. The compiled route is the default because tests/test_compiled_route.py shows both
#: reach the same optimum (relative objective difference < 1e-6) on trials of both tasks and
#: costs. OCP_SOLVER_ROUTE overrides it.
SOLVER_ROUTES = ("compiled", "reference")
DEFAULT_SOLVER_ROUTE = "compiled"


def default_route() -> str:
    """OCP_SOLVER_ROUTE if set (checked), else DEFAULT_SOLVER_ROUTE."""
    route = os.environ.get("OCP_SOLVER_ROUTE", DEFAULT_SOLVER_ROUTE)
    if route not in SOLVER_ROUTES:
        raise ValueError(f"OCP_SOLVER_ROUTE={route!r}: use one of {', '.join(SOLVER_ROUTES)}")
    return route


class SolverSetupError(RuntimeError):
    """A piece of the solver chain is missing; the message says which and how to install it."""

    def __init__(self, piece: str, detail: str, fix: str):
        self.piece, self.detail, self.fix = piece, detail, fix
        super().__init__(f"solver chain incomplete: {piece} is missing ({detail}).\n"
                         f"  Fix: {fix}")


def pyomo_config_dir() -> Path:
    """PYOMO_CONFIG_DIR if the user set it, else the project's own `.pyomo` folder."""
    return Path(os.environ.get("PYOMO_CONFIG_DIR", PROJECT_PYOMO_DIR)).resolve()


def _use_config_dir(config_dir: Path) -> None:
    # PyNumero looks in pyomo.common.envvar.PYOMO_CONFIG_DIR/lib at first use, not at import
    from pyomo.common import envvar
    from pyomo.contrib.pynumero.asl import AmplInterface
    envvar.PYOMO_CONFIG_DIR = str(config_dir)
    lib = config_dir / "lib" / "libpynumero_ASL.so"
    AmplInterface.libname = str(lib) if lib.exists() else None


def check_solver_chain(config_dir: Path | None = None,
                       asl_library: str | None = "amplsolver") -> None:
    """Raise SolverSetupError for the first missing link of the chain, else return None.

    config_dir : folder holding lib/libpynumero_ASL.so (default `pyomo_config_dir()`).
    asl_library : the system ASL library's name for ctypes.util.find_library, or a path.
    """
    config_dir = Path(config_dir) if config_dir else pyomo_config_dir()
    for module, package in (("pyomo", "pyomo"), ("packaging", "packaging"),
                            ("cyipopt", "cyipopt-wheels")):
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise SolverSetupError(f"the Python package {package}", str(exc),
                                   f"{SETUP_COMMAND} (or: pip install {package})") from None
    found = (asl_library if asl_library and os.path.sep in asl_library and
             os.path.exists(asl_library) else ctypes.util.find_library(asl_library or ""))
    if not found:
        raise SolverSetupError(
            "the AMPL Solver Library (Debian package libamplsolver-dev)",
            f"no library {asl_library!r} on this system",
            f"{SETUP_COMMAND} (or, as root: apt-get install libamplsolver-dev cmake)")
    lib = config_dir / "lib" / "libpynumero_ASL.so"
    if not lib.exists():
        raise SolverSetupError(
            "PyNumero's ASL library (libpynumero_ASL.so)", f"not found in {lib.parent}",
            f"{SETUP_COMMAND} (or: {PYNUMERO_BUILD_COMMAND.format(dir=config_dir)})")
    try:
        ctypes.CDLL(str(lib))
    except OSError as exc:
        raise SolverSetupError("a loadable libpynumero_ASL.so", str(exc),
                               f"rebuild it: rm -r {config_dir} && {SETUP_COMMAND}") from None
    _use_config_dir(config_dir)
    import pyomo.environ as pyo
    if not pyo.SolverFactory("cyipopt").available(exception_flag=False):
        raise SolverSetupError("a working cyipopt solver", "SolverFactory('cyipopt') is "
                               "not available", f"{SETUP_COMMAND}")


def check_compiled_route() -> None:
    """Raise SolverSetupError unless CasADi and its Ipopt plugin load (milliseconds)."""
    try:
        import casadi
    except ImportError as exc:
        raise SolverSetupError("the Python package casadi", str(exc),
                               f"{SETUP_COMMAND} (or: pip install casadi)") from None
    if not casadi.has_nlpsol("ipopt"):
        raise SolverSetupError("CasADi's Ipopt plugin", "casadi.has_nlpsol('ipopt') is False",
                               "reinstall casadi: pip install --force-reinstall casadi, or use "
                               "--solver-route reference")


_CHECKED: set = set()
_COMPILED_IMPORT_ERROR: list = []


def compiled_route_error() -> str | None:
    """None if CasADi imports in this process, else why not (then `solving.solution.solve` uses
    the reference route). OpenSim 4.6 bundles its own libcasadi.so.3.7 with the same soname as
    the casadi package's, so a process that imported opensim first cannot load casadi: the
    pipelines run OpenSim in a process of its own (pipelines.runtime.own_process)."""
    if not _COMPILED_IMPORT_ERROR:
        try:
            import casadi  # noqa: F401
            _COMPILED_IMPORT_ERROR.append(None)
        except ImportError as exc:
            _COMPILED_IMPORT_ERROR.append(f"{type(exc).__name__}: {exc}"
                                          + (" (opensim, imported first, bundles another libcasadi)"
                                             if "opensim" in __import__("sys").modules else ""))
    return _COMPILED_IMPORT_ERROR[0]


def make_solver(options: dict[str, Any] | None = None):
    """SolverFactory('cyipopt') after `check_solver_chain()` (once per process and config
    folder), with DEFAULT_IPOPT_OPTIONS updated by `options`."""
    config_dir = pyomo_config_dir()
    if config_dir not in _CHECKED:
        check_solver_chain(config_dir)
        _CHECKED.add(config_dir)
    import pyomo.environ as pyo
    solver = pyo.SolverFactory("cyipopt")
    solver.config.options.update({**DEFAULT_IPOPT_OPTIONS, **(options or {})})
    return solver
