"""Vantage points: where to stand, and which way to face, to look at a search location: the one rule
every method uses.

A location's viewpoints are the cells from which the camera sees some of its unseen part in some
direction (on the agent's map: walls, furniture and the obstacles found so far occlude; a viewpoint
stands on a cell of the static map, and one with clutter found on it is not a vantage point), each
with the share of that part it sees. Its *vantage pose* from where the robot stands is checked with
the camera's fan (``fan_views``, default :data:`FAN_VIEWS`): of the ``fan_views`` viewpoints that see
the most per step of the way, ``share / (1 + steps / TRAVEL_SCALE)``, and of the three headings
nearest to facing the location from each, the poses whose fan (occluded by the agent's map) really
sees some of it are the location's *poses* (:meth:`VantagePoints.poses`), each with the share its fan
takes in; the vantage pose is the one whose fan sees the most per step of the way. With
``fan_views=0``, or where no such fan sees any of it, the vantage pose is the best viewpoint by its
all-round share, facing what is left of the location.

The viewpoints of a location are recomputed when more of it has been seen and when an obstacle turns
up within the camera's depth of it (it may hide the location from some cells); a pose's fan is
recast when an obstacle turns up on a cell its rays run over. A look that clutter blocked
then leads to another vantage pose rather than the same blocked one.

What the known map alone decides, a whole location's viewpoints with no obstacle found near it and
a pose's fan with none on its rays' cells, is the same in every mission in a house: it is
kept per known map (:class:`HouseViews`, a few houses per process) and shared by every mission and
method there, so each trial starts with the looks the earlier ones already cast.
"""

from __future__ import annotations

from typing import ClassVar, NamedTuple

import numba
import numpy as np

from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.maps.per_house import PerHouse, digest
from interpomdp.maps.semantic import SemanticMap
from interpomdp.maps.viewpoints import facing, seers, view_targets, viewpoints
from interpomdp.world.visibility import FanSensor

MAX_VIEW_TARGETS = 24  # cells of a location sampled to find its viewpoints
TRAVEL_SCALE = 10.0  # steps of travel that halve a viewpoint's worth
FAN_VIEWS = 6  # a location's best viewpoints whose poses are checked with the camera's fan


class Vantage(NamedTuple):
    """A pose to look at a location from."""

    cell: int  # flat cell
    heading: int
    share: float  # of the location's unseen part, what a look from the pose takes in
    steps: float  # path length from the robot to the cell


class HouseViews:
    """The views a house's known map alone decides, shared by the missions in it: per location,
    its viewpoints (mask, share) while none of it has been seen and no obstacle is known near it;
    per pose, the flat cells its fan sees while no obstacle is known on the cells its rays run over;
    per cell, the cells it is seen from (within the camera's depth) while no obstacle is known
    within the camera's depth of it; per location and viewpoint, the headings whose fan sees some of
    it while none of it is seen and no obstacle is known near it. Arrays are read-only."""

    kept: ClassVar[PerHouse[HouseViews]] = PerHouse()

    def __init__(self) -> None:
        self.views: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.fans: dict[tuple[int, int, int], np.ndarray] = {}
        self.seers: dict[int, np.ndarray] = {}  # flat cell -> flat cells that see it
        # location -> viewpoint -> [(heading, fan share)] near facing it, while none of it is seen
        self.looks: dict[int, dict[int, list[tuple[int, float]]]] = {}

    @classmethod
    def of(cls, sem: SemanticMap, occ: OccupancyMap, fan: FanSensor) -> HouseViews:
        """The shared views of the known map ``sem`` and ``occ`` were made from, seen by ``fan``."""
        known = occ.known
        key = digest(fan.fov_deg, fan.depth, MAX_VIEW_TARGETS, known.plan.visibility_codes(),
                     occ.static_blocked, *(np.asarray(loc.cells, np.int64) for loc in sem.locations))
        return cls.kept.get(key, cls)


