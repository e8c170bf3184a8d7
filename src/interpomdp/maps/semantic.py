"""The semantic map M_s: search locations (each furniture item, one floor region per room), which of
their cells have been seen, their viewpoints, and the landmarks discovered on them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interpomdp.knowledge.household import FLOOR
from interpomdp.maps.viewpoints import facing, viewpoints
from interpomdp.sim.robot import Detection, KnownMap


@dataclass(frozen=True)
class Location:
    index: int
    type: str  # furniture type, or "Floor" for a room's floor region
    room: int  # room index, -1 outside every room
    furniture: int  # furniture index, -1 for a floor region
    cells: np.ndarray  # (n, 2) where an object at this location can be


class SemanticMap:
    """Search locations over the known map; every index into beliefs is a location index."""

    def __init__(self, known: KnownMap):
        self.known = known
        plan = known.plan
        locs: list[Location] = []
        for f in known.furniture:
            if len(f.cells):
                locs.append(Location(len(locs), f.type, f.room, f.index, f.cells))
        for room in known.rooms:
            cells = np.argwhere(plan.free & (plan.room == room.index))
            if len(cells):
                locs.append(Location(len(locs), FLOOR, room.index, -1, cells))
        self.locations = tuple(locs)
        self.cell_location = np.full(known.shape, -1, np.int32)
        for loc in self.locations:
            self.cell_location[loc.cells[:, 0], loc.cells[:, 1]] = loc.index
        self.size = np.array([len(loc.cells) for loc in self.locations], float)
        self.unseen = self.size.copy()
        self.seen = np.zeros(known.shape, bool)
        self.landmarks: list[tuple[str, int]] = []  # (type, location index)
        self._landmark_cells: set[tuple[int, int]] = set()

    def __len__(self) -> int:
        return len(self.locations)

    @property
    def furniture_types(self) -> tuple[str, ...]:
        return tuple(sorted({loc.type for loc in self.locations if loc.furniture >= 0}))

    def observe(self, seen_flat: np.ndarray, landmarks: tuple[Detection, ...] = ()) -> np.ndarray:
        """Mark cells seen; return per location the share of its still-unseen cells now seen."""
        flat_seen = self.seen.reshape(-1)
        new = seen_flat[~flat_seen[seen_flat]]
        flat_seen[new] = True
        loc = self.cell_location.reshape(-1)[new]
        loc = loc[loc >= 0]
        newly = np.bincount(loc, minlength=len(self.locations)).astype(float)
        share = np.divide(newly, self.unseen, out=np.zeros_like(newly), where=self.unseen > 0)
        self.unseen = np.maximum(self.unseen - newly, 0.0)
        for d in landmarks:
            if d.cell not in self._landmark_cells:
                self._landmark_cells.add(d.cell)
                where = int(self.cell_location[d.cell])
                if where >= 0:
                    self.landmarks.append((d.type, where))
        return np.minimum(share, 1.0)

    def unseen_cells(self, index: int) -> np.ndarray:
        cells = self.locations[index].cells
        left = cells[~self.seen[cells[:, 0], cells[:, 1]]]
        return left if len(left) else cells

    def goal(self, index: int, codes: np.ndarray, stand: np.ndarray) -> np.ndarray:
        """(rows, cols, 8) goal poses for visiting a location: its viewpoints, facing its unseen part."""
        targets = self.unseen_cells(index)
        mask, coverage = viewpoints(codes, targets, stand, self.known.depth_cells)
        goal = np.zeros((*self.known.shape, 8), bool)
        cells = np.argwhere(mask)
        if len(cells) == 0:
            return goal
        # prefer the viewpoints that see the most of what is left
        best = cells[coverage[mask] >= max(1, 0.5 * coverage[mask].max())]
        for r, c in best:
            goal[r, c, facing((r, c), targets)] = True
        return goal
