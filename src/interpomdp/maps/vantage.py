"""Vantage points: where to stand to look at a search location, the one rule every method uses.

A location's viewpoints are the cells from which the camera sees some of its unseen part (on the
agent's map: walls, furniture and the obstacles found so far occlude; a viewpoint stands on a cell of
the static map, and one with clutter found on it is not a vantage point), each with the share of that
part it sees. Its *vantage point* from where the robot stands is the reachable viewpoint that sees the
most per step of the way: ``share / (1 + steps / TRAVEL_SCALE)``.

The viewpoints of a location are recomputed when more of it has been seen and when an obstacle turns
up within the camera's depth of it (it may hide the location from some cells): a look that clutter
blocked then leads to another vantage point rather than the same blocked one.
"""

from __future__ import annotations

import numpy as np

from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.maps.semantic import SemanticMap
from interpomdp.maps.viewpoints import facing, viewpoints

MAX_VIEW_TARGETS = 24  # cells of a location sampled to find its viewpoints
TRAVEL_SCALE = 10.0  # steps of travel that halve a viewpoint's worth


class VantagePoints:
    """Viewpoints of the locations of a :class:`SemanticMap`, cached until more of a location has
    been seen, an obstacle is found near it (:meth:`near_obstacles`), or :meth:`forget`."""

    def __init__(self, sem: SemanticMap, occ: OccupancyMap):
        self.sem = sem
        self.occ = occ
        self._cache: dict[int, tuple[tuple[float, int], np.ndarray, np.ndarray]] = {}
        self._windows: dict[int, tuple[slice, slice]] = {}

    def near_obstacles(self, loc: int) -> int:
        """How many obstacles the agent knows within the camera's depth of ``loc`` (of its bounding
        box): only those can change what is seen of it, and from where."""
        window = self._windows.get(loc)
        if window is None:
            cells = self.sem.locations[loc].cells
            d = int(np.ceil(self.occ.known.depth_cells))
            lo = np.maximum(cells.min(0) - d, 0)
            hi = cells.max(0) + d + 1
            window = self._windows[loc] = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
        return int(np.count_nonzero(self.occ.obstacle[window]))

    def views(self, loc: int) -> tuple[np.ndarray, np.ndarray]:
        """(mask, share): where the unseen part of ``loc`` can be seen from, and the share of it
        each cell sees (of at most ``MAX_VIEW_TARGETS`` sampled cells)."""
        key = (float(self.sem.unseen[loc]), self.near_obstacles(loc))
        cached = self._cache.get(loc)
        if cached is None or cached[0] != key:
            cells = self.sem.unseen_cells(loc)
            mask, coverage = viewpoints(self.occ.visibility_codes(), cells,
                                        ~self.occ.static_blocked, self.occ.known.depth_cells,
                                        max_targets=MAX_VIEW_TARGETS)
            cached = self._cache[loc] = (key, mask,
                                         coverage / min(len(cells), MAX_VIEW_TARGETS))
        return cached[1], cached[2]

    def best(self, loc: int, from_robot: np.ndarray) -> tuple[int, float, float] | None:
        """``(flat cell, share, steps)`` of the vantage point of ``loc`` given the path length from
        the robot to every cell (flat); None when no viewpoint can be reached."""
        mask, share = self.views(loc)
        vp = np.flatnonzero((mask & ~self.occ.blocked).reshape(-1))
        vp = vp[np.isfinite(from_robot[vp])]
        if not vp.size:
            return None
        flat_share = share.reshape(-1)
        best = int(vp[np.argmax(flat_share[vp] / (1.0 + from_robot[vp] / TRAVEL_SCALE))])
        return best, float(min(flat_share[best], 1.0)), float(from_robot[best])

    def goal(self, loc: int, cell: int) -> np.ndarray:
        """(rows, cols, 8) the pose at vantage ``cell`` facing what is left of ``loc``."""
        shape = self.sem.known.shape
        goal = np.zeros((*shape, 8), bool)
        r, c = divmod(int(cell), shape[1])
        goal[r, c, facing((r, c), self.sem.unseen_cells(loc))] = True
        return goal

    def forget(self, loc: int) -> None:
        self._cache.pop(loc, None)
