"""The generic POUCT / POMCP engine: models, options, planners (Python and numba-compiled).

The compiled planner (``TabularHooks``, ``TabularPOUCT``) is imported on first use, so that agents on
the Python path do not pay for importing numba.
"""

from typing import Any

from interpomdp.planning.model import GenerativeModel, Planner, RootSampler, SearchHooks
from interpomdp.planning.options import PlannerOptions, PlanStats
from interpomdp.planning.pouct import POMCP, POUCT
from interpomdp.planning.tabular import TabularPOMDP

__all__ = [
    "POMCP",
    "POUCT",
    "GenerativeModel",
    "PlanStats",
    "Planner",
    "PlannerOptions",
    "RootSampler",
    "SearchHooks",
    "TabularHooks",
    "TabularPOMDP",
    "TabularPOUCT",
]


def __getattr__(name: str) -> Any:
    if name in ("TabularHooks", "TabularPOUCT"):
        from interpomdp.planning import compiled

        return getattr(compiled, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
