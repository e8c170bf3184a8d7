"""Rasterise a :class:`House` onto an occupancy grid (0.25 m cells by default, AI2-THOR's grid).

Cells are ``(row, col)``: rows run along +z, columns along +x, and cell ``(r, c)`` covers
``[x0 + c*cell, x0 + (c+1)*cell) x [z0 + r*cell, z0 + (r+1)*cell)``. Every layer is a numpy array of the
grid's shape; flat cell indices are ``r * cols + c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from interpomdp.errors import HouseError
from interpomdp.world.geometry import points_in_polygon
from interpomdp.world.house import House

CELL_M = 0.25  # metres: the default grid cell, AI2-THOR's grid
MAX_CELLS = 4_000_000  # a 500 m x 500 m house at 0.25 m: anything larger is a corrupt file
FREE, HARD = -1, -2  # visibility codes: furniture cells carry their furniture index (>= 0)

# 8 headings, 45 degrees apart, counter-clockwise seen from above with +x right and +z up
HEADINGS = np.array([(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)])  # (dr, dc)


@dataclass(frozen=True)
class GridGeometry:
    origin: tuple[float, float]  # world (x, z) of the grid's corner
    cell: float
    shape: tuple[int, int]  # (rows, cols)

    def to_cell(self, x: float, z: float) -> tuple[int, int]:
        return int(np.floor((z - self.origin[1]) / self.cell)), int(
            np.floor((x - self.origin[0]) / self.cell))

    def cells_of(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) world (x, z) -> (n, 2) int (row, col)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        col = np.floor((pts[:, 0] - self.origin[0]) / self.cell)
        row = np.floor((pts[:, 1] - self.origin[1]) / self.cell)
        return np.stack([row, col], axis=1).astype(np.int64)

    def to_world(self, row: float, col: float) -> tuple[float, float]:
        """World (x, z) of a cell's centre."""
        return (self.origin[0] + (col + 0.5) * self.cell, self.origin[1] + (row + 0.5) * self.cell)

    def inside(self, row, col):
        return (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])


