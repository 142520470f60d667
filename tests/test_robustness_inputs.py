"""The input variants of the robustness sweeps (pipelines/study/robustness_inputs.py): the lab's ankle
and knee overrides reach the processed trials, the mesh override gives finer grids, variants are
reused when their stamp matches and redone when it is missing, and the default recording is the
same bytes with the new code path. One cyclist (C01) throughout, to stay fast."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pipelines.processing.process as process_module
import pipelines.virtual_lab.record as lab_main
from pipelines.study.robustness_inputs import (ACHIEVED, INPUT_FACTORS, STAMP, achieved, prepare_inputs,
                                         variant_name)
from pipelines.virtual_lab.cohort import LabOverrides

ONE = ["C01"]


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("robustness_inputs")


def _pedalling(processed: Path) -> dict[str, pd.DataFrame]:
    out = {}
    for meta in sorted(processed.glob("*/*.json")):
        if not meta.name.endswith("_model.json") and json.loads(meta.read_text()).get("task") == "pedalling":
            out[meta.stem] = pd.read_csv(meta.with_suffix(".csv"))
    return out


def _range_deg(grid: pd.DataFrame, col: str) -> float:
    return float(np.degrees(np.ptp(grid[col].to_numpy())))


def _hip_distance(truth_json: Path) -> float:
    return float(np.linalg.norm(json.loads(truth_json.read_text())["cyclist"]["hip_offset"][:2]))


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != lab_main.STAMP}


def test_the_sweep_values_cover_the_published_and_the_real_ranges():
    ankle = INPUT_FACTORS["ankle_range_deg"]
    assert len(ankle) >= 5 and min(ankle) == 20.0 and max(ankle) == 50.0
    assert {40.0, 50.0} <= set(ankle)
    assert {66.0, 75.2} <= set(INPUT_FACTORS["knee_range_deg"])
    assert INPUT_FACTORS["nodes"] == (50, 100, 200)
    doc = (Path(__file__).resolve().parents[1] / "docs" / "modelling-choices.md").read_text()
    assert "Robustness sweeps: input values" in doc


@pytest.mark.slow
def test_an_ankle_range_override_gives_that_range_in_the_processed_trials(root):
    processed = prepare_inputs("ankle_range_deg", 40.0, root, cyclists=ONE, default_raw=None)
    trials = _pedalling(processed)
    assert len(trials) == 6 and all(name.startswith("C01_") for name in trials)
    for name, grid in trials.items():
        assert _range_deg(grid, "ankle_dorsiflexion_rad") == pytest.approx(40.0, abs=1.0), name
    a = achieved("ankle_range_deg", 40.0, root)
    assert set(a["trials"]) == set(trials) and not a["failed"]
    assert a["summary"]["ankle_range_deg"]["min"] > 39.0


@pytest.mark.slow
def test_a_knee_range_override_moves_the_saddle_and_the_knee_range(root):
    default = prepare_inputs("nodes", 50, root, cyclists=ONE, default_raw=None)
    lower = prepare_inputs("knee_range_deg", 66.0, root, cyclists=ONE, default_raw=None)
    knee = lambda p: np.mean([_range_deg(g, "knee_flexion_rad") for g in _pedalling(p).values()])  # noqa: E731
    k_default, k_66 = knee(default), knee(lower)
    assert k_default > 78.0                         # the lab's own fit: about 80-82
    assert k_66 == pytest.approx(66.0, abs=2.0)     # the rigid leg reaches 66 with a lower saddle
    truth_default = next((root / "default_recording").rglob("C01_truth.json"))
    truth_66 = root / variant_name("knee_range_deg", 66.0) / "truth" / "C01" / "C01_truth.json"
    assert _hip_distance(truth_66) < _hip_distance(truth_default) - 0.02   # lower by > 2 cm
    fit = json.loads((root / variant_name("knee_range_deg", 66.0) / "raw" / lab_main.STAMP).read_text())
    assert fit["overrides"] == {"knee_range_deg": pytest.approx(66.0)}
    assert fit["bike_fit"]["C01"]["knee_range_deg"] == pytest.approx(66.0, abs=0.1)


@pytest.mark.slow
def test_nodes_gives_finer_grids_from_the_same_recording(root):
    processed = prepare_inputs("nodes", 100, root, cyclists=ONE, default_raw=None)
    for meta in processed.glob("C01/C01_*.json"):
        if meta.name.endswith("_model.json"):
            continue
        assert json.loads(meta.read_text())["nodes"] == 100
        assert len(pd.read_csv(meta.with_suffix(".csv"))) == 101
    assert json.loads((root / "nodes=100" / ACHIEVED).read_text())["raw"].startswith(str(root / "default_recording"))
    # one default recording for every nodes variant
    assert len(list((root / "default_recording").rglob(lab_main.STAMP))) == 1


@pytest.mark.slow
def test_a_second_call_reuses_the_variant(root, monkeypatch):
    prepare_inputs("ankle_range_deg", 40.0, root, cyclists=ONE, default_raw=None)
    folder = root / variant_name("ankle_range_deg", 40.0)
    before = {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}
    calls = []
    monkeypatch.setattr(lab_main, "record_cohort", lambda *a, **k: calls.append("record"))
    monkeypatch.setattr(process_module, "process_all", lambda *a, **k: calls.append("process"))
    assert prepare_inputs("ankle_range_deg", 40.0, root, cyclists=ONE, default_raw=None) == folder / "processed"
    assert calls == []
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()} == before


@pytest.mark.slow
def test_a_variant_without_its_stamp_is_made_again(root, monkeypatch):
    prepare_inputs("nodes", 100, root, cyclists=ONE, default_raw=None)
    folder = root / "nodes=100"
    (folder / STAMP).unlink()                                   # a crash before the stamp
    (folder / "processed" / "C01" / "C01_60rpm_13Nm.csv").write_text("half-written")
    calls = []
    real = process_module.process_all
    monkeypatch.setattr(process_module, "process_all", lambda *a, **k: calls.append(k["nodes"]) or real(*a, **k))
    prepare_inputs("nodes", 100, root, cyclists=ONE, default_raw=None)
    assert calls == [100] and (folder / STAMP).is_file()
    assert len(pd.read_csv(folder / "processed" / "C01" / "C01_60rpm_13Nm.csv")) == 101
    # a changed stamp key (another seed's, say) also counts as not made
    stamp = json.loads((folder / STAMP).read_text())
    stamp["key"]["code_version"] = "something else"
    (folder / STAMP).write_text(json.dumps(stamp))
    prepare_inputs("nodes", 100, root, cyclists=ONE, default_raw=None)
    assert calls == [100, 100]


@pytest.mark.slow
def test_the_default_recording_is_unchanged_by_the_new_code_path(tmp_path, root):
    """The recording made with no overrides (the old call) is, byte for byte, the one the new
    code path makes: the nodes variants' default recording (one cyclist of the cohort), and an
    ankle override equal to the range the default lab drew (so the override changes the range
    only, and every random draw stays the same)."""
    prepare_inputs("nodes", 50, root, cyclists=ONE, default_raw=None)
    lab_main.record_cohort(tmp_path / "raw", tmp_path / "truth", seed=0, verbose=False)
    whole = _files(tmp_path / "raw" / "C01")
    shared = next((root / "default_recording").rglob("raw"))
    assert _files(shared / "C01") == whole
    drawn = json.loads((tmp_path / "truth" / "C01" / "C01_truth.json").read_text())["cyclist"]["ankle_range"]
    lab_main.record_cohort(tmp_path / "same", tmp_path / "same_truth", seed=0, verbose=False,
                           overrides=LabOverrides(ankle_range=drawn), cyclists=ONE)
    assert _files(tmp_path / "same" / "C01") == whole
    # and the default lab's stamp keeps its two keys; an override's recording is stale for it
    assert set(json.loads((tmp_path / "raw" / lab_main.STAMP).read_text())) == {"seed", "lab_version"}
    assert lab_main.stale_lab_recordings(tmp_path / "raw", 0) is None
    assert "overrides" in lab_main.stale_lab_recordings(tmp_path / "same", 0)
    assert lab_main.stale_lab_recordings(tmp_path / "same", 0, LabOverrides(ankle_range=drawn), ONE) is None
    # the lab's current default recording (data/raw, say) is what a nodes variant processes,
    # and only the virtual cohort in it: another cyclist's folder there is left alone
    other = tmp_path / "raw" / "W01"
    other.mkdir()
    (other / "W01_subject.json").write_text("{not a subject file")
    variants = tmp_path / "variants"
    processed = prepare_inputs("nodes", 100, variants, cyclists=ONE, default_raw=tmp_path / "raw")
    assert json.loads((variants / "nodes=100" / ACHIEVED).read_text())["raw"] == str(tmp_path / "raw")
    assert not (variants / "default_recording").exists()
    assert sorted(p.name for p in processed.iterdir() if p.is_dir()) == ["C01"]
    assert "W01" not in (processed / "processing_report.json").read_text()


def test_bad_overrides_are_refused_with_a_clear_error(root):
    with pytest.raises(ValueError, match="math.radians"):
        LabOverrides(ankle_range=40.0)          # degrees where radians belong
    with pytest.raises(ValueError, match="unknown input factor"):
        prepare_inputs("saddle_height", 0.7, root)
    with pytest.raises(ValueError, match="whole number"):
        prepare_inputs("nodes", 75.5, root)
    assert math.isclose(LabOverrides(knee_range=math.radians(70)).knee_targets()["range"][0], 70.0)


def _prepare_counting(root: Path) -> str:
    """In a worker process: prepare one variant, counting processing runs in root/calls.txt."""
    real = process_module.process_all

    def counting(*a, **k):
        with open(root / "calls.txt", "a") as f:
            f.write("process\n")
        return real(*a, **k)

    process_module.process_all = counting
    return str(prepare_inputs("nodes", 100, root, cyclists=ONE, default_raw=None))


@pytest.mark.slow
def test_two_workers_asking_for_one_variant_make_it_once(tmp_path):
    import concurrent.futures
    import multiprocessing
    with concurrent.futures.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("forkserver")) as pool:
        paths = list(pool.map(_prepare_counting, [tmp_path, tmp_path]))
    assert paths == [str(tmp_path / "nodes=100" / "processed")] * 2
    assert (tmp_path / "calls.txt").read_text() == "process\n"
    assert len(list((tmp_path / "nodes=100" / "processed" / "C01").glob("*.csv"))) == 7


def test_an_unreachable_knee_range_gets_the_closest_the_leg_reaches():
    """The rigid leg's knee range runs from about 57 degrees (lowest saddle the fit searches) to
    about 97 (highest that still reaches the pedal): beyond either, the fit stops at that end."""
    from pipelines.virtual_lab.cohort import fitted_knee_deg, make_cohort
    rng = lambda: np.random.default_rng(np.random.SeedSequence([0]))  # noqa: E731
    reach = {}
    for target in (30.0, 66.0, 150.0):
        cohort = make_cohort(rng(), LabOverrides(knee_range=math.radians(target)))
        reach[target] = [fitted_knee_deg(c)["range"] for c in cohort]
    assert reach[66.0] == pytest.approx([66.0] * 3, abs=0.05)
    assert all(50.0 < r < 62.0 for r in reach[30.0])
    assert all(90.0 < r < 110.0 for r in reach[150.0])
