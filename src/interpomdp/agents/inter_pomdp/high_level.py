"""The high-level POMDP: where the remaining targets are, over a shortlist of search locations.

State :class:`HighState` ``(node, locs, found, sensed, visited)``: the robot's node (a candidate index,
or ``K`` for where it stands now), each remaining target's location (a candidate index, or -1 for
"elsewhere"), a bit mask of the targets found, whether the robot has sensed at its node since arriving,
and the candidates visited in this simulation. Actions: Navigate(k) for the ``K`` candidates, then
Sense, Search, Declare. Rewards are the paper's (+100 / -100 Declare, -1 per Navigate, -10 per
collision) with the low-level navigation cost carried by each Navigate, plus ``find_reward`` per target
detected in simulation so a finite horizon sees progress. :func:`high_level_costs` assembles what the
low level hands up for one decision.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from interpomdp.maps.navigation import NavGraph
from interpomdp.robot import REWARD_ACTION, declare_reward


class HighState(NamedTuple):
    """A high-level model state."""

    node: int  # a candidate index, or K: where the robot stands now
    locs: tuple[tuple[int, int], ...]  # (target index, candidate index or -1) of each remaining target
    found: int  # bit mask of the targets found
    sensed: int  # 1 once the robot has sensed at its node since arriving
    visited: int  # bit mask of the candidates navigated to in this simulation


@dataclass(frozen=True)
class HighLevelCosts:
    """Low-level knowledge handed up: navigation costs between the nodes and what each node sees."""

    candidates: np.ndarray  # (K,) location indices
    cost: np.ndarray  # (K+1, K+1) expected primitive cost (steps + 10 x expected collisions)
    near: np.ndarray  # (K+1, K) bool: Search from node m looks over candidate k
    mass: np.ndarray  # (T, K) refined belief b' of each target at each candidate
    p_sense: np.ndarray  # (K,) chance one Sense on arrival sees a target that is there
    search_cost: float = 12.0


def high_level_costs(graph: NavGraph, here: int, from_robot: np.ndarray, candidates: list[int],
                     vantage: list[int], view_masks: np.ndarray, view_share: np.ndarray,
                     refined: np.ndarray, searched_here: bool) -> HighLevelCosts:
    """The low level's costs for one high-level decision.

    Nodes are the candidates' vantage cells and, last, the robot's cell ``here``; ``cost`` is the
    navigation-graph distance between them plus a turn or two to face the location (1e3 where there is
    no way). ``view_masks`` (K, cells) are the cells each candidate can be seen from: a Search from a
    node looks over the candidates whose mask holds it, except from a cell already searched from.
    ``view_share`` is the share of each candidate one look from its vantage cell takes in.
    """
    k = len(candidates)
    nodes = np.array([*vantage, here])
    dist = graph.cell_distances(nodes[:k])
    cost = np.zeros((k + 1, k + 1))
    cost[:k, :k] = dist[:, nodes[:k]]
    cost[k, :k] = from_robot[nodes[:k]]
    cost[:k, k] = dist[:, here]
    cost = np.where(np.isfinite(cost), cost + 2.0, 1e3)  # + a turn or two to face it
    near = view_masks[:, nodes].T  # (node, candidate): a Search from the node looks over it
    if searched_here:
        near[k] = False  # a second Search from the same spot shows nothing new
    return HighLevelCosts(np.array(candidates), cost, near, refined[:, candidates],
                          p_sense=np.clip(0.95 * view_share, 0.05, 0.95))


class HighLevelModel:
    """Generative model of the high level for :class:`interpomdp.planning.POUCT`."""

    def __init__(self, costs: HighLevelCosts, n_targets: int, found: int,
                 p_search: float = 0.6, find_reward: float = 100.0):
        self.c = costs
        self.k = len(costs.candidates)
        self.sense, self.search, self.declare = self.k, self.k + 1, self.k + 2
        self.n_targets = n_targets
        self.all_found = (1 << n_targets) - 1
        self.found0 = found
        self.p_sense, self.p_search = costs.p_sense.tolist(), p_search
        self.find_reward = find_reward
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

    def step(self, state, action: int, rng: np.random.Generator):
        node, locs, found, _, visited = state
        if action < self.k:
            cost = float(self.c.cost[node, action]) if action != node else 0.0
            return HighState(action, locs, found, 0, visited | 1 << action), 0, REWARD_ACTION - cost, False
        if action == self.declare:
            return state, 0, declare_reward(found == self.all_found), True
        if action == self.sense:
            p = self.p_sense[node] if node < self.k else 0.0
            hit = [i for i, loc in locs if loc == node and rng.random() < p]
            reward = REWARD_ACTION
        else:
            near = self.c.near[node]
            hit = [i for i, loc in locs if loc >= 0 and near[loc] and rng.random() < self.p_search]
            reward = -self.c.search_cost
        new = 0
        for i in hit:
            new |= 1 << i
        new &= ~found
        if new:
            locs = tuple((i, loc) for i, loc in locs if not (new >> i) & 1)
            reward += self.find_reward * bin(new).count("1")
        return HighState(node, locs, found | new, 1, visited), new, reward, False

    # -- domain knowledge from the low level ------------------------------------------------------

    def remaining_mass(self, found: int) -> np.ndarray:
        rows = [i for i in range(self.n_targets) if not (found >> i) & 1]
        return self.c.mass[rows].sum(0) if rows else np.zeros(self.k)

    def q_init(self, state, depth, actions, context):
        """Q_init(h, a) from the low-level costs and b' (the paper's domain-knowledge UCT)."""
        node, _, found, sensed, _ = state
        mass = self.remaining_mass(found)
        gain = self.find_reward
        q = np.empty(self.k + 3)
        q[: self.k] = gain * self.c.p_sense * mass + REWARD_ACTION - self.c.cost[node, : self.k]
        if node < self.k:
            q[node] = -50.0  # staying put is what Sense and Search are for
        here = mass[node] if node < self.k and not sensed else 0.0
        q[self.sense] = gain * (self.p_sense[node] if node < self.k else 0.0) * here + REWARD_ACTION
        q[self.search] = gain * self.p_search * float(mass[self.c.near[node]].sum()) \
            - self.c.search_cost
        q[self.declare] = declare_reward(found == self.all_found)
        return q[actions], context.n_init if context is not None else 5.0

    def rollout(self, state, depth, context, rng: np.random.Generator) -> int:
        """Informed rollout: declare when done, sense on arrival, else go where b' per cost is high."""
        node, _, found, sensed, visited = state
        if found == self.all_found:
            return self.declare
        if not sensed:
            return self.sense
        mass = self.remaining_mass(found)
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
        return HighState(self.k, locs, self.found, 1, 0)  # the robot has just sensed where it stands
