"""The literate examples in examples/ run as a user runs them (each in a process of its own, on
the session's virtual cohort, reduced where it must be) and write their figures; the README's
Python code runs as written."""
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / "examples").glob("0*.py"))
FIGURES = {"01_one_pedalling_simulation.py": "01_activations.png", "02_a_cost_of_your_own.py": "02_costs.png",
           "03_your_own_opensim_recording.py": "03_opensim_recording.png", "04_a_sweep_on_dask.py": "04_sweep.png"}


def test_every_example_is_tested():
    assert {p.name for p in EXAMPLES} == set(FIGURES)


@pytest.mark.slow
@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
def test_the_example_runs_and_writes_its_figure(example, virtual_lab, tmp_path):
    if "opensim" in example.name and importlib.util.find_spec("opensim") is None:
        pytest.skip("the opensim extra is not installed here")
    argv = [sys.executable, str(example), "--out", str(tmp_path)]
    argv += [] if "opensim" in example.name else ["--processed", str(virtual_lab[0] / "processed")]
    argv += ["--quick"] if "dask" in example.name else []
    p = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=600,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-3000:]
    assert (tmp_path / FIGURES[example.name]).stat().st_size > 10_000
    assert "wrote" in p.stdout


@pytest.mark.slow
def test_the_readmes_python_runs_as_written(virtual_lab, tmp_path):
    """Each ```python block of the README, in a checkout-like folder whose data/processed holds
    the session's virtual cohort (as after `make reproduce`)."""
    blocks = re.findall(r"```python\n(.*?)```", (REPO / "README.md").read_text(), re.S)
    assert blocks
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "processed").symlink_to(virtual_lab[0] / "processed")
    for k, code in enumerate(blocks):
        p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                           timeout=600, env={**os.environ, "PYTHONPATH": str(REPO)})
        assert p.returncode == 0, f"README block {k + 1}:\n{code}\n{p.stderr[-3000:]}"


@pytest.mark.slow
def test_the_readmes_muscle_set_runs_as_written(virtual_lab, tmp_path):
    """The README's TOML muscle set, passed to `python -m pipelines.simulate --muscles`: it
    solves, with the set's units (its soleus split 0.8 / 0.2 of the reference model's F0)."""
    import json
    (block,) = re.findall(r"```toml\n(.*?)```", (REPO / "README.md").read_text(), re.S)
    (tmp_path / "mine.toml").write_text(block)
    p = subprocess.run([sys.executable, "-m", "pipelines.simulate", "--trial", "C01_100rpm_13Nm",
                        "--muscles", str(tmp_path / "mine.toml"), "--processed", str(virtual_lab[0] / "processed"),
                        "--out", str(tmp_path / "out")], cwd=REPO, capture_output=True, text=True, timeout=600,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-3000:]
    (result,) = (tmp_path / "out").glob("*.json")
    assert json.loads(result.read_text())["muscles"] == "soleus-mostly-slow"
    (series,) = (tmp_path / "out").glob("*.csv")
    header = series.read_text().splitlines()[0].split(",")
    assert {c for c in header if c.endswith("_activation")} == {"soleus_pf1_activation", "soleus_pf2_activation",
                                                                "df_activation"}


def readme_prose_counts(text: str) -> tuple[int, int]:
    """(words, sentences) of the README's prose: without code blocks, tables, images and the
    markup of headings; a sentence ends at '.', '!' or '?' before a space or the line's end, or at
    a list item's or paragraph's end."""
    prose = re.sub(r"```.*?```", "", text, flags=re.S)
    lines = [re.sub(r"^#+ |^> ", "", ln) for ln in prose.splitlines()
             if not ln.startswith(("|", "![")) and ln.strip()]
    prose = "\n".join(lines)
    words = len(re.findall(r"\S+", prose))
    units = re.split(r"\n(?=- |#)|(?<=[.!?])\s+", prose)
    return words, sum(1 for u in units if re.search(r"\w", u))


def test_the_readme_reads_in_five_minutes():
    words, sentences = readme_prose_counts((REPO / "README.md").read_text())
    print(f"README prose: {words} words in {sentences} sentences, {words / sentences:.1f} words a sentence")
    assert words <= 1000 and words / sentences < 25
