"""Every edit reaches the answer: in a copy of the project after a reduced reproduction, one file
at a time is edited where a user would (a curve constant, the ankle-support decision, the
calibration, the study's cost weights, the scaling rule's code, a figure's module), and the rerun
re-solves exactly the simulations whose problem changed; with nothing changed it re-solves none.

What was re-solved is read from the results cache itself: the entries that were not there before
the rerun (solving.provenance and pipelines.study.batch decide what a key covers; nothing here
lists it).

And, fast (no solve): each kind of file a result can depend on (a module, a module imported only
inside a function, a file a constant names, a data file beside a module, an input file), edited
in a copy of the project, gives the result a new key and makes a stage on the same code stale;
an edit of a file the job does not read changes neither.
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


# --- Every kind of file a result depends on ------------------------------------------------------
# Fast (no solve): in a copy of the project's code and reference data, one file of each kind the
# job's code reads is edited, and the key of a cached result (batch.cache_key, with the copy's
# code_digest of JOB_CODE) and a stage stamped on the same code and the trial's files
# (stage_cache.Stage, rooted in the copy) are compared before and after. What each kind covers is
# found by solving.provenance from the code; nothing here lists the job's files.

#: (kind, a file of that kind which the job's code reads, in the copy); each is reached that way
#: only (test_each_kind_is_reached_by_that_kind_only)
KINDS = [
    ("a module", "model/curves.py"),
    ("an import inside a function", "pipelines/processing/ankle_capacity.py"),
    ("a file a constant names", "reference_data/models/LaiUhlrich2022.osim"),
    ("a data file beside a module", "model/data/muscle_paths.json"),
    ("a data file beside a module, named by no constant", "pipelines/recordings/markersets/virtual_lab.toml"),
]
#: files of the same kinds that the job's code does not read: an edit there changes nothing
UNREAD = [
    ("a module", "pipelines/figures/paper.py"),
    ("a data file beside a module", "pipelines/virtual_lab/data/measured_kinematics.json"),
    ("a file in the reference data", "reference_data/README.md"),
]
#: the job whose key is compared, and its input files: the processed trial's grid and metadata and
#: the cyclist's model the metadata names
JOB_TRIAL, MODEL_FILE = "C01_60rpm_13Nm", "C01_model.json"
INPUTS = [f"{JOB_TRIAL}.csv", f"{JOB_TRIAL}.json", MODEL_FILE]
#: an input of another job beside them
OTHER_INPUT = "C01_100rpm_13Nm.csv"


@pytest.fixture
def edited(tmp_path):
    """A copy of the project (_copy_project), a processed folder of constructed bytes for one
    trial of C01 and another trial beside it, and a stage stamped on the job's code and the
    trial's files. Yields state(), which gives (the job's cache key, whether the stage is up to
    date), and the copy's and the processed folder's paths."""
    from pipelines.runtime.stage_cache import Stage
    from pipelines.study.batch import JOB_CODE, cache_key
    from pipelines.study.jobs import Job
    from solving.provenance import code_digest
    project, processed = tmp_path / "project", tmp_path / "processed"
    _copy_project(project)
    folder = processed / "C01"
    folder.mkdir(parents=True)
    (folder / f"{JOB_TRIAL}.csv").write_text("t,crank_angle\n0.0,0.0\n")
    (folder / f"{JOB_TRIAL}.json").write_text(json.dumps({"model_file": MODEL_FILE}))
    (folder / MODEL_FILE).write_text('{"mass": 70.0}')
    (folder / OTHER_INPUT).write_text("t,crank_angle\n0.0,1.0\n")
    job = Job("x", "pedalling", JOB_TRIAL, "slow-fast", "meta")

    def stage():
        return Stage("job", tmp_path / "out" / ".stamp-job.json", inputs=[folder / n for n in INPUTS],
                     code=JOB_CODE, root=project)

    stage().done([], {"done": True})

    def state():
        return cache_key(job, processed, code_digest(JOB_CODE, project)), stage().up_to_date() is not None

    yield state, project, folder


def _append(f):
    f.write_bytes(f.read_bytes() + b"\n")


@pytest.mark.parametrize("kind, rel", KINDS, ids=[k for k, _ in KINDS])
def test_an_edit_of_each_kind_of_file_the_job_reads_is_a_new_key(edited, kind, rel):
    state, project, _ = edited
    key, current = state()
    assert current
    _append(project / rel)
    new_key, current = state()
    assert new_key != key, f"{kind} ({rel}) edited: the results' key is the same"
    assert not current, f"{kind} ({rel}) edited: the stage is still up to date"


def test_a_data_file_added_beside_a_module_the_job_runs_is_a_new_key(edited):
    """A file a module may read (it may list its data folder) is new: not only an edit is seen."""
    state, project, _ = edited
    key, _ = state()
    (project / "model" / "data" / "added.json").write_text("{}\n")
    new_key, current = state()
    assert new_key != key and not current


@pytest.mark.parametrize("name", INPUTS)
def test_an_edit_of_an_input_file_is_a_new_key(edited, name):
    state, _, folder = edited
    key, _ = state()
    f = folder / name
    if name.endswith(".json"):  # still the metadata naming the model
        f.write_text(json.dumps({**json.loads(f.read_text()), "edited": True}))
    else:
        _append(f)
    new_key, current = state()
    assert new_key != key, f"the input {name} edited: the results' key is the same"
    assert not current, f"the input {name} edited: the stage is still up to date"


@pytest.mark.parametrize("kind, rel", [*UNREAD, ("another job's input", None)],
                         ids=[k for k, _ in UNREAD] + ["another job's input"])
def test_an_edit_of_a_file_the_job_does_not_read_changes_nothing(edited, kind, rel):
    state, project, folder = edited
    before = state()
    f = folder / OTHER_INPUT if rel is None else project / rel
    _append(f)
    assert state() == before, f"{kind} ({f.name}) edited: the key or the stage changed"


def test_each_kind_is_reached_by_that_kind_only():
    """The files KINDS edits stand for their kind: the module is imported at a module's top level,
    the other module only inside functions of the job's code; the reference model lies outside
    every package and only a module-level constant names it; the data files lie beside (or in the
    data/ folder of) a module the job runs, the marker set's named by no module-level constant
    (the muscle paths' also by one). And the job's code reads none of UNREAD."""
    import ast
    from pathlib import Path
    from pipelines.study.batch import JOB_CODE
    from solving.provenance import PROJECT_PACKAGES, PROJECT_ROOT, code_files
    files = {p.relative_to(PROJECT_ROOT).as_posix(): p for p in code_files(JOB_CODE)}
    kinds = dict(KINDS)
    assert set(kinds.values()) <= set(files)
    assert not {r for _, r in UNREAD} & set(files)
    trees = {r: ast.parse(p.read_bytes()) for r, p in files.items() if r.endswith(".py")}

    def imported(name, nested):
        """Whether an import statement of the job's code, at a module's top level or inside a
        function or class (`nested`), names `name`."""
        for tree in trees.values():
            top = {id(n) for n in tree.body}
            for node in ast.walk(tree):
                if isinstance(node, (ast.Import, ast.ImportFrom)) and (id(node) not in top) == nested:
                    names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                    if any(name in n for n in names):
                        return True
        return False

    def constants_naming(name):
        return sorted(r for r, t in trees.items() for n in t.body
                      if isinstance(n, (ast.Assign, ast.AnnAssign)) and name in ast.unparse(n))

    assert imported("curves", nested=False)
    assert imported("ankle_capacity", nested=True) and not imported("ankle_capacity", nested=False)
    osim = Path(kinds["a file a constant names"])
    assert osim.parts[0] not in PROJECT_PACKAGES and constants_naming(osim.name) == ["model/muscle_sets.py"]
    assert constants_naming("muscle_paths.json") == ["model/muscle_paths.py"]
    assert constants_naming("virtual_lab.toml") == []
    for kind in ("a data file beside a module", "a data file beside a module, named by no constant"):
        folder = Path(kinds[kind]).parent
        beside = folder.parent if folder.name == "data" else folder
        assert any(Path(r).parent == beside for r in trees), kind
