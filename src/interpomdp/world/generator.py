"""Procedural ProcTHOR-like houses, in ProcTHOR's own house JSON schema.

``generate_house(seed)`` returns a house dict that
:func:`interpomdp.world.procthor.house_from_json` reads like any real ProcTHOR house (save it with
``json.dump`` and ``load_house`` reopens it). A house is made in four passes, all drawn from one
``numpy.random.default_rng(seed)``:

1. **Floor plan** on a 0.25 m lattice: a public block (kitchen, living rooms) split by a squarified
   treemap beside a private block (bedrooms, bathrooms) that is either a treemap too or a wing of
   rooms on both sides of a corridor (a narrow LivingRoom). The plan is turned by one of the 8
   symmetries of the square. Rooms are joined along a spanning tree of the room adjacency
   (bathrooms as leaves) plus a few loops, by doors (``Doorway_*`` assets) or, between public
   rooms, by open walls.
2. **Furniture** (kinematic) per room type, from the ``placement-annotations.json`` room
   frequencies plus a required core (a kitchen has a counter and a fridge, ...): against walls
   with a clear strip in front, dining and coffee tables in the middle, never in front of a door,
   never cutting a room's floor in two.
3. **Small objects** on receptacles from the ``receptacles.json`` ``{count, p}`` frequencies, a
   share moved to receptacles that never hold that type (``metadata.generator.misplaced``).
4. **Floor clutter**: non-kinematic movable floor objects (bins, plants, boxes, toys, chairs).

The generator rasterises exactly as :class:`interpomdp.world.grid.HouseGrid` does (0.25 m cells,
walls on the +x / +z side of their line, items on the cells whose centres they cover) and repairs
as it goes: a piece that would block a door or split a room's floor is not placed, and a small
object that no reachable cell sees (:func:`interpomdp.world.visibility.sees`, 2 m camera) is moved
or dropped. So every house is connected and every small object observable by construction;
``tests/test_generator.py`` checks both through the loader and the grid. ``docs/houses.md`` has
the parameters and the decisions.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from scipy import ndimage

from interpomdp.errors import ConfigError, HouseError
from interpomdp.world.assets import Asset, AssetDatabase, default_assets
from interpomdp.world.geometry import points_in_polygon
from interpomdp.world.grid import FloorPlan, GridGeometry
from interpomdp.world.house import House, Item
from interpomdp.world.visibility import sees

log = logging.getLogger(__name__)

DEFAULT_SEED = 12  # the project's embedded default house is generate_house(DEFAULT_SEED)

UNIT = 0.25  # metres: the layout lattice, equal to the default grid cell
WALL_HEIGHT = 2.6
CAMERA_DEPTH = 2.0  # metres: every small object is seen from a reachable cell within this range
PUBLIC = ("Kitchen", "LivingRoom")
ROOM_AREA = {"Kitchen": (9.0, 16.0), "LivingRoom": (14.0, 24.0), "Bedroom": (9.0, 15.0),
             "Bathroom": (3.5, 6.0)}  # m², uniform
MIN_SIDE = {"Kitchen": 9, "LivingRoom": 9, "Bedroom": 10, "Bathroom": 6}  # lattice units
MAX_ASPECT = 3.2
DOOR_CELLS = 4  # a door hole spans 4 cells (1.0-1.08 m assets)
OPEN_CELLS = 4  # the shortest open wall between two public rooms (a corridor's end)
ANNOTATION_KEY = {"Kitchen": "inKitchens", "LivingRoom": "inLivingRooms", "Bedroom": "inBedrooms",
                  "Bathroom": "inBathrooms"}

# Furniture the annotations leave out or rate too low for a room to make sense (ProcTHOR has the
# same kind of required core), and the types that stand in the middle of a room, not at a wall.
REQUIRED = {"Kitchen": ("Fridge", "CounterTop"), "LivingRoom": ("Sofa",), "Bedroom": ("Bed",),
            "Bathroom": ("Toilet", "Sink")}
CENTRE_TYPES = ("DiningTable", "CoffeeTable")
COMPANION_ONLY = ("Chair",)  # chairs come with dining tables and desks (and as clutter)
NOT_FURNITURE = ("Television", "Cart")
CORRIDOR_FURNITURE = ("SideTable", "ShelvingUnit")
FREQUENCY_P = {1: 0.35, 2: 0.7}  # annotation frequency -> probability of an optional piece
EXTRA_CLUTTER = {"HousePlant": 1, "Chair": 1}  # on ProcTHOR floors though not flagged onFloor
FURNITURE_SHARE = 0.4  # stop adding optional furniture past this share of the room's floor
FRONT_CLEAR = 2  # cells kept free of furniture in front of a piece
DOOR_CLEAR = 2  # cells kept free of furniture and clutter around a door hole
OPEN_CLEAR = 2  # ... and along an open wall
GAP = 0.02  # metres between a piece and its wall


@dataclass(frozen=True)
class GeneratorConfig:
    """Knobs of :func:`generate_house`; the defaults give ProcTHOR-like 8-12 room houses."""

    min_rooms: int = 8
    max_rooms: int = 12
    corridor_probability: float = 0.5  # a wing of bedrooms and bathrooms along a corridor
    l_shape_probability: float = 0.6  # (twice per house) two neighbours trade a corner: L rooms
    open_wall_probability: float = 0.4  # a join of two public rooms is an open wall, not a door
    extra_door_probability: float = 0.2  # each non-tree adjacency also gets a door (loops)
    misplaced_share: float = 0.1  # share of small objects put on a receptacle that never holds them
    object_density: float = 2.5  # multiplies the receptacles.json p of each type (capped at 1)
    clutter_per_room: float = 1.0  # mean number of floor clutter objects per room
    max_objects_per_receptacle: int = 8

    def validate(self) -> None:
        if not 1 <= self.min_rooms <= self.max_rooms <= 30:
            raise ConfigError(f"room counts must satisfy 1 <= min_rooms <= max_rooms <= 30, got "
                              f"min_rooms={self.min_rooms}, max_rooms={self.max_rooms}")
        for name in ("corridor_probability", "l_shape_probability", "open_wall_probability",
                     "extra_door_probability", "misplaced_share"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"{name} must be in [0, 1], got {value}")
        if not 0.0 <= self.object_density <= 20.0:
            raise ConfigError(f"object_density must be in [0, 20], got {self.object_density}")
        if not 0.0 <= self.clutter_per_room <= 10.0:
            raise ConfigError(f"clutter_per_room must be in [0, 10], got {self.clutter_per_room}")
        if self.max_objects_per_receptacle < 0:
            raise ConfigError("max_objects_per_receptacle must be >= 0, "
                              f"got {self.max_objects_per_receptacle}")


def generate_house(seed: int, config: GeneratorConfig | None = None,
                   assets: AssetDatabase | None = None) -> dict:
    """A ProcTHOR-schema house dict, the same for the same ``seed`` and ``config`` byte for byte."""
    config = config or GeneratorConfig()
    config.validate()
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    catalogue = _catalogue(assets or default_assets())
    plan = _floor_plan(rng, config)
    house = _Furnisher(plan, catalogue, config, rng).run()
    house["metadata"]["generator"].update(name="interpomdp", seed=int(seed), config=asdict(config))
    return house


def generated_house(seed: int, config: GeneratorConfig | None = None,
                    assets: AssetDatabase | None = None) -> House:
    """:func:`generate_house` loaded as a :class:`House` (named ``generated-<seed>``)."""
    from interpomdp.world.procthor import house_from_json

    return house_from_json(generate_house(seed, config, assets), name=f"generated-{seed}",
                           assets=assets)


# -------------------------------------------------------------------------------------------------
# Floor plan


@dataclass
class _Segment:
    """A maximal straight run of one room's boundary with one neighbour (lattice units)."""

    room: int
    start: tuple[int, int]  # (x, z), in the room's counter-clockwise order
    end: tuple[int, int]
    neighbour: int  # room index, -1 outside

    @property
    def direction(self) -> tuple[int, int]:
        dx, dz = self.end[0] - self.start[0], self.end[1] - self.start[1]
        return ((dx > 0) - (dx < 0), (dz > 0) - (dz < 0))

    @property
    def normal(self) -> tuple[int, int]:
        """Unit normal pointing into the room (the room lies left of its boundary)."""
        dx, dz = self.direction
        return (-dz, dx)

    @property
    def length(self) -> int:
        return abs(self.end[0] - self.start[0]) + abs(self.end[1] - self.start[1])

    @property
    def horizontal(self) -> bool:
        return self.start[1] == self.end[1]

    def key(self) -> tuple[tuple[int, int], tuple[int, int]]:
        return tuple(sorted((self.start, self.end)))  # type: ignore[return-value]


