"""What a reused result was computed from, and the one lock that guards a shared cache.

Every cache of the project (a simulation's result, a compiled solver, a lab variant, a stage's
outputs) reuses what it holds only while everything it was computed from is unchanged. The code
part of that is found here, never listed by hand: `code_files(modules)` follows the import
statements of `modules` (at any depth, imports inside functions included: they run when the code
does) through the project's packages, and adds the data each module reads:

- the data files beside it (DATA_SUFFIXES, in its folder and its data/ subfolder);
- a file elsewhere in the repository that a module-level constant names from `__file__`
  (`REFERENCE_MODEL = Path(__file__).resolve().parents[1] / "reference_data" / ... .osim`).

`code_digest(modules)` is the SHA-256 of those files' paths and bytes. What a cache key adds to it
(the input files' bytes: `file_digests`; the settings; library versions) is the caller's.

`file_lock(path)` is the one advisory lock (flock) of every cache folder: exclusive or shared, and
it says whether the caller was alone when it came (a run alone may remove stale temporary files;
a process that waited for another's compiled solver loads it instead of making it again).
"""
from __future__ import annotations

import ast
import contextlib
import fcntl
import fnmatch
import hashlib
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Iterator, Sequence

#: the repository's root: the packages below are found there
PROJECT_ROOT = Path(__file__).resolve().parents[1]
#: the project's own top-level packages: their modules are code a result depends on
PROJECT_PACKAGES = ("model", "solving", "pipelines")
#: files beside a module (or in its data/ folder) that the module may read: part of its code
DATA_SUFFIXES = (".json", ".toml", ".csv")
#: files in an input folder that are not inputs: logs that tools write beside what they read
#: (OpenSim writes opensim.log beside a model it loads, e.g. in reference_data/models/)
NOT_INPUTS = ("*.log",)


# --- Files and their digests ---------------------------------------------------------------------

def sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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


# --- The code a module runs ----------------------------------------------------------------------

def _module_file(name: str, root: Path) -> Path | None:
    parts = name.split(".")
    if parts[0] not in PROJECT_PACKAGES:
        return None
    base = root.joinpath(*parts)
    for f in (base / "__init__.py", base.with_suffix(".py")):
        if f.is_file():
            return f
    return None


@lru_cache(maxsize=None)
def _parsed(path: Path, module: str, mtime_ns: int, size: int) -> tuple[frozenset[str], tuple[Path, ...]]:
    """(every module name an import statement in `path` may load, with the packages above each;
    the repository files its module-level constants name from __file__), parsed once per
    version of the file in a process."""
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
    return frozenset(with_parents), tuple(_files_named_from_file(tree, path))


def _files_named_from_file(tree: ast.Module, path: Path) -> list[Path]:
    """Files that module-level constants of `tree` name from `__file__` (evaluated with Path and
    __file__ alone; anything else in the expression and it is not a constant of this kind)."""
    found = []
    for node in tree.body:
        value = node.value if isinstance(node, (ast.Assign, ast.AnnAssign)) else None
        if value is None or not any(isinstance(n, ast.Name) and n.id == "__file__" for n in ast.walk(value)):
            continue
        try:
            target = eval(compile(ast.Expression(value), str(path), "eval"),  # noqa: S307 - the project's own source
                          {"__builtins__": {}, "Path": Path, "__file__": str(path)})
        except Exception:  # noqa: BLE001 - not a plain path expression
            continue
        if isinstance(target, Path) and target.is_file():
            found.append(target.resolve())
    return found


def code_files(modules: Sequence[str], root: Path = PROJECT_ROOT) -> list[Path]:
    """The project's source files (PROJECT_PACKAGES under `root`) that `modules` import,
    directly or not, and the data they read (this module's docstring), sorted."""
    seen: dict[str, Path] = {}
    named: set[Path] = set()
    todo = list(modules)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        f = _module_file(name, Path(root))
        if f is None:
            continue
        seen[name] = f
        st = f.stat()
        imports, files = _parsed(f, name, st.st_mtime_ns, st.st_size)
        named.update(files)
        todo += sorted(imports - seen.keys())
    out = set(seen.values()) | named
    for folder in {f.parent for f in seen.values()}:
        for d in (folder, folder / "data"):
            out.update(p for p in d.glob("*") if p.is_file() and p.suffix in DATA_SUFFIXES)
    return sorted(out)


def relative_name(path: Path, root: Path = PROJECT_ROOT) -> str:
    """`path` relative to `root` (POSIX), or absolute when it lies outside."""
    try:
        return Path(path).resolve().relative_to(Path(root).resolve()).as_posix()
    except ValueError:
        return str(Path(path).resolve())


def code_digest(modules: Sequence[str], root: Path = PROJECT_ROOT) -> str:
    """SHA-256 of the paths (relative to `root`) and bytes of `code_files(modules, root)`: the
    code part of every cache key."""
    h = hashlib.sha256()
    for f in code_files(modules, root):
        h.update(relative_name(f, root).encode() + b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()


# --- The lock ------------------------------------------------------------------------------------

@contextlib.contextmanager
def file_lock(path: Path, shared: bool = False) -> Iterator[bool]:
    """Hold an advisory lock (flock) on `path` (created) for the block, exclusive or `shared`;
    yields whether nobody else held it when it was asked for. flock also holds across the
    machines sharing a folder on NFS (Linux emulates it with POSIX locks there)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            alone = True
            if shared:  # from here on, others may hold it beside this one
                fcntl.flock(f, fcntl.LOCK_SH)
        except BlockingIOError:
            alone = False
            fcntl.flock(f, fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        try:
            yield alone
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
