"""What a comparison stage's runs file says (tendon_runs.json, knee_runs.json), and whether its
results are still this checkout's: the report's sections of `make tendon` and `make knee`."""
from __future__ import annotations

import json
from pathlib import Path


def runs_and_staleness(runs_json: Path | None, processed: Path | None, target: str,
                       comparison: str) -> tuple[dict, list[str]]:
    """(the runs file's content, {} if missing; the report's lines saying that the results were
    computed from other code (the simulations' or the `comparison` module's) or other processed
    trials than `processed`'s, naming the make `target` that computes them again; none when they
    are current or `processed` is None)."""
    runs = json.loads(runs_json.read_text()) if runs_json and runs_json.is_file() else {}
    if processed is None:
        return runs, []
    from pipelines.study.tendon_comparison import inputs_digest
    if runs.get("inputs") == inputs_digest(processed, comparison):
        return runs, []
    return runs, [f"**Out of date:** these results were computed from other code or other processed trials "
                  f"than this run's ({runs.get('computed_utc', 'time unknown')}); `make {target}` computes "
                  "them again.", ""]