@dataclass
class _Plan:
    types: list[str]
    corridor: int | None
    labels: np.ndarray  # (rows, cols) room index per lattice cell, -1 outside; rows run along +z
    segments: list[list[_Segment]]  # per room, counter-clockwise
    # (a, b, "door" | "open", the shared segment as seen from a, first door cell along it)
    connections: list[tuple[int, int, str, _Segment, int]]
    exterior_door: tuple[_Segment, int] | None


def _floor_plan(rng: np.random.Generator, config: GeneratorConfig) -> _Plan:
    n = int(rng.integers(config.min_rooms, config.max_rooms + 1))
    for _attempt in range(200):
        corridor = n >= 6 and rng.random() < config.corridor_probability
        types = _room_types(n, rng, corridor)
        labels = _layout(types, 0 if corridor else None, rng)
        if labels is None:
            continue
        for _ in range(2):
            if rng.random() < config.l_shape_probability:
                labels = _notch(labels, types, 0 if corridor else None, rng)
        labels = _symmetry(labels, int(rng.integers(8)))
        segments = [_trace(labels, i) for i in range(n)]
        links = _connect(types, 0 if corridor else None, segments, rng, config)
        if links is None:
            continue
        return _Plan(types, 0 if corridor else None, labels, segments, links,
                     _exterior_door(types, segments, rng))
    raise HouseError(f"generator: no valid floor plan for {n} rooms after 200 attempts")


def _room_types(n: int, rng: np.random.Generator, corridor: bool) -> list[str]:
    """Room types, the corridor (a LivingRoom) first when there is one."""
    small = {1: ["LivingRoom"], 2: ["Kitchen", "LivingRoom"],
             3: ["Kitchen", "LivingRoom", "Bedroom"]}
    if n in small:
        return small[n]
    rest = n - 1 - int(corridor)
    bath = max(1, round(rest * rng.uniform(0.22, 0.3)))
    bed = max(1, round(rest * rng.uniform(0.35, 0.45)))
    living = rest - bath - bed
    while living < 1:
        if bath > 1 and bath >= bed:
            bath -= 1
        else:
            bed -= 1
        living += 1
    types = ["Kitchen"] + ["LivingRoom"] * living + ["Bedroom"] * bed + ["Bathroom"] * bath
    return (["LivingRoom"] if corridor else []) + types


