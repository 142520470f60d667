"""Figure 1 from the model functions: files, tidy data, and the physics it shows."""
import numpy as np
import pandas as pd
import pytest

from pipelines.figures.paper import main


def test_fig1_writes_png_pdf_and_tidy_csv(tmp_path):
    assert main(["fig1", "--out", str(tmp_path)]) == 0
    png, pdf = (tmp_path / "fig1.png").read_bytes(), (tmp_path / "fig1.pdf").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 50_000
    assert pdf.startswith(b"%PDF")
    assert not list(tmp_path.glob(".*.tmp*"))  # no temporary file left behind
    assert b"/CreationDate" not in pdf  # the same bytes every run, as below
    assert main(["fig1", "--out", str(tmp_path / "again")]) == 0
    assert [(tmp_path / "again" / f"fig1.{x}").read_bytes() for x in ("png", "pdf")] == [png, pdf]
    d = pd.read_csv(tmp_path / "fig1.csv")
    assert list(d.columns) == ["fibre_type", "v_over_V0", "force_over_F0",
                               "power_over_F0_l0_per_s", "metabolic_rate_over_F0_l0_per_s",
                               "efficiency"]
    assert set(d.fibre_type) == {"slow", "mixed", "fast"}
    by = {name: g for name, g in d.groupby("fibre_type")}
    for name, g in by.items():
        iso = g.loc[np.isclose(g.v_over_V0, 0.0)].iloc[0]
        assert iso.force_over_F0 == pytest.approx(1.0) and iso.power_over_F0_l0_per_s == 0
        assert g.loc[np.isclose(g.v_over_V0, 1.0), "force_over_F0"].iloc[0] == pytest.approx(0, abs=1e-12)
        assert g.loc[g.v_over_V0 <= 0, "efficiency"].isna().all()
    # peak efficiencies: mouse soleus 0.30 and EDL 0.23 (Barclay, Weber & Gibbs 2004)
    assert by["slow"].efficiency.max() == pytest.approx(0.30, rel=2e-3)
    assert by["fast"].efficiency.max() == pytest.approx(0.23, rel=2e-3)
    # fast fibres produce more power and cost more energy per unit F0 l0 at every shortening speed
    s, f = by["slow"].set_index("v_over_V0"), by["fast"].set_index("v_over_V0")
    mid = (s.index > 0.01) & (s.index < 0.99)
    assert (f.power_over_F0_l0_per_s[mid] > s.power_over_F0_l0_per_s[mid]).all()
    assert (f.metabolic_rate_over_F0_l0_per_s > s.metabolic_rate_over_F0_l0_per_s).all()
    # the mixed curve of panel (c) is the mean of the slow and fast ones (study 2.3)
    m = by["mixed"].set_index("v_over_V0")
    np.testing.assert_allclose(m.metabolic_rate_over_F0_l0_per_s,
                               (s.metabolic_rate_over_F0_l0_per_s + f.metabolic_rate_over_F0_l0_per_s) / 2, rtol=1e-12)


def test_save_figure_draws_a_tight_laid_out_figure_once_per_file(tmp_path, monkeypatch):
    """fig.tight_layout() leaves a layout engine that adjusts nothing; savefig would take it as
    a reason to draw the whole figure once more before each file (pipelines.figures.style drops it)."""
    import matplotlib.figure

    from pipelines.figures.style import plt, save_figure
    draws = []
    draw = matplotlib.figure.Figure.draw
    monkeypatch.setattr(matplotlib.figure.Figure, "draw", lambda self, r: draws.append(1) or draw(self, r))
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    fig.tight_layout()
    paths = save_figure(fig, pd.DataFrame({"x": [0, 1]}), tmp_path, "f")
    assert [p.name for p in paths] == ["f.png", "f.pdf", "f.csv"]
    assert len(draws) == 2  # the PNG's and the PDF's


def test_the_result_figures_drawn_by_workers_come_back_in_order_with_their_failures(monkeypatch):
    """With an executor whose workers share this machine's files, each result figure is a task
    of its own, handed out slowest first; the paths come back in the figures' own order, and a
    figure whose task raised or whose worker died is reported failed, the others drawn. With one
    worker, or a cluster elsewhere, they are drawn here."""
    from pathlib import Path

    import pipelines.figures.result_figures as fr
    import pipelines.figures.results as results
    from pipelines.runtime.executor import Outcome
    calls = []

    def draw(study, processed, out, names=fr.STUDY_FIGURES):
        calls.append(tuple(names))
        return [Path(f"{n}.png") for n in names], {"emg": "ValueError: no EMG"} if "emg" in names else {}

    class Workers:
        local_workers = 2

        def run(self, fn, tasks):
            for key, args in tasks.items():
                yield (Outcome(key, crashed="the Dask worker running it died") if key == "fig6"
                       else Outcome(key, value=fn(*args)))

    monkeypatch.setattr(results, "draw_study_figures", draw)  # the workers call it by name
    paths, failed = fr.study_figures(None, Path("processed"), Path("out"), executor=Workers())
    assert calls == [(n,) for n in fr.DRAWING_ORDER if n != "fig6"]
    assert paths == [Path(f"{n}.png") for n in fr.STUDY_FIGURES if n != "fig6"]
    assert failed == {"emg": "ValueError: no EMG", "fig6": "the Dask worker running it died"}
    for elsewhere in (0, 1):
        calls.clear()
        Workers.local_workers = elsewhere
        assert fr.study_figures(None, Path("processed"), Path("out"), executor=Workers())[0] == [
            Path(f"{n}.png") for n in fr.STUDY_FIGURES]
        assert calls == [fr.STUDY_FIGURES]


def test_the_process_that_hands_out_the_result_figures_loads_no_matplotlib():
    """The batch's parent gives each result figure to a worker by name; only the worker that
    draws imports matplotlib (half a second of a process)."""
    import subprocess
    import sys
    from pathlib import Path
    code = ("import sys, pipelines.figures.result_figures\n"
            "print(any(m.startswith('matplotlib') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1],
                         capture_output=True, text=True, check=True).stdout
    assert out == "False\n"


def test_the_result_figures_are_keyed_on_what_they_draw_not_on_timings_or_cache_file_names(tmp_path):
    """Undoing an edit takes every result from the cache again (other solve times, other cache
    files of the same bytes): the result figures' key stays, so they are not drawn again; a result
    that changed changes it."""
    from types import SimpleNamespace

    from pipelines.reproduce import results_digest
    for name in ("old", "new"):
        (tmp_path / f"{name}.csv").write_text("time_s,a\n0,0.1\n1,0.2\n")
    sims = pd.DataFrame({"sim_id": ["s1"], "ratio": [1.25], "solve_s": [0.2], "wall_s": [0.3],
                         "computed_utc": ["2026-01-01 10:00"]})
    before = SimpleNamespace(sims=sims, rows={"s1": {"series_file": str(tmp_path / "old.csv")}})
    after = SimpleNamespace(sims=sims.assign(solve_s=0.5, wall_s=0.7, computed_utc="2026-01-02 11:00"),
                            rows={"s1": {"series_file": str(tmp_path / "new.csv")}})
    assert results_digest(before) == results_digest(after)
    assert results_digest(SimpleNamespace(sims=sims.assign(ratio=1.3), rows=before.rows)) != results_digest(before)
    (tmp_path / "new.csv").write_text("time_s,a\n0,0.1\n1,0.3\n")
    assert results_digest(after) != results_digest(before)
