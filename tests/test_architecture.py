"""The import contract of pyproject.toml ([tool.importlinter]): the layers from model/ up to the
stages, no import circles, no library code in a __main__; checked by import-linter, and shown to
fail when a lower layer imports a stage."""
import os
import shutil

import pytest
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LINT = [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command; "
        "sys.exit(lint_imports_command())", "--no-cache"]


def _lint(root: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([*LINT, "--config", str(root / "pyproject.toml")], cwd=root, env=env,
                          capture_output=True, text=True)


def test_the_import_contract_is_kept():
    p = _lint(REPO)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    assert "3 kept, 0 broken" in p.stdout


@pytest.mark.parametrize("module, imported", [("leg", "pipelines.reproduce"), ("ocp", "solving.solution")])
def test_a_model_module_importing_a_layer_above_breaks_it(tmp_path, module, imported):
    """model/ imports neither a stage nor the ways to solve it (solving/)."""
    for part in ("model", "solving", "pipelines"):
        shutil.copytree(REPO / part, tmp_path / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path)
    source = tmp_path / "model" / f"{module}.py"
    source.write_text(source.read_text() + f"\n\ndef _above():\n    import {imported}  # noqa: F401\n")
    p = _lint(tmp_path)
    assert p.returncode != 0
    assert f"model.{module} -> {imported}" in p.stdout
    assert "BROKEN" in p.stdout