@dataclass(frozen=True, eq=False)
class FloorPlan:
    """The static layers of a house: what the robot knows before it starts."""

    geometry: GridGeometry
    room: np.ndarray  # int16 room index, -1 outside every room
    wall: np.ndarray  # bool
    opening: np.ndarray  # bool: door and open-wall passage cells
    furniture: np.ndarray  # int16 furniture index, -1 none
    room_ids: tuple[str, ...]
    name: str

    @property
    def shape(self) -> tuple[int, int]:
        return self.geometry.shape

    @property
    def n_furniture(self) -> int:
        return int(self.furniture.max()) + 1 if self.furniture.size else 0

    @property
    def free(self) -> np.ndarray:
        """Cells the robot may stand on as far as the static map says (obstacles not counted)."""
        return (self.room >= 0) & ~self.wall & (self.furniture < 0)

    def visibility_codes(self, obstacles: np.ndarray | None = None, n_furniture: int | None = None
                         ) -> np.ndarray:
        """int32 codes for ray casting: FREE, HARD (wall, outside) or an item id (>= 0).

        Items are low blocks a ray runs across and stops leaving: furniture ``i`` has id ``i``;
        ``obstacles``, an int layer of obstacle indices (-1 none), gives obstacle ``k`` the id
        ``n_furniture + k``.
        """
        codes = self.furniture.astype(np.int32)
        codes[codes < 0] = FREE
        if obstacles is not None:
            base = self.n_furniture if n_furniture is None else n_furniture
            codes = np.where(obstacles >= 0, base + obstacles, codes)
        codes[(self.room < 0) | self.wall] = HARD
        return codes

    def components(self, passable: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """4-connected components of passable cells (default: :attr:`free`)."""
        return ndimage.label(self.free if passable is None else passable)

    def check_connected(self, passable: np.ndarray | None = None) -> np.ndarray:
        """Raise :class:`HouseError` unless one component of passable cells reaches every room.

        Returns that component as a bool mask (the cells reachable from anywhere in the house).
        """
        passable = self.free if passable is None else passable
        labels, n = self.components(passable)
        if n == 0:
            raise HouseError(f"{self.name}: no free floor cell at all")
        sizes = np.bincount(labels.reshape(-1), minlength=n + 1)
        sizes[0] = 0
        main = labels == int(np.argmax(sizes))
        missing = [rid for i, rid in enumerate(self.room_ids) if not np.any(main & (self.room == i))]
        if missing:
            raise HouseError(
                f"{self.name}: disconnected house: room(s) {', '.join(missing)} cannot be "
                "reached from the rest through doors or open walls")
        return main

    def flat(self, cells: np.ndarray) -> np.ndarray:
        cells = np.asarray(cells).reshape(-1, 2)
        return cells[:, 0] * self.shape[1] + cells[:, 1]



@dataclass(frozen=True, eq=False)
class HouseGrid(FloorPlan):
    """A house rasterised: the floor plan plus the ground truth (obstacles, objects)."""

    house: House | None = None
    obstacle: np.ndarray | None = None  # int16 index into house.obstacles, -1 none
    object_cells: np.ndarray | None = None  # (n_objects, 2) int (row, col) of each small object

    @classmethod
    def from_house(cls, house: House, cell: float = CELL_M) -> HouseGrid:
        if not 0.05 <= cell <= 1.0:
            raise HouseError(f"{house.name}: grid cell size {cell} m out of range [0.05, 1.0]")
        x0, z0, x1, z1 = house.bounds()
        origin = (x0 - cell, z0 - cell)
        shape = (int(np.ceil((z1 - z0) / cell)) + 2, int(np.ceil((x1 - x0) / cell)) + 2)
        if shape[0] * shape[1] > MAX_CELLS:
            raise HouseError(f"{house.name}: the house spans {x1 - x0:.0f} x {z1 - z0:.0f} m, "
                             f"too large for a grid of {cell} m cells")
        geo = GridGeometry(origin, cell, shape)
        centres = _cell_centres(geo)

        room = np.full(shape, -1, np.int16)
        for i, r in enumerate(house.rooms):
            cells = _cells_near(geo, r.polygon)
            inside = cells[points_in_polygon(centres[cells], r.polygon)]
            flat = room.reshape(-1)
            flat[inside[flat[inside] < 0]] = i

        wall = np.zeros(shape, bool)
        for w in house.walls:
            _mark_segment(wall, geo, w.start, w.end, trim=0.0)
        opening = np.zeros(shape, bool)
        for c in house.connections:
            _mark_segment(opening, geo, c.start, c.end, trim=min(0.6 * cell, 0.25 * c.width))
        opening &= room >= 0
        wall &= ~opening

        furniture = _paint_items(geo, centres, house.furniture, allowed=(room >= 0) & ~wall & ~opening)
        obstacle = _paint_items(geo, centres, house.obstacles, allowed=(room >= 0) & ~wall)

        # each object on the nearest cell of its furniture, else of the floor or furniture:
        # work bounded by the grid and the furniture's own cells, never by the distance to them
        objects = np.zeros((len(house.objects), 2), np.int64)
        index = {f.id: i for i, f in enumerate(house.furniture)}
        floor = (room >= 0) & ~wall
        nearest_floor = None
        cells_of = _cells_by_index(furniture)
        for i, o in enumerate(house.objects):
            r, c = geo.to_cell(*o.position)
            cells = cells_of.get(index.get(o.parent, -1))
            if cells is not None:
                objects[i] = cells[int(np.argmin(((cells - (r, c)) ** 2).sum(1)))]
                continue
            objects[i] = _snap(geo, (r, c), floor)
            if not floor[tuple(objects[i])] and floor.any():  # no floor within 3 cells
                nearest_floor = _nearest_cells(floor) if nearest_floor is None else nearest_floor
                objects[i] = nearest_floor[:, objects[i][0], objects[i][1]]
        return cls(geo, room, wall, opening, furniture, tuple(r.id for r in house.rooms), house.name,
                   house, obstacle, objects)

    def floor_plan(self) -> FloorPlan:
        """The static layers alone (copies): no obstacles, no objects."""
        return FloorPlan(self.geometry, self.room.copy(), self.wall.copy(), self.opening.copy(),
                         self.furniture.copy(), self.room_ids, self.name)


def _cell_centres(geo: GridGeometry) -> np.ndarray:
    rows, cols = np.mgrid[0:geo.shape[0], 0:geo.shape[1]]
    x = geo.origin[0] + (cols.reshape(-1) + 0.5) * geo.cell
    z = geo.origin[1] + (rows.reshape(-1) + 0.5) * geo.cell
    return np.stack([x, z], axis=1)


def _cells_near(geo: GridGeometry, polygon: np.ndarray) -> np.ndarray:
    """Flat indices of the cells in a polygon's bounding box (plus one cell), clipped to the grid."""
    lo = geo.cells_of(polygon.min(0)[None] - geo.cell)[0]
    hi = geo.cells_of(polygon.max(0)[None] + geo.cell)[0]
    r0, c0 = np.maximum(lo, 0)
    r1, c1 = np.minimum(hi, np.array(geo.shape) - 1)
    if r0 > r1 or c0 > c1:
        return np.zeros(0, np.int64)
    rows, cols = np.mgrid[r0:r1 + 1, c0:c1 + 1]
    return (rows * geo.shape[1] + cols).reshape(-1)


def _nearest_cells(allowed: np.ndarray) -> np.ndarray:
    """(2, rows, cols): for every cell, the (row, col) of the nearest allowed cell."""
    return ndimage.distance_transform_edt(~allowed, return_distances=False, return_indices=True)


def _cells_by_index(layer: np.ndarray) -> dict[int, np.ndarray]:
    """index -> (n, 2) (row, col) of the cells an index layer gives it (-1 none)."""
    cells = np.argwhere(layer >= 0)
    if not len(cells):
        return {}
    values = layer[cells[:, 0], cells[:, 1]]
    order = np.argsort(values, kind="stable")
    cells, values = cells[order], values[order]
    keys, starts = np.unique(values, return_index=True)
    return {int(k): part for k, part in zip(keys, np.split(cells, starts[1:]), strict=True)}


def _mark_segment(layer: np.ndarray, geo: GridGeometry, start, end, trim: float) -> None:
    a, b = np.asarray(start, float), np.asarray(end, float)
    length = float(np.linalg.norm(b - a))
    if length <= 2 * trim:
        return
    u = (b - a) / length
    t = np.linspace(trim, length - trim, max(2, int(np.ceil(length / (geo.cell / 4))) + 1))
    cells = geo.cells_of(a + t[:, None] * u)
    ok = geo.inside(cells[:, 0], cells[:, 1])
    layer[cells[ok, 0], cells[ok, 1]] = True


def _paint_items(geo: GridGeometry, centres: np.ndarray, items, allowed: np.ndarray) -> np.ndarray:
    """Index layer of item footprints; larger items first so a small one on top keeps its cells."""
    layer = np.full(geo.shape, -1, np.int16)
    flat = layer.reshape(-1)
    order = sorted(range(len(items)), key=lambda i: -items[i].size[0] * items[i].size[1])
    for i in order:
        corners = items[i].corners()
        near = _cells_near(geo, corners)
        inside = near[points_in_polygon(centres[near], corners)]
        inside = inside[allowed.reshape(-1)[inside]]
        if inside.size == 0:  # thinner than a cell: it still occupies the cell of its centre
            r, c = _snap(geo, geo.to_cell(*items[i].center), allowed)
            inside = np.array([r * geo.shape[1] + c])
        flat[inside] = i
    return layer


def _snap(geo: GridGeometry, cell: tuple[int, int], allowed: np.ndarray, radius: int = 3):
    """The allowed cell nearest to ``cell`` (itself if allowed)."""
    r, c = cell
    if geo.inside(r, c) and allowed[r, c]:
        return r, c
    rr, cc = np.mgrid[r - radius:r + radius + 1, c - radius:c + radius + 1]
    ok = geo.inside(rr, cc)
    rr, cc = rr[ok], cc[ok]
    ok = allowed[rr, cc]
    if not ok.any():
        return min(max(r, 0), geo.shape[0] - 1), min(max(c, 0), geo.shape[1] - 1)
    d = (rr[ok] - r) ** 2 + (cc[ok] - c) ** 2
    k = int(np.argmin(d))
    return int(rr[ok][k]), int(cc[ok][k])
