"""The import contract of pyproject.toml ([tool.importlinter]): the layers from model/ up to the
stages, no import circles, no library code in a __main__; checked by import-linter, and shown to
fail when a lower layer imports a stage."""
import os
import shutil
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


def test_a_model_module_importing_a_stage_breaks_it(tmp_path):
    for part in ("model", "pipelines"):
        shutil.copytree(REPO / part, tmp_path / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path)
    leg = tmp_path / "model" / "leg.py"
    leg.write_text(leg.read_text() + "\n\ndef _stage():\n    import pipelines.reproduce  # noqa: F401\n")
    p = _lint(tmp_path)
    assert p.returncode != 0
    assert "model.leg -> pipelines.reproduce" in p.stdout
    assert "BROKEN" in p.stdout
