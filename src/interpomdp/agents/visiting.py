"""What the location-visiting baselines share: driving on the agent's own map, and the choose-a-
location / drive / Sense loop.

:class:`Driver` follows shortest primitive paths on the occupancy map (static map plus discovered
obstacles) and replans after every collision, as an off-the-shelf navigation stack does. It never
spends the steps the mission needs to end cleanly: a path longer than the remaining budget (less
one Sense and a margin) is refused, so the agent can still declare.

:class:`LocationVisitor` is the skeleton of Greedy, Random and CSG-TL: each decision picks one
search location (a furniture item or a 1.5 m tile of a room's floor, as Inter-POMDP's), drives to its
vantage pose (:mod:`interpomdp.maps.vantage`, the rule Inter-POMDP's shares: a viewpoint and a
heading whose fan sees the most of its unseen part per step of the way) and senses once. A
location whose Sense showed nothing new of it is dropped, unless that look (or a collision on the
way) found obstacles near it: then its viewpoints are recomputed around them and it stays open.
A target seen beyond the found distance (the camera reports it as a landmark) is walked up to and
sensed again first.
"""

from __future__ import annotations

import logging
from abc import abstractmethod
from collections import Counter

import numpy as np
from scipy import ndimage

from interpomdp.agents.base import Agent, execute
from interpomdp.maps.navigation import NavGraph
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.maps.semantic import FLOOR_TILE, SemanticMap
from interpomdp.maps.vantage import FAN_VIEWS, VantagePoints
from interpomdp.maps.viewpoints import facing, viewpoints
from interpomdp.robot import Observation, Robot

log = logging.getLogger(__name__)

MAX_APPROACHES = 3  # walks up to one sighting before it is left to the regular search


class Driver:
    """Drives a robot to goal poses on its :class:`OccupancyMap`, replanning after collisions.

    Args:
        robot: the robot to drive.
        occupancy: the agent's map; collisions and Senses update it.
        reserve: steps always kept back so that a Sense and a clean ``declare`` stay possible.
    """

    def __init__(self, robot: Robot, occupancy: OccupancyMap, reserve: int = 2):
        self.robot = robot
        self.occupancy = occupancy
        self.reserve = reserve
        self._nav: NavGraph | None = None
        self._version = -1
        self._stand: np.ndarray | None = None

    @property
    def nav(self) -> NavGraph:
        """The navigation graph of the current map (updated when the map changed)."""
        if self._nav is None or self._version != self.occupancy.version:
            self._nav = NavGraph(self.occupancy.blocked)
            self._version = self.occupancy.version
            self._stand = None
        return self._nav

    @property
    def stand(self) -> np.ndarray:
        """Cells the robot can reach from where it is, as far as its map says."""
        nav = self.nav
        if self._stand is None:
            labels, _ = ndimage.label(~nav.blocked)
            r, c = self.robot.pose.cell
            self._stand = labels == labels[r, c]
        return self._stand

    def cell_distances(self) -> np.ndarray:
        """(rows, cols) path length from the robot's cell to every cell (inf where unreachable)."""
        r, c = self.robot.pose.cell
        return self.nav.cell_distances(np.array([r * self.nav.shape[1] + c]))[0].reshape(
            self.nav.shape)

    def affordable(self, n_steps: int) -> bool:
        return n_steps + 1 + self.reserve <= self.robot.steps_left

    def drive(self, goal: np.ndarray, max_replans: int = 50) -> bool:
        """Drive to any pose of ``goal`` ((rows, cols) or (rows, cols, 8) bool).

        Returns True on arrival; False when no goal pose is reachable, the path does not fit the
        step budget, or the robot kept colliding.
        """
        for _ in range(max_replans):
            if self.robot.done:
                return False
            path = self.nav.plan(self.robot.pose, goal)
            if path is None or not self.affordable(len(path)):
                return False
            if execute(self.robot, path, self.occupancy):
                return True
        log.debug("gave up driving after %d replans", max_replans)
        return False

    def sense(self) -> Observation:
        obs = self.robot.sense()
        self.occupancy.update_sense(obs)
        return obs


