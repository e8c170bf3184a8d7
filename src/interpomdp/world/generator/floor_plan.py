"""Pass 1, the floor plan on the 0.25 m lattice: room types and areas, a treemap of the public
block beside a treemap or corridor wing of the private one, L-shaped corners, the 8 symmetries,
traced walls, and doors and open walls along a spanning tree of the room adjacency."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interpomdp.errors import HouseError
from interpomdp.world.generator.config import UNIT, GeneratorConfig

PUBLIC = ("Kitchen", "LivingRoom")
# House and room sizes as ProcTHOR draws them (allenai/procthor, generation/interior_boundaries.py,
# room_specs.py, utils/types.py SamplingVars): a grid of cells about 3 sqrt(n) on each side (ProcTHOR's
# one spec with explicit dimensions, 8 rooms, is 13-16 x 5-8 cells), a few corner cuts, each cell
# 1.6-2.2 m square; the area is shared by ratios in a public block (kitchen 3, the first living
# room 3, others 2) and a private one (bedroom 2, bathroom 1), each about half the house.
CELLS_PER_SQRT_ROOM = 3
EIGHT_ROOM_CELLS = ((13, 16), (5, 8))  # inclusive ranges of x and z cells
CELL_SCALE_M = (1.6, 2.2)
MAX_CUT_CELLS = 6  # area of one corner cut, in cells
RATIO = {"Kitchen": 3.0, "LivingRoom": 2.0, "Bedroom": 2.0, "Bathroom": 1.0}
FIRST_LIVING_RATIO = 3.0
PUBLIC_SHARE = (0.4, 0.6)  # uniform
ROOM_JITTER = (0.8, 1.25)  # each room's ratio times this, uniform (ProcTHOR's growth is uneven)
MIN_SIDE = {"Kitchen": 9, "LivingRoom": 9, "Bedroom": 10, "Bathroom": 6}  # lattice units
MAX_ASPECT = 3.2
DOOR_CELLS = 4  # a door hole spans 4 cells (1.0-1.08 m assets)
OPEN_CELLS = 4  # the shortest open wall between two public rooms (a corridor's end)


@dataclass
class Segment:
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
class Plan:
    types: list[str]
    corridor: int | None
    labels: np.ndarray  # (rows, cols) room index per lattice cell, -1 outside; rows run along +z
    segments: list[list[Segment]]  # per room, counter-clockwise
    # (a, b, "door" | "open", the shared segment as seen from a, first door cell along it)
    connections: list[tuple[int, int, str, Segment, int]]
    exterior_door: tuple[Segment, int] | None


def floor_plan(rng: np.random.Generator, config: GeneratorConfig) -> Plan:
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
        return Plan(types, 0 if corridor else None, labels, segments, links,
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
    area = _room_areas(types, corridor, rng)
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


def house_area(n: int, rng: np.random.Generator) -> float:
    """A house's floor area in m² for ``n`` rooms, drawn as ProcTHOR draws its interior boundary."""
    if n == 8:
        (x0, x1), (z0, z1) = EIGHT_ROOM_CELLS
        x, z = int(rng.integers(x0, x1 + 1)), int(rng.integers(z0, z1 + 1))
    else:
        centre = np.sqrt(n) * CELLS_PER_SQRT_ROOM
        lo = int(max(2, centre - CELLS_PER_SQRT_ROOM // 2))
        x, z = (int(v) for v in rng.integers(lo, int(centre + CELLS_PER_SQRT_ROOM // 2) + 1, 2))
    inside = np.ones((z, x), bool)
    for _ in range(round(rng.beta(0.5 * n, 6) * 10)):  # corner cuts
        cx = int(rng.integers(1, max(2, min(x - 1, MAX_CUT_CELLS // 2))))
        cz = int(rng.integers(1, max(1, min(MAX_CUT_CELLS // cx, z - 1)) + 1))
        rows = slice(0, cz) if rng.random() < 0.5 else slice(z - cz, z)
        cols = slice(0, cx) if rng.random() < 0.5 else slice(x - cx, x)
        inside[rows, cols] = False
    return float(inside.sum() * rng.uniform(*CELL_SCALE_M) ** 2)


def _room_areas(types: list[str], corridor: int | None, rng: np.random.Generator) -> list[float]:
    """Each room's area in lattice cells (the corridor's is set by the wing instead)."""
    ratio = np.array([RATIO[t] for t in types]) * rng.uniform(*ROOM_JITTER, len(types))
    living = [i for i, t in enumerate(types) if t == "LivingRoom" and i != corridor]
    if living:
        ratio[living[0]] *= FIRST_LIVING_RATIO / RATIO["LivingRoom"]
    public = np.array([t in PUBLIC and i != corridor for i, t in enumerate(types)])
    private = np.array([t not in PUBLIC for t in types])
    total = house_area(len(types), rng) / UNIT**2
    share = rng.uniform(*PUBLIC_SHARE) if public.any() and private.any() else float(public.any())
    area = np.zeros(len(types))
    for mask, part in ((public, share), (private, 1.0 - share)):
        if mask.any():
            area[mask] = total * part * ratio[mask] / ratio[mask].sum()
    return area.tolist()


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
    depth = np.sqrt(np.mean([area[i] for i in private])) * rng.uniform(0.85, 1.15)
    length = max(MIN_SIDE["Bedroom"], round(sum(totals) / (2 * depth)))
    corridor_w = int(rng.integers(5, 7))
    depths = [int(np.clip(round(t / length), 10, 2 * depth)) if t else 0 for t in totals]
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


def _trace(labels: np.ndarray, room: int) -> list[Segment]:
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
    segments: list[Segment] = []
    for p0, p1, direction, neighbour in loop:
        last = segments[-1] if segments else None
        if last is not None and last.neighbour == neighbour and last.direction == direction:
            last.end = p1
        else:
            segments.append(Segment(room, p0, p1, neighbour))
    return segments


def _connect(types: list[str], corridor: int | None, segments: list[list[Segment]],
             rng: np.random.Generator, config: GeneratorConfig):
    """Doors and open walls: a spanning tree of the room adjacency (bathrooms as leaves), loops."""
    n = len(types)
    shared: dict[tuple[int, int], Segment] = {}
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


def _exterior_door(types: list[str], segments: list[list[Segment]], rng: np.random.Generator):
    """The front door, on an outside wall of a public room if one is long enough."""
    options = [s for i, t in enumerate(types) if t in PUBLIC for s in segments[i]
               if s.neighbour == -1 and s.length >= DOOR_CELLS + 2]
    if not options:
        return None
    seg = options[int(rng.integers(len(options)))]
    return seg, int(rng.integers(1, seg.length - DOOR_CELLS))
