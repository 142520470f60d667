"""A simulation's files: `write_result` writes `<out>/<stem>.json` (scalars: status, Ipopt's
message and iterations, cost terms and shares, timings) and, if it solved, `.csv` (the time
series), each to a temporary name then renamed; a failed solve writes only its JSON (status
"failed"). Without Pyomo: the batch's parent caches its workers' results here."""
from __future__ import annotations

import json
from pathlib import Path

from pipelines.runtime.atomic import write_atomic, write_text_atomic
from solving.result import Result


def write_result(result: Result, out: Path, stem: str, extra: dict | None = None) -> Path:
    scalars = {**(extra or {}), **result.scalars()}
    if result.ok:
        write_atomic(out / f"{stem}.csv", lambda p: result.series.to_csv(p, index=False, float_format="%.10g"))
    write_text_atomic(out / f"{stem}.json", json.dumps(scalars, indent=1, default=float) + "\n")
    return out / f"{stem}.json"
