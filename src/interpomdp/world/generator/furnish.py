"""Passes 2 and 3, furniture and floor clutter, placed on a raster that is cell for cell the one
:class:`interpomdp.world.grid.HouseGrid` builds from the JSON, so a piece that would block a door
or split a room's floor is never placed."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from interpomdp.world.assets import Asset
from interpomdp.world.generator.catalogue import REQUIRED, Catalogue
from interpomdp.world.generator.config import UNIT, GeneratorConfig
from interpomdp.world.generator.floor_plan import DOOR_CELLS, Plan, Segment
from interpomdp.world.geometry import points_in_polygon
from interpomdp.world.grid import GridGeometry
from interpomdp.world.house import Item

CENTRE_TYPES = ("DiningTable", "CoffeeTable")  # stand in the middle of a room, not at a wall
CORRIDOR_FURNITURE = ("SideTable", "ShelvingUnit")
FURNITURE_SHARE = 0.4  # stop adding optional furniture past this share of the room's floor
# ProcTHOR's floor-object sampler (allenai/procthor, generation/objects.py), as values: a room's
# priority types first, then up to 7 floor objects in all, each an asset group with p 0.6 (its
# semantic groups, here by the piece that carries objects and how many of ProcTHOR's groups lead
# with it: seven dining-table-with-chairs groups, four with a TV stand, ...), else one type drawn
# uniformly among those the room type allows, the rarely placed ones (annotation frequency 1)
# skipped with p 0.8; the TV groups are allowed in half the rooms; each group and each type that
# is not multiplePerRoom is placed once per room. The larger the room, the more of the 7 find a
# spot.
PRIORITY = {"Kitchen": (), "LivingRoom": ("TVStand", "DiningTable"), "Bedroom": ("Dresser",),
            "Bathroom": ()}  # beyond the required core (catalogue.REQUIRED)
ASSET_GROUPS = {"Kitchen": (("DiningTable", 7),),
                "LivingRoom": (("DiningTable", 7), ("TVStand", 4), ("ArmChair", 2)),
                "Bedroom": (("DiningTable", 7), ("TVStand", 4), ("ArmChair", 2), ("Desk", 1)),
                "Bathroom": ()}
MAX_FLOOR_OBJECTS = 7
P_ASSET_GROUP = 0.6
P_SKIP_RARE = 0.8
P_ALLOW_TV_GROUP = 0.5
CHAIR_PITCH = 0.75  # metres of table edge per dining chair
FRONT_CLEAR = 2  # cells kept free of furniture in front of a piece
DOOR_CLEAR = 2  # cells kept free of furniture and clutter around a door hole
OPEN_CLEAR = 2  # ... and along an open wall
GAP = 0.02  # metres between a piece and its wall


@dataclass
class Part:
    asset: Asset
    center: tuple[float, float]  # world metres, rounded as the JSON will carry them
    yaw: float
    kinematic: bool
    room: int
    children: list[dict]

    def __post_init__(self):
        self.center = (round(float(self.center[0]), 4), round(float(self.center[1]), 4))

    def item(self) -> Item:
        return Item("", self.asset.type, self.asset.asset_id, None, self.center,
                    (self.asset.size[0], self.asset.size[2]), self.yaw, self.asset.size[1])

    @cached_property
    def corners(self) -> np.ndarray:
        """(4, 2) footprint corners, exactly as the loaded :class:`Item` computes them."""
        return self.item().corners()


class Furnisher:
    """Furniture, small objects and clutter, placed on a raster identical to ``HouseGrid``'s."""

    def __init__(self, plan: Plan, catalogue: Catalogue, config: GeneratorConfig,
                 rng: np.random.Generator):
        self.plan, self.cat, self.config, self.rng = plan, catalogue, config, rng
        rows, cols = plan.labels.shape
        # the grid HouseGrid.from_house builds: one cell of margin, origin one cell below (0, 0)
        self.geo = GridGeometry((-UNIT, -UNIT), UNIT, (rows + 2, cols + 2))
        self.room = np.pad(plan.labels, 1, constant_values=-1)
        self.wall, self.opening = self._structure()
        shape = self.room.shape
        self.furniture = np.full(shape, -1, np.int16)  # painted as the grid paints (cell centres)
        self.obstacle = np.full(shape, -1, np.int16)
        self.occupied = np.zeros(shape, bool)  # footprint cover, conservatively (any overlap)
        self.clear = np.zeros(shape, bool)  # kept free of furniture (fronts of pieces)
        reserve = ndimage.binary_dilation(self.opening & self._door_cells, iterations=DOOR_CLEAR)
        reserve |= ndimage.binary_dilation(self.opening & ~self._door_cells, iterations=OPEN_CLEAR)
        self.reserved = reserve & (self.room >= 0)
        # where HouseGrid lets furniture and obstacles paint their cells
        self.furniture_allowed = (self.room >= 0) & ~self.wall & ~self.opening
        self.obstacle_allowed = (self.room >= 0) & ~self.wall
        self.parts: list[Part] = []
        self._areas = np.zeros(0)  # footprint area per part, for the painting order
        self.clutter: list[Part] = []
        self.box = []  # per room: its bounding box on the grid, with a margin
        for i in range(len(plan.types)):
            rows, cols = np.nonzero(self.room == i)
            self.box.append((slice(max(rows.min() - 3, 0), rows.max() + 4),
                             slice(max(cols.min() - 3, 0), cols.max() + 4)))
        self.pieces = self._components_per_room()
        self.slots = [self._wall_slots(i) for i in range(len(plan.types))]

    # -- structure ------------------------------------------------------------------------------

    def _structure(self) -> tuple[np.ndarray, np.ndarray]:
        """Wall and opening layers exactly as HouseGrid marks them (the +x / +z side of a line)."""
        shape = self.room.shape
        wall = np.zeros(shape, bool)
        opening = np.zeros(shape, bool)
        self._door_cells = np.zeros(shape, bool)
        self.open_keys = {seg.key() for _a, _b, kind, seg, _ in self.plan.connections
                          if kind == "open"}
        for segs in self.plan.segments:
            for seg in segs:
                if seg.key() not in self.open_keys:
                    _mark(wall, seg.key(), 0, None)
        for _a, _b, kind, seg, cell in self.plan.connections:
            if kind == "open":
                _mark(opening, seg.key(), 0, seg.length - 1)
            else:
                _mark(opening, seg.key(), cell, cell + DOOR_CELLS - 1)
                _mark(self._door_cells, seg.key(), cell, cell + DOOR_CELLS - 1)
        opening &= self.room >= 0
        self._door_cells &= opening
        return wall & ~opening, opening

    def _wall_slots(self, room: int) -> dict:
        """Every cell along the room's solid walls where a piece may start (padded grid), as
        arrays: start cell ``a`` along the wall, ``end`` of the wall, the wall's row/column on its
        +side ``line``, the ``inward`` sign, whether it runs along x, and its segment."""
        cols: dict[str, list] = {k: [] for k in ("a", "end", "line", "inward", "horizontal")}
        segs = []
        for seg in self.plan.segments[room]:
            if seg.key() in self.open_keys:
                continue
            axis = 0 if seg.horizontal else 1
            lo = min(seg.start[axis], seg.end[axis]) + 1
            n = seg.length
            cols["a"].append(np.arange(lo, lo + n))
            cols["end"].append(np.full(n, lo + n))
            cols["line"].append(np.full(n, seg.start[1 - axis] + 1))
            cols["inward"].append(np.full(n, seg.normal[1 - axis]))
            cols["horizontal"].append(np.full(n, seg.horizontal))
            segs.extend([seg] * n)
        out = {k: np.concatenate(v) if v else np.zeros(0, int) for k, v in cols.items()}
        out["horizontal"] = out["horizontal"].astype(bool)
        out["segs"] = segs
        return out

    def floor(self) -> np.ndarray:
        return (self.room >= 0) & ~self.wall & (self.furniture < 0) & (self.obstacle < 0)

    def _components_per_room(self) -> list[int]:
        free = self.floor()
        return [ndimage.label(free[self.box[i]] & (self.room[self.box[i]] == i))[1]
                for i in range(len(self.plan.types))]

    def _keeps_room_whole(self, room: int, cells: np.ndarray) -> bool:
        """Whether taking ``cells`` (flat) off the floor leaves room ``room`` in as many pieces."""
        box = self.box[room]
        free = (self.room[box] == room) & ~self.wall[box] & (self.furniture[box] < 0) \
            & (self.obstacle[box] < 0)
        rows, cols = np.divmod(cells, self.room.shape[1])
        free[rows - box[0].start, cols - box[1].start] = False
        return ndimage.label(free)[1] == self.pieces[room]

    # -- painting -------------------------------------------------------------------------------

    def _paint_cells(self, part: Part, allowed: np.ndarray) -> np.ndarray:
        """Flat cells HouseGrid paints for the part: centres inside the footprint, else its own."""
        corners = part.corners
        (c0, r0), (c1, r1) = (np.floor(corners.min(0) / UNIT).astype(int),
                              np.ceil(corners.max(0) / UNIT).astype(int) + 2)
        rows, cols = np.mgrid[max(r0, 0):min(r1, self.room.shape[0]),
                              max(c0, 0):min(c1, self.room.shape[1])]
        near = (rows * self.room.shape[1] + cols).ravel()
        cx, cz = (cols.ravel() - 0.5) * UNIT, (rows.ravel() - 0.5) * UNIT
        (x0, z0), (x1, z1) = corners.min(0), corners.max(0)
        gaps = np.abs(np.concatenate([cx - x0, cx - x1, cz - z0, cz - z1]))
        if part.yaw % 90 == 0 and gaps.min() > 1e-6:  # a box clear of every centre: no ties
            hit = (cx > x0) & (cx < x1) & (cz > z0) & (cz < z1)
        else:
            hit = points_in_polygon(np.stack([cx, cz], axis=1), corners)
        inside = near[hit]
        inside = inside[allowed.reshape(-1)[inside]]
        if inside.size == 0:
            r, c = self.geo.to_cell(*part.center)
            inside = np.array([r * self.room.shape[1] + c]) if allowed[r, c] else inside
        return inside

    def _cover(self, part: Part) -> tuple[int, int, int, int]:
        """(r0, r1, c0, c1): every cell the footprint overlaps, end-exclusive."""
        corners = part.corners
        (x0, z0), (x1, z1) = corners.min(0), corners.max(0)
        c0, c1 = int(np.floor(x0 / UNIT + 1e-6)) + 1, int(np.ceil(x1 / UNIT - 1e-6)) + 1
        r0, r1 = int(np.floor(z0 / UNIT + 1e-6)) + 1, int(np.ceil(z1 / UNIT - 1e-6)) + 1
        return r0, r1, c0, c1

    def _try_place(self, parts: list[Part], room: int, front: tuple | None) -> bool:
        """Place a group of furniture parts if it is inside the room, clear of everything, and keeps
        the room's floor in one piece. ``front`` is the (r0, r1, c0, c1) strip to keep clear."""
        cells, covers = [], []
        allowed = self.furniture_allowed
        for part in parts:
            r0, r1, c0, c1 = self._cover(part)
            block = self.room[r0:r1, c0:c1]
            if block.size == 0 or np.any(block != room):
                return False
            if np.any(self.occupied[r0:r1, c0:c1] | self.reserved[r0:r1, c0:c1]
                      | self.clear[r0:r1, c0:c1]):
                return False
            covers.append((r0, r1, c0, c1))
            painted = self._paint_cells(part, allowed)
            if painted.size == 0:
                return False
            cells.append(painted)
        flat = np.concatenate(cells)
        if not self._keeps_room_whole(room, flat):
            return False
        for part, painted, (r0, r1, c0, c1) in zip(parts, cells, covers, strict=True):
            # HouseGrid paints larger footprints first: where two overlap, the smaller keeps it
            layer = self.furniture.reshape(-1)
            held = layer[painted]
            area = part.asset.size[0] * part.asset.size[2]
            areas = np.append(self._areas, np.inf)  # index -1: nobody holds the cell
            mine = areas[held] >= area
            layer[painted[mine]] = len(self.parts)
            self._areas = np.append(self._areas, area)
            self.occupied[r0:r1, c0:c1] = True
            self.parts.append(part)
        if front is not None:
            r0, r1, c0, c1 = front
            self.clear[max(r0, 0):r1, max(c0, 0):c1] = True
        return True

    # -- furniture ------------------------------------------------------------------------------

    def run(self) -> None:
        """Furniture room by room, then floor clutter."""
        types = self.plan.types
        for i, rtype in enumerate(types):
            if i == self.plan.corridor:
                for ftype in CORRIDOR_FURNITURE:
                    if self.rng.random() < 0.5:
                        self._place_furniture(i, ftype)
                continue
            for ftype in REQUIRED[rtype]:
                self._place_furniture(i, ftype, attempts=4)
            if rtype == "Kitchen":  # kitchens run counters along several walls
                for p in (0.5,):
                    if self.rng.random() < p:
                        self._place_furniture(i, "CounterTop")
            self._sample_floor_objects(i, rtype)
        self._place_clutter()

    def _sample_floor_objects(self, room: int, rtype: str) -> None:
        """The room's priority pieces, then ProcTHOR's draws until 7 floor objects are drawn or the
        floor runs out (a loose floor type drawn leaves its slot to the clutter pass)."""
        placed = [p.asset.type for p in self.parts if p.room == room and p.asset.type != "Chair"]
        once = {t for t in placed if t not in self.cat.multiple}
        # loose floor types take their draw too (the clutter pass places such objects)
        standalone = self.cat.furniture[rtype] + [(t, 2) for t in self.cat.clutter[rtype][0]]
        area = float(np.sum(self.plan.labels == room))
        groups = [(t, w) for t, w in ASSET_GROUPS[rtype]
                  if t != "TVStand" or self.rng.random() < P_ALLOW_TV_GROUP]
        for ftype in self.rng.permutation(PRIORITY[rtype]).tolist():
            if ftype not in once and self._place_furniture(room, ftype):
                placed.append(ftype)
                once |= {ftype} - self.cat.multiple
        for _ in range(MAX_FLOOR_OBJECTS - len(placed)):
            if self.occupied[self.room == room].sum() > FURNITURE_SHARE * area:
                break
            groups = [(t, w) for t, w in groups if t not in once]
            if groups and self.rng.random() < P_ASSET_GROUP:
                w = np.array([w for _, w in groups], float)
                ftype = groups[int(self.rng.choice(len(groups), p=w / w.sum()))][0]
                groups = [g for g in groups if g[0] != ftype]
            else:
                skip_rare = self.rng.random() < P_SKIP_RARE
                options = [t for t, f in standalone if t not in once and not (skip_rare and f == 1)]
                if not options:
                    continue
                ftype = options[int(self.rng.integers(len(options)))]
                if ftype in self.cat.clutter[rtype][0]:
                    continue
            if self._place_furniture(room, ftype):
                once |= {ftype} - self.cat.multiple

    def _choose_asset(self, ftype: str, small: bool = False) -> Asset | None:
        options = self.cat.fitting(ftype, small)
        return options[int(self.rng.integers(len(options)))] if options else None

    def _place_furniture(self, room: int, ftype: str, attempts: int = 2) -> bool:
        for attempt in range(attempts):  # later attempts: smaller assets, bare pieces
            asset = self._choose_asset(ftype, small=attempt > 0)
            if asset is None:
                return False
            if ftype in CENTRE_TYPES:
                placed = self._place_centre(room, asset, with_chairs=attempt < 1)
            else:
                placed = self._place_on_wall(room, asset, with_extras=attempt < 1)
            if placed:
                return True
        return False

    def _wall_group(self, asset: Asset, with_extras: bool) -> list[tuple[Asset, float, float,
                                                                         float]]:
        """Parts of a wall group as (asset, along centre, depth centre, yaw turn) in metres."""
        w, _, d = asset.size
        parts = [(asset, w / 2, d / 2, 0.0)]
        if not with_extras:
            return parts
        if asset.type == "Desk":
            chair = self._choose_asset("Chair")
            if chair is not None:
                parts.append((chair, w / 2, d + chair.size[2] / 2 - 0.15, 180.0))
        return parts

    def _place_on_wall(self, room: int, asset: Asset, with_extras: bool) -> bool:
        """Back against a solid wall of the room, with a clear strip in front."""
        group = self._wall_group(asset, with_extras)
        u_min = min(u - a.size[0] / 2 for a, u, _, _ in group)
        along = max(u + a.size[0] / 2 for a, u, _, _ in group) - u_min
        depth = max(v + a.size[2] / 2 for a, _, v, _ in group) + GAP
        n_along = int(np.ceil(along / UNIT - 1e-6))
        n_deep = int(np.ceil(depth / UNIT - 1e-6))
        box = self.box[room]
        origin = (box[0].start, box[1].start)
        bad_cover = SAT((self.room[box] != room) | self.occupied[box] | self.reserved[box]
                         | self.clear[box], origin)
        bad_front = SAT((self.room[box] != room) | self.wall[box] | self.occupied[box], origin)
        slots = self.slots[room]
        fits = slots["a"] + n_along <= slots["end"]
        a, line, inward, horizontal = (slots[k][fits]
                                       for k in ("a", "line", "inward", "horizontal"))
        segs = [slots["segs"][k] for k in np.flatnonzero(fits)]
        if not segs:
            return False
        deep = np.where(inward > 0, line, line - n_deep)
        front = np.where(inward > 0, line + n_deep, line - n_deep - FRONT_CLEAR)
        along_span = (a, a + n_along)

        def empty(sat: SAT, depth_start: np.ndarray, size: int) -> np.ndarray:
            depth_span = (depth_start, depth_start + size)
            rows = [np.where(horizontal, d, s) for d, s in zip(depth_span, along_span, strict=True)]
            cols = [np.where(horizontal, s, d) for d, s in zip(depth_span, along_span, strict=True)]
            return sat.empty(rows, cols)

        ok = np.flatnonzero(empty(bad_cover, deep, n_deep) & empty(bad_front, front, FRONT_CLEAR))
        for j in ok[self.rng.permutation(len(ok))[:16]]:
            seg, (f0, f1) = segs[j], (int(front[j]), int(front[j]) + FRONT_CLEAR)
            first = int(a[j]) - 1  # lattice cell where the group's cover starts along the wall
            parts = self._wall_parts(seg, first, group, along, u_min, n_along, room)
            strip = (f0, f1, first + 1, first + 1 + n_along)
            if not seg.horizontal:
                strip = (first + 1, first + 1 + n_along, f0, f1)
            if self._try_place(parts, room, strip):
                return True
        return False

    def _wall_parts(self, seg: Segment, a: int, group, along: float, u_min: float, n_along: int,
                    room: int) -> list[Part]:
        nx, nz = seg.normal
        yaw = float(np.degrees(np.arctan2(nx, nz))) % 360  # Unity yaw facing into the room
        line = (seg.start[1] if seg.horizontal else seg.start[0]) * UNIT
        inward = nz if seg.horizontal else nx
        offset = a * UNIT + (n_along * UNIT - along) / 2 - u_min
        parts = []
        for asset, u, v, turn in group:
            s, t = offset + u, line + inward * (GAP + v)
            center = (s, t) if seg.horizontal else (t, s)
            parts.append(Part(asset, center, (yaw + turn) % 360, True, room, []))
        return parts

    def _place_centre(self, room: int, asset: Asset, with_chairs: bool) -> bool:
        """A table in the open middle of the room (a dining table with chairs), a walkway round."""
        w, _, d = asset.size
        local = [(asset, 0.0, 0.0, 0.0)]
        chair = self._choose_asset("Chair") if with_chairs and asset.type == "DiningTable" else None
        if chair is not None:
            cd = chair.size[2]
            k = int(np.clip(w // max(CHAIR_PITCH, chair.size[0] + 0.05), 1, 3))
            for x in (np.arange(k) + 0.5) * w / k - w / 2:
                local.append((chair, x, d / 2 + cd / 2 - 0.1, 180.0))
                local.append((chair, x, -(d / 2 + cd / 2 - 0.1), 0.0))
        turn = 90.0 * int(self.rng.integers(2))
        t = np.deg2rad(turn)

        def parts_at(r: int, c: int) -> list[Part]:
            cx, cz = self.geo.to_world(r, c)
            cos, sin = np.cos(t), np.sin(t)
            return [Part(a, (cx + x * cos + z * sin, cz - x * sin + z * cos),
                          (turn + yaw) % 360, True, room, []) for a, x, z, yaw in local]

        cells = np.argwhere(self.room == room)
        r_ref, c_ref = cells[0]
        covers = np.array([self._cover(p) for p in parts_at(r_ref, c_ref)])
        # the group's walkway ring, as offsets from the cell the group is centred on
        dr0 = covers[:, 0].min() - r_ref - FRONT_CLEAR
        dr1 = covers[:, 1].max() - r_ref + FRONT_CLEAR
        dc0 = covers[:, 2].min() - c_ref - FRONT_CLEAR
        dc1 = covers[:, 3].max() - c_ref + FRONT_CLEAR
        box = self.box[room]
        bad = SAT((self.room[box] != room) | self.wall[box] | self.occupied[box]
                   | self.reserved[box], (box[0].start, box[1].start))
        ok = bad.empty((cells[:, 0] + dr0, cells[:, 0] + dr1),
                       (cells[:, 1] + dc0, cells[:, 1] + dc1))
        cells = cells[ok]
        if not len(cells):
            return False
        middle = np.argwhere(self.room == room).mean(0)
        order = np.argsort(np.hypot(*(cells - middle).T) + self.rng.normal(0, 1.5, len(cells)))
        for k in order[:6]:
            r, c = cells[k]
            ring = (r + dr0, r + dr1, c + dc0, c + dc1)
            if self._try_place(parts_at(r, c), room, ring):
                return True
        return False


    # -- clutter --------------------------------------------------------------------------------

    def _place_clutter(self) -> None:
        for i, rtype in enumerate(self.plan.types):
            names, p = self.cat.clutter[rtype]
            count = min(3, int(self.rng.poisson(self.config.clutter_per_room)))
            open_floor = (self.room == i) & ~self.wall & ~self.reserved & ~self.occupied
            spots = np.argwhere(ndimage.binary_erosion(open_floor, np.ones((3, 3), bool)))
            if not len(spots) or not names:
                continue
            placed = tries = 0
            while placed < count and tries < 6 * count:
                tries += 1
                ctype = names[int(self.rng.choice(len(names), p=p))]
                options = self.cat.by_type.get(ctype, [])
                options = [a for a in options if np.hypot(a.size[0], a.size[2]) <= 0.75]
                if not options:
                    continue
                asset = options[int(self.rng.integers(len(options)))]
                r, c = spots[int(self.rng.integers(len(spots)))]
                x, z = self.geo.to_world(r, c)
                x += float(self.rng.uniform(-0.05, 0.05))
                z += float(self.rng.uniform(-0.05, 0.05))
                part = Part(asset, (x, z), float(self.rng.integers(360)), False, i, [])
                if self._try_clutter(part, i):
                    placed += 1

    def _try_clutter(self, part: Part, room: int) -> bool:
        r0, r1, c0, c1 = self._cover(part)
        block = (slice(r0, r1), slice(c0, c1))
        if np.any(self.room[block] != room) or np.any(self.occupied[block] | self.reserved[block]):
            return False
        cells = self._paint_cells(part, self.obstacle_allowed)
        if cells.size == 0 or not self._keeps_room_whole(room, cells):
            return False
        self.obstacle.reshape(-1)[cells] = len(self.clutter)
        self.occupied[block] = True
        self.clutter.append(part)
        return True


def _mark(layer: np.ndarray, key, first: int, last: int | None) -> None:
    """Mark the cells HouseGrid marks for a wall line (padded grid): the row/column on its +side.

    ``first``/``last`` select cells along the line counted from its low end; a whole wall
    (``last=None``) also marks the cell at its far end, as the rasteriser does.
    """
    (x0, z0), (x1, z1) = key
    if z0 == z1:  # horizontal, at z = z0
        stop = x1 if last is None else x0 + last
        layer[z0 + 1, x0 + first + 1:stop + 2] = True
    else:
        stop = z1 if last is None else z0 + last
        layer[z0 + first + 1:stop + 2, x0 + 1] = True


class SAT:
    """Summed-area table of a bool mask: whether many axis-aligned rectangles are all False at once.

    Cells up to ``PAD`` outside the mask count as True, so rectangles poking out are never empty.
    """

    PAD = 8

    def __init__(self, mask: np.ndarray, origin: tuple[int, int] = (0, 0)):
        self.origin = origin  # grid (row, col) of mask[0, 0]
        p = self.PAD
        padded = np.ones((mask.shape[0] + 2 * p, mask.shape[1] + 2 * p), np.int32)
        padded[p:-p, p:-p] = mask
        self.table = np.zeros((padded.shape[0] + 1, padded.shape[1] + 1), np.int32)
        self.table[1:, 1:] = padded.cumsum(0).cumsum(1)

    def empty(self, rows, cols, rows_first: bool = True) -> np.ndarray:
        """``rows``/``cols`` are (start, stop) pairs of ints or arrays (end-exclusive); with
        ``rows_first=False`` the two are swapped (for walls along z)."""
        (r0, r1), (c0, c1) = (rows, cols) if rows_first else (cols, rows)
        t = self.table
        pr, pc = self.PAD - self.origin[0], self.PAD - self.origin[1]
        r0, r1 = np.asarray(r0) + pr, np.asarray(r1) + pr
        c0, c1 = np.asarray(c0) + pc, np.asarray(c1) + pc
        return (t[r1, c1] - t[r0, c1] - t[r1, c0] + t[r0, c0]) == 0
