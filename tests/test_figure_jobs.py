"""The result figures as one side job on two cores (pipelines.figure_jobs, side_jobs.in_two):
each half drawn in its own process, merged as if drawn in one; a failure of either reported
as the figure's."""
import os

import pytest

import pipelines.study.run as study
from pipelines.figure_jobs import draw_study_figures
from pipelines.side_jobs import in_two


def _fails(why):
    return f"failed: {why}"


def test_in_two_runs_the_first_in_another_process_and_prints_its_output(capsys):
    here = os.getpid()

    def first():
        print("from the copy")
        return os.getpid()

    copy_pid, mine = in_two(first, os.getpid, _fails)
    assert mine == here and copy_pid != here
    assert capsys.readouterr().out == "from the copy\n"


def test_in_two_reports_the_first_raising_or_dying_and_keeps_the_second():
    def raises():
        raise ValueError("no data")

    assert in_two(raises, lambda: 2, _fails) == ("failed: ValueError: no data", 2)
    first, second = in_two(lambda: os._exit(3), lambda: 2, _fails)
    assert first.startswith("failed: SideJobError: the forked copy of the side process died") and second == 2


def test_in_two_lets_the_second_raise_after_the_copy_ended():
    with pytest.raises(KeyError):
        in_two(lambda: 1, lambda: {}["x"], _fails)


def _fake_figures(drawn_in: dict, fail: set):
    def study_figures(sims, by_id, processed, out, names=study.STUDY_FIGURES):
        paths, failed = [], {}
        for n in names:
            if n in fail:
                failed[n] = f"RuntimeError: {n} cannot be drawn"
            else:
                paths.append(f"{n}.png@{os.getpid()}")
        return paths, failed
    return study_figures


def test_the_halves_are_drawn_in_two_processes_and_merged(monkeypatch):
    monkeypatch.setattr(study, "study_figures", _fake_figures({}, fail={"fig6", "fig4"}))
    beside = ("fig5", "fig4")
    figures, failed = draw_study_figures(None, {}, None, None, (beside, ("fig2", "fig6", "fig7")))
    drawn = {p.split(".")[0]: int(p.split("@")[1]) for p in figures}
    # real_cyclist is in neither half: drawn here, not forgotten
    assert set(drawn) == set(study.STUDY_FIGURES) - {"fig6", "fig4"}
    assert drawn["fig2"] == drawn["fig7"] == drawn["real_cyclist"] == os.getpid() != drawn["fig5"]
    assert list(failed) == [n for n in study.STUDY_FIGURES if n in {"fig6", "fig4"}]
    # without halves (one core): all here, in the same order as the halves would merge them
    figures1, failed1 = draw_study_figures(None, {}, None, None, None)
    assert {p.split("@")[0] for p in figures1} == {p.split("@")[0] for p in figures} and failed1 == failed


def test_a_copy_that_dies_fails_its_figures_only(monkeypatch):
    def study_figures(sims, by_id, processed, out, names=study.STUDY_FIGURES):
        if "fig5" in names:
            os._exit(9)
        return [f"{n}.png" for n in names], {}
    monkeypatch.setattr(study, "study_figures", study_figures)
    figures, failed = draw_study_figures(None, {}, None, None, (("fig5", "fig4"), ("fig2",)))
    assert set(failed) == {"fig5", "fig4"} and "died" in failed["fig5"]
    assert {f.split(".")[0] for f in figures} == set(study.STUDY_FIGURES) - {"fig5", "fig4"}
