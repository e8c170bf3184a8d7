"""The generic POUCT / POMCP engine: models, options, planners (Python and numba-compiled)."""

from interpomdp.planning.compiled import TabularHooks, TabularPOUCT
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
