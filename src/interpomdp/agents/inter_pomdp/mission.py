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
from interpomdp.maps.vantage import FAN_VIEWS, TRAVEL_SCALE, Vantage, VantagePoints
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
    fan_views: int = FAN_VIEWS  # ``vantage_views``: viewpoints whose poses are checked with the fan
    collision_cost: float = 2 * COLLISION  # steps an expected collision costs on a route (as the option)
    vantage: VantagePoints = field(init=False)
    # per location, the vantage pose of the last shortlist
    view_pose: dict[int, Vantage] = field(default_factory=dict)
    graph: NavGraph | None = None
    graph_key: tuple = ()
    p_unknown: np.ndarray | None = None  # P(obstacle) of each unknown cell the graph was made with
    risk: np.ndarray | None = None  # expected obstacles ahead of each pose
    risk_key: tuple | None = None
    moves: int = 0  # motion primitives a Navigate has executed so far
    sensed_at: Pose | None = None  # the pose of the last Sense (a second one there sees nothing new)

    def __post_init__(self) -> None:
        self.vantage = VantagePoints(self.sem, self.occ, self.fan_views)

    @property
    def fan(self) -> FanSensor:
        """The camera, to predict what a Sense from a pose will see."""
        return self.vantage.fan

    @property
    def here(self) -> int:
        """The robot's flat cell."""
        return self.robot.pose.row * self.robot.known.shape[1] + self.robot.pose.col

    def missing(self) -> list[int]:
        """Indices of the targets not found yet."""
        return [i for i, t in enumerate(self.targets) if t not in self.robot.found]

    def seen_from(self, pose: Pose) -> np.ndarray:
        """Flat cells a Sense from ``pose`` would see on the known map (the obstacles found so far
        occluding; :meth:`VantagePoints.seen_from`)."""
        return self.vantage.seen_from(pose.row, pose.col, pose.heading)

    def view_mass(self, pose: Pose, missing: list[int], p_detect: float = 0.95,
                  refined: np.ndarray | None = None) -> float:
        """The expected number of missing targets a Sense from ``pose`` would detect: per location,
        the share of its unseen cells the camera's fan would take in times its refined belief b'
        (``refined``: b' of the missing targets, if already at hand), summed over the missing
        targets."""
        return self.view_masses([(pose.row, pose.col, pose.heading)], missing, p_detect, refined)[0]

    def view_masses(self, poses: list[tuple[int, int, int]], missing: list[int], p_detect: float = 0.95,
                    refined: np.ndarray | None = None) -> list[float]:
        """:meth:`view_mass` of each (row, col, heading) pose, their fans counted in one pass."""
        if not missing or not poses:
            return [0.0] * len(poses)
        newly = self.vantage.location_counts(poses)
        share = np.divide(newly, self.sem.unseen, out=np.zeros(newly.shape), where=self.sem.unseen > 0)
        share = np.minimum(share, 1.0)
        if refined is None:
            refined = self.beliefs.refined()[missing]
        # one matrix-vector product per pose, as refined @ row would be
        detect = (refined[None] @ share[:, :, None])[:, :, 0].sum(1)
        return [p_detect * d for d in detect.tolist()]

    def nav_graph(self) -> NavGraph:
        """The pose graph of the known map, each unknown cell weighted by its expected collisions."""
        key = (self.occ.version, self.obstacles.version)
        if self.graph is None or key != self.graph_key:
            self.p_unknown = np.where(self.occ.unknown, self.obstacles.probability(), 0.0)
            self.graph = NavGraph(self.occ.blocked, self.collision_cost * self.p_unknown)
            self.graph_key = key
        return self.graph

    def risk_ahead(self) -> np.ndarray:
        """(rows, cols, 8): expected obstacles on the camera's depth straight ahead of each pose."""
        if self.risk_key != self.graph_key:
            self.nav_graph()
            self.risk = risk_ahead(self.p_unknown, self.occ.blocked, int(self.robot.known.depth_cells))
            self.risk_key = self.graph_key
        return self.risk

    def view_share(self, loc: int, cell: int) -> float:
        """The share of a location one look from its viewpoint ``cell`` takes in: that of its
        vantage pose (:class:`~interpomdp.maps.vantage.Vantage`) there, else the all-round share."""
        chosen = self.view_pose.get(loc)
        if chosen is not None and chosen.cell == cell:
            return chosen.share
        return min(1.0, float(self.vantage.views(loc)[1].reshape(-1)[cell]))

    def heading_at(self, loc: int, cell: int) -> int:
        """The heading to look at ``loc`` from its vantage ``cell``: its vantage pose's there, else
        facing what is left of it."""
        chosen = self.view_pose.get(loc)
        if chosen is not None and chosen.cell == cell:
            return chosen.heading
        return facing(divmod(int(cell), self.robot.known.shape[1]), self.sem.unseen_cells(loc))

    def shortlist(self, mass: np.ndarray, from_robot: np.ndarray, k: int,
                  rooms: int | None = None, by_belief: bool = False
                  ) -> tuple[list[int], list[int]]:
        """The Navigate branching: half the ``k`` most likely locations under b', half the most likely
        per step of the way, each with its vantage point: the reachable viewpoint that sees the most of
        what is left of it per step of the way (the low level then drives to that very cell, so the
        cost the high level plans with is the cost it pays).

        ``rooms``: the room level; the shortlist comes from the ``rooms`` rooms of most b' per step
        of the way to them (their nearest floor cell), or from the whole house when nothing there can
        be looked at.

        ``by_belief``: of a location's fan-checked poses (:meth:`VantagePoints.poses`), the vantage
        pose is the one whose look is expected to detect the most missing targets anywhere in its
        view per step of the way (:meth:`view_mass`): a look that takes in a neighbour too is worth
        more. False: by the location's own share alone.
        """
        if rooms is not None:
            focused = self._shortlist(mass * self.room_focus(mass, from_robot, rooms), from_robot,
                                      k, by_belief)
            if focused[0]:
                return focused
        return self._shortlist(mass, from_robot, k, by_belief)

    def _best_views(self, locs: list[int], from_robot: np.ndarray, missing: list[int],
                    refined: np.ndarray) -> list[Vantage | None]:
        """Per location of ``locs``: of its fan-checked poses (:meth:`VantagePoints.poses`), the one
        whose look takes in the most of the missing targets' belief anywhere in view per step of the
        way (:meth:`view_mass`); None when no fan sees any of it. Every pose's mass in one pass."""
        cols = self.robot.known.shape[1]
        poses = [self.vantage.poses(loc, from_robot) for loc in locs]
        at = [(v.cell // cols, v.cell % cols, v.heading) for p in poses for v in p]
        masses = iter(self.view_masses(at, missing, refined=refined))
        out: list[Vantage | None] = []
        for mine in poses:
            best, best_worth = None, 0.0
            for v in mine:
                worth = next(masses) / (1.0 + v.steps / TRAVEL_SCALE)
                if best is None or worth > best_worth:
                    best, best_worth = v, worth
            out.append(best)
        return out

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

    def _shortlist(self, mass: np.ndarray, from_robot: np.ndarray, k: int,
                   by_belief: bool = False) -> tuple[list[int], list[int]]:
        reach: dict[int, tuple[int, float]] = {}
        order = np.argsort(-mass, kind="stable")[: 4 * k]
        locs = order[:np.count_nonzero(mass[order] > 1e-9)].tolist()
        if by_belief:
            missing = self.missing()
            views = self._best_views(locs, from_robot, missing, self.beliefs.refined()[missing])
        else:
            views = [None] * len(locs)
        for loc, best in zip(locs, views, strict=True):
            best = best or self.vantage.best(loc, from_robot)  # the rule every method uses
            if best is None:
                self.view_pose.pop(loc, None)
                continue
            self.view_pose[loc] = best
            reach[loc] = (best.cell, best.steps)
        by_mass = sorted(reach, key=lambda loc: -mass[loc])
        by_rate = sorted(reach, key=lambda loc: -mass[loc] / (1.0 + reach[loc][1] / 10.0))
        chosen: list[int] = []
        for loc in [*by_mass[: k // 2], *by_rate, *by_mass]:
            if len(chosen) == k:
                break
            if loc not in chosen:
                chosen.append(loc)
        return chosen, [reach[loc][0] for loc in chosen]
