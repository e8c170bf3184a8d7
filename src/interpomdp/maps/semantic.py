"""The semantic map M_s: search locations (each furniture item, the floor of each room), which of their
cells have been seen, their viewpoints, and the landmarks discovered on them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from interpomdp.knowledge.household import FLOOR
from interpomdp.knowledge.relations import RelationModel
from interpomdp.maps.viewpoints import facing, viewpoints
from interpomdp.robot import Detection, KnownMap

FLOOR_TILE = 6  # cells a side of the squares every method searches a room's floor as (1.5 m)


@dataclass(frozen=True)
class Location:
    index: int
    type: str  # furniture type, or "Floor" for a room's floor region
    room: int  # room index, -1 outside every room
    furniture: int  # furniture index, -1 for a floor region
    cells: np.ndarray  # (n, 2) where an object at this location can be
    share: float = 1.0  # of a floor region: its share of the room's floor


class SemanticMap:
    """Search locations over the known map; every index into beliefs is a location index.

    Args:
        known: the map the robot is given.
        floor_tile: side, in cells, of the squares a room's floor is split into (each its own location,
            small enough for a look or two to cover); ``None``: one floor region per room.
    """

    def __init__(self, known: KnownMap, floor_tile: int | None = None):
        self.known = known
        plan = known.plan
        locs: list[Location] = []
        for f in known.furniture:
            if len(f.cells):
                locs.append(Location(len(locs), f.type, f.room, f.index, f.cells))
        for room in known.rooms:
            cells = np.argwhere(plan.free & (plan.room == room.index))
            for part in floor_tiles(cells, floor_tile):
                locs.append(Location(len(locs), FLOOR, room.index, -1, part, len(part) / len(cells)))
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

    def prior(self, model: RelationModel, targets: Sequence[str], floor_weight: float = 1.0
              ) -> np.ndarray:
        """(T, L) prior affinity of each target for each location: ``C_of(type) x C_room(room)``.

        A floor region weighs ``floor_weight x C_of(Floor)`` times its share of the room's floor, so
        splitting a floor into tiles does not make the floor more likely. Rows are not normalised.
        """
        prior = model.prior(list(targets), [loc.type for loc in self.locations],
                            [loc.room for loc in self.locations],
                            [r.type for r in self.known.rooms])
        for j, loc in enumerate(self.locations):
            if loc.type == FLOOR:
                prior[:, j] *= floor_weight * loc.share
        return prior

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


def floor_tiles(cells: np.ndarray, tile: int | None) -> list[np.ndarray]:
    """Split a room's floor cells into squares of ``tile`` cells a side, aligned to the room.

    Slivers (under a third of a full tile) join the tile nearest to them, so no location is a
    couple of cells along a wall. Without ``tile``, or for a floor of about one tile, one region.
    """
    if len(cells) == 0:
        return []
    if tile is None or len(cells) <= 1.5 * tile * tile:
        return [cells]
    key = (cells - cells.min(0)) // tile
    _, label = np.unique(key, axis=0, return_inverse=True)
    label = label.reshape(-1)
    counts = np.bincount(label)
    big = np.flatnonzero(counts >= tile * tile / 3)
    if len(big) <= 1:
        return [cells]
    centres = np.stack([cells[label == k].mean(0) for k in big])
    for k in np.flatnonzero(counts < tile * tile / 3):
        mine = label == k
        d = np.linalg.norm(centres - cells[mine].mean(0), axis=1)
        label[mine] = big[int(np.argmin(d))]
    return [cells[label == k] for k in big]
