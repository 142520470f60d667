"""Up-to-date checks for the reproduction's stages, keyed on what each stage reads.

A stage's outputs are reused when its stamp matches: the stamp (JSON, beside the outputs) holds
the SHA-256 of every input file's bytes, of the project code the stage runs (the modules it
imports and the data they read, found from its entry modules: solving.provenance.code_files), of its options
and the versions of the libraries that shape its numbers and figures, and the SHA-256 of every
output as it was written. The stamp is removed before a stage runs and written (atomically) only
after all its outputs are whole, so a crash mid-stage leaves no stamp, and an output changed or
removed since is caught by its digest. A stage that is reused writes nothing: its outputs keep
their bytes (processed trials feed the simulation cache keys).

    stage = Stage("processing", stamp=processed / ".stamp-processing.json",
                  inputs=[raw, truth], code=["pipelines.processing.process"], options={"allow": [...]})
    record = stage.up_to_date()            # the dict given to done(), or None
    if record is None:
        stage.begin()
        ... run, write outputs ...
        stage.done(outputs, {"problems": [...]})
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Sequence

from solving.provenance import PROJECT_ROOT, code_files, file_digests, relative_name, sha256_file
from pipelines.runtime.atomic import write_text_atomic

#: libraries whose version can change a stage's numbers or figures (a new version reruns)
LIBRARIES = ("numpy", "scipy", "pandas", "matplotlib", "statsmodels", "ezc3d", "opensim")
#: bumped when the stamp's layout or meaning changes
STAMP_FORMAT = 1


@lru_cache(maxsize=None)
def library_versions() -> dict[str, str]:
    """Installed versions of LIBRARIES ("absent" for one not installed)."""
    from importlib import metadata
    out = {}
    for name in LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


@dataclass
class Stage:
    """One stage's up-to-date check: its stamp file, the files and folders it reads, the modules
    it runs (entry points; what they import is found), and its options (JSON-able)."""

    name: str
    stamp: Path
    inputs: Sequence[Path] = ()
    code: Sequence[str] = ()
    options: dict[str, Any] = field(default_factory=dict)
    root: Path = PROJECT_ROOT  # where the code's packages are (tests use another)

    def key(self) -> str:
        """SHA-256 of the stage's name, options, library versions and input files' bytes."""
        blob = json.dumps({"format": STAMP_FORMAT, "stage": self.name, "options": self.options,
                           "libraries": library_versions(), "code": sorted(self.code),
                           "inputs": file_digests(self.inputs)}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()

    def _read(self) -> dict | None:
        try:
            return json.loads(Path(self.stamp).read_text())
        except (FileNotFoundError, ValueError):
            return None

    def code_digests(self) -> dict[str, str]:
        """{file (relative to root): SHA-256} of the code the stage runs, as it is now: the
        files found from its modules (solving.provenance.code_files)."""
        return {relative_name(f, self.root): sha256_file(f) for f in code_files(self.code, self.root)}

    def up_to_date(self) -> dict | None:
        """The record stored by `done` if the stamp matches (same key, the same code files with
        the same bytes: none edited, removed or new, every output as written), else None."""
        s = self._read()
        if not s or s.get("key") != self.key() or s.get("code") != self.code_digests():
            return None
        for path, digest in s.get("outputs", {}).items():
            f = Path(path)
            if not f.is_file() or sha256_file(f) != digest:
                return None
        return s.get("record", {})

    def begin(self) -> None:
        """Remove the stamp before the stage writes anything: a crash leaves no stamp."""
        Path(self.stamp).unlink(missing_ok=True)

    def done(self, outputs: Iterable[Path], record: dict | None = None) -> Path:
        """Stamp the stage once its outputs (files, or folders of files) are whole; `record`
        (JSON-able: problems found, failed trials) is returned by `up_to_date` on reuse."""
        stamp = {"key": self.key(), "stage": self.name,
                 "code": self.code_digests(),
                 "outputs": file_digests(outputs), "record": record or {}}
        return write_text_atomic(self.stamp, json.dumps(stamp, indent=1, sort_keys=True) + "\n")


def stamp_path(folder: Path, name: str) -> Path:
    """Where a stage's stamp lives: a hidden file in its main output folder."""
    return Path(folder) / f".stamp-{name.replace(' ', '_')}.json"
