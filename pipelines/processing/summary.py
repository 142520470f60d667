"""The report's lines on what processing refused, overrode and removed, read from
<processed>/processing_report.json (apart from pipelines.processing.process, so that the report need not
import the whole processing chain)."""
from __future__ import annotations

import json
from pathlib import Path


def summary_lines(processed: Path) -> list[str]:
    """Markdown lines for the report: what processing refused, overrode and removed (from
    <processed>/processing_report.json); empty if all went through unremarked."""
    path = processed / "processing_report.json"
    if not path.is_file():
        return []
    d = json.loads(path.read_text())
    L = []
    if d["failed"]:
        L += ["", "**Trials not processed** (docs/bad-input.md)", ""]
        L += [f"- {k}: {v}" for k, v in d["failed"].items()]
    if d["warnings"]:
        L += ["", "**Checks overridden on purpose, and lab frames rotated**", ""] + [f"- {w}" for w in d["warnings"]]
    if d["removed"]:
        L += ["", "**Stale processed files removed** (not produced by the last processing run)", ""]
        L += [f"- {r}" for r in d["removed"]]
    return L
