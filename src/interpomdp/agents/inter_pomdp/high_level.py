"""The high-level POMDP: where the remaining targets are, over a shortlist of search locations.

State :class:`HighState` ``(node, locs, found, sensed, visited)``: the robot's node (a candidate index,
or ``K`` for where it stands now), each remaining target's location (a candidate index, or -1 for
"elsewhere"), a bit mask of the targets found, whether the robot has sensed at its node since arriving,
and the candidates visited in this simulation. Actions: Navigate(k) for the ``K`` candidates, then
Sense, Search, Declare. Rewards are the paper's (+100 / -100 Declare, -1 per Navigate, -10 per
collision) with the low-level navigation cost carried by each Navigate, and one of two objectives
(``objective``):

- ``"time"``: the expected time until every target is found, summed over the targets: each step
  (a Navigate's cost, a Sense, a Search) costs once per target still missing, and where a simulation
  stops, each target still missing costs its ``leaf_cost`` more (the steps the rest of its search is
  expected to take). A place that may hold two targets, or an order of places along a route, shows
  in Q.
- ``"finds"``: ``find_reward`` per target detected in simulation, each step costing once.

Two trees over that model (``tree``): :class:`HighLevelModel` ("states", the paper's POUCT) draws
the targets' locations from b' at the root and simulates each Sense's outcome; :class:`BeliefModel`
("beliefs") makes every tree node the belief itself after the looks on its path, each failed look
removing the mass it covered, and every reward an expectation under that belief: a route's value has
no sampling noise, and :meth:`BeliefModel.route_values` searches the routes exactly (the default).

:func:`high_level_costs` assembles what the low level hands up for one decision.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from interpomdp.agents.inter_pomdp import high_level_compiled
from interpomdp.maps.navigation import NavGraph
from interpomdp.robot import REWARD_ACTION, declare_reward

OBJECTIVES = ("time", "finds")
TREES = ("states", "beliefs")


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
    # (K+1, K): chance a Search from node m sees a target at candidate k (None: p_search where near)
    p_search: np.ndarray | None = None
    search_cost: float = 12.0
    # (T,) "time": per target, the steps the rest of its search is expected to take
    leaf_cost: np.ndarray | None = None


def high_level_costs(graph: NavGraph, here: int, from_robot: np.ndarray, candidates: list[int],
                     vantage: list[int], view_masks: np.ndarray, view_share: np.ndarray,
                     refined: np.ndarray, searched_here: bool, view_all_round: np.ndarray,
                     leaf_cost: float | None = None,
                     search: bool = True) -> HighLevelCosts:
    """The low level's costs for one high-level decision.

    Nodes are the candidates' vantage cells and, last, the robot's cell ``here``; ``cost`` is the
    navigation-graph distance between them plus a turn or two to face the location (1e3 where there is
    no way). ``view_masks`` (K, cells) are the cells each candidate can be seen from: a Search from a
    node looks over the candidates whose mask holds it, except from a cell already searched from.
    ``view_share`` is the share of each candidate one look from its vantage cell takes in;
    ``view_all_round`` (K, cells) the share of it a look all round from a cell takes in, which gives a
    Search its chance of seeing a target at each candidate (``search=False``: no Search at all).
    ``leaf_cost`` None: per target, the expected steps of a search that keeps going at the best rate
    the shortlist offers it (travel / chance of finding it there), within [20, 2000].
    """
    k = len(candidates)
    nodes = np.array([*vantage, here])
    dist = graph.cell_distances(nodes[:k], nodes)  # (k, k + 1)
    cost = np.zeros((k + 1, k + 1))
    cost[:k, :k] = dist[:, :k]
    cost[k, :k] = from_robot[nodes[:k]]
    cost[:k, k] = dist[:, k]
    cost = np.where(np.isfinite(cost), cost + 2.0, 1e3)  # + a turn or two to face it
    near = view_masks[:, nodes].T  # (node, candidate): a Search from the node looks over it
    if searched_here:
        near[k] = False  # a second Search from the same spot shows nothing new
    if not search:
        near[:] = False
    p_sense = np.clip(0.95 * view_share, 0.05, 0.95)
    if leaf_cost is None:
        rate = p_sense * refined[:, candidates] / (1.0 + cost[k, :k])
        leaf = np.clip(1.0 / np.maximum(rate.max(1), 1e-9), 20.0, 2000.0)
    else:
        leaf = np.full(len(refined), float(leaf_cost))
    return HighLevelCosts(np.array(candidates), cost, near, refined[:, candidates],
                          p_sense=p_sense, leaf_cost=leaf,
                          p_search=np.minimum(0.95 * view_all_round[:, nodes].T, 0.95) * near)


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
        # what a find of each target is worth: the rest of its search ("time"), or find_reward
        self.worth = costs.leaf_cost if self.time else np.full(n_targets, find_reward)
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

    def _weight(self, found: int) -> float:
        """What one step costs: once per missing target ("time"), else once."""
        return float(self.n_targets - bin(found).count("1")) if self.time else 1.0

    def step(self, state, action: int, rng: np.random.Generator):
        node, locs, found, _, visited = state
        w = self._weight(found)
        if action < self.k:
            cost = float(self.c.cost[node, action]) if action != node else 0.0
            nxt = HighState(action, locs, found, 0, visited | 1 << action)
            return nxt, 0, w * (REWARD_ACTION - cost), False
        if action == self.declare:
            return state, 0, self._declare_value(found), True
        if action == self.sense:
            p = self.p_sense[node] if node < self.k else 0.0
            hit = [i for i, loc in locs if loc == node and rng.random() < p]
            reward = w * REWARD_ACTION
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
        return HighState(node, locs, found, 1, visited), new, reward, done

    def _declare_value(self, found: int) -> float:
        if self.time:  # each missing target's rest of the search, as at a leaf
            return self.leaf_value(HighState(0, (), found, 0, 0), 0, None)
        return declare_reward(found == self.all_found)

    def leaf_value(self, state, depth, context) -> float:
        """Where a simulation stops: each missing target's expected rest of the search ("time")."""
        if not self.time:
            return 0.0
        return -float(sum(self.worth[i] for i in range(self.n_targets) if not (state.found >> i) & 1))

    # -- domain knowledge from the low level ------------------------------------------------------

    def worth_mass(self, found: int) -> np.ndarray:
        """(K,) what finding the missing targets at each candidate is worth, weighted by b'."""
        rows = [i for i in range(self.n_targets) if not (found >> i) & 1]
        return self.worth[rows] @ self.c.mass[rows] if rows else np.zeros(self.k)

    def remaining_mass(self, found: int) -> np.ndarray:
        rows = [i for i in range(self.n_targets) if not (found >> i) & 1]
        return self.c.mass[rows].sum(0) if rows else np.zeros(self.k)

    def q_init(self, state, depth, actions, context):
        """Q_init(h, a) from the low-level costs and b' (the paper's domain-knowledge UCT)."""
        node, _, found, sensed, _ = state
        mass = self.worth_mass(found)
        w = self._weight(found)
        q = np.empty(self.k + 3)
        q[: self.k] = self.c.p_sense * mass + w * (REWARD_ACTION - self.c.cost[node, : self.k])
        if node < self.k:
            q[node] = -50.0 * w  # staying put is what Sense and Search are for
        here = mass[node] if node < self.k and not sensed else 0.0
        q[self.sense] = (self.p_sense[node] if node < self.k else 0.0) * here + w * REWARD_ACTION
        q[self.search] = float(self.search_p[node] @ mass) - w * self.c.search_cost
        if self.time:  # then the leaf: each target still missing after the action costs leaf_cost
            q += self.leaf_value(state, depth, context)
        q[self.declare] = self._declare_value(found)
        return q[actions], context.n_init if context is not None else 5.0

    def rollout(self, state, depth, context, rng: np.random.Generator) -> int:
        """Informed rollout: declare when done, sense on arrival, else go where b' per cost is high
        (drawn in proportion to mass per cost)."""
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