def _layout(types: list[str], corridor: int | None, rng: np.random.Generator) -> np.ndarray | None:
    """Lattice labels for the rooms, or None when the draw gave an unusable shape."""
    area = [rng.uniform(*ROOM_AREA[t]) / UNIT**2 for t in types]
    public = [i for i, t in enumerate(types) if t in PUBLIC and i != corridor]
    private = [i for i, t in enumerate(types) if t not in PUBLIC]
    rng.shuffle(public)
    private = _interleave_baths(private, types, rng)
    rects: dict[int, tuple[int, int, int, int]] = {}  # (x0, z0, x1, z1), block-local

    corridor_z = None
    if corridor is not None:
        wing_h, corridor_z = _wing(private, corridor, area, rng, rects)
    elif private:
        block_area = sum(area[i] for i in private)
        wing_h = max(MIN_SIDE["Bedroom"], round(np.sqrt(block_area / rng.uniform(1.0, 1.6))))
        wing_w = max(MIN_SIDE["Bedroom"], round(block_area / wing_h))
        _treemap((0, 0, wing_w, wing_h), [(i, area[i]) for i in private], rng, rects)
    else:
        wing_h = 0

    public_area = sum(area[i] for i in public)
    if wing_h:
        pub_h = round(wing_h * rng.uniform(0.8, 1.25))
        pub_h = max(pub_h, MIN_SIDE["LivingRoom"])
    else:
        pub_h = round(np.sqrt(public_area / rng.uniform(1.0, 1.5)))
    pub_w = max(MIN_SIDE["LivingRoom"], round(public_area / pub_h))
    public_rects: dict[int, tuple[int, int, int, int]] = {}
    _treemap((0, 0, pub_w, pub_h), [(i, area[i]) for i in public], rng, public_rects)

    if wing_h:
        if corridor_z is not None:  # the public block covers the corridor's end
            lo, hi = corridor_z[1] - pub_h, corridor_z[0]
        else:
            overlap = min(8, pub_h, wing_h)
            lo, hi = overlap - pub_h, wing_h - overlap
        if lo > hi:
            return None
        pub_z = int(rng.integers(lo, hi + 1))
    else:
        pub_z = 0
    for i, (x0, z0, x1, z1) in public_rects.items():
        rects[i] = (x0 - pub_w, z0 + pub_z, x1 - pub_w, z1 + pub_z)

    for i, (x0, z0, x1, z1) in rects.items():
        w, h = x1 - x0, z1 - z0
        if i == corridor:
            continue
        if min(w, h) < MIN_SIDE[types[i]] or max(w, h) > MAX_ASPECT * min(w, h):
            return None
    xs = [r[0] for r in rects.values()] + [r[2] for r in rects.values()]
    zs = [r[1] for r in rects.values()] + [r[3] for r in rects.values()]
    labels = np.full((max(zs) - min(zs), max(xs) - min(xs)), -1, np.int16)
    for i, (x0, z0, x1, z1) in rects.items():
        labels[z0 - min(zs):z1 - min(zs), x0 - min(xs):x1 - min(xs)] = i
    return labels


