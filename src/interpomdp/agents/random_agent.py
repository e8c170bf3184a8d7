"""Random: visit search locations in random order, one Sense each: the floor of the comparison."""

from __future__ import annotations

import numpy as np

from interpomdp.agents.visiting import LocationVisitor


class RandomAgent(LocationVisitor):
    """Drives to a uniformly drawn search location that still has unseen cells, senses, repeats.

    It uses the same map and navigation as the other visitors, so it ends within the step limit
    with a clean ``declare``; only the choice of where to look carries no knowledge.
    """

    name = "random"

    def choose(self, open_locations: np.ndarray) -> int | None:
        return int(self.rng.choice(open_locations))
