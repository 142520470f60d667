"""How a failed plausibility check is reported and applied, for every input route: a `Finding`
(which check, where, what was measured, what was expected, the fix), `Implausible` (the error it
becomes), and `Checks`, which enforces findings or records the ones a user overrode on purpose
(`--allow CHECK`). The physical checks themselves: pipelines.processing.plausibility."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

#: checks that a user may override on purpose (the data are unusual but right); the others are
#: unit, sign, frame or file mix-ups that have a fix and are never waved through
OVERRIDABLE = ("cadence", "power", "static-moves", "ik-residual", "segment-lengths", "subject-range",
               "marker-labels", "joint-range")


@dataclass(frozen=True)
class Finding:
    """One failed check: which, where (file), what was measured, what was expected, the fix."""

    check: str
    where: str
    measured: str
    expected: str
    fix: str

    @property
    def message(self) -> str:
        return f"{self.where}: {self.measured}; expected {self.expected}. {self.fix}"


class Implausible(ValueError):
    """A recording or subject file that is readable but physically wrong."""

    def __init__(self, finding: Finding):
        self.finding = finding
        extra = (f" (if the data are right, pass --allow {finding.check})"
                 if finding.check in OVERRIDABLE else "")
        super().__init__(finding.message + extra)

    def __reduce__(self):  # picklable, so it crosses from a process of its own (OpenSim's) intact
        return type(self), (self.finding,)


@dataclass
class Checks:
    """Applies findings: raises `Implausible`, or records an allowed override."""

    allow: frozenset[str] = frozenset()
    overridden: list[Finding] = field(default_factory=list)

    def __post_init__(self):
        unknown = set(self.allow) - set(OVERRIDABLE)
        if unknown:
            raise ValueError(f"--allow {', '.join(sorted(unknown))}: not a check that can be "
                             f"overridden; these can: {', '.join(OVERRIDABLE)}")

    def enforce(self, *findings: Finding | None) -> None:
        for f in findings:
            if f is None:
                continue
            if f.check in self.allow:
                self.overridden.append(f)
            else:
                raise Implausible(f)


def check_duplicate_labels(labels: Sequence[str], files: Sequence[str], where: str) -> Finding | None:
    """No condition listed twice in one trial list (the second would replace the first)."""
    seen: dict[str, str] = {}
    for label, file in zip(labels, files):
        if label in seen:
            return Finding("duplicate-condition", where, f"condition {label} is listed twice "
                           f"({seen[label]} and {file})", "each condition once",
                           "remove or relabel one of the two entries")
        seen[label] = file
    return None
