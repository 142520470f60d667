"""What a simulation gives (`Result`), without Pyomo: the process that receives results from
the batch's workers and caches them (pipelines.study.batch) reads them without importing what
built the problem. solving.solution makes them."""
from __future__ import annotations

import math
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any

import pandas as pd


@dataclass
class Result:
    status: str                       # "optimal", "failed" (Ipopt did not converge) or "error"
    message: str
    iterations: int
    seed: int
    objective: float
    terms: dict[str, float]           # J and every scalar named Expression of the model (J_phy,
                                      # J_track, J_reserve, int_E, meta_term, ...: model.reporting)
    shares: dict[str, float]          # phy_share = s_phy J_phy / J; meta_share = meta part / J_phy
    # build_s; setup_s (the compiled problem made or loaded in this solve, 0 once a process has
    # it; convert_s, solver_s or load_s then); solve_s and ipopt_cpu_s (Ipopt: wall and this
    # thread's CPU; the reference route's NL set-up included); results_s
    timings: dict[str, float]
    series: pd.DataFrame = field(repr=False)
    units: dict[str, str] = field(default_factory=dict)
    traceback: str = ""               # for status "error": where the exception was raised
    route: str = ""                   # the route that solved it: "compiled" or "reference"

    @property
    def ok(self) -> bool:
        return self.status == "optimal"

    def scalars(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("series")
        return d


def error_result(exc: BaseException, seed: int) -> Result:
    """The Result of a simulation that raised `exc` before Ipopt ran (building the problem):
    status "error", with the exception's message and traceback."""
    return Result(status="error", message=f"{type(exc).__name__}: {exc}", iterations=0, seed=seed,
                  objective=math.nan, terms={}, shares={}, timings={}, series=pd.DataFrame(),
                  traceback="".join(traceback.format_exception(exc)))