def _interleave_baths(private: list[int], types: list[str], rng: np.random.Generator) -> list[int]:
    """Bedrooms in random order with the bathrooms spread between them (so each has a neighbour)."""
    beds = [i for i in private if types[i] == "Bedroom"]
    baths = [i for i in private if types[i] == "Bathroom"]
    rng.shuffle(beds)
    order = list(beds)
    for k, b in enumerate(baths):
        pos = min(len(order), (k + 1) * max(1, len(order) // max(1, len(baths))) + k)
        order.insert(int(rng.integers(max(0, pos - 1), pos + 1)), b)
    return order


def _wing(private: list[int], corridor: int, area: list[float], rng: np.random.Generator,
          rects: dict) -> tuple[int, tuple[int, int]]:
    """Rooms on both sides of a corridor along +x; returns (height, the corridor's z range)."""
    sides: list[list[int]] = [[], []]
    totals = [0.0, 0.0]
    for i in private:  # keep the order (bathrooms beside bedrooms), balance the sides
        s = 0 if totals[0] <= totals[1] else 1
        sides[s].append(i)
        totals[s] += area[i]
    depth = rng.uniform(12, 15)
    length = max(MIN_SIDE["Bedroom"], round(sum(totals) / (2 * depth)))
    corridor_w = int(rng.integers(5, 7))
    depths = [int(np.clip(round(t / length), 10, 18)) if t else 0 for t in totals]
    z = 0
    for s, rooms in enumerate(sides):
        if s == 1:
            rects[corridor] = (0, z, length, z + corridor_w)
            corridor_z = (z, z + corridor_w)
            z += corridor_w
        if not rooms:
            continue
        cuts = np.round(np.cumsum([area[i] for i in rooms]) / totals[s] * length).astype(int)
        x0 = 0
        for i, x1 in zip(rooms, cuts, strict=True):
            rects[i] = (x0, z, int(x1), z + depths[s])
            x0 = int(x1)
        z += depths[s]
    return z, corridor_z


def _treemap(rect: tuple[int, int, int, int], items: list[tuple[int, float]],
             rng: np.random.Generator, out: dict) -> None:
    """Split ``rect`` among ``items`` (index, area) in order, cutting across its longer side."""
    if len(items) == 1:
        out[items[0][0]] = rect
        return
    x0, z0, x1, z1 = rect
    areas = np.array([a for _, a in items])
    cum = np.cumsum(areas)[:-1]
    k = int(np.argmin(np.abs(cum - areas.sum() / 2) * rng.uniform(0.85, 1.15, len(cum)))) + 1
    frac = cum[k - 1] / areas.sum()
    w, h = x1 - x0, z1 - z0
    if w > h or (w == h and rng.random() < 0.5):
        cut = x0 + round(w * frac)
        _treemap((x0, z0, cut, z1), items[:k], rng, out)
        _treemap((cut, z0, x1, z1), items[k:], rng, out)
    else:
        cut = z0 + round(h * frac)
        _treemap((x0, z0, x1, cut), items[:k], rng, out)
        _treemap((x0, cut, x1, z1), items[k:], rng, out)


def _notch(labels: np.ndarray, types: list[str], corridor: int | None,
           rng: np.random.Generator) -> np.ndarray:
    """Give a corner of one rectangular room to the room beside it: two L- (or T-) shaped rooms.

    Works on one of four views of the plan (so the donor lies left of the taker) and returns the
    plan in its own orientation; returns it unchanged when no pair of rectangles can trade.
    """
    view = int(rng.integers(4))
    flip = view % 2 == 1
    grid = labels.T if view >= 2 else labels
    grid = np.ascontiguousarray(grid[:, ::-1] if flip else grid)
    boxes = {}
    for i in range(len(types)):
        rows, cols = np.nonzero(grid == i)
        box = (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)  # x0, z0, x1, z1
        if len(rows) == (box[2] - box[0]) * (box[3] - box[1]):  # still a rectangle
            boxes[i] = box
    options = []
    for a, (ax0, az0, ax1, az1) in boxes.items():
        for b, (bx0, bz0, _bx1, bz1) in boxes.items():
            if a == b or ax1 != bx0 or corridor in (a, b) or "Bathroom" in (types[a], types[b]):
                continue
            low, high = max(az0, bz0), min(az1, bz1)
            max_w = (ax1 - ax0) - MIN_SIDE[types[a]]
            max_h = min((az1 - az0) - MIN_SIDE[types[a]], high - low)
            if max_w >= 4 and max_h >= 6 and (az0 >= bz0 or az1 <= bz1):
                options.append((a, b, max_w, max_h))
    if not options:
        return labels
    a, b, max_w, max_h = options[int(rng.integers(len(options)))]
    ax0, az0, ax1, az1 = boxes[a]
    bz0, bz1 = boxes[b][1], boxes[b][3]
    w = int(rng.integers(4, max_w + 1))
    h = int(rng.integers(6, max_h + 1))
    corners = [z for z, ok in ((az0, az0 >= bz0), (az1 - h, az1 <= bz1)) if ok]
    z0 = corners[int(rng.integers(len(corners)))]
    grid[z0:z0 + h, ax1 - w:ax1] = b
    grid = grid[:, ::-1] if flip else grid
    return np.ascontiguousarray(grid.T if view >= 2 else grid)


def _symmetry(labels: np.ndarray, k: int) -> np.ndarray:
    out = np.rot90(labels, k % 4)
    return np.ascontiguousarray(out[:, ::-1] if k >= 4 else out)


def _trace(labels: np.ndarray, room: int) -> list[_Segment]:
    """The room's boundary as maximal segments with one neighbour each, counter-clockwise."""
    padded = np.pad(labels, 1, constant_values=-1)
    inside = padded == room
    core = inside[1:-1, 1:-1]
    edges: dict[tuple[int, int], tuple[tuple[int, int], tuple[int, int], int]] = {}
    # (neighbour offset, edge start and end as offsets from the cell's corner (c, r), direction)
    for (dr, dc), (s0, s1), direction in (((-1, 0), ((0, 0), (1, 0)), (1, 0)),
                                           ((1, 0), ((1, 1), (0, 1)), (-1, 0)),
                                           ((0, -1), ((0, 1), (0, 0)), (0, -1)),
                                           ((0, 1), ((1, 0), (1, 1)), (0, 1))):
        other = padded[1 + dr:padded.shape[0] - 1 + dr, 1 + dc:padded.shape[1] - 1 + dc]
        rows, cols = np.nonzero(core & (other != room))
        for r, c, nb in zip(rows.tolist(), cols.tolist(), other[rows, cols].tolist(), strict=True):
            edges[(c + s0[0], r + s0[1])] = ((c + s1[0], r + s1[1]), direction, nb)
    start = min(edges)
    loop = []
    point = start
    while True:
        end, direction, neighbour = edges[point]
        loop.append((point, end, direction, neighbour))
        point = end
        if point == start:
            break
    if len(loop) != len(edges):
        raise HouseError(f"generator: room {room} is not a simple rectilinear polygon")
    first = next(j for j in range(len(loop)) if loop[j][2:] != loop[j - 1][2:])
    loop = loop[first:] + loop[:first]
    segments: list[_Segment] = []
    for p0, p1, direction, neighbour in loop:
        last = segments[-1] if segments else None
        if last is not None and last.neighbour == neighbour and last.direction == direction:
            last.end = p1
        else:
            segments.append(_Segment(room, p0, p1, neighbour))
    return segments


def _connect(types: list[str], corridor: int | None, segments: list[list[_Segment]],
             rng: np.random.Generator, config: GeneratorConfig):
    """Doors and open walls: a spanning tree of the room adjacency (bathrooms as leaves), loops."""
    n = len(types)
    shared: dict[tuple[int, int], _Segment] = {}
    for a in range(n):
        for seg in segments[a]:
            b = seg.neighbour
            public = b >= 0 and types[a] in PUBLIC and types[b] in PUBLIC
            # a door needs its hole plus a cell each side; public rooms may join openly on less
            if b > a and seg.length >= (OPEN_CELLS if public else DOOR_CELLS + 2):
                best = shared.get((a, b))
                if best is None or seg.length > best.length:
                    shared[(a, b)] = seg
    if n == 1:
        return []

    def weight(a: int, b: int) -> float:
        ta, tb = types[a], types[b]
        if {a, b} & {corridor}:
            return 4.0
        pair = {ta, tb}
        if pair == {"Bathroom"}:
            return 0.02
        if pair == {"Bedroom"}:
            return 0.3
        if pair == {"Bedroom", "Bathroom"}:
            return 3.0
        if "Bathroom" in pair:
            return 0.5 if "Kitchen" in pair else 1.0
        if pair <= set(PUBLIC):
            return 3.0
        return 1.0

    hub = corridor if corridor is not None else max(
        (i for i in range(n) if types[i] == "LivingRoom"), default=0,
        key=lambda i: sum(s.length for s in segments[i]))
    tree, links = {hub}, []
    while len(tree) < n:
        frontier = [(a, b) for (a, b) in shared if (a in tree) != (b in tree)]
        if not frontier:
            return None
        grow = [(a, b) for a, b in frontier if types[a if a in tree else b] != "Bathroom"]
        frontier = grow or frontier
        w = np.array([weight(a, b) for a, b in frontier])
        a, b = frontier[int(rng.choice(len(frontier), p=w / w.sum()))]
        tree.add(b if a in tree else a)
        links.append((a, b))
    for pair in shared:
        private = [types[i] for i in pair if types[i] not in PUBLIC]
        if pair not in links and len(private) < 2 and "Bathroom" not in private \
                and rng.random() < config.extra_door_probability:
            links.append(pair)
    out = []
    for a, b in sorted(links):
        seg = shared[(a, b)]
        public = types[a] in PUBLIC and types[b] in PUBLIC
        narrow = seg.length < DOOR_CELLS + 2
        kind = "open" if narrow or (public and rng.random() < config.open_wall_probability) \
            else "door"
        cell = int(rng.integers(1, seg.length - DOOR_CELLS)) if kind == "door" else 0
        out.append((a, b, kind, seg, cell))
    return out


def _exterior_door(types: list[str], segments: list[list[_Segment]], rng: np.random.Generator):
    """The front door, on an outside wall of a public room if one is long enough."""
    options = [s for i, t in enumerate(types) if t in PUBLIC for s in segments[i]
               if s.neighbour == -1 and s.length >= DOOR_CELLS + 2]
    if not options:
        return None
    seg = options[int(rng.integers(len(options)))]
    return seg, int(rng.integers(1, seg.length - DOOR_CELLS))


# -------------------------------------------------------------------------------------------------
# Asset catalogue


@dataclass(frozen=True, eq=False)
class _Catalogue:
    assets: AssetDatabase
    by_type: dict[str, list[Asset]]
    doorways: list[Asset]
    furniture: dict[str, list[tuple[str, float]]]  # room type -> [(furniture type, probability)]
    clutter: dict[str, tuple[list[str], np.ndarray]]  # room type -> (types, probabilities)
    receptacles: dict[str, dict[str, float]]  # receptacle type -> {pickupable type: p}
    pickupable: list[str]

    @lru_cache(maxsize=256)  # noqa: B019 (a catalogue lives as long as its asset database)
    def fitting(self, obj_type: str, small: bool = False) -> list[Asset]:
        """Assets of a type usable as furniture; ``small``: the smaller half (for a retry)."""
        options = [a for a in self.by_type.get(obj_type, []) if _fits(a)]
        if small and options:
            areas = np.array([a.size[0] * a.size[2] for a in options])
            options = [a for a, s in zip(options, areas, strict=True) if s <= np.median(areas)]
        return options


@lru_cache(maxsize=4)
def _catalogue(assets: AssetDatabase) -> _Catalogue:
    placement = assets.placement
    types = sorted(assets.types)
    by_type = {t: assets.assets_of_type(t) for t in types}
    furniture, clutter = {}, {}
    for room, key in ANNOTATION_KEY.items():
        freq = placement[key]
        on_floor = [t for t in types if placement["onFloor"].get(t) and (freq.get(t) or 0) > 0]
        kinematic = [t for t in on_floor if placement["isKinematic"].get(t)
                     and t not in COMPANION_ONLY + NOT_FURNITURE + REQUIRED[room]]
        # big pieces first, so they find a wall before the small ones take it
        kinematic.sort(key=lambda t: -np.median([a.size[0] * a.size[2] for a in by_type[t]]))
        furniture[room] = [(t, FREQUENCY_P[int(freq[t])]) for t in kinematic]
        loose = {t: float(freq[t]) for t in on_floor if not placement["isKinematic"].get(t)}
        if room != "Bathroom":
            loose.update({t: w for t, w in EXTRA_CLUTTER.items() if t not in loose})
        names = sorted(loose)
        weights = np.array([loose[t] for t in names])
        clutter[room] = (names, weights / weights.sum())
    pickupable = [t for t in types if by_type[t] and all(a.pickupable for a in by_type[t])]
    receptacles = {
        rtype: {t: float(v["p"]) for t, v in sorted(table.items()) if t in pickupable}
        for rtype, table in assets.receptacles().items()
    }
    doorways = [a for a in by_type.get("Doorway", []) if a.size[0] < 1.2]
    return _Catalogue(assets, by_type, doorways, furniture, clutter, receptacles, pickupable)


def _fits(asset: Asset) -> bool:
    """Asset-level filters: straight counters, free-standing sinks, no giant pieces."""
    w, h, d = asset.size
    if asset.type == "CounterTop":
        return d < 0.95 and w >= 1.2
    if asset.type == "Sink":
        return 0.6 <= h <= 1.2
    return 0.05 < w <= 3.0 and 0.05 < d <= 2.6


# -------------------------------------------------------------------------------------------------
# Furnishing, on the grid the loader will build


@dataclass
class _Part:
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


class _Furnisher:
    """Furniture, small objects and clutter, placed on a raster identical to ``HouseGrid``'s."""

    def __init__(self, plan: _Plan, catalogue: _Catalogue, config: GeneratorConfig,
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
        self.parts: list[_Part] = []
        self._areas = np.zeros(0)  # footprint area per part, for the painting order
        self.clutter: list[_Part] = []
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

    def _paint_cells(self, part: _Part, allowed: np.ndarray) -> np.ndarray:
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

    def _cover(self, part: _Part) -> tuple[int, int, int, int]:
        """(r0, r1, c0, c1): every cell the footprint overlaps, end-exclusive."""
        corners = part.corners
        (x0, z0), (x1, z1) = corners.min(0), corners.max(0)
        c0, c1 = int(np.floor(x0 / UNIT + 1e-6)) + 1, int(np.ceil(x1 / UNIT - 1e-6)) + 1
        r0, r1 = int(np.floor(z0 / UNIT + 1e-6)) + 1, int(np.ceil(z1 / UNIT - 1e-6)) + 1
        return r0, r1, c0, c1

    def _try_place(self, parts: list[_Part], room: int, front: tuple | None) -> bool:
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

    def run(self) -> dict:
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
                for p in (0.7, 0.35):
                    if self.rng.random() < p:
                        self._place_furniture(i, "CounterTop")
            area = float(np.sum(self.plan.labels == i))
            for ftype, p in self.cat.furniture[rtype]:
                if self.occupied[self.room == i].sum() > FURNITURE_SHARE * area:
                    break
                if self.rng.random() < p:
                    self._place_furniture(i, ftype)
        self._place_clutter()
        misplaced = self._place_objects()
        return self._to_json(misplaced)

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
        if asset.type == "Bed":
            table = self._choose_asset("SideTable", small=True)
            if table is not None and table.size[0] < 0.7 and table.size[2] < 0.7:
                tw, td = table.size[0], table.size[2]
                parts = [(asset, tw + 0.05 + w / 2, d / 2, 0.0)]
                if self.rng.random() < 0.8:
                    parts.append((table, tw / 2, td / 2, 0.0))
                if self.rng.random() < 0.6:
                    parts.append((table, tw + 0.1 + w + tw / 2, td / 2, 0.0))
        elif asset.type == "Desk":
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
        bad_cover = _SAT((self.room[box] != room) | self.occupied[box] | self.reserved[box]
                         | self.clear[box], origin)
        bad_front = _SAT((self.room[box] != room) | self.wall[box] | self.occupied[box], origin)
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

        def empty(sat: _SAT, depth_start: np.ndarray, size: int) -> np.ndarray:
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

    def _wall_parts(self, seg: _Segment, a: int, group, along: float, u_min: float, n_along: int,
                    room: int) -> list[_Part]:
        nx, nz = seg.normal
        yaw = float(np.degrees(np.arctan2(nx, nz))) % 360  # Unity yaw facing into the room
        line = (seg.start[1] if seg.horizontal else seg.start[0]) * UNIT
        inward = nz if seg.horizontal else nx
        offset = a * UNIT + (n_along * UNIT - along) / 2 - u_min
        parts = []
        for asset, u, v, turn in group:
            s, t = offset + u, line + inward * (GAP + v)
            center = (s, t) if seg.horizontal else (t, s)
            parts.append(_Part(asset, center, (yaw + turn) % 360, True, room, []))
        return parts

    def _place_centre(self, room: int, asset: Asset, with_chairs: bool) -> bool:
        """A table in the open middle of the room (a dining table with chairs), a walkway round."""
        w, _, d = asset.size
        local = [(asset, 0.0, 0.0, 0.0)]
        chair = self._choose_asset("Chair") if with_chairs and asset.type == "DiningTable" else None
        if chair is not None:
            cd = chair.size[2]
            for x in ([-w / 4, w / 4] if w >= 1.2 + chair.size[0] else [0.0]):
                local.append((chair, x, d / 2 + cd / 2 - 0.1, 180.0))
                local.append((chair, x, -(d / 2 + cd / 2 - 0.1), 0.0))
        turn = 90.0 * int(self.rng.integers(2))
        t = np.deg2rad(turn)

        def parts_at(r: int, c: int) -> list[_Part]:
            cx, cz = self.geo.to_world(r, c)
            cos, sin = np.cos(t), np.sin(t)
            return [_Part(a, (cx + x * cos + z * sin, cz - x * sin + z * cos),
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
        bad = _SAT((self.room[box] != room) | self.wall[box] | self.occupied[box]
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
                part = _Part(asset, (x, z), float(self.rng.integers(360)), False, i, [])
                if self._try_clutter(part, i):
                    placed += 1

    def _try_clutter(self, part: _Part, room: int) -> bool:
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

    # -- small objects --------------------------------------------------------------------------

    def _place_objects(self) -> list[str]:
        """Children of the receptacles; a share moved to unusual receptacles; unseen ones moved."""
        plan = FloorPlan(self.geo, self.room, self.wall, self.opening, self.furniture,
                         tuple(f"room|{i + 2}" for i in range(len(self.plan.types))), "generated")
        passable = plan.free & (self.obstacle < 0)
        reachable = plan.check_connected(passable)
        self.codes = plan.visibility_codes(self.obstacle, len(self.parts))
        self.viewers = np.argwhere(reachable)
        self._seen: dict[tuple[int, int], bool] = {}

        hosts = [k for k, p in enumerate(self.parts) if p.asset.type in self.cat.receptacles]
        wanted: list[tuple[int, str]] = []  # (part index, object type)
        for k in hosts:
            table = self.cat.receptacles[self.parts[k].asset.type]
            density = self.config.object_density
            picks = [t for t, p in table.items() if self.rng.random() < min(1.0, p * density)]
            w, _, d = self.parts[k].asset.size
            cap = min(self.config.max_objects_per_receptacle, max(1, int(w * d / 0.12)))
            if len(picks) > cap:
                picks = [picks[j] for j in sorted(self.rng.choice(len(picks), cap, replace=False))]
            wanted.extend((k, t) for t in picks)
        n_moved = round(self.config.misplaced_share * len(wanted))
        moved = set(self.rng.choice(len(wanted), n_moved, replace=False).tolist())
        misplaced = []
        for j, (k, otype) in enumerate(wanted):
            if j in moved:
                odd = [h for h in hosts
                       if otype not in self.cat.receptacles[self.parts[h].asset.type]]
                if odd:
                    k = odd[int(self.rng.integers(len(odd)))]
            if self._put_object(k, otype) and j in moved and k != wanted[j][0]:
                misplaced.append(self.parts[k].children[-1]["id"])
        return misplaced

    def _put_object(self, k: int, otype: str) -> bool:
        host = self.parts[k]
        options = self.cat.by_type.get(otype, [])
        if not options:
            return False
        asset = options[int(self.rng.integers(len(options)))]
        w, h, d = host.asset.size
        cells = np.argwhere(self.furniture == k)
        for _ in range(4):
            u = self.rng.uniform(-0.5, 0.5) * max(w - 0.1 - asset.size[0], 0.0)
            v = self.rng.uniform(-0.5, 0.5) * max(d - 0.1 - asset.size[2], 0.0)
            t = np.deg2rad(host.yaw)
            x = host.center[0] + u * np.cos(t) + v * np.sin(t)
            z = host.center[1] - u * np.sin(t) + v * np.cos(t)
            cell = _nearest(cells, self.geo.to_cell(x, z))
            if self._observable(cell):
                y = h * (0.55 if host.asset.type == "Fridge" else 1.0) + asset.size[1] / 2
                number = sum(len(p.children) for p in self.parts)
                host.children.append({
                    "assetId": asset.asset_id,
                    "id": f"{otype}|surface|{host.room + 2}|{number}",
                    "kinematic": False,
                    "position": _xyz(x, y, z),
                    "rotation": _xyz(0, 90.0 * int(self.rng.integers(4)), 0),
                })
                return True
        log.debug("generator: dropped a %s on %s, seen from nowhere", otype, host.asset.type)
        return False

    def _observable(self, cell: tuple[int, int]) -> bool:
        if cell not in self._seen:
            self._seen[cell] = self._sees(cell)
        return self._seen[cell]

    def _sees(self, cell: tuple[int, int]) -> bool:
        r, c = cell
        depth = CAMERA_DEPTH / UNIT
        v = self.viewers
        near = v[np.abs(v[:, 0] - r) + np.abs(v[:, 1] - c) <= 2 * depth]
        return bool(sees(self.codes, near, (r, c), depth).any())

    # -- JSON -----------------------------------------------------------------------------------

    def _to_json(self, misplaced: list[str]) -> dict:
        plan = self.plan
        rid = [f"room|{i + 2}" for i in range(len(plan.types))]
        rooms = [{
            "id": rid[i],
            "roomType": t,
            "floorPolygon": [{"x": _m(s.start[0]), "y": 0, "z": _m(s.start[1])}
                             for s in plan.segments[i]],
            "children": [],
            "ceilings": [],
        } for i, t in enumerate(plan.types)]
        empty = {seg.key() for _a, _b, kind, seg, _ in plan.connections if kind == "open"}
        walls = []
        for i, segs in enumerate(plan.segments):
            for s in segs:
                walls.append(_wall(_wall_id(str(i + 2), s), rid[i], s.start, s.end,
                                   s.key() in empty))
                if s.neighbour == -1:
                    walls.append(_wall(_wall_id("exterior", s), "exterior", s.end, s.start, False))
        doors = []
        for a, b, kind, seg, cell in plan.connections:
            if kind != "door":
                continue
            doors.append(self._door(f"door|{a + 2}|{b + 2}", rid[a], rid[b], seg,
                                    _wall_id(str(b + 2), seg), cell))
        if plan.exterior_door is not None:
            seg, cell = plan.exterior_door
            doors.append(self._door(f"door|1|{seg.room + 2}", rid[seg.room], rid[seg.room], seg,
                                    _wall_id("exterior", seg), cell))
        objects = []
        counters = [0] * len(plan.types)
        for part in self.parts + self.clutter:
            number = counters[part.room]
            counters[part.room] += 1
            obj = {
                "assetId": part.asset.asset_id,
                "id": f"{part.asset.type}|{part.room + 2}|{number}",
                "kinematic": part.kinematic,
                "position": _xyz(part.center[0], part.asset.size[1] / 2, part.center[1]),
                "rotation": _xyz(0, part.yaw, 0),
            }
            if part.children:
                obj["children"] = part.children
            objects.append(obj)
        return {
            "doors": doors,
            "metadata": {
                "agent": self._agent(),
                "roomSpecId": f"generated-{len(plan.types)}-room",
                "schema": "1.0.0",
                "generator": {"misplaced": misplaced},
            },
            "objects": objects,
            "proceduralParameters": {"ceilingMaterial": {"name": "PureWhite"},
                                     "floorColliderThickness": 1.0, "lights": []},
            "rooms": rooms,
            "walls": walls,
            "windows": [],
        }

    def _door(self, did: str, room0: str, room1: str, seg: _Segment, wall1: str,
              cell: int) -> dict:
        asset = self.cat.doorways[int(self.rng.integers(len(self.cat.doorways)))]
        width = asset.size[0]
        axis = 0 if seg.horizontal else 1
        forward = seg.end[axis] > seg.start[axis]
        first = cell if forward else seg.length - cell - DOOR_CELLS  # from wall0's first vertex
        lo = first * UNIT - (width - DOOR_CELLS * UNIT) / 2
        return {
            "assetId": asset.asset_id,
            "id": did,
            "openable": True,
            "openness": 1,
            "room0": room0,
            "room1": room1,
            "wall0": _wall_id(room0.split("|")[1], seg),
            "wall1": wall1,
            "holePolygon": [{"x": round(lo, 4), "y": 0, "z": 0},
                            {"x": round(lo + width, 4), "y": round(asset.size[1], 4), "z": 0}],
            "assetPosition": {"x": round(lo + width / 2, 4), "y": round(asset.size[1] / 2, 4),
                              "z": 0},
        }

    def _agent(self) -> dict:
        """Start in the hub room: the free cell nearest its middle, away from doors."""
        hub = self.plan.corridor if self.plan.corridor is not None else int(
            np.argmax(np.bincount(self.plan.labels[self.plan.labels >= 0].ravel())))
        cells = np.argwhere((self.room == hub) & self.floor() & ~self.reserved)
        if not len(cells):
            cells = np.argwhere(self.floor())
        middle = np.argwhere(self.room == hub).mean(0)
        r, c = cells[int(np.argmin(np.hypot(*(cells - middle).T)))]
        x, z = self.geo.to_world(r, c)
        return {"horizon": 30, "position": _xyz(x, 0.95, z),
                "rotation": _xyz(0, 90.0 * int(self.rng.integers(4)), 0), "standing": True}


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


class _SAT:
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


def _nearest(cells: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
    """The cell of ``cells`` nearest ``cell`` (itself if listed), as HouseGrid snaps an object."""
    d = (cells[:, 0] - cell[0]) ** 2 + (cells[:, 1] - cell[1]) ** 2
    k = int(np.argmin(d))
    return int(cells[k, 0]), int(cells[k, 1])


def _m(units: float) -> float:
    return round(units * UNIT, 4)


def _xyz(x: float, y: float, z: float) -> dict:
    return {"x": round(float(x), 4), "y": round(float(y), 4), "z": round(float(z), 4)}


def _wall_id(owner: str, seg: _Segment) -> str:
    (x0, z0), (x1, z1) = seg.key()
    return f"wall|{owner}|{x0 * UNIT:.2f}|{z0 * UNIT:.2f}|{x1 * UNIT:.2f}|{z1 * UNIT:.2f}"


def _wall(wid: str, room: str, start, end, empty: bool) -> dict:
    (x0, z0), (x1, z1) = start, end
    wall: dict[str, Any] = {
        "id": wid,
        "roomId": room,
        "polygon": [{"x": _m(x0), "y": 0, "z": _m(z0)}, {"x": _m(x1), "y": 0, "z": _m(z1)},
                    {"x": _m(x0), "y": WALL_HEIGHT, "z": _m(z0)},
                    {"x": _m(x1), "y": WALL_HEIGHT, "z": _m(z1)}],
        "material": {"name": "PureWhite"},
    }
    if empty:
        wall["empty"] = True
    return wall


__all__ = ["DEFAULT_SEED", "GeneratorConfig", "generate_house", "generated_house"]
