"""What a result was computed on: one line naming the machine and the solver chain, recorded
with every simulation (so a cached result keeps the machine that produced it) and in the report."""
from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import json
import os
import platform
import sys
from functools import lru_cache
from pathlib import Path
from pipelines import REPOSITORY

#: the last description, stamped on a fingerprint of what it names (MACHINE_STAMP overrides):
#: importing cyipopt to ask its Ipopt version costs a second (it imports scipy)
MACHINE_STAMP = Path(os.environ.get("MACHINE_STAMP", REPOSITORY / "data" / "machine.json"))


@lru_cache(maxsize=1)
def machine_description() -> str:
    """Host, platform, cores, Python, Pyomo and Ipopt versions, e.g. for the report's timings."""
    from pipelines.runtime.check_setup import _package
    # this file's own bytes too: an edit of how the machine is described describes it again
    key = json.dumps([hashlib.sha256(Path(__file__).read_bytes()).hexdigest(),
                      platform.node(), platform.platform(), os.cpu_count(), sys.version,
                      _package("pyomo", "pyomo"), _package("cyipopt", "cyipopt-wheels"),
                      [(str(lib), lib.stat().st_size, lib.stat().st_mtime_ns) for lib in _casadi_ipopt_libraries()]],
                     default=str)
    try:
        stamp = json.loads(MACHINE_STAMP.read_text())
        if stamp.get("key") == key:
            return stamp["description"]
    except (OSError, ValueError, KeyError):
        pass
    description = _describe()
    try:
        from pipelines.runtime.atomic import write_text_atomic
        write_text_atomic(MACHINE_STAMP, json.dumps({"key": key, "description": description}) + "\n")
    except OSError:  # a read-only checkout: described again next time
        pass
    return description


def _describe() -> str:
    from importlib import metadata
    import pyomo
    try:
        import cyipopt
        ipopt = getattr(cyipopt, "IPOPT_VERSION", None) or "3.14 (cyipopt-wheels)"
        if isinstance(ipopt, tuple):
            ipopt = ".".join(map(str, ipopt))
        reference = f"Ipopt {ipopt} (cyipopt {cyipopt.__version__}: the reference route)"
    except ImportError:
        reference = "no Ipopt for the reference route (cyipopt unavailable)"
    try:
        compiled = f"Ipopt {casadi_ipopt_version()} (CasADi {metadata.version('casadi')}: the compiled route)"
    except metadata.PackageNotFoundError:
        compiled = "no Ipopt for the compiled route (CasADi unavailable)"
    return (f"{platform.node() or 'this machine'}: {platform.platform()}, {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, Pyomo {pyomo.__version__}, {compiled}, {reference}")


def casadi_ipopt_version() -> str:
    """The version of the Ipopt CasADi bundles (it solves the compiled route; cyipopt's may
    differ), asked of the library itself (GetIpoptVersion, Ipopt 3.14 and later) without
    importing CasADi."""
    for lib in _casadi_ipopt_libraries():
        try:
            get = ctypes.CDLL(str(lib)).GetIpoptVersion
        except (OSError, AttributeError):
            continue
        parts = [ctypes.c_int() for _ in range(3)]
        get(*map(ctypes.byref, parts))
        return ".".join(str(p.value) for p in parts)
    return "of unknown version"


def _casadi_ipopt_libraries() -> list[Path]:
    """The Ipopt libraries in the casadi package's folder (none without CasADi)."""
    spec = importlib.util.find_spec("casadi")
    if spec is None or not spec.origin:
        return []
    return [lib for lib in sorted(Path(spec.origin).parent.glob("*ipopt*"))
            if lib.name.startswith(("libipopt.", "ipopt.", "libipopt-"))]
