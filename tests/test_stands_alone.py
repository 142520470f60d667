"""The repository stands alone: no code names a folder beside it, and (through the audit hook in
conftest.py) no test run opens one."""
import os
import subprocess
import sys

from conftest import REPO

from pipelines.recordings.reference_data import REPOSITORY_DATA, kautz_dir, real_cyclist_dir, reference_model


def test_no_source_file_names_a_folder_beside_the_repository():
    offenders = []
    for folder in ("model", "solving", "pipelines", "bench", "tests"):
        for p in (REPO / folder).rglob("*.py"):
            if p.name == "test_stands_alone.py":
                continue
            text = p.read_text()
            for needle in ("../shared", '"shared"', "'shared'", "shared/reference-data", "shared/real-data"):
                if needle in text:
                    offenders.append(f"{p.relative_to(REPO)}: {needle}")
    assert not offenders, offenders


def test_reference_data_ship_with_the_repository(monkeypatch):
    monkeypatch.delenv("REFERENCE_DATA", raising=False)
    assert REPOSITORY_DATA.is_relative_to(REPO)
    for path in (reference_model(), kautz_dir() / "Kautz1991a.csv", kautz_dir() / "Kautz1991b.csv",
                 real_cyclist_dir() / "s01c0101_inverseKinematics.mot", real_cyclist_dir() / "LICENSE"):
        assert path.is_file(), path
    for folder in (REPOSITORY_DATA / "models", REPOSITORY_DATA / "wilkinson-seated-sprint"):
        assert (folder / "LICENSE").is_file(), folder  # each source keeps its licence


def test_the_audit_hook_catches_a_read_beside_the_repository(tmp_path):
    """The guard itself can fail: a child process with the same hook opening a file beside the
    repository is caught."""
    beside = REPO.parent / f".stands-alone-probe-{os.getpid()}"
    if not os.access(REPO.parent, os.W_OK):
        import pytest
        pytest.skip(f"cannot write beside the repository in {REPO.parent}")
    subprocess.run(["sh", "-c", f"echo x > '{beside}'"], check=True)  # not through this process's hook
    log = tmp_path / "log"
    try:
        code = ("import sys; sys.path.insert(0, 'tests'); import conftest; "
                f"open({str(beside)!r}).read()")
        subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True,
                       env={**os.environ, "OUTSIDE_READS_LOG": str(log)})
    finally:
        beside.unlink()
    assert str(beside) in log.read_text()
