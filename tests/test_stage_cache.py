"""Per-stage up-to-date checks (pipelines/runtime/stage_cache.py): a stage is reused only when its input
files' bytes, its code (the modules it imports, directly or not) and its options are those of
the run that stamped it, and its outputs are as that run wrote them; a stage that crashed is not
up to date; a reused processing stage reports the trials that failed when it ran."""
from dataclasses import replace
import shutil
from pathlib import Path

import pytest

from solving.provenance import PROJECT_ROOT, code_files
from pipelines.runtime.stage_cache import Stage


@pytest.fixture
def project(tmp_path):
    """A tiny project: pipelines.stage_a imports pipelines.helper inside a function (as the
    stages' lazy imports do), which reads a data file beside it; one input file and one output."""
    root = tmp_path / "project"
    (root / "pipelines").mkdir(parents=True)
    (root / "pipelines" / "__init__.py").write_text("")
    (root / "pipelines" / "stage_a.py").write_text("def run():\n    from pipelines import helper\n    return helper.f()\n")
    (root / "pipelines" / "helper.py").write_text("def f():\n    return 1\n")
    (root / "pipelines" / "table.json").write_text('{"k": 1}\n')
    (root / "pipelines" / "unrelated.py").write_text("x = 1\n")
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "a.csv").write_text("1,2\n")
    return root


def _stage(tmp_path, root, **options):
    return Stage("a", tmp_path / "out" / ".stamp-a.json", inputs=[tmp_path / "in"],
                 code=["pipelines.stage_a"], options=options or {"x": 1}, root=root)


def _run(stage, tmp_path, record=None):
    """The stage as a stage runs: remove its stamp, write its output, stamp it."""
    stage.begin()
    out = tmp_path / "out" / "result.txt"
    out.parent.mkdir(exist_ok=True)
    out.write_text("result\n")
    stage.done([out], record or {"problems": []})
    return out


def test_nothing_changed_is_up_to_date(tmp_path, project):
    _run(_stage(tmp_path, project), tmp_path, {"problems": ["p"]})
    assert _stage(tmp_path, project).up_to_date() == {"problems": ["p"]}


def test_an_input_file_changed_reruns(tmp_path, project):
    _run(_stage(tmp_path, project), tmp_path)
    (tmp_path / "in" / "a.csv").write_text("1,3\n")
    assert _stage(tmp_path, project).up_to_date() is None


def test_an_input_file_added_reruns(tmp_path, project):
    _run(_stage(tmp_path, project), tmp_path)
    (tmp_path / "in" / "b.csv").write_text("1\n")
    assert _stage(tmp_path, project).up_to_date() is None


def test_hidden_files_and_logs_are_not_inputs(tmp_path, project):
    _run(_stage(tmp_path, project), tmp_path)
    (tmp_path / "in" / ".stamp-other.json").write_text("{}")
    (tmp_path / "in" / "opensim.log").write_text("a tool's log beside its input")
    assert _stage(tmp_path, project).up_to_date() is not None


@pytest.mark.parametrize("edit", ["pipelines/stage_a.py", "pipelines/helper.py", "pipelines/table.json"])
def test_its_code_changed_reruns(tmp_path, project, edit):
    """The stage's own module, one it imports inside a function, a data file beside them."""
    _run(_stage(tmp_path, project), tmp_path)
    f = project / edit
    f.write_text(f.read_text() + "\n# edited\n")
    assert _stage(tmp_path, project).up_to_date() is None



def test_a_data_file_added_beside_its_code_reruns(tmp_path, project):
    """A data file new beside a module the stage runs is part of its code from now on (the module
    may read its folder's files): the stamp, made without it, no longer matches."""
    _run(_stage(tmp_path, project), tmp_path)
    (project / "pipelines" / "added.json").write_text("{}\n")
    assert _stage(tmp_path, project).up_to_date() is None

def test_code_it_does_not_import_changes_nothing(tmp_path, project):
    _run(_stage(tmp_path, project), tmp_path)
    (project / "pipelines" / "unrelated.py").write_text("x = 2\n")
    assert _stage(tmp_path, project).up_to_date() is not None


def test_its_options_changed_reruns(tmp_path, project):
    _run(_stage(tmp_path, project, allow=[]), tmp_path)
    assert _stage(tmp_path, project, allow=[]).up_to_date() is not None
    assert _stage(tmp_path, project, allow=["cadence"]).up_to_date() is None


