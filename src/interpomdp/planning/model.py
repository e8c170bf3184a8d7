"""What a model and the domain-knowledge hooks look like to the engine.

The engine treats states as opaque: it only hands them back to the model and the hooks. Actions are
ints, observations are ints (any hashable works in the Python engine; ints are fastest).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from interpomdp.planning.options import PlanStats


class GenerativeModel(Protocol):
    """A POMDP as a black-box simulator (the only thing POUCT and POMCP need)."""

    def legal_actions(self, state: Any) -> Sequence[int]:
        """The actions available in ``state`` (non-empty; the engine keeps their order)."""
        ...

    def step(self, state: Any, action: int, rng: np.random.Generator) -> tuple[Any, int, float, bool]:
        """Sample ``(next_state, observation, reward, done)``; ``done`` ends the simulation."""
        ...


class Planner(Protocol):
    """The interface of ``POUCT``, ``POMCP`` and ``TabularPOUCT``; agents type against it."""

    last_stats: PlanStats

    def plan(self, belief: Any, rng: np.random.Generator, context: Any = None) -> int:
        """Search from the current root; return the chosen action."""
        ...

    def update(self, action: int, observation: Hashable) -> bool:
        """Re-root at the real (action, observation); False (fresh tree) if never simulated."""
        ...

    def reset(self) -> None:
        """Drop the tree."""
        ...

    def root_action_values(self) -> dict[int, float]:
        """Q(h, a) per legal root action."""
        ...

    def root_action_visits(self) -> dict[int, float]:
        """N(h, a) per legal root action, pseudo-counts included."""
        ...


class RootSampler(Protocol):
    """Anything a root state can be drawn from: a particle belief, a histogram belief, ..."""

    def sample(self, rng: np.random.Generator) -> Any:
        """Draw one state."""
        ...


QInit = Callable[[Any, int, Sequence[int], Any], tuple[Any, Any]]
"""``q_init(state, depth, actions, context) -> (values, n_init)``: per new action node, its initial
Q(h, a) and pseudo-count N(h, a) (arrays aligned with ``actions``, or scalars for all). ``state`` is
the simulated state that reached the new history node ``h`` at tree depth ``depth``."""

RolloutPolicy = Callable[[Any, int, Any, np.random.Generator], int]
"""``rollout_policy(state, depth, context, rng) -> action`` (must be legal in ``state``)."""

LeafValue = Callable[[Any, int, Any], float]
"""``leaf_value(state, depth, context) -> float``: value of a non-terminal state where a simulation
stops (the end of a rollout, the depth limit, or a new node when ``rollout_depth == 0``)."""


@dataclass
class SearchHooks:
    """Domain knowledge a caller plugs into the search; every hook is optional.

    The hooks receive the ``context`` given to ``plan`` (e.g. the current low-level navigation
    costs), so values can change between decisions without rebuilding the planner. Nodes already
    in a reused tree keep the statistics they have; only new nodes read ``q_init``.

    Attributes:
        q_init: initial (Q, n_init) of new action nodes; default (0, 0).
        rollout_policy: the action in a rollout; default uniform over the legal actions.
        leaf_value: value where a simulation is cut off; default 0.
    """

    q_init: QInit | None = None
    rollout_policy: RolloutPolicy | None = None
    leaf_value: LeafValue | None = None