class LocationVisitor(Agent):
    """One Sense per decision at a chosen search location, until every target is found.

    Subclasses implement :meth:`choose`; the loop, the bookkeeping of what has been seen, and the
    end of the mission are here.

    Args:
        reopen: a location whose look showed nothing new of it, or whose vantage point could not be
            reached, stays open when obstacles turned up near it meanwhile (its viewpoints are
            recomputed around them); False drops it at once.
        vantage_views: how many of a location's best viewpoints have their poses checked with the
            camera's fan (:class:`~interpomdp.maps.vantage.VantagePoints`); 0: the best viewpoint by
            its all-round share, facing the location.
    """

    def __init__(self, reopen: bool = True, vantage_views: int = FAN_VIEWS):
        super().__init__()
        self.reopen = reopen
        self.vantage_views = vantage_views

    def run(self, robot: Robot, rng: np.random.Generator) -> None:
        self.start(robot, rng)
        while not robot.done and robot.found != set(robot.known.target_types):
            if not self._next_visit():
                break
        if not robot.done:
            robot.declare()

    def start(self, robot: Robot, rng: np.random.Generator) -> None:
        """The mission's maps, vantage points and bookkeeping, then :meth:`setup`."""
        known = robot.known
        self.robot = robot
        self.rng = rng
        self.semantic = SemanticMap(known, FLOOR_TILE)
        self.driver = Driver(robot, OccupancyMap(known))
        self.vantage = VantagePoints(self.semantic, self.driver.occupancy, self.vantage_views)
        self.dead = np.zeros(len(self.semantic), bool)  # nothing more to see there, or unreachable
        self.sightings: dict[str, list[tuple[int, int]]] = {}  # targets seen beyond found range
        self.approached: Counter[tuple[int, int]] = Counter()  # walks up to each sighting
        self.setup(known)

    def setup(self, known) -> None:
        """Per-mission preparation (priors, scores) before the first decision."""

    @abstractmethod
    def choose(self, open_locations: np.ndarray) -> int | None:
        """The next location to visit among ``open_locations`` (indices); None gives up."""

    @property
    def remaining(self) -> list[str]:
        found = self.robot.found
        return [t for t in self.robot.known.target_types if t not in found]

    def open_locations(self) -> np.ndarray:
        return np.flatnonzero(~self.dead & (self.semantic.unseen > 0))

    def _next_visit(self) -> bool:
        sighted = [c for t in self.remaining for c in self.sightings.pop(t, [])
                   if self.approached[c] < MAX_APPROACHES]
        if sighted:
            here = np.array(self.robot.pose.cell)
            cell = min(sighted, key=lambda c: np.hypot(*(np.array(c) - here)))
            self.approached[cell] += 1  # bounded: a view that keeps missing it is given up
            goal = self._cells_goal(np.array([cell]))
            if goal.any() and self.driver.drive(goal):
                self._sense()
            return True
        with self.stats.timed("high"):
            open_ = self.open_locations()
            choice = self.choose(open_) if len(open_) else None
            goal = None if choice is None else self.goal(choice)
        if choice is None:
            return False
        if goal is None:
            self.dead[choice] = True
            return True
        near = self.vantage.near_obstacles(choice)
        if not self.driver.drive(goal):
            # unreachable, too far for the budget left, or kept colliding; an obstacle bumped into
            # near it may only have moved its vantage point
            if not (self.reopen and self.vantage.near_obstacles(choice) > near):
                self.dead[choice] = True
            return not self.robot.done and self.driver.affordable(0)
        before = self.semantic.unseen[choice]
        self._sense()
        if self.semantic.unseen[choice] >= before and not (
                self.reopen and self.vantage.near_obstacles(choice) > near):
            self.dead[choice] = True  # the view was blocked by what was known: do not come back
        return True

    def from_robot(self) -> np.ndarray:
        """Path length from the robot to every cell (flat), on the agent's map."""
        return self.driver.cell_distances().reshape(-1)

    def goal(self, loc: int) -> np.ndarray | None:
        """The pose to look at ``loc`` from: its vantage pose (or, with clutter on every
        viewpoint, any viewpoint facing its unseen part); None if there is none."""
        best = self.vantage.best(loc, self.from_robot())
        if best is not None:
            return self.vantage.goal(best)
        goal = self.semantic.goal(loc, self.driver.occupancy.visibility_codes(), self.driver.stand)
        return goal if goal.any() else None

    def _cells_goal(self, cells: np.ndarray) -> np.ndarray:
        """Poses within found range that see one of ``cells``, facing them."""
        known = self.robot.known
        found_cells = known.sensor.found_m / known.plan.geometry.cell
        depth = min(known.depth_cells, found_cells)
        mask, _ = viewpoints(self.driver.occupancy.visibility_codes(), cells, self.driver.stand,
                             depth)
        goal = np.zeros((*known.shape, 8), bool)
        for r, c in np.argwhere(mask):
            goal[r, c, facing((r, c), cells)] = True
        return goal

    def _sense(self) -> Observation:
        obs = self.driver.sense()
        self.semantic.observe(obs.seen, obs.landmarks)
        targets = set(self.remaining)
        for d in obs.landmarks:
            if d.type in targets:
                self.sightings.setdefault(d.type, []).append(d.cell)
        return obs

