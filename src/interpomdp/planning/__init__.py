"""The generic POUCT / POMCP engine: models, options, planners (Python and numba-compiled).

Every agent of the package plans on the Python path (``POUCT``, ``POMCP``): their models change with
every decision and their budgets are small. The compiled planner (``TabularPOMDP``, ``TabularHooks``,
``TabularPOUCT``) is for small fixed POMDPs a user writes down as arrays once and searches many times
(Tiger, RockSample: ``benchmarks/engine.py``), and holds the Python path to the same results in the
tests; docs/engine.md says why no agent uses it. It is imported on first use, so that the agents do
not pay for importing numba.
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
