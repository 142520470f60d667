"""The report keeps the cost of the computation behind its results: a rerun from the cache
reports the same computation timings and machine as the run that solved them."""
import pytest
import re
import subprocess
import sys

import pandas as pd
from conftest import REPO

from pipelines.processing.process import process_all
from pipelines.report.write import computation_lines
from pipelines.virtual_lab.record import record_cohort


def test_computation_lines_sum_the_results_own_timings():
    sims = pd.DataFrame({"wall_s": [1.0, 2.5, None], "build_s": [0.25, 0.5, None], "solve_s": [0.5, 1.5, None],
                         "computed_on": ["m1", "m2", None], "computed_utc": ["2026-01-01 10:00", "2026-01-02 11:00", None]})
    text = "\n".join(computation_lines(sims))
    assert "2 simulations" in text and "3.5 s of worker time" in text
    assert "build 0.8 s" in text and "Ipopt 2.0 s" in text
    assert "2026-01-01 10:00 to 2026-01-02 11:00" in text and "m1 (1 simulations)" in text


@pytest.mark.slow
def test_a_cached_rerun_keeps_the_computation_timings(tmp_path):
    """Two runs as a user makes them (two processes): the second solves nothing and reports the
    first one's computation."""
    def main(argv):
        subprocess.run([sys.executable, "-m", "pipelines.reproduce", *argv], cwd=REPO, check=False,
                       stdout=subprocess.DEVNULL)

    record_cohort(tmp_path / "raw", tmp_path / "truth", seed=0, verbose=False)
    process_all(tmp_path / "raw", tmp_path / "processed")
    argv = ["--raw", str(tmp_path / "raw"), "--truth", str(tmp_path / "truth"),
            "--processed", str(tmp_path / "processed"), "--out", str(tmp_path / "paper"),
            "--cache", str(tmp_path / "cache"), "--jobs", "1", "--only", "C01", "60rpm_13Nm", "slow-fast", "act"]

    def computation():
        report = (tmp_path / "paper" / "REPORT.md").read_text()
        lines = [ln for ln in report.splitlines() if ln.startswith(("Computation behind", "Computed "))]
        assert len(lines) == 2, report
        return lines

    main(argv)
    first = computation()
    assert re.search(r"summed over the 1 simulations", first[0])
    main(argv)
    assert "1 reused from the cache" in (tmp_path / "paper" / "REPORT.md").read_text()
    assert computation() == first
