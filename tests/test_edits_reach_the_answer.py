"""Every edit reaches the answer: in a copy of the project after a reduced reproduction, one file
at a time is edited where a user would (a curve constant, the ankle-support decision, the
calibration, the study's cost weights, the scaling rule's code, a figure's module), and the rerun
re-solves exactly the simulations whose problem changed; with nothing changed it re-solves none.

What was re-solved is read from the results cache itself: the entries that were not there before
the rerun (solving.provenance and pipelines.study.batch decide what a key covers; nothing here
lists it).
"""
import json
import os
import shutil
import subprocess
import sys

import pandas as pd
import pytest

from conftest import REPO

#: the reduced reproduction: cyclist C01 at 60 rpm / 13 N m (both fibre combinations and costs,
#: and the sensitivity study, which runs at that condition), without the real cyclist
REDUCED = ["--real-cyclist", "none", "--only", "C01", "60rpm_13Nm"]
TRIAL = "C01_60rpm_13Nm"
ALL = {f"{TRIAL}_{f}_{c}" for f in ("slow-fast", "mixed-mixed", "sens-V0", "sens-curvature", "sens-time_constants")
       for c in ("act", "meta")}
META = {s for s in ALL if s.endswith("_meta")}

#: (what is edited, file, text, replacement, the simulations whose problem it changes)
EDITS = [
    ("a curve constant", "model/defaults.py", "    gamma: float = 0.45", "    gamma: float = 0.5", ALL),
    ("the ankle-support decision", "pipelines/study/one_simulation.py", None,
     '\n\ndef ankle_support_for(trial, fibres, muscles=STUDY_MUSCLES) -> str:  # edited\n    return "reserve"\n', ALL),
    ("the calibration", "pipelines/processing/calibration.py",
     "    return {n: fr * subject.mass for n, fr in fractions.items()}",
     "    return {n: 1.05 * fr * subject.mass for n, fr in fractions.items()}", ALL),
    # the key is as fine as the files: every simulation runs model/defaults.py, so an edit there
    # solves them all again (a constant changed through the settings, as a sweep does, only those
    # that read it: tests/test_cost_scaling.py); the study takes the edited weights
    ("the study's cost weights", "model/defaults.py", "    w_meta: float = 0.95\n    w_act: float = 0.05",
     "    w_meta: float = 0.9\n    w_act: float = 0.1", ALL),
    ("the scaling rule's code", "model/cost_scaling.py", "    return s_act * act_term / meta_term, s_act",
     "    return 2.0 * s_act * act_term / meta_term, s_act", set()),
    ("a figure's module", "pipelines/figures/paper.py", 'fig.suptitle("Figure 1. Properties',
     'fig.suptitle("Figure 1 (edited). Properties', set()),
]


def _copy_project(dst):
    for part in ("model", "solving", "pipelines", "reference_data", "pyproject.toml"):
        src = REPO / part
        if src.is_dir():
            shutil.copytree(src, dst / part, ignore=shutil.ignore_patterns("__pycache__", "*.log"))
        else:
            shutil.copy2(src, dst / part)


def _reproduce(project):
    """A reduced reproduction in the copy (its own code: the copy's folder is first on the path);
    returns its output."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "OCP_COMPILED_DIR")}
    p = subprocess.run([sys.executable, "-m", "pipelines.reproduce", *REDUCED], cwd=project, env=env,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return p.stdout


def _cached(project) -> dict[str, str]:
    """{cache key: simulation} of every whole result in the copy's cache."""
    out = {}
    for f in (project / "data" / "simulations" / "cache").glob("*.json"):
        if not f.name.startswith("."):
            out[f.stem] = json.loads(f.read_text())["sim_id"].removesuffix("_scaling-reference")
    return out


def _rerun(project) -> tuple[set[str], str]:
    """Rerun; (the simulations solved by it, its output)."""
    before = _cached(project)
    out = _reproduce(project)
    after = _cached(project)
    return {sim for key, sim in after.items() if key not in before}, out


@pytest.mark.slow
def test_a_rerun_re_solves_exactly_the_simulations_an_edit_changes(tmp_path):
    project = tmp_path / "project"
    _copy_project(project)
    _reproduce(project)
    assert set(_cached(project).values()) == ALL
    solved, out = _rerun(project)
    assert solved == set(), "a rerun with nothing changed re-solved " + ", ".join(sorted(solved))
    assert "  10 simulations: 0 solved, 10 from the cache" in out
    figure1 = project / "paper" / "figures" / "fig1.png"
    for what, rel, old, new, expected in EDITS:
        f = project / rel
        original = f.read_text()
        edited = original + new if old is None else original.replace(old, new)
        assert edited != original and (old is None or original.count(old) == 1), f"{what}: {rel} moved on"
        f.write_text(edited)
        drawn = figure1.read_bytes()
        solved, out = _rerun(project)
        assert solved == expected, (f"{what} ({rel}): re-solved {sorted(solved)}, "
                                    f"expected {sorted(expected)}")
        sims = pd.read_csv(project / "paper" / "results" / "simulations.csv")
        if what == "the ankle-support decision":
            assert (sims.ankle_support == "reserve").all(), sims.ankle_support.tolist()
        if what == "the study's cost weights":
            meta = sims[sims.cost == "meta"]
            assert len(meta) == len(META) and (meta.w_meta == 0.9).all() and (meta.w_act == 0.1).all()
        if what == "the scaling rule's code":  # no problem changed; the report shows the rule's new value
            report = (project / "paper" / "REPORT.md").read_text()
            assert "which is no longer the rule's" in report
        if what == "a figure's module":  # redrawn; the recordings and their processing reused
            assert figure1.read_bytes() != drawn
            assert "[processing]\n  (up to date" in out and "[virtual lab]\n  (up to date" in out
        f.write_text(original)
    solved, _ = _rerun(project)
    assert solved == set(), "with every edit undone, a rerun re-solved " + ", ".join(sorted(solved))
    sims = pd.read_csv(project / "paper" / "results" / "simulations.csv")
    assert set(sims.ankle_support) == {"none"}


@pytest.mark.parametrize("module", ["pipelines.study.one_simulation"])
def test_the_job_code_is_found_from_the_imports(module):
    """The files the results cache covers are found from the job's imports, at any depth (imports
    inside functions too) and with the data the modules read, the reference model among them."""
    from solving.provenance import PROJECT_ROOT, code_files
    rel = {p.relative_to(PROJECT_ROOT).as_posix() for p in code_files([module])}
    assert {"pipelines/processing/ankle_capacity.py", "pipelines/processing/calibration.py",
            "model/defaults.py", "model/curves.py", "model/data/muscle_paths.json", "solving/compiled_route.py",
            "reference_data/models/LaiUhlrich2022.osim"} <= rel
    assert not any(r.startswith("pipelines/figures/") or r.startswith("pipelines/report/") for r in rel)


def test_the_results_cache_covers_how_a_result_is_written():
    """A cached result is a result's files as `write_result` wrote them: an edit of that module
    (or of the Result it writes) is a new key, like an edit of the problem."""
    from pipelines.study.batch import JOB_CODE
    from solving.provenance import PROJECT_ROOT, code_files
    rel = {p.relative_to(PROJECT_ROOT).as_posix() for p in code_files(JOB_CODE)}
    assert {"pipelines/study/result_files.py", "solving/result.py", "model/units.py"} <= rel
