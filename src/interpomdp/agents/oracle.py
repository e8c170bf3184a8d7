"""Oracle: told every object and obstacle, it drives the shortest tour that sees one instance of
each target, senses once at each stop and declares: the lower bound of every method.

The tour is exact over target orders, instances and viewing poses for up to ``MAX_EXACT`` targets:
one Dijkstra on the product of the true pose graph (turns included) and the set of targets seen so
far, where a pose from which the true camera fan sees an instance within the found distance links
layer ``S`` to layer ``S | {target}``. Beyond ``MAX_EXACT`` targets it goes to the nearest unseen
target next.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from interpomdp.agents.base import Agent, execute
from interpomdp.maps.navigation import NavGraph, primitive_between
from interpomdp.robot import Pose, Robot
from interpomdp.world.episode import Episode
from interpomdp.world.grid import HEADINGS
from interpomdp.world.visibility import FanSensor, sees

MAX_EXACT = 5
_SENSE_COST = 1e-6  # Dijkstra needs positive weights; a Sense costs no motion


class OracleAgent(Agent):
    """Shortest tour on the ground truth (privileged: the runner passes the episode)."""

    name = "oracle"
    privileged = True

    def __init__(self, episode: Episode):
        super().__init__()
        self.episode = episode

    def run(self, robot: Robot, rng: np.random.Generator) -> None:
        known = robot.known
        ep = self.episode
        self.nav = NavGraph(~ep.passable)
        cell = ep.grid.geometry.cell
        self.reach = min(known.sensor.found_m, known.sensor.depth_m) / cell
        self.fan = FanSensor.make(known.sensor.fov_deg, known.depth_cells)
        self.codes = ep.visibility_codes()
        for _ in range(3):  # a tour that somehow missed a target is replanned once or twice
            remaining = [k for k, t in enumerate(ep.targets) if t not in robot.found]
            if not remaining or robot.done:
                break
            with self.stats.timed("high"):
                tour = self.tour(robot.pose, remaining)
            if tour is None:
                break
            for primitives in tour:
                if robot.done or not execute(robot, primitives):
                    break
                if robot.steps_left <= 1:
                    break
                robot.sense()
        if not robot.done:
            robot.declare()

    # -- viewing poses ----------------------------------------------------------------------------

    def view_states(self, k: int) -> np.ndarray:
        """Flat pose states (cell * 8 + heading) whose camera fan sees an instance of target k."""
        grid = self.episode.grid
        rows, cols = grid.shape
        out = []
        headings: dict[tuple[int, int], list[int]] = {}  # per offset to the target, as below
        for i in self.episode.target_objects[k]:
            tr, tc = (int(v) for v in grid.object_cells[i])
            r0, r1 = max(tr - int(self.reach) - 1, 0), min(tr + int(self.reach) + 2, rows)
            c0, c1 = max(tc - int(self.reach) - 1, 0), min(tc + int(self.reach) + 2, cols)
            window = np.zeros(grid.shape, bool)
            window[r0:r1, c0:c1] = True
            viewers = np.argwhere(window & ~self.nav.blocked)
            viewers = viewers[sees(self.codes, viewers, (tr, tc), self.reach)]
            target = tr * cols + tc
            for r, c in viewers:
                offset = (int(tr - r), int(tc - c))
                if offset not in headings:
                    headings[offset] = self._facing(*offset)
                for h in headings[offset]:
                    seen = self.fan.visible_cells(self.codes, int(r), int(c), h)
                    if target in seen:
                        out.append((r * cols + c) * 8 + h)
        return np.unique(np.array(out, np.int64))

    def _facing(self, dr: int, dc: int) -> list[int]:
        """The headings whose fan (with 10 degrees to spare) may hold a cell ``(dr, dc)`` away;
        every heading for the viewer's own cell."""
        bearing = np.arctan2(np.int64(dr), np.int64(dc))
        out = []
        for h, (hr, hc) in enumerate(HEADINGS):
            off = np.angle(np.exp(1j * (bearing - np.arctan2(hr, hc))))
            if (dr, dc) == (0, 0) or abs(off) <= np.deg2rad(self.fan.fov_deg / 2 + 10):
                out.append(h)
        return out

    # -- tours ------------------------------------------------------------------------------------

    def tour(self, start: Pose, targets: list[int]) -> list[list[int]] | None:
        """Primitive legs of the tour; a Sense follows each leg."""
        views = [self.view_states(k) for k in targets]
        if any(len(v) == 0 for v in views):
            views = [v for v in views if len(v)]
        if not views:
            return None
        if len(views) <= MAX_EXACT:
            return self._exact_tour(start, views)
        legs, pose = [], start
        left = list(range(len(views)))
        while left:
            dist = self.nav.pose_distances(pose).reshape(-1)
            best = min(left, key=lambda j: dist[views[j]].min())
            goal = np.zeros(dist.size, bool)
            goal[views[best]] = True
            path = self.nav.plan(pose, goal.reshape(*self.nav.shape, 8))
            if path is None:
                break
            legs.append(path)
            state = views[best][np.argmin(dist[views[best]])]
            pose = Pose(int(state // 8 // self.nav.shape[1]), int(state // 8 % self.nav.shape[1]),
                        int(state % 8))
            left = [j for j in left if not np.isin(views[j], state).any()]
        return legs

    def _exact_tour(self, start: Pose, views: list[np.ndarray]) -> list[list[int]] | None:
        graph = self.nav.pose_graph.tocoo()
        n, layers = graph.shape[0], 1 << len(views)
        rows, cols, weights = [], [], []
        for s in range(layers):
            rows.append(graph.row + s * n)
            cols.append(graph.col + s * n)
            weights.append(graph.data)
            for j, v in enumerate(views):
                if not (s >> j) & 1:
                    rows.append(v + s * n)
                    cols.append(v + (s | 1 << j) * n)
                    weights.append(np.full(len(v), _SENSE_COST))
        edges = (np.concatenate(rows), np.concatenate(cols))
        product = sp.csr_matrix((np.concatenate(weights), edges), shape=(n * layers, n * layers))
        origin = (start.row * self.nav.shape[1] + start.col) * 8 + start.heading
        dist, pred = dijkstra(product, indices=origin, return_predecessors=True)
        last = dist[(layers - 1) * n:]
        end = int(np.argmin(last))
        if not np.isfinite(last[end]):
            return None
        chain = [(layers - 1) * n + end]
        while chain[-1] != origin:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
        legs, leg = [], []
        for a, b in itertools.pairwise(chain):
            if a // n != b // n:  # a Sense; several targets seen from one pose share it
                if leg or not legs:
                    legs.append(leg)
                leg = []
            else:
                leg.append(primitive_between(a % n, b % n))
        return legs
