"""Greedy: the location with the best chance of finding a target per step of travel, sense, repeat.

The belief is a histogram per target over the search locations: the commonsense prior (C_of of the
location's type times C_room of its room, :meth:`SemanticMap.prior`, the prior Inter-POMDP starts
from), conditioned on what the camera has seen (with a perfect detector, a location keeps the prior
mass of its unseen share). Each decision scores every open location by the chance that one look from
its vantage point finds a remaining target (its mass times the share of it that look takes in) over
the steps to get there and look (path length, two turns, the Sense), drives to the best and senses.
It is the strongest simple rule under the same prior and the same vantage points: no lookahead, no
model of obstacles.
"""

from __future__ import annotations

import numpy as np

from interpomdp.agents.visiting import LocationVisitor
from interpomdp.knowledge.registry import make_relation_model
from interpomdp.maps.vantage import FAN_VIEWS, Vantage

LOOK_COST = 3.0  # steps to look once on arrival: a turn or two and the Sense


class GreedyAgent(LocationVisitor):
    """Best probability per step of travel, on the known map plus the obstacles discovered.

    Args:
        relations: relation backend of the prior (``commonsense`` by default).
        reopen, vantage_views: see :class:`~interpomdp.agents.visiting.LocationVisitor`.
    """

    name = "greedy"

    def __init__(self, relations: str = "commonsense", reopen: bool = True,
                 vantage_views: int = FAN_VIEWS):
        super().__init__(reopen, vantage_views)
        self.relations = relations

    def setup(self, known) -> None:
        options = {"strict": False} if self.relations == "commonsense" else {}
        model = make_relation_model(self.relations, **options)
        self.targets = list(known.target_types)
        self.prior = self.semantic.prior(model, self.targets)
        self._pick: tuple[int, Vantage] | None = None

    def belief(self) -> np.ndarray:
        """(T_remaining, L) location belief of each target still to find."""
        rows = [self.targets.index(t) for t in self.remaining]
        unseen_share = self.semantic.unseen / np.maximum(self.semantic.size, 1)
        b = self.prior[rows] * unseen_share * ~self.dead
        return b / np.maximum(b.sum(axis=1, keepdims=True), 1e-300)

    def choose(self, open_locations: np.ndarray) -> int | None:
        mass = self.belief().sum(axis=0)
        from_robot = self.from_robot()
        best, best_rate = None, 0.0
        for loc in open_locations[np.argsort(-mass[open_locations], kind="stable")]:
            if mass[loc] <= best_rate * LOOK_COST:  # even a look from here could not beat it
                break
            if mass[loc] <= best_rate * (self.vantage.nearest(int(loc), from_robot) + LOOK_COST):
                continue  # nor one from its nearest viewpoint, taking in all of it
            vantage = self.vantage.best(int(loc), from_robot)
            if vantage is None:
                continue
            rate = mass[loc] * vantage.share / (vantage.steps + LOOK_COST)
            if rate > best_rate:
                best, best_rate = (int(loc), vantage), rate
        self._pick = best
        return None if best is None else best[0]

    def goal(self, loc: int) -> np.ndarray | None:
        if self._pick is not None and self._pick[0] == loc:
            return self.vantage.goal(self._pick[1])
        return super().goal(loc)
