"""Up-to-date checks for the reproduction's stages, keyed on what each stage reads.

A stage's outputs are reused when its stamp matches: the stamp (JSON, beside the outputs) holds
the SHA-256 of every input file's bytes, of the project code the stage runs (the modules it
imports, found statically from its entry modules, and the data files beside them), of its options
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

import ast
import fnmatch
import hashlib
import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Sequence

from pipelines import REPOSITORY
from pipelines.runtime.atomic import write_text_atomic

PROJECT_ROOT = REPOSITORY
#: the project's own top-level packages: their modules are code a stage depends on
PROJECT_PACKAGES = ("model", "pipelines")
#: files beside a module (or in its data/ folder) that the module may read: part of its code
DATA_SUFFIXES = (".json", ".toml", ".csv")
#: libraries whose version can change a stage's numbers or figures (a new version reruns)
LIBRARIES = ("numpy", "scipy", "pandas", "matplotlib", "seaborn", "statsmodels", "ezc3d", "opensim")
#: bumped when the stamp's layout or meaning changes
STAMP_FORMAT = 1


def sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


#: files in an input folder that are not inputs: logs that tools write beside what they read
#: (OpenSim writes opensim.log beside a model it loads, e.g. in reference_data/models/)
NOT_INPUTS = ("*.log",)


def _visible(path: Path, root: Path) -> bool:
    """Hidden names (stamps, partial folders, temporary files), caches and logs are not inputs."""
    rel = path.relative_to(root).parts
    return not (any(p.startswith(".") or p == "__pycache__" for p in rel)
                or any(fnmatch.fnmatch(path.name, pattern) for pattern in NOT_INPUTS))


def expand(paths: Iterable[Path]) -> list[Path]:
    """Files named, and every visible file under folders named, sorted; missing paths are
    skipped (their absence is part of the key: see file_digests)."""
    files: set[Path] = set()
    for p in map(Path, paths):
        if p.is_file():
            files.add(p)
        elif p.is_dir():
            files.update(f for f in p.rglob("*") if f.is_file() and _visible(f, p))
    return sorted(files)


def file_digests(paths: Iterable[Path]) -> dict[str, str]:
    """{path: SHA-256 of its bytes} for every file in `paths` (folders expanded)."""
    return {str(f): sha256_file(f) for f in expand(paths)}


def _module_file(name: str, root: Path) -> Path | None:
    parts = name.split(".")
    if parts[0] not in PROJECT_PACKAGES:
        return None
    base = root.joinpath(*parts)
    for f in (base / "__init__.py", base.with_suffix(".py")):
        if f.is_file():
            return f
    return None


def _imported_names(path: Path, module: str) -> set[str]:
    """Every module name an import statement in `path` may load, at any depth (imports inside
    functions included: they run when the stage does), with the packages above each."""
    st = path.stat()
    return set(_parsed_imports(path, module, st.st_mtime_ns, st.st_size))


@lru_cache(maxsize=None)
def _parsed_imports(path: Path, module: str, mtime_ns: int, size: int) -> frozenset[str]:
    """_imported_names, parsed once per version of the file in a process (several stages share
    most of their modules)."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)  # a submodule, or just a name
    with_parents = set()
    for n in names:
        parts = n.split(".")
        with_parents.update(".".join(parts[:k]) for k in range(1, len(parts) + 1))
    return frozenset(with_parents)


def code_files(modules: Sequence[str], root: Path = PROJECT_ROOT) -> list[Path]:
    """The project's source files (PROJECT_PACKAGES under `root`) that `modules` import,
    directly or not, and the data files beside each (DATA_SUFFIXES, in its folder and its data/
    subfolder), sorted."""
    return list(_code_files(tuple(modules), Path(root)))


def _code_files(modules: tuple[str, ...], root: Path) -> tuple[Path, ...]:
    seen: dict[str, Path] = {}
    todo = list(modules)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        f = _module_file(name, root)
        if f is None:
            continue
        seen[name] = f
        todo += sorted(_imported_names(f, name) - seen.keys())
    files = set(seen.values())
    for folder in {f.parent for f in seen.values()}:
        for d in (folder, folder / "data"):
            files.update(p for p in d.glob("*") if p.is_file() and p.suffix in DATA_SUFFIXES)
    return tuple(sorted(files))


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


def _rel(path: Path, root: Path) -> str:
    try:
        return Path(path).resolve().relative_to(root).as_posix()
    except ValueError:
        return str(Path(path).resolve())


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

    def up_to_date(self) -> dict | None:
        """The record stored by `done` if the stamp matches (same key, same code, every output
        as written), else None."""
        s = self._read()
        if not s or s.get("key") != self.key():
            return None
        for digests, resolve in ((s.get("code", {}), Path(self.root).joinpath), (s.get("outputs", {}), Path)):
            for path, digest in digests.items():
                f = resolve(path)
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
                 "code": {_rel(f, self.root): sha256_file(f) for f in code_files(self.code, self.root)},
                 "outputs": file_digests(outputs), "record": record or {}}
        return write_text_atomic(self.stamp, json.dumps(stamp, indent=1, sort_keys=True) + "\n")


def stamp_path(folder: Path, name: str) -> Path:
    """Where a stage's stamp lives: a hidden file in its main output folder."""
    return Path(folder) / f".stamp-{name.replace(' ', '_')}.json"
