"""Planner options (the search budget and UCT constants) and the statistics of one decision."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from interpomdp.errors import ConfigError


@dataclass(frozen=True)
class PlannerOptions:
    """How long and how deep a planner searches, and how it trades exploration against exploitation.

    Attributes:
        num_sims: simulations per decision; ``None`` means only ``time_limit_s`` bounds the search.
        time_limit_s: wall-clock seconds per decision; ``None`` means only ``num_sims`` bounds it.
            With both set, the search stops at whichever comes first.
        max_depth: the most steps one simulation takes (tree steps plus rollout steps).
        discount: the discount factor gamma in (0, 1].
        exploration: the UCB1 constant c in ``Q + c * sqrt(log(N(h) + 1) / N(h, a))``.
        rollout_depth: the most rollout steps after the tree (``None``: until ``max_depth``;
            ``0``: no rollout, a new node is valued by the leaf value hook alone).
    """

    num_sims: int | None = 1000
    time_limit_s: float | None = None
    max_depth: int = 20
    discount: float = 0.95
    exploration: float = 1.0
    rollout_depth: int | None = None

    def __post_init__(self) -> None:
        if self.num_sims is None and self.time_limit_s is None:
            raise ConfigError("PlannerOptions: set num_sims, time_limit_s or both (both are None)")
        if self.num_sims is not None and self.num_sims < 1:
            raise ConfigError(f"PlannerOptions.num_sims must be >= 1, got {self.num_sims}")
        if self.time_limit_s is not None and not self.time_limit_s > 0:
            raise ConfigError(f"PlannerOptions.time_limit_s must be > 0, got {self.time_limit_s}")
        if self.max_depth < 1:
            raise ConfigError(f"PlannerOptions.max_depth must be >= 1, got {self.max_depth}")
        if not 0.0 < self.discount <= 1.0:
            raise ConfigError(f"PlannerOptions.discount must be in (0, 1], got {self.discount}")
        if not (self.exploration >= 0.0 and math.isfinite(self.exploration)):
            raise ConfigError(f"PlannerOptions.exploration must be finite and >= 0, got {self.exploration}")
        if self.rollout_depth is not None and self.rollout_depth < 0:
            raise ConfigError(f"PlannerOptions.rollout_depth must be >= 0 or None, got {self.rollout_depth}")

    @property
    def rollout_steps(self) -> int:
        """The rollout length cap as an int (``max_depth`` when ``rollout_depth`` is None)."""
        return self.max_depth if self.rollout_depth is None else self.rollout_depth


@dataclass
class PlanStats:
    """What one call of ``plan`` did.

    Attributes:
        simulations: simulations run in this decision.
        max_depth_reached: the deepest tree node (not rollout step) a simulation visited; root is 0.
        elapsed_s: wall-clock seconds spent in the search.
        tree_vnodes: history nodes in the tree after the search (reused ones included).
        action_values: root Q(h, a) per legal action (pseudo-count priors included).
        action_visits: root N(h, a) per legal action (pseudo-counts included).
    """

    simulations: int = 0
    max_depth_reached: int = 0
    elapsed_s: float = 0.0
    tree_vnodes: int = 0
    action_values: dict[int, float] = field(default_factory=dict)
    action_visits: dict[int, float] = field(default_factory=dict)

    def best_action(self) -> int:
        """The root action with the highest Q among those visited (pseudo-counts count as visits);
        among all actions when none was visited."""
        visited = [a for a, n in self.action_visits.items() if n > 0] or list(self.action_values)
        return max(visited, key=self.action_values.__getitem__)

    @property
    def sims_per_s(self) -> float:
        """Simulations per second of wall-clock search time."""
        return self.simulations / self.elapsed_s if self.elapsed_s > 0 else 0.0