def test_a_crash_before_the_stamp_is_not_up_to_date(tmp_path, project):
    _run(_stage(tmp_path, project), tmp_path)
    stage = _stage(tmp_path, project)
    stage.begin()                                             # the stage starts again ...
    (tmp_path / "out" / "result.txt").write_text("half")      # ... and dies half-way
    assert _stage(tmp_path, project).up_to_date() is None


def test_a_stamp_written_before_its_outputs_are_whole_is_not_taken(tmp_path, project):
    stage = _stage(tmp_path, project)
    out = tmp_path / "out" / "result.txt"
    out.parent.mkdir()
    out.write_text("res")
    stage.done([out])            # stamped too early ...
    out.write_text("result\n")   # ... the output was still being written
    assert _stage(tmp_path, project).up_to_date() is None


def test_a_removed_output_reruns(tmp_path, project):
    out = _run(_stage(tmp_path, project), tmp_path)
    out.unlink()
    assert _stage(tmp_path, project).up_to_date() is None


def test_the_stages_code_includes_what_a_user_edits():
    """Processing settings, figure functions and the statistics are part of the stamps' code."""
    from pipelines.reproduce import FIGURES_CODE, PROCESSING_CODE, RESULT_FIGURES_CODE, VIRTUAL_LAB_CODE
    from pipelines.study.run import STATISTICS_CODE
    rel = lambda mods: {p.relative_to(PROJECT_ROOT).as_posix() for p in code_files(mods)}  # noqa: E731
    assert {"pipelines/processing/pipeline_settings.py", "pipelines/processing/calibration.py",
            "pipelines/recordings/markersets/virtual_lab.toml", "pipelines/processing/opensim_cyclist.py"} <= rel(PROCESSING_CODE)
    assert "pipelines/figures/paper.py" in rel(FIGURES_CODE)
    assert {"pipelines/figures/results.py", "pipelines/figures/real_cyclist.py"} <= rel(RESULT_FIGURES_CODE)
    assert {"pipelines/study/statistics.py", "pipelines/study/run.py"} <= rel(STATISTICS_CODE)
    assert {"pipelines/virtual_lab/session.py", "pipelines/figures/virtual_lab.py",
            "pipelines/virtual_lab/data/measured_kinematics.json"} <= rel(VIRTUAL_LAB_CODE)


from pipelines.reproduce import Options, RunLog, _processing_stage  # noqa: E402


def _args(root: Path, raw: Path, **changes) -> Options:
    from model.defaults import DEFAULT_SETTINGS
    options = Options(out=root / "paper", raw=raw, truth=root / "truth", processed=root / "processed2",
                      real_cyclists=(), seed=0, cache=root / "cache", jobs=None, scheduler=None, only=None,
                      settings=DEFAULT_SETTINGS, allow=(), benchmark=False, rotate_lab=False)
    return replace(options, **changes)


@pytest.mark.slow
def test_a_reused_processing_stage_reports_its_failed_trials(virtual_lab, tmp_path, capsys):
    """Processing with one damaged recording: the rerun reuses the stage, writes nothing, and
    reports the same problem and the failed trial with its reason."""
    from pipelines.reproduce import _process
    root, _ = virtual_lab
    raw = tmp_path / "raw"
    shutil.copytree(root / "raw", raw)
    damaged = raw / "C02" / "C02_80rpm_14Nm.c3d"
    damaged.write_bytes(damaged.read_bytes()[:2000])
    args, log = _args(tmp_path, raw, truth=root / "truth"), RunLog()
    _process(args, log)
    first = capsys.readouterr()
    assert "C02_80rpm_14Nm" in first.err and log.problems and "processing" not in log.reused
    files = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in args.processed.rglob("*") if p.is_file()}

    again, again_log = _args(tmp_path, raw, truth=root / "truth"), RunLog()
    _process(again, again_log)
    out = capsys.readouterr().out
    assert "processing" in again_log.reused and "up to date" in out
    assert again_log.problems == log.problems
    assert "FAILED C02_80rpm_14Nm:" in out
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in args.processed.rglob("*") if p.is_file()} == files

    (raw / "C03" / "C03_subject.json").write_text((raw / "C03" / "C03_subject.json").read_text() + "\n")
    assert _processing_stage(again).up_to_date() is None  # a subject file edited: processed again


