"""Check that the solver chain is complete: `python -m pipelines.runtime.check_setup [--route ...]`.

Prints one line and exits 0 when it is; otherwise names the missing piece and the fixing command
and exits 1. `--route all` (the default) checks both routes to Ipopt: the compiled one (CasADi and
its Ipopt plugin, milliseconds) and the reference one (Pyomo + cyipopt + PyNumero's ASL, whose
cyipopt import costs about a second); `--route default` only the route simulations use.

A check that passes is stamped (data/setup_check.json) on a fingerprint of what it depends on:
the interpreter, the packages' versions and folders, the libraries' paths, sizes and times, and
LD_LIBRARY_PATH. `--if-stale` (what `python -m pipelines.reproduce` does) trusts the stamp while
the fingerprint is unchanged, which costs milliseconds; anything installed, removed or rebuilt
changes the fingerprint, and the full check runs again with its messages.
"""
from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import os
import sys
from pathlib import Path

from solving.routes import (PROJECT_ROOT, SolverSetupError, check_compiled_route, check_solver_chain,
                          default_route, pyomo_config_dir)

#: where a passed check is stamped (data/ is ignored by git); OCP_SETUP_STAMP overrides it
SETUP_STAMP = Path(os.environ.get("OCP_SETUP_STAMP", PROJECT_ROOT / "data" / "setup_check.json"))
#: the Python packages of each route (import name, distribution name)
ROUTE_PACKAGES = {"compiled": (("casadi", "casadi"),),
                  "reference": (("pyomo", "pyomo"), ("packaging", "packaging"), ("cyipopt", "cyipopt-wheels"))}


def _stat(path: Path | str | None) -> list:
    try:
        st = os.stat(path)  # type: ignore[arg-type]
        return [str(path), st.st_size, st.st_mtime_ns]
    except (OSError, TypeError):
        return [str(path), "missing"]


def _package(name: str, dist: str) -> list:
    """A package's version and the times of its folder and of the files in it (a file added,
    removed or replaced changes them), found without importing it."""
    from importlib import metadata
    try:
        version = metadata.version(dist)
    except metadata.PackageNotFoundError:
        version = "absent"
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.origin:
        return [name, version, "not importable"]
    folder = Path(spec.origin).parent
    files = sorted(folder.glob("*.so*")) + [Path(spec.origin)]
    return [name, version, _stat(folder), [_stat(f) for f in files]]


def chain_fingerprint(route: str) -> str:
    """SHA-256 of everything the check of `route` ("compiled" or "reference") depends on."""
    import ctypes.util
    parts: list = [sys.executable, sys.version, route,
                   os.environ.get("LD_LIBRARY_PATH", "")]
    parts += [_package(n, d) for n, d in ROUTE_PACKAGES[route]]
    if route == "reference":
        lib = pyomo_config_dir() / "lib" / "libpynumero_ASL.so"
        parts += [str(pyomo_config_dir()), _stat(lib), ctypes.util.find_library("amplsolver")]
    return hashlib.sha256(json.dumps(parts, default=str).encode()).hexdigest()


def _read_stamp() -> dict:
    try:
        return json.loads(SETUP_STAMP.read_text())
    except (FileNotFoundError, ValueError):
        return {}


def checked_routes(routes: set[str]) -> set[str]:
    """Those of `routes` whose last check passed with the same fingerprint as now."""
    stamp = _read_stamp()
    return {r for r in routes if stamp.get(r) == chain_fingerprint(r)}


def record_passed(routes: set[str]) -> None:
    """Stamp the routes that just passed (others keep their stamps)."""
    from pipelines.runtime.atomic import write_text_atomic
    stamp = _read_stamp() | {r: chain_fingerprint(r) for r in routes}
    try:
        write_text_atomic(SETUP_STAMP, json.dumps(stamp, indent=1, sort_keys=True) + "\n")
    except OSError:  # a read-only checkout: the check still passed, it just runs again next time
        pass


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipelines.runtime.check_setup", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--route", choices=["all", "default", "compiled", "reference"], default="all")
    ap.add_argument("--if-stale", action="store_true",
                    help="trust the last passed check if nothing it depends on changed since")
    args = ap.parse_args(argv)
    route = default_route() if args.route == "default" else args.route
    wanted = set()
    if route in ("all", "compiled"):
        wanted.add("compiled")
    if route in ("all", "reference"):
        wanted.add("reference")
    if args.if_stale and checked_routes(wanted) == wanted:
        print(f"solver chain OK ({', '.join(sorted(wanted))} route: as last checked, nothing it "
              "depends on has changed)")
        return 0
    checked = []
    try:
        if "compiled" in wanted:
            check_compiled_route()
            checked.append("CasADi + its Ipopt")
        if "reference" in wanted:
            check_solver_chain()
            checked.append(f"Pyomo + cyipopt + PyNumero ASL from {pyomo_config_dir()}")
    except SolverSetupError as exc:
        print(exc, file=sys.stderr)
        return 1
    record_passed(wanted)
    print(f"solver chain OK ({'; '.join(checked)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
