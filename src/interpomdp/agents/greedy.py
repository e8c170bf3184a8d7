"""Greedy: go to the nearest of the most likely search locations, sense, repeat.

The belief is a histogram per target over the search locations: the commonsense prior (C_of of the
location's type times C_room of its room), conditioned on what the camera has seen (with a perfect
detector, a location keeps the prior mass of its unseen share). Each decision takes the locations
holding at least ``near_share`` of the largest remaining mass and drives to the nearest of them.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from interpomdp.agents.visiting import LocationVisitor
from interpomdp.knowledge.registry import make_relation_model


class GreedyAgent(LocationVisitor):
    """Nearest most-likely location first, on the known map plus the obstacles discovered.

    Args:
        relations: relation backend of the prior (``commonsense`` by default).
        near_share: a location is "most likely" when its mass is at least this share of the best.
    """

    name = "greedy"

    def __init__(self, relations: str = "commonsense", near_share: float = 0.5):
        super().__init__()
        self.relations = relations
        self.near_share = near_share

    def setup(self, known) -> None:
        options = {"strict": False} if self.relations == "commonsense" else {}
        model = make_relation_model(self.relations, **options)
        self.targets = list(known.target_types)
        self.prior = self.semantic.prior(model, self.targets)

    def belief(self) -> np.ndarray:
        """(T_remaining, L) location belief of each target still to find."""
        rows = [self.targets.index(t) for t in self.remaining]
        unseen_share = self.semantic.unseen / np.maximum(self.semantic.size, 1)
        b = self.prior[rows] * unseen_share * ~self.dead
        return b / np.maximum(b.sum(axis=1, keepdims=True), 1e-300)

    def choose(self, open_locations: np.ndarray) -> int | None:
        mass = self.belief().sum(axis=0)[open_locations]
        if mass.max() <= 0:
            return None
        likely = open_locations[mass >= self.near_share * mass.max()]
        # furniture cells cannot be entered: measure to the free cells around a location
        reach = ndimage.minimum_filter(self.driver.cell_distances(), size=3, mode="nearest")
        locations = self.semantic.locations
        dist = np.array([reach[locations[i].cells[:, 0], locations[i].cells[:, 1]].min()
                         for i in likely])
        return int(likely[np.argmin(dist)])