def _read_only(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


class VantagePoints:
    """Viewpoints and vantage poses of the locations of a :class:`SemanticMap`.

    A location's viewpoints are cached until more of it has been seen, an obstacle is found near it
    (:meth:`near_obstacles`), or :meth:`forget`; a pose's fan until an obstacle is found on a cell
    its rays run over (the camera's fan reads the map nowhere else).

    Args:
        fan_views: how many of a location's best viewpoints (by all-round share per step of the way)
            to check with the camera's fan; 0: the best viewpoint, facing the location, unchecked.
    """

    def __init__(self, sem: SemanticMap, occ: OccupancyMap, fan_views: int = FAN_VIEWS):
        if fan_views < 0:
            raise ValueError(f"fan_views={fan_views} is negative")
        self.sem = sem
        self.occ = occ
        self.fan_views = fan_views
        known = occ.known
        self.fan = FanSensor.make(known.sensor.fov_deg, known.depth_cells)
        self._depth = int(np.ceil(known.depth_cells))
        # per heading, the offsets of every cell a fan's rays may run over
        self._ray_cells = [np.unique(self.fan.offsets[h][self.fan.within[h]], axis=0) for h in range(8)]
        self._cache: dict[int, tuple[tuple[float, int], np.ndarray, np.ndarray]] = {}
        self._windows: dict[tuple[int, int], tuple[slice, slice]] = {}
        # pose -> (map version it was checked at, obstacles on its rays' cells, flat cells seen)
        self._fans: dict[tuple[int, int, int], tuple[int, int, np.ndarray]] = {}
        # location -> (key, viewpoint -> [(heading, fan share)] near facing it)
        self._looks: dict[int, tuple[tuple[float, int], dict[int, list[tuple[int, float]]]]] = {}
        # location -> (viewpoint mask, map version, flat cells free to stand on, their shares)
        self._standing: dict[int, tuple[np.ndarray, int, np.ndarray, np.ndarray]] = {}
        self._house = HouseViews.of(sem, occ, self.fan)

    def near_obstacles(self, loc: int) -> int:
        """How many obstacles the agent knows within the camera's depth of ``loc`` (of its bounding
        box): only those can change what is seen of it, and from where."""
        return self._near(loc, self._depth)

    def _near(self, loc: int, margin: int) -> int:
        """Obstacles known within ``margin`` cells of the bounding box of ``loc``."""
        window = self._windows.get((loc, margin))
        if window is None:
            cells = self.sem.locations[loc].cells
            lo = np.maximum(cells.min(0) - margin, 0)
            hi = cells.max(0) + margin + 1
            window = self._windows[loc, margin] = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
        return int(np.count_nonzero(self.occ.obstacle[window]))

    def views(self, loc: int) -> tuple[np.ndarray, np.ndarray]:
        """(mask, share): where the unseen part of ``loc`` can be seen from, and the share of it
        each cell sees (of at most ``MAX_VIEW_TARGETS`` sampled cells)."""
        key = (float(self.sem.unseen[loc]), self.near_obstacles(loc))
        cached = self._cache.get(loc)
        if cached is None or cached[0] != key:
            static = key == (float(self.sem.size[loc]), 0)  # as the known map alone has it
            shared = self._house.views.get(loc) if static else None
            if shared is None:
                cells = self.sem.unseen_cells(loc)
                if key[1] == 0:  # no obstacle near: each cell is seen from where the known map says
                    coverage = self._static_coverage(view_targets(cells, MAX_VIEW_TARGETS))
                    mask = coverage > 0
                else:
                    mask, coverage = viewpoints(self.occ.visibility_codes(), cells,
                                                ~self.occ.static_blocked, self.occ.known.depth_cells,
                                                max_targets=MAX_VIEW_TARGETS)
                shared = (mask, coverage / min(len(cells), MAX_VIEW_TARGETS))
                if static:
                    _read_only(*shared)
                    self._house.views[loc] = shared
            cached = self._cache[loc] = (key, *shared)
        return cached[1], cached[2]

    def _static_coverage(self, targets: np.ndarray) -> np.ndarray:
        """:func:`viewpoints`' coverage of ``targets`` where no obstacle is known within the camera's
        depth of them, from each target cell's viewers on the known map (shared per house)."""
        shape = self.occ.known.shape
        flat = (targets[:, 0] * shape[1] + targets[:, 1]).tolist()
        missing = [i for i, t in enumerate(flat) if t not in self._house.seers]
        if missing:
            found = seers(self.occ.visibility_codes(), targets[missing], ~self.occ.static_blocked,
                          self.occ.known.depth_cells)
            for i, cells in zip(missing, found, strict=True):
                _read_only(cells)
                self._house.seers[flat[i]] = cells
        every = [self._house.seers[t] for t in flat]
        size = shape[0] * shape[1]
        counts = np.bincount(np.concatenate(every), minlength=size) if every else np.zeros(size, int)
        return counts.reshape(shape)

    def seen_from(self, row: int, col: int, heading: int) -> np.ndarray:
        """Flat cells (sorted) a Sense from the pose would see on the agent's map, the obstacles
        found so far occluding; recast only when an obstacle turns up on a cell its rays run over."""
        key = (row, col, heading)
        cached = self._fans.get(key)
        version = self.occ.version
        if cached is not None and cached[0] == version:
            return cached[2]
        near = _obstacles_at(self.occ.obstacle, row, col, self._ray_cells[heading])
        if cached is None or cached[1] != near:
            cells = self._house.fans.get(key) if near == 0 else None
            if cells is None:
                cells = self.fan.visible_cells(self.occ.visibility_codes(), row, col, heading)
                if near == 0:
                    _read_only(cells)
                    self._house.fans[key] = cells
        else:
            cells = cached[2]
        self._fans[key] = (version, near, cells)
        return cells

    def fan_share(self, loc: int, row: int, col: int, heading: int) -> float:
        """The share of what is left of ``loc`` a Sense from the pose would see."""
        return self.fan_shares(loc, [(row, col, heading)])[0]

    def fan_shares(self, loc: int, poses: list[tuple[int, int, int]]) -> list[float]:
        """:meth:`fan_share` of each (row, col, heading) pose, their fans counted in one pass."""
        left = float(self.sem.unseen[loc])
        counts = self.location_counts(poses, unseen_only=left > 0)
        whole = left if left > 0 else self.sem.size[loc]
        return [float(n) / whole for n in counts[:, loc].tolist()]

    def location_counts(self, poses: list[tuple[int, int, int]], unseen_only: bool = True
                        ) -> np.ndarray:
        """(poses, locations): how many cells of each location a Sense from each pose (row, col,
        heading) would see (:meth:`seen_from`); ``unseen_only``: of the cells not seen yet."""
        fans, version = self._fans, self.occ.version
        seen = []
        for p in poses:  # seen_from, its cache read here first: a shortlist counts hundreds of poses
            cached = fans.get(p)
            seen.append(cached[2] if cached is not None and cached[0] == version else self.seen_from(*p))
        offsets = np.zeros(len(seen) + 1, np.int64)
        np.cumsum([len(c) for c in seen], out=offsets[1:])
        cells = np.concatenate(seen) if seen else np.zeros(0, np.int64)
        return _location_counts(cells, offsets, self.sem.cell_location.reshape(-1),
                                self.sem.seen.reshape(-1), unseen_only, len(self.sem))

    def standing(self, loc: int) -> np.ndarray:
        """The viewpoints of ``loc`` free to stand on (no obstacle found there)."""
        return self.views(loc)[0] & ~self.occ.blocked

    def _standing_cells(self, loc: int) -> tuple[np.ndarray, np.ndarray]:
        """The flat cells of :meth:`standing` and their all-round shares; cached while the
        viewpoints and the map stay the same."""
        mask, share = self.views(loc)
        entry = self._standing.get(loc)
        if entry is None or entry[0] is not mask or entry[1] != self.occ.version:
            vp = np.flatnonzero((mask & ~self.occ.blocked).reshape(-1))
            entry = self._standing[loc] = (mask, self.occ.version, vp, share.reshape(-1)[vp])
        return entry[2], entry[3]

    def _ranked(self, loc: int, from_robot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reachable viewpoints of ``loc`` (flat), best all-round share per step first, and
        their shares."""
        vp, flat_share = self._standing_cells(loc)
        reach = np.isfinite(from_robot[vp])
        vp, flat_share = vp[reach], flat_share[reach]
        order = np.argsort(-flat_share / (1.0 + from_robot[vp] / TRAVEL_SCALE), kind="stable")
        return vp[order], flat_share[order]

    def nearest(self, loc: int, from_robot: np.ndarray) -> float:
        """Path length to the nearest reachable viewpoint of ``loc`` (inf when none): no look at it
        costs fewer steps."""
        vp = self._standing_cells(loc)[0]
        return float(from_robot[vp].min()) if vp.size else float("inf")

    def poses(self, loc: int, from_robot: np.ndarray) -> list[Vantage]:
        """The fan-checked poses of ``loc``: of its ``fan_views`` best viewpoints (further ones, up
        to ``4 fan_views``, while no fan sees any of it) and the three headings nearest to facing it
        from each, those whose fan sees some of it, in that order. Empty with ``fan_views=0``."""
        n = self.fan_views
        if not n:
            return []
        vp, _ = self._ranked(loc, from_robot)
        looks = self._looks_at(loc)
        cells = vp[:4 * n].tolist()
        left = None  # what is left of it, taken once for all its viewpoints
        first = [c for c in cells[:n] if c not in looks]  # always checked: their fans in one pass
        if first:
            left = self.sem.unseen_cells(loc)
            looks.update(zip(first, self._fans_at(loc, first, left), strict=True))
        out: list[Vantage] = []
        for i, c in enumerate(cells):
            if i >= n and out:  # past the n best, only until a fan sees some of it
                break
            found = looks.get(c)
            if found is None:
                if left is None:
                    left = self.sem.unseen_cells(loc)
                found = looks[c] = self._fans_at(loc, [c], left)[0]
            out += [Vantage(c, h, share, float(from_robot[c])) for h, share in found]
        return out

    def _looks_at(self, loc: int) -> dict[int, list[tuple[int, float]]]:
        """Viewpoint -> :meth:`_fans_at` of ``loc`` so far; kept, like :meth:`views`, until more of
        it is seen or an obstacle turns up near it (within the camera's depth and the two cells a
        fan's ray may stray), and shared per house while none of it is seen and none is near."""
        key = (float(self.sem.unseen[loc]), self._near(loc, self._depth + 2))
        entry = self._looks.get(loc)
        if entry is None or entry[0] != key:
            if key == (float(self.sem.size[loc]), 0):
                looks = self._house.looks.setdefault(loc, {})
            else:
                looks = {}
            entry = self._looks[loc] = (key, looks)
        return entry[1]

    def _fans_at(self, loc: int, cells: list[int], left: np.ndarray) -> list[list[tuple[int, float]]]:
        """Per viewpoint of ``cells``: (heading, fan share) of the three headings nearest to facing
        ``loc`` (its unseen cells ``left``) from it whose fan sees some of it; every fan counted in
        one pass (:meth:`fan_shares`)."""
        cols = self.occ.known.shape[1]
        poses = []
        for cell in cells:
            r, c = divmod(cell, cols)
            h0 = facing((r, c), left)
            poses += [(r, c, h0), (r, c, (h0 + 1) % 8), (r, c, (h0 - 1) % 8)]
        shares = self.fan_shares(loc, poses)
        return [[(h, share) for (_, _, h), share in zip(poses[i:i + 3], shares[i:i + 3], strict=True)
                 if share > 0] for i in range(0, len(poses), 3)]

    def best(self, loc: int, from_robot: np.ndarray) -> Vantage | None:
        """The vantage pose of ``loc`` given the path length from the robot to every cell (flat):
        of its fan-checked :meth:`poses`, the one whose fan sees the most of it per step of the
        way; without any, its best viewpoint by all-round share per step, facing it. None when no
        viewpoint can be reached."""
        poses = self.poses(loc, from_robot)
        if poses:
            worth = [v.share / (1.0 + v.steps / TRAVEL_SCALE) for v in poses]
            return poses[int(np.argmax(worth))]
        vp, share = self._ranked(loc, from_robot)
        if not vp.size:
            return None
        cell = int(vp[0])
        heading = facing(divmod(cell, self.occ.known.shape[1]), self.sem.unseen_cells(loc))
        return Vantage(cell, heading, float(min(share[0], 1.0)), float(from_robot[cell]))

    def goal(self, vantage: Vantage) -> np.ndarray:
        """(rows, cols, 8) the vantage pose alone."""
        shape = self.sem.known.shape
        goal = np.zeros((*shape, 8), bool)
        r, c = divmod(int(vantage.cell), shape[1])
        goal[r, c, vantage.heading] = True
        return goal

    def forget(self, loc: int) -> None:
        self._cache.pop(loc, None)
        self._standing.pop(loc, None)
        self._looks.pop(loc, None)


@numba.njit(cache=True)
def _location_counts(cells, offsets, cell_location, seen, unseen_only, n_locations):
    """(poses, locations) counts of the cells ``cells[offsets[p]:offsets[p + 1]]`` of pose ``p``
    in each location (those not ``seen`` only, with ``unseen_only``)."""
    out = np.zeros((len(offsets) - 1, n_locations), np.int64)
    for p in range(len(offsets) - 1):
        for i in range(offsets[p], offsets[p + 1]):
            c = cells[i]
            loc = cell_location[c]
            if loc >= 0 and not (unseen_only and seen[c]):
                out[p, loc] += 1
    return out


@numba.njit(cache=True)
def _obstacles_at(obstacle, row, col, offsets):
    """How many cells of ``obstacle`` are set at (row, col) + each of ``offsets`` (within the map)."""
    rows, cols = obstacle.shape
    n = 0
    for i in range(len(offsets)):
        r, c = row + offsets[i, 0], col + offsets[i, 1]
        if 0 <= r < rows and 0 <= c < cols and obstacle[r, c]:
            n += 1
    return n