def test_processing_options_are_part_of_its_stamp(tmp_path):
    raw = tmp_path / "raw"
    raw.mkdir()
    (raw / "x.txt").write_text("x")
    args = _args(tmp_path, raw)
    _processing_stage(args).done([])
    assert _processing_stage(args).up_to_date() is not None
    for option, value in (("allow", ("cadence",)), ("rotate_lab", True), ("processed", tmp_path / "elsewhere")):
        assert _processing_stage(replace(args, **{option: value})).up_to_date() is None, option



def test_the_real_cyclists_are_stamped_apart_from_the_cohort(tmp_path):
    """The real cyclists run beside the virtual lab, before the cohort's recordings exist: their
    stamp holds their folders and options, the cohort's its recordings, and neither the other's;
    a real cyclist whose stamp matches is not started."""
    from pipelines.reproduce import _real_cyclists_stage, _start_real_cyclists
    raw, real = tmp_path / "raw", tmp_path / "real"
    raw.mkdir()
    real.mkdir()
    (raw / "x.txt").write_text("x")
    (real / "R01_subject.json").write_text('{"id": "R01"}')
    (real / "trial.txt").write_text("1")
    args = _args(tmp_path, raw, real_cyclists=(real,))
    cohort, cyclists = _processing_stage(args), _real_cyclists_stage(args, [("R01", real)])
    cohort.done([])
    cyclists.done([])
    assert _start_real_cyclists(args).job is None   # up to date: nothing started
    (real / "trial.txt").write_text("2")
    assert cohort.up_to_date() is not None and cyclists.up_to_date() is None
    cyclists.done([])
    (raw / "x.txt").write_text("y")
    assert cohort.up_to_date() is None and cyclists.up_to_date() is not None
    assert _real_cyclists_stage(replace(args, allow=("cadence",)), [("R01", real)]).up_to_date() is None


def test_the_real_cyclists_are_handed_over_by_name_without_importing_processing_first(tmp_path):
    """The process that starts the real cyclists hands their processing to their own process by
    name: it imports neither processing nor SciPy for it (a second of CPU before the virtual lab
    could start beside them); the name is that of the function that processes them."""
    import subprocess
    import sys
    from importlib import import_module
    real = tmp_path / "real"
    real.mkdir()
    (real / "R01_subject.json").write_text('{"id": "R01"}')
    code = f"""
import sys
from pathlib import Path
import pipelines.runtime.own_process as own_process
from model.defaults import DEFAULT_SETTINGS
from pipelines.reproduce import Options, _start_real_cyclists
sent = []
class Process:
    def submit(self, fn, *args):
        sent.append(args)
own_process.OwnProcess = Process
root = Path({str(tmp_path)!r})
(root / "raw").mkdir()
args = Options(out=root / "paper", raw=root / "raw", truth=root / "truth", processed=root / "processed",
               real_cyclists=(root / "real",), seed=0, cache=root / "cache", jobs=None, scheduler=None,
               only=None, settings=DEFAULT_SETTINGS, allow=(), benchmark=False, rotate_lab=False)
_start_real_cyclists(args)
print(sent[0][0], "pipelines.processing.process" in sys.modules, "scipy.signal" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1],
                         capture_output=True, text=True, check=True).stdout.split()
    assert out[1:] == ["False", "False"]
    module, name = out[0].split(":")
    assert getattr(import_module(module), name).__name__ == "process_cyclist_folders"


# --- the solver-chain check, stamped ---------------------------------------------------------------

@pytest.fixture
def setup_stamp(tmp_path, monkeypatch):
    import pipelines.runtime.check_setup as cs
    monkeypatch.setattr(cs, "SETUP_STAMP", tmp_path / "setup_check.json")
    return cs


def test_a_passed_setup_check_is_trusted_in_milliseconds(setup_stamp, capsys):
    import time
    cs = setup_stamp
    assert cs.main(["--route", "reference"]) == 0 and cs.SETUP_STAMP.is_file()
    t0 = time.perf_counter()
    assert cs.checked_routes({"reference", "compiled"}) == {"reference"}  # compiled: never checked here
    assert time.perf_counter() - t0 < 0.1
    capsys.readouterr()
    assert cs.main(["--route", "reference", "--if-stale"]) == 0
    assert "as last checked" in capsys.readouterr().out


def test_a_piece_missing_after_a_passed_check_is_named(setup_stamp, tmp_path, monkeypatch, capsys):
    cs = setup_stamp
    assert cs.main(["--route", "reference"]) == 0
    monkeypatch.setenv("PYOMO_CONFIG_DIR", str(tmp_path / "no_pynumero"))  # PyNumero's library gone
    assert cs.checked_routes({"reference"}) == set()
    assert cs.main(["--route", "reference", "--if-stale"]) == 1
    err = capsys.readouterr().err
    assert "libpynumero_ASL.so" in err and "make setup" in err


def test_a_package_changed_changes_the_fingerprint(tmp_path, monkeypatch):
    """A file of a package's folder removed (a broken reinstall) is seen without importing it."""
    from pipelines.runtime.check_setup import _package
    pkg = tmp_path / "fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "libplugin.so").write_bytes(b"\0")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = _package("fakepkg", "fakepkg")
    (pkg / "libplugin.so").unlink()
    assert _package("fakepkg", "fakepkg") != before
    assert "fakepkg" not in __import__("sys").modules


