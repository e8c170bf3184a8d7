"""One Inter-POMDP mission: the maps and beliefs it updates, and the caches both levels read: the
navigation graph under the obstacle belief, each location's viewpoints and view shares, the Navigate
shortlist and the expected obstacles ahead of each pose."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from interpomdp.agents.inter_pomdp.beliefs import ObstacleBelief, TargetBeliefs
from interpomdp.agents.inter_pomdp.low_level import COLLISION, risk_ahead
from interpomdp.maps.navigation import NavGraph
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.maps.semantic import SemanticMap
from interpomdp.maps.vantage import TRAVEL_SCALE, VantagePoints
from interpomdp.maps.viewpoints import facing
from interpomdp.robot import Pose, Robot
from interpomdp.world.visibility import FanSensor


@dataclass
class Mission:
    robot: Robot
    occ: OccupancyMap
    sem: SemanticMap
    beliefs: TargetBeliefs
    obstacles: ObstacleBelief
    rng: np.random.Generator
    targets: tuple[str, ...]
    landmark_types: list[str] = field(default_factory=list)
    landmarks_used: int = 0  # landmarks of the semantic map already folded into b'
    searched: set[int] = field(default_factory=set)  # flat cells a Search was made from
    vantage: VantagePoints = field(init=False)
    fan: FanSensor = field(init=False)  # the camera, to predict what a Sense from a pose will see
    # per location, the vantage pose the fan chose (``vantage_views``): (cell, heading, its share)
    view_pose: dict[int, tuple[int, int, float]] = field(default_factory=dict)
    _fan_cache: dict = field(default_factory=dict)
    _fan_version: int = -1
    graph: NavGraph | None = None
    graph_key: tuple = ()
    risk: np.ndarray | None = None  # expected obstacles ahead of each pose
    risk_key: tuple | None = None
    moves: int = 0  # motion primitives a Navigate has executed so far
    sensed_at: Pose | None = None  # the pose of the last Sense (a second one there sees nothing new)

    def __post_init__(self) -> None:
        self.vantage = VantagePoints(self.sem, self.occ)
        known = self.robot.known
        self.fan = FanSensor.make(known.sensor.fov_deg, known.depth_cells)

    @property
    def here(self) -> int:
        """The robot's flat cell."""
        return self.robot.pose.row * self.robot.known.shape[1] + self.robot.pose.col

    def missing(self) -> list[int]:
        """Indices of the targets not found yet."""
        return [i for i, t in enumerate(self.targets) if t not in self.robot.found]

    def seen_from(self, pose: Pose) -> np.ndarray:
        """Flat cells a Sense from ``pose`` would see on the known map (the obstacles found so far
        occluding), cached until the map changes."""
        if self._fan_version != self.occ.version:
            self._fan_cache, self._fan_version = {}, self.occ.version
        key = (pose.row, pose.col, pose.heading)
        if key not in self._fan_cache:
            self._fan_cache[key] = self.fan.visible_cells(self.occ.visibility_codes(), *key)
        return self._fan_cache[key]

    def view_mass(self, pose: Pose, missing: list[int], p_detect: float = 0.95,
                  refined: np.ndarray | None = None) -> float:
        """The expected number of missing targets a Sense from ``pose`` would detect: per location,
        the share of its unseen cells the camera's fan would take in times its refined belief b'
        (``refined``: b' of the missing targets, if already at hand), summed over the missing
        targets."""
        if not missing:
            return 0.0
        seen = self.seen_from(pose)
        seen = seen[~self.sem.seen.reshape(-1)[seen]]
        loc = self.sem.cell_location.reshape(-1)[seen]
        newly = np.bincount(loc[loc >= 0], minlength=len(self.sem))
        share = np.divide(newly, self.sem.unseen, out=np.zeros(len(self.sem)),
                          where=self.sem.unseen > 0)
        if refined is None:
            refined = self.beliefs.refined()[missing]
        return p_detect * float((refined @ np.minimum(share, 1.0)).sum())

    def nav_graph(self) -> NavGraph:
        """The pose graph of the known map, each unknown cell weighted by its expected collisions."""
        key = (self.occ.version, self.obstacles.version)
        if self.graph is None or key != self.graph_key:
            extra = COLLISION * np.where(self.occ.unknown, self.obstacles.probability(), 0.0)
            self.graph = NavGraph(self.occ.blocked, extra)
            self.graph_key = key
        return self.graph

    def risk_ahead(self) -> np.ndarray:
        """(rows, cols, 8): expected obstacles on the camera's depth straight ahead of each pose."""
        if self.risk_key != self.graph_key:
            p = np.where(self.occ.unknown, self.obstacles.probability(), 0.0)
            self.risk = risk_ahead(p, self.occ.blocked, int(self.robot.known.depth_cells))
            self.risk_key = self.graph_key
        return self.risk

    def viewpoints(self, loc: int, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mask, share): where the unseen part of a location can be seen from, and what share of it
        each cell sees (:class:`~interpomdp.maps.vantage.VantagePoints`, which reads the codes from
        the occupancy map: ``codes`` are those)."""
        return self.vantage.views(loc)

    def viewpoint_mask(self, loc: int, codes: np.ndarray) -> np.ndarray:
        """The free cells a location's unseen part can be seen from."""
        return self.viewpoints(loc, codes)[0] & ~self.occ.blocked

    def view_share(self, loc: int, cell: int, codes: np.ndarray) -> float:
        """The share of a location one look from its viewpoint ``cell`` takes in (at most the fan;
        the fan's own count where the vantage pose was chosen with it)."""
        chosen = self.view_pose.get(loc)
        if chosen is not None and chosen[0] == cell:
            return chosen[2]
        return min(1.0, float(self.viewpoints(loc, codes)[1].reshape(-1)[cell]))

    def heading_at(self, loc: int, cell: int) -> int:
        """The heading to look at ``loc`` from its vantage ``cell``: the fan's choice, else facing
        what is left of it."""
        chosen = self.view_pose.get(loc)
        if chosen is not None and chosen[0] == cell:
            return chosen[1]
        return facing(divmod(int(cell), self.robot.known.shape[1]), self.sem.unseen_cells(loc))

    def shortlist(self, mass: np.ndarray, from_robot: np.ndarray, codes: np.ndarray,
                  k: int, rooms: int | None = None, by_view: int = 0
                  ) -> tuple[list[int], list[int]]:
        """The Navigate branching: half the ``k`` most likely locations under b', half the most likely
        per step of the way, each with its vantage point: the reachable viewpoint that sees the most of
        what is left of it per step of the way (the low level then drives to that very cell, so the
        cost the high level plans with is the cost it pays).

        ``rooms``: the room level; the shortlist comes from the ``rooms`` rooms of most b' per step
        of the way to them (their nearest floor cell), or from the whole house when nothing there can
        be looked at.

        ``by_view``: of a location's that many best viewpoints by its own share, the vantage point is
        the one whose look (facing the location) is expected to detect the most missing targets
        anywhere in its view per step of the way (:meth:`view_mass`): a look that takes in a
        neighbour too is worth more. 0: by the location's own share alone.
        """
        if rooms is not None:
            focused = self._shortlist(mass * self.room_focus(mass, from_robot, rooms), from_robot,
                                      codes, k, by_view)
            if focused[0]:
                return focused
        return self._shortlist(mass, from_robot, codes, k, by_view)

    def _best_view(self, loc: int, from_robot: np.ndarray, n: int, missing: list[int],
                   refined: np.ndarray) -> tuple[int, float, float] | None:
        """Of the ``n`` best viewpoints of ``loc`` by its share per step of the way (up to ``4 n``
        while no fan sees any of it), and of the three headings nearest to facing it, the pose whose
        fan takes in some of ``loc`` and the most of the missing targets' belief anywhere in view
        per step of the way (:meth:`view_mass`). ``(cell, the fan's share of loc, steps)``; None
        when no such fan sees any of it."""
        mask, share = self.vantage.views(loc)
        vp = np.flatnonzero((mask & ~self.occ.blocked).reshape(-1))
        vp = vp[np.isfinite(from_robot[vp])]
        travel = 1.0 + from_robot[vp] / TRAVEL_SCALE
        vp = vp[np.argsort(-share.reshape(-1)[vp] / travel, kind="stable")[:4 * n]]
        cols = self.robot.known.shape[1]
        unseen = self.sem.unseen_cells(loc)
        flat = unseen[:, 0] * cols + unseen[:, 1]
        best, best_worth = None, 0.0
        for i, c in enumerate(vp):
            if i >= n and best is not None:  # past the n best, only until a fan sees some of it
                break
            cell = divmod(int(c), cols)
            h0 = facing(cell, unseen)
            for h in (h0, (h0 + 1) % 8, (h0 - 1) % 8):
                pose = Pose(*cell, h)
                own = float(np.isin(flat, self.seen_from(pose)).mean())
                if own <= 0:
                    continue
                worth = self.view_mass(pose, missing, refined=refined) / (
                    1.0 + from_robot[c] / TRAVEL_SCALE)
                if best is None or worth > best_worth:
                    best, best_worth = (int(c), h, own), worth
        if best is None:
            self.view_pose.pop(loc, None)
            return None
        self.view_pose[loc] = best
        return best[0], best[2], float(from_robot[best[0]])

    def room_focus(self, mass: np.ndarray, from_robot: np.ndarray, rooms: int) -> np.ndarray:
        """Per location: whether it lies in one of the ``rooms`` rooms of most mass per step of the
        way (or in no room)."""
        plan = self.robot.known.plan
        n_rooms = len(self.robot.known.rooms)
        room_of = np.array([loc.room for loc in self.sem.locations])
        inside = room_of >= 0
        room_mass = np.bincount(room_of[inside], mass[inside], minlength=n_rooms)
        to_room = ndimage.minimum(from_robot.reshape(plan.shape), labels=plan.room + 1,
                                  index=np.arange(1, n_rooms + 1))
        rate = room_mass / (1.0 + np.asarray(to_room) / 10.0)
        best = np.argsort(-rate, kind="stable")[:rooms]
        return np.isin(room_of, best[rate[best] > 0]) | ~inside

    def _shortlist(self, mass: np.ndarray, from_robot: np.ndarray, codes: np.ndarray,
                   k: int, by_view: int = 0) -> tuple[list[int], list[int]]:
        reach: dict[int, tuple[int, float]] = {}
        missing = self.missing()
        refined = self.beliefs.refined()[missing] if by_view else None
        for loc in np.argsort(-mass, kind="stable")[: 4 * k]:
            if mass[loc] <= 1e-9:
                break
            best = self.vantage.best(int(loc), from_robot)  # the rule every method uses
            if best is not None and by_view:
                best = self._best_view(int(loc), from_robot, by_view, missing, refined) or best
            if best is not None:
                reach[int(loc)] = (best[0], best[2])
        by_mass = sorted(reach, key=lambda loc: -mass[loc])
        by_rate = sorted(reach, key=lambda loc: -mass[loc] / (1.0 + reach[loc][1] / 10.0))
        chosen: list[int] = []
        for loc in [*by_mass[: k // 2], *by_rate, *by_mass]:
            if len(chosen) == k:
                break
            if loc not in chosen:
                chosen.append(loc)
        return chosen, [reach[loc][0] for loc in chosen]

