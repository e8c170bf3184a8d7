"""The high-level POMDP: where the remaining targets are, over a shortlist of search locations.

State ``(node, locs, found, sensed, visited)``: the robot's node (a candidate index, or ``K`` for where it
stands now), each remaining target's location (a candidate index, or -1 for "elsewhere"), a bit mask of
the targets found, and whether the robot has sensed at its node since arriving. Actions: Navigate(k) for
the ``K`` candidates, then Sense, Search, Declare. Rewards are the paper's (+100 / -100 Declare, -1 per
Navigate, -10 per collision) with the low-level navigation cost carried by each Navigate, and one of
two objectives (``objective``):

- ``"time"``: the expected time until every target is found, summed over the targets: each step
  (a Navigate's cost, a Sense, a Search) costs once per target still missing, and where a simulation
  stops, each target still missing costs ``leaf_cost`` more (the steps one more find is expected to
  take). A place that may hold two targets, or an order of places along a route, shows in Q.
- ``"finds"``: ``find_reward`` per target detected in simulation, each step costing once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OBJECTIVES = ("time", "finds")
ROLLOUTS = ("one-step", "sampled")


@dataclass(frozen=True)
class HighLevelCosts:
    """Low-level knowledge handed up: navigation costs between the nodes and what each node sees."""

    candidates: np.ndarray  # (K,) location indices
    cost: np.ndarray  # (K+1, K+1) expected primitive cost (steps + 10 x expected collisions)
    near: np.ndarray  # (K+1, K) bool: Search from node m looks over candidate k
    mass: np.ndarray  # (T, K) refined belief b' of each target at each candidate
    p_sense: np.ndarray  # (K,) chance one Sense on arrival sees a target that is there
    search_cost: float = 12.0
    # (K+1, K): chance a Search from node m sees a target at candidate k (None: p_search where near)
    p_search: np.ndarray | None = None
    leaf_cost: float = 100.0  # "time": expected steps to one more find, charged per missing target


class HighLevelModel:
    """Generative model of the high level for :class:`interpomdp.planning.POUCT`."""

    def __init__(self, costs: HighLevelCosts, n_targets: int, found: int,
                 p_search: float = 0.6, find_reward: float = 100.0, objective: str = "finds"):
        self.c = costs
        self.k = len(costs.candidates)
        self.sense, self.search, self.declare = self.k, self.k + 1, self.k + 2
        self.n_targets = n_targets
        self.all_found = (1 << n_targets) - 1
        self.found0 = found
        self.p_sense = costs.p_sense.tolist()
        self.search_p = costs.p_search if costs.p_search is not None else p_search * costs.near
        if objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        self.time = objective == "time"
        # "time": a find saves the rest of that target's search (leaf_cost); "finds": find_reward
        self.find_reward = costs.leaf_cost if self.time else find_reward
        self._legal: dict[tuple[int, int], list[int]] = {}

    def legal_actions(self, state) -> list[int]:
        """Navigate elsewhere; Sense only where not yet sensed; Search only where it shows something."""
        node, _, _, sensed, _ = state
        key = (node, sensed)
        if key not in self._legal:
            acts = [a for a in range(self.k) if a != node]
            if not sensed:
                acts.append(self.sense)
            if self.c.near[node].any():
                acts.append(self.search)
            acts.append(self.declare)
            self._legal[key] = acts
        return self._legal[key]

    def _weight(self, found: int) -> float:
        """What one step costs: once per missing target ("time"), else once."""
        return float(self.n_targets - bin(found).count("1")) if self.time else 1.0

    def step(self, state, action: int, rng: np.random.Generator):
        node, locs, found, _, visited = state
        w = self._weight(found)
        if action < self.k:
            cost = float(self.c.cost[node, action]) if action != node else 0.0
            return (action, locs, found, 0, visited | 1 << action), 0, -w * (1.0 + cost), False
        if action == self.declare:
            return state, 0, self._declare_value(found), True
        if action == self.sense:
            p = self.p_sense[node] if node < self.k else 0.0
            hit = [i for i, loc in locs if loc == node and rng.random() < p]
            reward = -w
        else:
            p = self.search_p[node]
            hit = [i for i, loc in locs if loc >= 0 and rng.random() < p[loc]]
            reward = -w * self.c.search_cost
        new = 0
        for i in hit:
            new |= 1 << i
        new &= ~found
        if new:
            locs = tuple((i, loc) for i, loc in locs if not (new >> i) & 1)
            if not self.time:
                reward += self.find_reward * bin(new).count("1")
        found |= new
        done = self.time and found == self.all_found  # nothing left to pay for
        return (node, locs, found, 1, visited), new, reward, done

    def _declare_value(self, found: int) -> float:
        if self.time:  # each missing target's rest of the search, as at a leaf
            return -self.c.leaf_cost * self._weight(found)
        return 100.0 if found == self.all_found else -100.0

    def leaf_value(self, state, depth, context) -> float:
        """Where a simulation stops: each missing target's expected rest of the search ("time")."""
        return -self.c.leaf_cost * self._weight(state[2]) if self.time else 0.0

    # -- domain knowledge from the low level ------------------------------------------------------

    def remaining_mass(self, found: int) -> np.ndarray:
        rows = [i for i in range(self.n_targets) if not (found >> i) & 1]
        return self.c.mass[rows].sum(0) if rows else np.zeros(self.k)

    def q_init(self, state, depth, actions, context):
        """Q_init(h, a) from the low-level costs and b' (the paper's domain-knowledge UCT)."""
        node, _, found, sensed, _ = state
        mass = self.remaining_mass(found)
        gain, w = self.find_reward, self._weight(found)
        q = np.empty(self.k + 3)
        q[: self.k] = gain * self.c.p_sense * mass - w * (1.0 + self.c.cost[node, : self.k])
        if node < self.k:
            q[node] = -50.0 * w  # staying put is what Sense and Search are for
        here = mass[node] if node < self.k and not sensed else 0.0
        q[self.sense] = gain * (self.p_sense[node] if node < self.k else 0.0) * here - w
        q[self.search] = gain * float(self.search_p[node] @ mass) - w * self.c.search_cost
        if self.time:  # then the leaf: each target still missing after the action costs leaf_cost
            q += self.leaf_value(state, depth, context)
        q[self.declare] = self._declare_value(found)
        return q[actions], context.n_init if context is not None else 5.0

    def rollout(self, state, depth, context, rng: np.random.Generator) -> int:
        """Informed rollout: declare when done, sense on arrival, else go where b' per cost is high
        (``context.rollout``: "sampled" in proportion to mass per cost, or "one-step": the place of
        best one-step value, as the `one-step` method would, so the tree improves on that policy)."""
        node, _, found, sensed, visited = state
        if found == self.all_found:
            return self.declare
        if not sensed:
            return self.sense
        mass = self.remaining_mass(found)
        if context is not None and context.rollout == "one-step":
            q = self.find_reward * self.c.p_sense * mass - self._weight(found) * \
                self.c.cost[node, : self.k]
            q[[k for k in range(self.k) if (visited >> k) & 1 or k == node]] = -np.inf
            if np.isfinite(q).any():
                return int(np.argmax(q))
            return self.uniform_rollout(state, depth, context, rng)
        score = mass / (1.0 + self.c.cost[node, : self.k] / 10.0)
        if visited:  # a rollout looks at each place once
            score = score * [not (visited >> k) & 1 for k in range(self.k)]
        total = score.sum()
        if total <= 0:
            return self.uniform_rollout(state, depth, context, rng)
        return int(rng.choice(self.k, p=score / total))

    def uniform_rollout(self, state, depth, context, rng: np.random.Generator) -> int:
        acts = self.legal_actions(state)
        return acts[int(rng.integers(len(acts)))]


class RootBelief:
    """Root states for the POUCT: target locations drawn from b', restricted to the candidates."""

    def __init__(self, refined: np.ndarray, remaining: list[int], candidates: np.ndarray,
                 found: int):
        self.remaining = remaining
        self.found = found
        self.k = len(candidates)
        self.slot = np.full(refined.shape[1], -1)
        self.slot[candidates] = np.arange(self.k)
        self.cum = np.cumsum(refined[remaining], axis=1)
        self.cum[:, -1] = 1.0

    def sample(self, rng: np.random.Generator):
        u = rng.random(len(self.remaining))
        locs = tuple(
            (i, int(self.slot[np.searchsorted(self.cum[j], u[j], side="right")]))
            for j, i in enumerate(self.remaining))
        return (self.k, locs, self.found, 1, 0)  # the robot has just sensed where it stands
