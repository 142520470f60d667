"""The movement map (pipelines/study/movement_sweep.py) and the lab settings it moves: the ankle's
timing and the cadence dependence of its range."""
import hashlib
import json
import math

import numpy as np
import pandas as pd
import pytest

from pipelines.report.movement_map_section import map_section
from pipelines.study.movement_sweep import ankle_timing
from pipelines.virtual_lab.cohort import LabOverrides
from pipelines.virtual_lab.kinematics import measured_ankle_shape
from pipelines.virtual_lab.record import record_cohort


@pytest.mark.parametrize("phase_deg", [-30.0, -12.5, 0.0, 7.0, 30.0])
def test_the_timing_of_a_known_trace_is_recovered(phase_deg):
    # the lab's shape shifted by a known phase, at the processed grid's 51 nodes
    theta = np.linspace(0.0, 2 * np.pi, 51) + 0.3
    trace = 0.17 + 0.45 * measured_ankle_shape()(theta - math.radians(phase_deg))
    range_deg, phase = ankle_timing(theta, trace)
    assert range_deg == pytest.approx(math.degrees(0.45), abs=0.5)
    assert phase == pytest.approx(phase_deg, abs=2.5)


def _digests(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*.c3d"))}


@pytest.mark.slow
def test_zero_settings_record_the_default_cohort_and_a_slope_changes_only_faster_cadences(tmp_path):
    """A phase and slopes of zero are the default lab, to the byte; a range slope leaves the
    reference cadence (60 rpm) as it was and changes every faster condition."""
    record_cohort(tmp_path / "default", tmp_path / "t0", seed=0, verbose=False, cyclists=["C01"])
    record_cohort(tmp_path / "zero", tmp_path / "t1", seed=0, verbose=False, cyclists=["C01"],
                  overrides=LabOverrides(ankle_phase=0.0, ankle_range_slope=0.0, ankle_mid_slope=0.0))
    record_cohort(tmp_path / "slope", tmp_path / "t2", seed=0, verbose=False, cyclists=["C01"],
                  overrides=LabOverrides(ankle_range_slope=math.radians(-3.0)))
    default, zero, slope = (_digests(tmp_path / n) for n in ("default", "zero", "slope"))
    assert zero == default
    same = {k for k in default if slope[k] == default[k]}
    assert {k.split("_", 1)[1] for k in same} == {"static.c3d", "60rpm_13Nm.c3d", "60rpm_44Nm.c3d"}


@pytest.mark.slow
def test_a_reduced_map_end_to_end(virtual_lab, tmp_path):
    from pipelines.robustness import main
    processed = virtual_lab[0] / "processed"
    out = tmp_path / "paper"
    rc = main(["--map", "--quick", "--processed", str(processed), "--out", str(out),
               "--cache", str(tmp_path / "cache"), "--inputs", str(tmp_path / "inputs"), "--jobs", "2"])
    assert rc == 0
    t = pd.read_csv(out / "results" / "movement_map.csv")
    assert set(zip(t.range_deg, t.phase_deg)) == {(26.0, 0.0), (26.0, 30.0), (44.0, 0.0), (44.0, 30.0)}
    assert (t.status == "optimal").all() and set(t.cost) == {"act", "meta"} and set(t.cyclist) == {"C01"}
    # each variant's processed trial has the range and phase it was recorded with
    assert np.abs(t.measured_range_deg - t.range_deg).max() < 1.0
    assert np.abs(t.measured_phase_deg - t.phase_deg).max() < 2.0
    # slow / fast from the series themselves: the metabolic cost prefers slow fibres more than
    # the min-activation cost does at every cell (the study's direction at 60 rpm)
    wide = t.pivot_table(index=["range_deg", "phase_deg"], columns="cost", values="ratio")
    assert (wide.meta > wide.act).all()
    assert (out / "figures" / "movement_map.png").is_file()
    runs = json.loads((out / "results" / "movement_map_runs.json").read_text())
    assert runs["variants"] == 4 and not runs["variants_failed"]
    text = "\n".join(map_section(out / "results" / "movement_map.csv", out / "results" / "movement_map_runs.json"))
    assert "## Where the findings appear" in text and "8 of 8 optimal" in text
    # a rerun makes no variant again (their stamps untouched) and solves nothing
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "inputs").glob("*/inputs.json")}
    assert len(stamps) == 4
    rc = main(["--map", "--quick", "--processed", str(processed), "--out", str(out),
               "--cache", str(tmp_path / "cache"), "--inputs", str(tmp_path / "inputs"), "--jobs", "2"])
    runs = json.loads((out / "results" / "movement_map_runs.json").read_text())
    assert rc == 0 and runs["solved"] == 0
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "inputs").glob("*/inputs.json")} == stamps


def _small_map_table() -> pd.DataFrame:
    rows = [{"sweep": "map", "range_deg": r, "phase_deg": p, "slope_deg": 0.0, "condition": "60rpm_13Nm",
             "cost": cost, "cyclist": "C01", "ratio": 0.6 + 0.02 * r + 0.01 * p + (cost == "meta"),
             "status": "optimal"}
            for r in (26.0, 44.0) for p in (0.0, 30.0) for cost in ("act", "meta")]
    rows += [{"sweep": "cadence_slope", "range_deg": math.nan, "phase_deg": 0.0, "slope_deg": s,
              "condition": "60rpm_13Nm", "cost": cost, "cyclist": "C01", "ratio": 1.1 - 0.1 * s,
              "status": "optimal"} for s in (0.0, -3.0) for cost in ("act", "meta")]
    return pd.DataFrame(rows)


def test_the_map_figure_has_the_same_bytes_each_time_it_is_drawn(tmp_path):
    """docs/movement_map.png is tracked: drawn again from the same table it must be the same file
    (no library version or date in it), and a file that already holds those bytes is left alone."""
    from pipelines.figures.movement_map import movement_map_figure
    table, real = _small_map_table(), [{"phase_deg": 5.0, "range_deg": 40.0}]
    first = movement_map_figure(table, real, tmp_path / "a")
    again = movement_map_figure(table, real, tmp_path / "b")
    assert [p.read_bytes() for p in first] == [p.read_bytes() for p in again]
    png = first[0].read_bytes()
    assert first[0].suffix == ".png" and b"Software" not in png and b"Matplotlib" not in png
    written = [p.stat().st_mtime_ns for p in first]
    movement_map_figure(table, real, tmp_path / "a")
    assert [p.stat().st_mtime_ns for p in first] == written
