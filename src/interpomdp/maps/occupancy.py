"""The agent's occupancy map M_o: the static map it starts with plus what it has seen and bumped into."""

from __future__ import annotations

import numpy as np

from interpomdp.robot import KnownMap, MoveResult, Observation


class OccupancyMap:
    """Known-static cells, obstacles discovered so far, and cells seen free of obstacles."""

    def __init__(self, known: KnownMap):
        self.known = known
        self.static_blocked = ~known.plan.free
        self.obstacle = np.zeros(known.shape, bool)  # discovered floor obstacles
        self.seen = np.zeros(known.shape, bool)  # cells ever inside a Sense's visible set
        self.version = 0  # bumps whenever ``blocked`` changes
        self._codes: tuple[int, np.ndarray] | None = None

    @property
    def blocked(self) -> np.ndarray:
        return self.static_blocked | self.obstacle

    @property
    def unknown(self) -> np.ndarray:
        """Free on the static map but never seen: an unknown obstacle may stand there."""
        return ~self.blocked & ~self.seen

    def visibility_codes(self) -> np.ndarray:
        """The camera's occlusion codes of the known map with the obstacles found so far."""
        if self._codes is None or self._codes[0] != self.version:
            codes = self.known.plan.visibility_codes(np.where(self.obstacle, 0, -1),
                                                     len(self.known.furniture))
            self._codes = (self.version, codes)
        return self._codes[1]

    def update_sense(self, obs: Observation) -> None:
        seen = self.seen.reshape(-1)
        seen[obs.seen] = True
        new = obs.obstacle_cells[~self.obstacle.reshape(-1)[obs.obstacle_cells]]
        if new.size:
            self.obstacle.reshape(-1)[new] = True
            self.version += 1

    def update_move(self, result: MoveResult) -> None:
        if result.collided and result.blocked_cell is not None:
            r, c = result.blocked_cell
            rows, cols = self.known.shape
            if 0 <= r < rows and 0 <= c < cols and not self.blocked[r, c]:
                self.obstacle[r, c] = True
                self.seen[r, c] = True
                self.version += 1