def test_reproduce_trusts_the_stamp_without_a_child_process(setup_stamp, monkeypatch):
    import subprocess

    import pipelines.reproduce as reproduce
    cs = setup_stamp
    cs.record_passed({"compiled", "reference"})

    def no_child(*a, **k):
        raise AssertionError("the setup check started a process although nothing changed")
    monkeypatch.setattr(subprocess, "run", no_child)
    assert reproduce._check_setup() == 0


def test_figures_drawn_beside_are_stamped_once_whole_and_a_failure_is_reported(tmp_path, monkeypatch):
    """Figures drawn in the process kept open beside this one (the real cyclists') are stamped
    when `_finish_drawn` has them, not before; one that raises is reported and left unstamped;
    once that process is closed, a stage's figures are drawn here and stamped at once."""
    import os
    from pipelines.reproduce import _draw, _finish_drawn
    from pipelines.runtime.own_process import OwnProcess
    (tmp_path / "beside_figures.py").write_text(
        "import os\nfrom pathlib import Path\n\n"
        "def draw(out, name):\n    p = Path(out) / f'{name}-{os.getpid()}.png'\n    p.write_text(name)\n    return [p]\n\n"
        "def fail(out, name):\n    raise ValueError('no data to draw')\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # the spawned process starts with this sys.path
    stage = {n: Stage(n, tmp_path / f".stamp-{n}.json", inputs=[], code=[], options={}) for n in "abc"}
    log = RunLog(beside=OwnProcess())
    _draw(log, stage["a"], "beside_figures:draw", tmp_path, "a")
    _draw(log, stage["b"], "beside_figures:fail", tmp_path, "b")
    assert stage["a"].up_to_date() is None and len(log.drawing) == 2
    _finish_drawn(log)
    assert stage["a"].up_to_date() is not None
    [drawn] = tmp_path.glob("a-*.png")
    assert drawn.name != f"a-{os.getpid()}.png"  # in the other process
    assert stage["b"].up_to_date() is None
    assert log.problems == ["figure b: ValueError: no data to draw"]
    assert not log.beside.open and not log.drawing
    _draw(log, stage["c"], "beside_figures:draw", tmp_path, "c")
    assert (tmp_path / f"c-{os.getpid()}.png").is_file() and stage["c"].up_to_date() is not None


def test_real_cyclists_whose_process_died_are_reported_and_not_stamped(tmp_path, capsys):
    """The real cyclists' process killed (BrokenProcessPool): they are reported as failed, but
    their stage is not stamped, so the next run processes them again instead of repeating it."""
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool
    from pipelines.reproduce import RealCyclists, _finish_real_cyclists, _real_cyclists_stage
    args = _args(tmp_path, tmp_path / "raw")
    folders = [("R01", tmp_path / "r01")]
    stage = _real_cyclists_stage(args, folders)
    died, failed = Future(), Future()
    died.set_exception(BrokenProcessPool("A process in the process pool was terminated abruptly"))
    failed.set_exception(ValueError("a fault in their processing"))
    log = RunLog()
    assert _finish_real_cyclists(log, RealCyclists(stage, folders, [], job=died)) is False
    assert log.problems == ["the real cyclist R01: 1 trials failed (listed above)"]
    assert "BrokenProcessPool" in capsys.readouterr().err and stage.up_to_date() is None
    _finish_real_cyclists(RunLog(), RealCyclists(stage, folders, [], job=failed))
    assert stage.up_to_date() is not None  # a fault of theirs is what they give: reported again on reuse
