"""COS-POMDP (Zheng et al., ICRA 2022), run target by target as the Inter-POMDP paper adapts it.

- State: the robot's pose and the current target's cell; correlated objects stay out of the state.
- Belief: an exact histogram over the cells an object can be in (floor and furniture tops), uniform
  at the start and conditioned on everything already observed (the earlier targets' Senses too).
- Observation: the target (perfect detector: seen cells lose their mass) and, for each correlated
  class ``i``, a detected cell or null, with ``Pr(z_i | s) = sum_{s_i} Pr(z_i | s_i) Pr(s_i | s)``
  where ``Pr(s_i | s)`` is uniform over the cells within the training mean distance ``d`` of ``s``
  for a "close" pair (``d < 2 m``), else over the cells at least ``d`` away.
- Planner: a high-level POUCT over a topological graph of about 20 places sampled from the belief
  (at least 1 m apart, always the robot's cell), each joined to its 4 nearest by shortest paths on
  the known map; actions MoveTopo (cost: path length; arrives facing the place's sample), Stay (a
  local POUCT over the primitives picks one) and Done. The graph is resampled when the belief mass
  it covers drops below 0.5; the tree is rebuilt at every decision. Rollouts and new nodes prefer
  Done when it would succeed, moves closer to the sampled target and moves after which it would be
  seen (``n_init`` 10, ``v_init`` 100). Depth 20, 150 simulations, discount 0.95, exploration 100,
  at most 100 decisions per target.

Every executed high-level action ends with one Sense (the observation of that step).
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import fftconvolve

from interpomdp.agents.base import Agent, step
from interpomdp.agents.visiting import Driver
from interpomdp.belief.histogram import HistogramBelief
from interpomdp.knowledge.correlations import CLOSE_M, CorrelationModel, default_correlations
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.maps.viewpoints import facing, viewpoints
from interpomdp.planning import POUCT, PlannerOptions, SearchHooks
from interpomdp.robot import (
    MOVE_AHEAD,
    REWARD_ACTION,
    TURN_LEFT,
    TURN_RIGHT,
    Observation,
    Pose,
    Robot,
    declare_reward,
)
from interpomdp.world.grid import HEADINGS
from interpomdp.world.visibility import FanSensor

log = logging.getLogger(__name__)

DONE = 3  # the low level's action after the primitives: the target is in view


# -- belief -------------------------------------------------------------------------------------


def _disk(radius: float) -> np.ndarray:
    r = math.ceil(radius)
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return np.hypot(y, x)


class CorrelationalBelief:
    """The histogram over object cells of one target, with COS-POMDP's observation model.

    The distance model makes ``Pr(s_i | s)`` exactly 0 beyond (or within) ``d``; COS-POMDP's own
    detector has false positives that keep a correlated reading from ruling a cell out, so each
    correlated likelihood is mixed with ``false_rate`` of an uninformative one.
    """

    def __init__(self, space: np.ndarray, correlated: Sequence[tuple[str, float]], cell_m: float,
                 false_rate: float = 0.1, known: dict[str, np.ndarray] | None = None):
        self.space = space  # (rows, cols) bool: cells an object can be in
        self.false_rate = false_rate
        self.flat = np.flatnonzero(space)
        self.index = np.full(space.size, -1)
        self.index[self.flat] = np.arange(self.flat.size)
        self.coords = np.stack(np.unravel_index(self.flat, space.shape), axis=1)
        self.belief = HistogramBelief.uniform(self.flat.size)
        mask = space.astype(float)
        self.classes = []
        for cls_type, d_m in correlated:
            radius = d_m / cell_m
            dist = _disk(radius)
            close = d_m < CLOSE_M
            kernel = (dist <= radius) if close else (dist < radius)
            count = np.rint(fftconvolve(mask, kernel.astype(float), mode="same"))
            norm = count if close else mask.sum() - count
            self.classes.append((cls_type, radius, close, kernel.astype(float),
                                 np.maximum(norm.reshape(-1)[self.flat], 1.0)))
        # classes on the known map (furniture) were observed before the first step
        self.known = {t: c for t, c in (known or {}).items() if len(c)}
        lik = np.ones(self.flat.size)
        for cls_type, radius, close, _, norm in self.classes:
            if cls_type in self.known:
                lik *= self._detected(self.known[cls_type], radius, close, norm)
        self._apply(lik)

    def update(self, obs: Observation, target: str) -> None:
        """Bayes' rule for one Sense: the target's null over the seen cells, then each class."""
        lik = np.ones(self.flat.size)
        seen_idx = self.index[obs.seen]
        seen_idx = seen_idx[seen_idx >= 0]
        lik[seen_idx] = 0.0
        sighted = [d.cell for d in (*obs.targets, *obs.landmarks) if d.type == target]
        if sighted:
            lik = np.zeros(self.flat.size)
            for c in sighted:
                i = self.index[c[0] * self.space.shape[1] + c[1]]
                if i >= 0:
                    lik[i] = 1.0
        seen = np.zeros(self.space.shape)
        seen.reshape(-1)[obs.seen] = 1.0
        seen *= self.space
        for cls_type, radius, close, kernel, norm in self.classes:
            if cls_type in self.known:
                continue
            cells = [d.cell for d in obs.landmarks if d.type == cls_type]
            if cells:
                lik *= self._detected(np.asarray(cells), radius, close, norm)
            else:
                inside = np.rint(fftconvolve(seen, kernel, mode="same")).reshape(-1)[self.flat]
                if not close:
                    inside = seen.sum() - inside
                p = np.clip(1.0 - inside / norm, 0.0, 1.0)
                lik *= (1 - self.false_rate) * p + self.false_rate
        self._apply(lik)

    def _detected(self, cells: np.ndarray, radius: float, close: bool,
                  norm: np.ndarray) -> np.ndarray:
        """``Pr(z_i = cells | s)``: any instance may be the one that correlates."""
        d = np.hypot(self.coords[:, None, 0] - cells[None, :, 0],
                     self.coords[:, None, 1] - cells[None, :, 1])
        hit = (d <= radius) if close else (d >= radius)
        return (1 - self.false_rate) * hit.mean(axis=1) / norm + self.false_rate / self.flat.size

    def _apply(self, lik: np.ndarray) -> None:
        probs = self.belief.probs * lik
        if probs.sum() <= 0:
            log.debug("cos-pomdp: the observations contradict the belief; restarting it")
            probs = np.where(lik > 0, 1.0, 1e-12)
        self.belief = HistogramBelief(probs)


# -- topological high level ---------------------------------------------------------------------


@dataclass
class TopoGraph:
    cells: np.ndarray  # (M, 2) node cells; node 0 is the robot's
    aims: np.ndarray  # (M, 2) the belief sample each node was drawn for (where to face)
    neighbours: list[list[int]]
    length: list[list[float]]  # path length between nodes, in cells
    view: np.ndarray  # (M, n_space) bool: what the camera sees on arrival (facing the aim)
    around: np.ndarray  # (M, n_space) bool: what it sees from the node turning around
    covered: np.ndarray  # (n_space,) bool: in some node's arrival view


class TopoModel:
    """COS-POMDP's high-level POMDP on a topological graph, for :class:`POUCT`.

    State ``(node, target, looked)``: ``looked`` is what the camera covers now (0 nothing new, 1 the
    arrival view, 2 all around after Stay). Actions ``0..M-1`` MoveTopo, ``M`` Stay, ``M + 1`` Done;
    observation 1 when the target would be detected.
    """

    def __init__(self, graph: TopoGraph, coords: np.ndarray):
        self.g = graph
        self.m = len(graph.cells)
        self.stay, self.done = self.m, self.m + 1
        self.coords = coords
        self.legal = [[*nb, self.stay, self.done] for nb in graph.neighbours]
        self.seen_by = (None, graph.view, graph.around)
        node_xy = graph.cells.astype(float)
        # distance from every node to every target cell, for the "closer" preference
        self.dist = np.hypot(node_xy[:, None, 0] - coords[None, :, 0],
                             node_xy[:, None, 1] - coords[None, :, 1])

    def legal_actions(self, state) -> list[int]:
        return self.legal[state[0]]

    def _in_view(self, node: int, target: int, looked: int) -> bool:
        return bool(looked and self.seen_by[looked][node, target])

    def step(self, state, action: int, rng: np.random.Generator):
        node, target, looked = state
        if action == self.done:
            ok = self._in_view(node, target, looked)
            return state, 0, declare_reward(ok), True
        if action == self.stay:
            return (node, target, 2), int(self.g.around[node, target]), REWARD_ACTION, False
        seen = int(self.g.view[action, target])
        return (action, target, 1), seen, -float(self.g.length[node][action]), False

    def preferred(self, state) -> list[int]:
        node, target, looked = state
        out = []
        if self._in_view(node, target, looked):
            out.append(self.done)
        here = self.dist[node, target]
        for a in self.g.neighbours[node]:
            if self.g.view[a, target] or self.dist[a, target] < here:
                out.append(a)
        if looked != 2 and self.g.around[node, target]:
            out.append(self.stay)
        return out

    def q_init(self, state, depth, actions, context):
        good = set(self.preferred(state))
        mask = np.array([a in good for a in actions], float)
        return 100.0 * mask, 10.0 * mask

    def rollout(self, state, depth, context, rng):
        options = self.preferred(state) or self.legal[state[0]]
        return options[int(rng.random() * len(options))]


class LocalModel:
    """The low level under Stay: primitives on the known map, the same target belief."""

    def __init__(self, blocked: np.ndarray, coords: np.ndarray, depth: float, fov_deg: float):
        self.blocked = blocked
        self.coords = coords
        self.depth = depth
        self.half = math.radians(fov_deg) / 2
        self.actions = [MOVE_AHEAD, TURN_LEFT, TURN_RIGHT, DONE]

    def legal_actions(self, state) -> list[int]:
        return self.actions

    def _sees(self, r, c, h, target) -> bool:
        tr, tc = self.coords[target]
        d = math.hypot(tr - r, tc - c)
        if d > self.depth:
            return False
        if d == 0:
            return True
        off = math.atan2(tr - r, tc - c) - math.atan2(*HEADINGS[h])
        return abs(math.atan2(math.sin(off), math.cos(off))) <= self.half

    def step(self, state, action: int, rng: np.random.Generator):
        r, c, h, target = state
        if action == DONE:
            return state, 0, declare_reward(self._sees(r, c, h, target)), True
        if action == MOVE_AHEAD:
            dr, dc = HEADINGS[h]
            r2, c2 = r + int(dr), c + int(dc)
            if 0 <= r2 < self.blocked.shape[0] and 0 <= c2 < self.blocked.shape[1] and \
                    not self.blocked[r2, c2] and not (dr and dc and (
                        self.blocked[r, c2] or self.blocked[r2, c])):
                r, c = r2, c2
        else:
            h = (h + (1 if action == TURN_LEFT else -1)) % 8
        return (r, c, h, target), int(self._sees(r, c, h, target)), REWARD_ACTION, False


class _Sampler:
    """Root states: the robot's part fixed, the target's cell drawn from the belief."""

    def __init__(self, belief: HistogramBelief, make):
        self.belief, self.make = belief, make

    def sample(self, rng):
        return self.make(self.belief.sample(rng))


def _topo_root(node: int, facing_now: np.ndarray, target: int) -> tuple[int, int, int]:
    return node, target, int(facing_now[target])


class COSPOMDPAgent(Agent):
    """COS-POMDP in sequence over the mission's targets.

    Args:
        num_sims: simulations per decision (150 in the paper's runs).
        max_depth: search depth (20).
        discount: 0.95.
        exploration: UCB constant (100).
        num_places: places sampled for the topological graph (about 20).
        max_decisions: decisions per target before giving it up (100).
        correlations: the correlation model (default: fitted on the training houses).
        training_houses: a folder of real house JSON files added to the generated training houses
            (default ``$INTERPOMDP_HOUSES``); the house being searched is left out.
    """

    name = "cos-pomdp"

    def __init__(self, num_sims: int = 150, max_depth: int = 20, discount: float = 0.95,
                 exploration: float = 100.0, num_places: int = 20, max_decisions: int = 100,
                 correlations: CorrelationModel | None = None,
                 training_houses: str | None = None):
        super().__init__()
        self.options = PlannerOptions(num_sims=num_sims, max_depth=max_depth, discount=discount,
                                      exploration=exploration)
        self.num_places = num_places
        self.max_decisions = max_decisions
        self.correlations = correlations
        self.training_houses = training_houses

    def run(self, robot: Robot, rng: np.random.Generator) -> None:
        known = robot.known
        self.robot, self.rng = robot, rng
        plan = known.plan
        self.cell_m = plan.geometry.cell
        self.depth = min(known.depth_cells, known.sensor.found_m / self.cell_m)
        self.space = (plan.room >= 0) & ~plan.wall
        self.codes = plan.visibility_codes()
        self.fan = FanSensor.make(known.sensor.fov_deg, known.depth_cells)
        self.driver = Driver(robot, OccupancyMap(known))
        correlations = self.correlations or default_correlations(plan.name, self.training_houses)
        centres: dict[str, list] = {}
        for f in known.furniture:
            if len(f.cells):
                centres.setdefault(f.type, []).append(np.rint(f.cells.mean(axis=0)).astype(int))
        self.furniture_cells = {t: np.array(c) for t, c in centres.items()}
        history: list[Observation] = []
        for target in known.target_types:
            if robot.done or not self.driver.affordable(0):
                break
            if target in robot.found:
                continue
            belief = CorrelationalBelief(self.space, correlations.correlated(target), self.cell_m,
                                         known=self.furniture_cells)
            for obs in history:  # what earlier targets' Senses showed holds for this one too
                belief.update(obs, target)
            self._search(target, belief, history)
        if not robot.done:
            robot.declare()

    # -- one target -------------------------------------------------------------------------------

    def _search(self, target: str, belief: CorrelationalBelief, history: list[Observation]) -> None:
        robot = self.robot
        graph = None
        for _ in range(self.max_decisions):
            if target in robot.found or robot.done or not self.driver.affordable(1):
                return
            with self.stats.timed("high"):
                here = None if graph is None else np.flatnonzero(
                    (graph.cells == np.array(robot.pose.cell)).all(axis=1))
                if graph is None or not len(here) or \
                        belief.belief.probs[graph.covered].sum() < 0.5:
                    graph, here = self._graph(belief), [0]
                model = TopoModel(graph, belief.coords)
                planner = POUCT(model, self.options, SearchHooks(model.q_init, model.rollout))
                root = functools.partial(_topo_root, int(here[0]), self._facing_set(robot.pose))
                action = planner.plan(_Sampler(belief.belief, root), self.rng)
                self.stats.simulations.append(planner.last_stats.simulations)
            if action == model.done:
                # the robot cannot claim a target its detector has not reported (and a false Done
                # would end the whole mission): take the best other action instead
                values = planner.root_action_values()
                values.pop(model.done)
                action = max(values, key=values.__getitem__)
            if action == model.stay:
                self._local_step(belief)
            else:
                aim = graph.aims[action]
                cell = tuple(graph.cells[action])
                goal = np.zeros((*self.space.shape, 8), bool)
                goal[cell[0], cell[1], facing(cell, aim[None])] = True
                if not self.driver.drive(goal):
                    if robot.done or not self.driver.affordable(1):
                        return
                    graph = None  # the place became unreachable: resample
                    continue
            self._sense(target, belief, history)

    def _sense(self, target: str, belief: CorrelationalBelief,
               history: list[Observation]) -> Observation | None:
        if self.robot.done or self.robot.steps_left < 2:
            return None
        obs = self.driver.sense()
        history.append(obs)
        belief.update(obs, target)
        return obs

    def _facing_set(self, pose: Pose) -> np.ndarray:
        """Target cells the camera sees from ``pose`` (bool over the belief's cells)."""
        seen = self.fan.visible_cells(self.codes, pose.row, pose.col, pose.heading)
        out = np.zeros(self.space.size, bool)
        out[seen] = True
        return out[np.flatnonzero(self.space)]

    def _local_step(self, belief: CorrelationalBelief) -> None:
        pose = self.robot.pose
        model = LocalModel(self.driver.occupancy.blocked, belief.coords, self.depth,
                           self.robot.known.sensor.fov_deg)
        with self.stats.timed("low"):
            planner = POUCT(model, self.options)
            action = planner.plan(_Sampler(belief.belief, lambda t: (
                pose.row, pose.col, pose.heading, t)), self.rng)
            self.stats.simulations.append(planner.last_stats.simulations)
        if action == DONE:
            action = TURN_LEFT  # Done at the low level: look around instead (the Sense follows)
        step(self.robot, action, self.driver.occupancy)

    def _graph(self, belief: CorrelationalBelief) -> TopoGraph:
        """Places sampled from the belief, mapped to reachable cells, at least 1 m apart."""
        stand = self.driver.stand
        robot_cell = np.array(self.robot.pose.cell)
        cells, aims = [robot_cell], [robot_cell]
        min_sep = 1.0 / self.cell_m
        draws = belief.belief.sample_many(self.rng, 20 * self.num_places)
        for t in draws:
            if len(cells) > self.num_places:
                break
            aim = belief.coords[t]
            mask, _ = viewpoints(self.codes, aim[None], stand, self.depth)
            views = np.argwhere(mask)
            if not len(views):
                continue
            cell = views[np.argmin(np.hypot(*(views - aim).T))]  # the reachable cell that sees it
            if min(np.hypot(*(cell - c)) for c in cells) >= min_sep:
                cells.append(cell)
                aims.append(aim)
        cells, aims = np.array(cells), np.array(aims)
        cols = self.space.shape[1]
        dist = self.driver.nav.cell_distances(cells[:, 0] * cols + cells[:, 1])
        length = dist[:, cells[:, 0] * cols + cells[:, 1]]
        length = np.minimum(length, length.T)
        neighbours = _neighbours(length, k=4)
        view = np.zeros((len(cells), belief.flat.size), bool)
        around = np.zeros_like(view)
        for m, (r, c) in enumerate(cells):
            fans = [self.fan.visible_cells(self.codes, int(r), int(c), h) for h in range(8)]
            h = self.robot.pose.heading if m == 0 else facing((r, c), aims[m][None])
            for mask, seen in ((view[m], fans[h]), (around[m], np.concatenate(fans))):
                idx = belief.index[seen]
                mask[idx[idx >= 0]] = True
        return TopoGraph(cells, aims, neighbours, length.tolist(), view, around, view.any(axis=0))


def _neighbours(length: np.ndarray, k: int) -> list[list[int]]:
    """Each node joined to its ``k`` nearest (both ways), then components joined by their
    shortest links until the graph is connected (unreachable nodes stay isolated)."""
    m = len(length)
    adj = np.zeros((m, m), bool)
    for i in range(m):
        order = [j for j in np.argsort(length[i]) if j != i and np.isfinite(length[i, j])]
        for j in order[:k]:
            adj[i, j] = adj[j, i] = True
    while True:
        n, labels = _components(adj)
        if n <= 1:
            break
        home = labels == labels[0]
        cross = np.where(home[:, None] & ~home[None, :], length, np.inf)
        i, j = np.unravel_index(np.argmin(cross), cross.shape)
        if not np.isfinite(cross[i, j]):
            break
        adj[i, j] = adj[j, i] = True
    return [list(np.flatnonzero(adj[i])) for i in range(m)]


def _components(adj: np.ndarray) -> tuple[int, np.ndarray]:
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    return connected_components(csr_matrix(adj), directed=False)