class BeliefState(NamedTuple):
    """A node of the belief tree: where the robot is and what the looks on the way left of b'."""

    node: int  # a candidate index, or K: where the robot stands now
    visited: int  # bit mask of the candidates looked at on this path (a Navigate and its Sense)
    searched: int  # bit mask of the nodes a Search was made from on this path (bit K: here)
    left: np.ndarray  # (R, K) each remaining target's b' at each candidate that every look missed
    missing: np.ndarray  # (R,) the chance each remaining target is still missing


class BeliefModel:
    """The high level over beliefs (``tree="beliefs"``): a deterministic model for the POUCT.

    A Navigate(k) drives to k's vantage point and looks (as executed: the robot senses on arrival);
    the look finds target i with probability ``p_sense[k] x left[i, k]``, which it takes off
    ``missing[i]``, and leaves ``left[i, k] x (1 - p_sense[k])``: the belief conditioned on the look
    having failed, so that the next place's worth is what remains. A Search does the same for every
    candidate with ``p_search[node]``. Nothing is sampled: the observation is always 0, each tree node
    is one belief, and a simulation's return is the expected return of its route. Rewards
    (``objective``):

    - ``"time"``: each step costs once per target still missing, weighted by the chance it still
      is; where a route stops, each target costs its chance of still missing times ``leaf_cost``
      (the steps the rest of its search is expected to take). Undiscounted: the expected sum of the
      targets' find times. A place that may hold two targets, or a route of near places each a little
      likely, is worth what it saves.
    - ``"finds"``: ``find_reward`` per expected find, each step costing once (the expectation of the
      paper's rewards with the find reward).

    A route never looks at a place twice; Declare (a stop: the leaf's value) is always legal.
    """

    observation = 0

    def __init__(self, costs: HighLevelCosts, remaining: list[int], find_reward: float = 100.0,
                 objective: str = "time", p_search: float = 0.6):
        if objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        self.c = costs
        self.k = len(costs.candidates)
        self.sense, self.search, self.declare = self.k, self.k + 1, self.k + 2
        self.remaining = list(remaining)
        self.time = objective == "time"
        self.find_reward = find_reward
        self.p_sense = np.asarray(costs.p_sense, float)
        self.search_p = costs.p_search if costs.p_search is not None else p_search * costs.near
        self.leaf = np.asarray(costs.leaf_cost, float)[self.remaining] if self.time else None
        # the price of each Navigate: its travel and the Sense on arrival
        self.travel = costs.cost[:, : self.k] - REWARD_ACTION * 2.0
        self.search_price = costs.search_cost
        # per node, the price of each action: Navigate(k), Sense, Search, Declare
        self._price = np.concatenate([self.travel, np.tile([0.0, self.search_price, 0.0],
                                                           (len(self.travel), 1))], axis=1)
        self._worth = self.leaf if self.time else np.full(len(self.remaining), self.find_reward)

    def root(self) -> BeliefState:
        mass = np.asarray(self.c.mass, float)[self.remaining]
        return BeliefState(self.k, 0, 0, mass, np.ones(len(self.remaining)))

    def legal_actions(self, state: BeliefState) -> list[int]:
        acts = [a for a in range(self.k) if not (state.visited >> a) & 1 and a != state.node]
        if self.c.near[state.node].any() and not (state.searched >> state.node) & 1:
            acts.append(self.search)
        acts.append(self.declare)
        return acts

    def _look(self, state: BeliefState, p: np.ndarray, price: float, node: int, visited: int,
              searched: int):
        """The expected reward of paying ``price`` for a look that sees candidate k with p[k], and
        the belief after it failed."""
        seen = state.left * p
        found = seen.sum(1)
        if self.time:
            reward = -price * float(state.missing.sum())
        else:
            reward = self.find_reward * float(found.sum()) - price
        nxt = BeliefState(node, visited, searched, state.left - seen, state.missing - found)
        return nxt, reward

    def step(self, state: BeliefState, action: int, rng: np.random.Generator | None = None):
        if action == self.declare:
            return state, 0, self.leaf_value(state, 0, None), True
        if action == self.search:
            nxt, reward = self._look(state, self.search_p[state.node], self.search_price,
                                     state.node, state.visited, state.searched | 1 << state.node)
        else:  # a look at one candidate: only its column of b' changes
            seen = state.left[:, action] * self.p_sense[action]
            left = state.left.copy()
            left[:, action] -= seen
            price = float(self.travel[state.node, action])
            if self.time:
                reward = -price * float(state.missing.sum())
            else:
                reward = self.find_reward * float(seen.sum()) - price
            nxt = BeliefState(action, state.visited | 1 << action, state.searched, left,
                              state.missing - seen)
        return nxt, 0, reward, False

    def leaf_value(self, state: BeliefState, depth, context) -> float:
        """Where a route stops: each target's chance of still missing times the rest of its search
        ("time"); nothing more ("finds")."""
        return -float(state.missing @ self.leaf) if self.time else 0.0

    def _gains(self, state: BeliefState, actions: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Per action: the expected finds (weighted by what each is worth) and the price."""
        held = self._worth @ state.left  # (K,) what finding the remaining targets at each place is worth
        gain = np.empty(self.k + 3)
        gain[: self.k] = self.p_sense * held
        gain[self.k:] = (0.0, self.search_p[state.node] @ held, 0.0)
        return gain[actions], self._price[state.node][actions]

    def q_init(self, state: BeliefState, depth, actions, context):
        """The one-step value: an action's expected finds, what they are worth, minus its price (per
        target still missing, "time"); then stop."""
        gain, price = self._gains(state, actions)
        weight = float(state.missing.sum()) if self.time else 1.0
        stop = self.leaf_value(state, depth, context)
        q = np.where(np.asarray(actions) == self.declare, stop, gain - weight * price + stop)
        return q, context.n_init if context is not None else 5.0

    def rollout(self, state: BeliefState, depth, context, rng: np.random.Generator | None = None):
        """The classical greedy rule of search, the action of most expected finds (what they are
        worth) per step."""
        actions = self.legal_actions(state)
        gain, price = self._gains(state, actions)
        score = gain / np.maximum(price, 1e-9)
        best = int(np.argmax(score))
        return actions[best] if gain[best] > 0 else self.declare

    def route_values(self, exhaustive: int, horizon: int, discount: float, context=None,
                     rng: np.random.Generator | None = None, compiled: bool = True
                     ) -> dict[int, float]:
        """Per root action, the value of the best route that starts with it: every route of
        ``exhaustive`` looks is tried, each then finished by the greedy rule (:meth:`rollout`; with
        ``rng``, by uniformly random legal actions instead) up to ``horizon`` looks; the route's
        value is its expected return (a max over routes, not the POUCT's mean: nothing here is
        noisy). Declare is the route that stops at once.

        A node's belief is the product of the looks made on its path, in whatever order, so the
        value of the rest of a route depends only on where the robot stands and which looks were
        made: it is computed once per such node (without ``rng``). Without ``rng`` the search runs
        compiled (:mod:`~interpomdp.agents.inter_pomdp.high_level_compiled`: the same values) unless
        ``compiled=False`` or the model is larger than it takes (``high_level_compiled.takes``)."""
        if rng is None and compiled and high_level_compiled.takes(self):
            return high_level_compiled.route_values(self, exhaustive, horizon, discount)
        finish = self.rollout if rng is None else self.uniform_rollout
        memo: dict[tuple[int, int, int, int], float] = {}

        def value(state: BeliefState, depth: int) -> float:
            key = (state.node, state.visited, state.searched, depth)
            if key in memo:
                return memo[key]
            if depth >= horizon:
                v = self.leaf_value(state, depth, context)
            elif depth >= exhaustive:
                action = finish(state, depth, context, rng)
                nxt, _, reward, done = self.step(state, action)
                v = reward if done else reward + discount * value(nxt, depth + 1)
            else:
                v = max(first(state, a, depth) for a in self.legal_actions(state))
            if rng is None:
                memo[key] = v
            return v

        def first(state: BeliefState, action: int, depth: int) -> float:
            nxt, _, reward, done = self.step(state, action)
            return reward if done else reward + discount * value(nxt, depth + 1)

        root = self.root()
        return {a: first(root, a, 0) for a in self.legal_actions(root)}

    def uniform_rollout(self, state, depth, context, rng: np.random.Generator) -> int:
        acts = self.legal_actions(state)
        return acts[int(rng.integers(len(acts)))]


class BeliefRoot:
    """The belief tree's root: always the same belief (nothing to sample)."""

    def __init__(self, model: BeliefModel):
        self.state = model.root()

    def sample(self, rng: np.random.Generator) -> BeliefState:
        return self.state
