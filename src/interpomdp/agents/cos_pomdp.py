"""COS-POMDP (Zheng et al., ICRA 2022), its hierarchical planner, run target by target as the
Inter-POMDP paper adapts it.

As the original (``cospomdp_complete``):

- State: the robot's pose and the current target's cell; correlated objects stay out of the state.
- Belief: an exact histogram over the cells an object can be in (floor and furniture tops), uniform,
  conditioned on every observation (the earlier targets' too).
- Observation: the target and each correlated class, a detected footprint or null, with
  ``Pr(z_i | s) = sum_{s_i} Pr(z_i | s_i) Pr(s_i | s)``; ``Pr(s_i | s)`` is uniform over the cells
  within the training mean distance ``d`` of ``s`` for a close pair (``d < 2 m``), over the cells
  at least ``d`` away for a far one (:mod:`interpomdp.knowledge.correlations`: the few classes of the
  target's scene type).
- High level: POUCT over a topological graph. Places are sampled from the belief mapped to the
  nearest reachable cell (20 samples, at least 1 m apart, the robot's cell always a place) by a
  sampler reseeded at every resampling, so the same belief gives the same graph; each place is
  linked to its nearest 3 (at most 5 links) by shortest paths on the known map. The graph is
  resampled when the belief mass it covers drops below 0.5 (a place covers the cells whose nearest
  reachable cell it is, as the original's; ``cover="view"``: the cells within its view). Actions
  MoveTopo (cost: path length, arriving facing the target), Stay (cost 1; a MoveTopo to the same
  place, so it too turns to face the target), Done (+100 when the target is in view, else -100).
  Rollouts and new nodes prefer Done when it would succeed, the first move that brings the robot
  closer to the target on the graph, and Stay when the target would be seen; as in the original (a
  pomdp_py POUCT built without an ``action_prior``) this prior guides the rollouts only, the tree's
  nodes start at N = 0, Q = 0 (``tree_prior=True`` also seeds new nodes' preferred actions with
  ``n_init`` 10, ``v_init`` 100). Depth 20, 150 simulations, discount 0.95, exploration 100.
- Execution: a subgoal (a place) is followed primitive by primitive, its path replanned after a
  collision; Stay hands each primitive to a local POUCT over the primitives with the same belief
  (only moves that change the pose are legal; rollouts by the original's local action prior: Done
  when it would succeed, the first primitive that brings the robot closer to the target or turns it
  towards it, primitives after which the target would be seen; what a pose sees is predicted by the
  belief update's own sensor model); a detection of the target or of a correlated class ends the
  subgoal.

Deviations, each because our setting differs (also in ``docs/baselines.md``):

- Observations: the original's detector runs on every camera frame; here a look is a Sense, which
  costs a step and counts as a detection for every method alike. COS-POMDP senses on arriving at a
  place (facing where its belief is densest: the original's MoveTopo arrives facing the target) and
  for a Done (the detector confirms or refutes it). Sensing also on the way at informative views
  (``sense_share``) or at nearly every primitive (``sense_share=0``, the closest to the original's
  detector) was measured: the latter succeeds a little more often for eight times the detections
  (``docs/baselines.md``, "Where it fails and why").
- Replanning: the original rebuilds its tree after every primitive, and every primitive brings it
  an observation; here the tree is rebuilt after every primitive that brought one (a Sense) and when
  a subgoal ends, and a Stay's local search then lasts its horizon (20 primitives) at most. In
  between the problem is the same, and redrawing the decision of a 150-simulation search whose
  MoveTopo costs (50-85 cells between rooms) sit within its noise makes it alternate between Stay
  and a far place at every primitive (``replan_every_primitive=True`` does it the original way,
  local searches then end only when the high level picks another subgoal: measured worse,
  ``docs/baselines.md``). The local POUCT's tree is rebuilt at every primitive (the original
  keeps it across its primitives).
- Detector: ours is perfect (TP 1, no false positives), so a seen cell loses all its mass; each
  correlated likelihood keeps ``false_rate`` of an uninformative one, as the original's detector
  (false positives) keeps one misleading reading from zeroing cells. Cells a Sense should have seen
  from a pose but did not (unknown clutter in the way) count as out of view from that pose.
- Multi-object: one target after another in mission order, each with at most its share of the steps
  left (``steps_per_target``; the original caps a search at 100 steps in one room); a target given up is
  searched again, with what is left, once the others are done.
- Sensor: the original's fan has no occlusion (in its belief update and its planners alike); here
  the camera's fan on the agent's map, occluded, in the belief update and in both planners.
- Search region: the object cells the camera can see from somewhere reachable.
- Components of the graph that the nearest-neighbour links leave apart are joined by their shortest
  link (in a many-room house the original's graph is often split between rooms).
- The high level's observation is the target's alone (the original's planner also samples the
  correlated classes' observations; they change its tree's branching, not its model of the target).
- A Done with nothing of the belief in view would only give up the target: the best other action is
  taken instead. Done succeeds in the model when the target is in view (our detector finds it
  anywhere in the 2 m fan); the original's needs it within 0.8 m and within 15 degrees of facing,
  and its Done ends the search (here the Sense confirms or refutes it).
- Correlation distances: the original pools the distances between every pair of instances' centres
  in single-room scenes; here each target instance's distance to the nearest instance (footprint) of
  the other class in the same room (:mod:`interpomdp.knowledge.correlations`).

The high level is planned by the compiled POUCT (:class:`~interpomdp.planning.compiled.TabularPOUCT`)
on an exact lumping of the topological POMDP: target cells seen from the same places, with the same
nearest place, are one target state (the model cannot tell them apart).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.signal import fftconvolve
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, shortest_path

from interpomdp.agents.base import Agent, step, with_overrides
from interpomdp.agents.visiting import Driver
from interpomdp.belief.histogram import HistogramBelief
from interpomdp.errors import ConfigError
from interpomdp.knowledge.correlations import CLOSE_M, CorrelationModel, default_correlations
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.planning import POUCT, PlannerOptions, SearchHooks
from interpomdp.planning.compiled import TabularHooks, TabularPOUCT
from interpomdp.planning.tabular import TabularPOMDP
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

MAX_STUCK = 3  # unreachable places picked in a row before a target is given up
STEP_COST = -REWARD_ACTION  # COS-POMDP's step cost; its Done earns ``declare_reward``


@dataclass(frozen=True)
class COSPOMDPOptions:
    """COS-POMDP's settings; the defaults are the original's AI2-THOR runs."""

    num_sims: int = 150
    max_depth: int = 20
    discount: float = 0.95
    exploration: float = 100.0
    n_init: float = 10.0  # pseudo-count of a preferred action (with ``tree_prior``)
    v_init: float = 100.0  # initial value of a preferred action (with ``tree_prior``)
    # the original's action prior guides rollouts only (its POUCT has no prior in the tree);
    # True also seeds new tree nodes' preferred actions with (n_init, v_init)
    tree_prior: bool = False
    num_places: int = 20  # place samples per topological graph
    place_sep_m: float = 1.0  # least distance between two places
    degree: tuple[int, int] = (3, 5)  # links per place: at least, at most
    cover_threshold: float = 0.5  # resample the graph when it covers less belief mass
    # what a place covers: "nearest", the original's (the cells whose nearest reachable cell it is,
    # so the graph follows the belief at almost every update), or "view" (the cells within its view)
    cover: str = "nearest"
    steps_per_target: int | None = None  # None: the steps left shared evenly by the targets left
    # False: after a Sense, and when a subgoal ends; True: after every primitive, as the original
    # (whose every primitive brings an observation): measured worse (docs/baselines.md)
    replan_every_primitive: bool = False
    # Sense on the way when the view holds this share of the belief mass the best place's view
    # holds (None: only at places and for a Done, as measured best; 0: whenever it holds any)
    sense_share: float | None = None
    false_rate: float = 0.1  # uninformative share of each correlated likelihood
    training_houses: str | None = None  # real houses for the correlation model ($INTERPOMDP_HOUSES)

    @property
    def planner(self) -> PlannerOptions:
        return PlannerOptions(num_sims=self.num_sims, max_depth=self.max_depth,
                              discount=self.discount, exploration=self.exploration)


# -- belief -------------------------------------------------------------------------------------


def _disk(radius: float) -> np.ndarray:
    r = math.ceil(radius)
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return np.hypot(y, x)


class CorrelationalBelief:
    """The histogram over object cells of one target, with COS-POMDP's observation model.

    Args:
        space: (rows, cols) bool, the cells an object can be in.
        correlated: ``(class, mean distance m)`` pairs (close below ``CLOSE_M``).
        cell_m: cell size.
        false_rate: uninformative share mixed into each correlated likelihood.
        known: footprints (bool masks) of classes on the known map (furniture): observed at once.
    """

    def __init__(self, space: np.ndarray, correlated: Sequence[tuple[str, float]], cell_m: float,
                 false_rate: float = 0.1, known: dict[str, np.ndarray] | None = None):
        self.space = space
        self.false_rate = false_rate
        self.flat = np.flatnonzero(space)
        self.index = np.full(space.size, -1)
        self.index[self.flat] = np.arange(self.flat.size)
        self.coords = np.stack(np.unravel_index(self.flat, space.shape), axis=1)
        self.belief = HistogramBelief.uniform(self.flat.size)
        self.version = 0  # bumps with every update
        mask = space.astype(float)
        self.classes = []
        for cls_type, d_m in correlated:
            radius = d_m / cell_m
            dist = _disk(radius)
            close = d_m < CLOSE_M
            kernel = ((dist <= radius) if close else (dist < radius)).astype(float)
            count = np.rint(fftconvolve(mask, kernel, mode="same"))
            norm = count if close else mask.sum() - count
            self.classes.append((cls_type, radius, close, kernel,
                                 np.maximum(norm.reshape(-1)[self.flat], 1.0)))
        self.known = {t: m for t, m in (known or {}).items() if m.any()}
        lik = np.ones(self.flat.size)
        for cls_type, radius, close, _, norm in self.classes:
            if cls_type in self.known:
                lik *= self._detected(self.known[cls_type], radius, close, norm)
        self._apply(lik)

    @property
    def probs(self) -> np.ndarray:
        return self.belief.probs

    def update(self, obs: Observation, target: str) -> None:
        """Bayes' rule for one Sense: the target's null over the seen cells (or its sighting), then
        each correlated class's detection or null."""
        lik = np.ones(self.flat.size)
        seen_idx = self.index[obs.seen]
        lik[seen_idx[seen_idx >= 0]] = 0.0
        sighted = [d.cell for d in (*obs.targets, *obs.landmarks) if d.type == target]
        if sighted:
            lik = np.zeros(self.flat.size)
            for r, c in sighted:
                i = self.index[r * self.space.shape[1] + c]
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
                where = np.zeros(self.space.shape, bool)
                where[tuple(np.asarray(cells).T)] = True
                lik *= self._detected(where, radius, close, norm)
            else:
                inside = np.rint(fftconvolve(seen, kernel, mode="same")).reshape(-1)[self.flat]
                if not close:
                    inside = seen.sum() - inside
                p = np.clip(1.0 - inside / norm, 0.0, 1.0)
                lik *= (1 - self.false_rate) * p + self.false_rate
        self._apply(lik)

    def _detected(self, footprint: np.ndarray, radius: float, close: bool,
                  norm: np.ndarray) -> np.ndarray:
        """``Pr(z_i = footprint | s)``: the distance from ``s`` to the nearest detected footprint
        cell is within (close) or beyond (far) the mean distance."""
        d = ndimage.distance_transform_edt(~footprint).reshape(-1)[self.flat]
        hit = (d <= radius) if close else (d >= radius)
        return (1 - self.false_rate) * hit / norm + self.false_rate / self.flat.size

    def _apply(self, lik: np.ndarray) -> None:
        self.version += 1
        probs = self.belief.probs * lik
        if probs.sum() <= 0:
            log.debug("cos-pomdp: the observations contradict the belief; restarting it")
            probs = np.where(lik > 0, 1.0, 1e-12)
        self.belief = HistogramBelief(probs)


# -- topological high level ---------------------------------------------------------------------


@dataclass
class TopoGraph:
    cells: np.ndarray  # (M, 2) place cells; place 0 was the robot's
    neighbours: list[list[int]]
    length: np.ndarray  # (M, M) path length between places, in cells
    fans: np.ndarray  # (M, 8, n_space) bool: what the camera sees from a place per heading
    around: np.ndarray  # (M, n_space) bool: within view of the place, any heading
    covered: np.ndarray  # (n_space,) bool: covered by some place (``COSPOMDPOptions.cover``)


def sample_places(mass: np.ndarray, nearest: np.ndarray, robot_cell: tuple[int, int],
                  num_samples: int, sep: float, seed: int) -> np.ndarray:
    """The original's place sampler: the belief moved to the nearest reachable cell, ``num_samples``
    draws from it by a generator reseeded with ``seed``, each kept when at least ``sep`` cells from
    the places kept so far; the robot's cell first. ``mass``: per grid cell; ``nearest``: per grid
    cell the flat index of its nearest reachable cell."""
    rows, cols = nearest.shape
    reach = np.bincount(nearest.reshape(-1), weights=mass.reshape(-1), minlength=rows * cols)
    places = [np.array(robot_cell)]
    if reach.sum() > 0:
        cum = np.cumsum(reach) / reach.sum()
        u = np.random.default_rng(seed).random(num_samples)
        for flat in np.minimum(np.searchsorted(cum, u, side="right"), cum.size - 1):
            cell = np.array(divmod(int(flat), cols))
            if min(np.hypot(*(cell - p)) for p in places) >= sep:
                places.append(cell)
    return np.array(places)


def link_places(cells: np.ndarray, length: np.ndarray, degree: tuple[int, int]) -> list[list[int]]:
    """The original's links: each place in turn to its Euclidean nearest until it has ``degree[0]``,
    never past ``degree[1]`` on the other end, only where a path exists; then components joined by
    their shortest path."""
    m = len(cells)
    adj = np.zeros((m, m), bool)
    euclid = np.hypot(cells[:, None, 0] - cells[None, :, 0], cells[:, None, 1] - cells[None, :, 1])
    lo, hi = degree
    for i in range(m):
        need = lo - adj[i].sum()
        if need <= 0:
            continue
        order = [j for j in np.argsort(euclid[i], kind="stable") if j != i and not adj[i, j]]
        for j in order[:need]:
            if adj[j].sum() < hi and np.isfinite(length[i, j]):
                adj[i, j] = adj[j, i] = True
    while True:
        n, labels = connected_components(csr_matrix(adj), directed=False)
        if n <= 1:
            break
        home = labels == labels[0]
        cross = np.where(home[:, None] & ~home[None, :], length, np.inf)
        i, j = np.unravel_index(np.argmin(cross), cross.shape)
        if not np.isfinite(cross[i, j]):
            break  # the rest cannot be reached
        adj[i, j] = adj[j, i] = True
    return [list(map(int, np.flatnonzero(adj[i]))) for i in range(m)]


class TopoPOMDP:
    """COS-POMDP's high-level POMDP on a topological graph, as a :class:`TabularPOMDP`.

    A state is (place, target class, in view): target cells that the same places see and that have
    the same nearest place are one class (an exact lumping: the model treats them alike). Actions
    ``0..M-1`` MoveTopo, ``M`` Stay, ``M + 1`` Done; observation 1 when the target is detected. One
    absorbing terminal state follows Done.
    """

    def __init__(self, graph: TopoGraph, coords: np.ndarray, n_init: float = 0.0,
                 v_init: float = 0.0):
        self.g = graph
        m = self.m = len(graph.cells)
        self.stay, self.done = m, m + 1
        euclid = np.hypot(coords[:, None, 0] - graph.cells[None, :, 0],
                          coords[:, None, 1] - graph.cells[None, :, 1])
        closest = np.argmin(euclid, axis=1)
        signature = np.concatenate([graph.around.T, closest[:, None]], axis=1)
        classes, self.cell_class = np.unique(signature, axis=0, return_inverse=True)
        self.cell_class = self.cell_class.reshape(-1)
        c = self.c = len(classes)
        sees = classes[:, :m].astype(bool)  # (C, M)
        near = classes[:, m]  # (C,)
        n_states = m * c * 2 + 1
        self.terminal_state = n_states - 1
        n_actions = m + 2
        node, cls, view = np.unravel_index(np.arange(n_states - 1), (m, c, 2))
        next_state = np.repeat(np.arange(n_states)[:, None], n_actions, axis=1)
        reward = np.zeros((n_states, n_actions))
        legal = np.zeros((n_states, n_actions), bool)
        adj = np.zeros((m, m), bool)
        for i, nb in enumerate(graph.neighbours):
            adj[i, nb] = True
        for j in range(m):
            ok = adj[node, j]
            legal[:-1, j] = ok
            next_state[:-1, j] = np.where(ok, self.state(j, cls, sees[cls, j]), next_state[:-1, j])
            reward[:-1, j] = -np.maximum(graph.length[node, j], STEP_COST)
        legal[:-1, self.stay] = legal[:-1, self.done] = True
        # Stay is the original's MoveTopo to the same place: the robot turns to face the target
        next_state[:-1, self.stay] = self.state(node, cls, sees[cls, node])
        reward[:-1, self.stay] = -STEP_COST
        next_state[:-1, self.done] = self.terminal_state
        reward[:-1, self.done] = np.where(view == 1, declare_reward(True), declare_reward(False))
        legal[-1, :] = True
        reward = np.where(np.isfinite(reward), reward, -1e3)  # illegal moves only
        observation = np.zeros((n_actions, n_states), np.int64)
        observation[:m + 1, :-1] = view[None, :]
        terminal = np.zeros(n_states, bool)
        terminal[-1] = True
        self.model = TabularPOMDP.deterministic(next_state, reward, observation, 2, terminal, legal)
        # the original's action prior: Done if it would succeed, the first move closer to the
        # target on the graph, Stay if the target would be seen
        geodesic = shortest_path(csr_matrix(np.where(adj, graph.length, 0.0)), directed=False)
        preferred = np.zeros((n_states, n_actions), bool)
        preferred[:-1, self.done] = view == 1
        preferred[:-1, self.stay] = sees[cls, node]
        here = geodesic[node, near[cls]]
        for i in range(m):
            rows = np.flatnonzero(node == i)
            closer = np.full(len(rows), -1)
            for j in reversed(graph.neighbours[i]):  # the first closer neighbour wins
                closer = np.where(geodesic[j, near[cls[rows]]] < here[rows], j, closer)
            hit = closer >= 0
            preferred[rows[hit], closer[hit]] = True
        rollout = np.where(preferred.any(axis=1, keepdims=True), preferred, legal).astype(float)
        self.hooks = TabularHooks(q_init_value=np.where(preferred, v_init, 0.0),
                                  q_init_count=np.where(preferred, n_init, 0.0),
                                  rollout_probs=rollout)

    def state(self, node, cls, view):
        return (np.asarray(node) * self.c + cls) * 2 + np.asarray(view, np.int64)

    def root(self, node: int, probs: np.ndarray, in_view: np.ndarray) -> HistogramBelief:
        """The belief over states at ``node``: the target belief per (class, in view now)."""
        out = np.zeros(self.model.n_states)
        idx = self.state(node, self.cell_class, in_view)
        np.add.at(out, idx, probs)
        return HistogramBelief(out)


class LocalModel:
    """The low level under Stay: primitives on the agent's map, the same target belief, Done as at
    the high level (the target in view). ``view(row, col, heading)``: the target cells (belief
    indices) the camera sees from a pose, by the same sensor model as the belief's update."""

    def __init__(self, blocked: np.ndarray, coords: np.ndarray, view):
        self.blocked = blocked
        self.coords = coords
        self.xy = coords.tolist()
        self._angle = [math.atan2(*HEADINGS[h]) for h in range(8)]
        self.view = view
        self.done = 3
        self.actions = [MOVE_AHEAD, TURN_LEFT, TURN_RIGHT, self.done]
        self._turns = [TURN_LEFT, TURN_RIGHT, self.done]

    def legal_actions(self, state) -> list[int]:
        """As the original's: only the primitives that change the pose (and Done)."""
        r, c, h, _ = state
        return self.actions if self._ahead(r, c, h) is not None else self._turns

    def _ahead(self, r: int, c: int, h: int) -> tuple[int, int] | None:
        """The cell a move ahead reaches on the agent's map (None: blocked)."""
        dr, dc = HEADINGS[h]
        r2, c2 = r + int(dr), c + int(dc)
        if 0 <= r2 < self.blocked.shape[0] and 0 <= c2 < self.blocked.shape[1] and \
                not self.blocked[r2, c2] and not (dr and dc and (
                    self.blocked[r, c2] or self.blocked[r2, c])):
            return r2, c2
        return None

    def _sees(self, r, c, h, target) -> bool:
        return target in self.view(r, c, h)

    def _facing_error(self, r, c, h, target) -> float:
        tr, tc = self.xy[target]
        off = math.atan2(tr - r, tc - c) - self._angle[h]
        return abs(math.atan2(math.sin(off), math.cos(off)))

    def rollout(self, state, depth, context, rng: np.random.Generator) -> int:
        """The original's rollout policy: a random preferred action, else a random legal one.
        Preferred: Done when it would succeed; the first primitive (move ahead, turn left, turn
        right) that brings the robot closer to the target or turns it towards it; a primitive
        after which the target would be seen."""
        r, c, h, target = state
        tr, tc = self.xy[target]
        preferred = [self.done] if self._sees(r, c, h, target) else []
        ahead = self._ahead(r, c, h)
        if ahead is not None and math.hypot(tr - ahead[0], tc - ahead[1]) < math.hypot(
                tr - r, tc - c):
            preferred.append(MOVE_AHEAD)
        else:
            if ahead is not None and self._sees(*ahead, h, target):
                preferred.append(MOVE_AHEAD)
            error = self._facing_error(r, c, h, target)
            for action, h2 in ((TURN_LEFT, (h + 1) % 8), (TURN_RIGHT, (h - 1) % 8)):
                if self._facing_error(r, c, h2, target) < error:
                    preferred.append(action)
                    break
                if self._sees(r, c, h2, target):
                    preferred.append(action)
        options = preferred or self.legal_actions(state)
        return options[int(rng.random() * len(options))]

    def step(self, state, action: int, rng: np.random.Generator):
        r, c, h, target = state
        if action == self.done:
            ok = self._sees(r, c, h, target)
            return state, 0, declare_reward(ok), True
        if action == MOVE_AHEAD:
            r, c = self._ahead(r, c, h) or (r, c)
        else:
            h = (h + (1 if action == TURN_LEFT else -1)) % 8
        return (r, c, h, target), int(self._sees(r, c, h, target)), -STEP_COST, False


class _LocalRoot:
    """Root states of the local POUCT: the robot's pose, the target's cell drawn from the belief."""

    def __init__(self, belief: HistogramBelief, pose):
        self.belief, self.pose = belief, pose

    def sample(self, rng):
        return self.pose.row, self.pose.col, self.pose.heading, self.belief.sample(rng)


# -- the agent -----------------------------------------------------------------------------------


@dataclass
class _Topo:
    """The high level's current graph, its model and planner, and the robot's place on it."""

    graph: TopoGraph | None = None
    model: TopoPOMDP | None = None
    planner: TabularPOUCT | None = None
    node: int = 0
    sampled_at: int = -1  # the belief's version the graph was sampled from


@dataclass
class _Subgoal:
    key: tuple  # (place cell, is a Stay)
    action: int  # its action on the graph it was chosen on
    goal: np.ndarray | None = None  # (rows, cols, 8) arrival poses of a MoveTopo
    path: list[int] | None = None  # primitives still to run
    steps: int = 0  # primitives a Stay's local search has run


@dataclass
class _Mission:
    robot: Robot
    rng: np.random.Generator
    driver: Driver
    correlations: CorrelationModel
    footprints: dict[str, np.ndarray]  # furniture classes on the known map
    history: list[Observation] = field(default_factory=list)
    hidden: dict = field(default_factory=dict)  # pose -> cells its last Sense did not see
    views: dict = field(default_factory=dict)  # pose -> the belief cells in view (local search)
    views_key: tuple = ()  # (map version, Senses) the views were computed for
    graph_seed: int = 0
    graphs: int = 0  # topological graphs sampled (all targets)
    replans: int = 0  # high-level decisions (all targets)


class COSPOMDPAgent(Agent):
    """COS-POMDP in sequence over the mission's targets (options: :class:`COSPOMDPOptions`; a
    ``correlations`` model may be given instead of the fitted one)."""

    name = "cos-pomdp"
    OPTIONS = COSPOMDPOptions

    def __init__(self, options: COSPOMDPOptions | None = None,
                 correlations: CorrelationModel | None = None, **overrides):
        super().__init__()
        if "degree" in overrides:
            overrides["degree"] = tuple(overrides["degree"])
        self.options = with_overrides(options or COSPOMDPOptions(), overrides, self.name)
        self.options.planner  # noqa: B018 - validates the planner settings now
        if self.options.cover not in ("nearest", "view"):
            raise ConfigError(f"cos-pomdp: cover must be 'nearest' or 'view', got "
                              f"{self.options.cover!r}")
        self.correlations = correlations
        self._mission: _Mission | None = None

    def run(self, robot: Robot, rng: np.random.Generator) -> None:
        m = self._mission = self._start(robot, rng)
        targets = list(robot.known.target_types)
        for i, target in enumerate(targets):
            if robot.done or not m.driver.affordable(0):
                break
            if target in robot.found:
                continue
            left = sum(t not in robot.found for t in targets[i:])
            limit = self.options.steps_per_target or robot.steps_left // max(left, 1)
            self._search(m, target, limit)
        for target in targets:  # the targets given up, with what is left
            if robot.done or not m.driver.affordable(0):
                break
            if target not in robot.found:
                self._search(m, target, robot.steps_left)
        if not robot.done:
            robot.declare()

    def _start(self, robot: Robot, rng: np.random.Generator) -> _Mission:
        known = robot.known
        plan = known.plan
        self.cell_m = plan.geometry.cell
        self.fan = FanSensor.make(known.sensor.fov_deg, known.depth_cells)
        driver = Driver(robot, OccupancyMap(known))
        self.space = self._search_region(known, driver)
        correlations = self.correlations or default_correlations(plan.name,
                                                                 self.options.training_houses)
        footprints: dict[str, np.ndarray] = {}
        for f in known.furniture:
            if len(f.cells):
                mask = footprints.setdefault(f.type, np.zeros(known.shape, bool))
                mask[f.cells[:, 0], f.cells[:, 1]] = True
        return _Mission(robot, rng, driver, correlations, footprints,
                        graph_seed=int(rng.integers(2**31)))

    def _search_region(self, known, driver: Driver) -> np.ndarray:
        """The cells an object can be in (floor and furniture tops) that the camera can see from
        somewhere the robot can reach (a target elsewhere could never be found)."""
        plan = known.plan
        codes = driver.occupancy.visibility_codes()
        seen = np.zeros(plan.free.size, bool)
        for r, c in np.argwhere(driver.stand):
            for h in range(0, 8, 2):  # four 90 degree fans see all around
                seen[self.fan.visible_cells(codes, int(r), int(c), h)] = True
        return (plan.room >= 0) & ~plan.wall & seen.reshape(plan.free.shape)

    # -- one target ---------------------------------------------------------------------------------

    def _search(self, m: _Mission, target: str, limit: int) -> None:
        robot, driver, opts = m.robot, m.driver, self.options
        belief = CorrelationalBelief(self.space, m.correlations.correlated(target), self.cell_m,
                                     opts.false_rate, m.footprints)
        for obs in m.history:  # what the earlier targets' Senses showed holds for this one too
            belief.update(obs, target)
        start = robot.steps_left
        top = _Topo()
        subgoal: _Subgoal | None = None
        planned_at = -1  # the belief's version at the last decision
        stuck = 0  # places found unreachable since the last primitive
        while target not in robot.found and not robot.done and driver.affordable(0) \
                and start - robot.steps_left < limit:
            if subgoal is None or opts.replan_every_primitive or belief.version != planned_at:
                planned_at = belief.version
                with self.stats.timed("high"):
                    action = self._decide(m, belief, top)
                if action == top.model.done:  # the detector confirms the target or refutes it
                    subgoal = None
                    self._sense(m, target, belief)
                    continue
                # a subgoal is a place (its cell): it survives a resampled graph that keeps it
                stay = action == top.model.stay
                key = tuple(top.graph.cells[top.node if stay else action]), stay
                if subgoal is None or subgoal.key != key:
                    subgoal = _Subgoal(key, action)
                    if not stay:
                        subgoal.goal = self._arrival(top.graph, action, belief)
            if subgoal.goal is None:  # Stay: the local POUCT's primitive
                primitive = self._local_step(m, belief)
                subgoal.steps += 1
                if primitive is None:  # its Done: look
                    subgoal = None
                    self._sense(m, target, belief)
                    continue
                if not opts.replan_every_primitive and subgoal.steps >= opts.max_depth:
                    subgoal = None  # without replanning, a local search lasts its horizon
            else:
                if not subgoal.path:
                    subgoal.path = driver.nav.plan(robot.pose, subgoal.goal)
                    if subgoal.path is not None and not driver.affordable(len(subgoal.path)):
                        return  # the steps left cannot take it there
                    if subgoal.path is None:
                        stuck += 1
                        if stuck > MAX_STUCK:
                            return  # every place it picks is cut off
                        top.graph = subgoal = None  # unreachable now: resample
                        continue
                    if not subgoal.path:  # already there
                        top.node, subgoal = subgoal.action, None
                        self._sense(m, target, belief)
                        continue
                primitive = subgoal.path.pop(0)
            result = step(robot, primitive, driver.occupancy)
            stuck = 0
            if subgoal is None:
                continue
            if result.collided:
                subgoal.path = None  # replan around what it bumped into
            if subgoal.goal is not None and \
                    subgoal.goal[robot.pose.row, robot.pose.col, robot.pose.heading]:
                top.node, subgoal = subgoal.action, None  # arrived: the place's view
                self._sense(m, target, belief)
            elif self._informative(top.graph, belief):
                if self._sense(m, target, belief):
                    subgoal = None  # a detection ends the subgoal

    def _decide(self, m: _Mission, belief: CorrelationalBelief, top: _Topo) -> int:
        """One high-level decision: resample the graph if it covers too little of the belief,
        then a fresh POUCT tree from the robot's place."""
        opts = self.options
        # the reseeded sampler gives the same places for the same belief: resample only when the
        # belief has changed since
        if top.graph is None or (belief.version != top.sampled_at and belief.probs[
                top.graph.covered].sum() < opts.cover_threshold):
            top.graph, top.sampled_at = self._graph(m, belief), belief.version
            prior = (opts.n_init, opts.v_init) if opts.tree_prior else (0.0, 0.0)
            top.model = TopoPOMDP(top.graph, belief.coords, *prior)
            top.planner = TabularPOUCT(top.model.model, opts.planner, top.model.hooks)
            top.node = 0  # the robot's cell
        planner = top.planner
        planner.reset()  # the original deletes its tree after every update
        in_view = self._in_view(belief)
        action = planner.plan(top.model.root(top.node, belief.probs, in_view), m.rng)
        self.stats.simulations.append(planner.last_stats.simulations)
        m.replans += 1
        if action == top.model.done and not belief.probs[in_view].any():
            # nothing the view holds could be the target: a Done would only give up
            values = planner.root_action_values()
            values.pop(top.model.done)
            action = max(values, key=values.__getitem__)
        return action

    def _sense(self, m: _Mission, target: str, belief: CorrelationalBelief) -> bool:
        """One Sense; True when it detected the target or a correlated class."""
        if m.robot.done or m.robot.steps_left < 2:
            return False
        pose = m.robot.pose
        predicted = self.fan.visible_cells(self._codes(), pose.row, pose.col, pose.heading)
        obs = m.driver.sense()
        m.history.append(obs)
        # what its map said it would see but did not (unknown clutter in the way) stays hidden
        m.hidden[pose] = np.setdiff1d(predicted, obs.seen)
        belief.update(obs, target)
        watched = {target, *(c for c, *_ in belief.classes)}
        return any(d.type in watched for d in (*obs.targets, *obs.landmarks))

    def _in_view(self, belief: CorrelationalBelief) -> np.ndarray:
        """(n_space,) bool: the belief's cells the camera sees from the robot's pose now."""
        pose = self.robot_pose
        out = np.zeros(belief.flat.size, bool)
        out[list(self._view_of(belief, pose.row, pose.col, pose.heading))] = True
        return out

    def _view_of(self, belief: CorrelationalBelief, r: int, c: int, h: int) -> frozenset[int]:
        """The belief's cells the camera sees from a pose on the agent's map, less what a Sense
        from that pose missed (cached while the map and the Senses stay the same)."""
        m = self._mission
        key = (m.driver.occupancy.version, len(m.history))
        if m.views_key != key:
            m.views, m.views_key = {}, key
        out = m.views.get((r, c, h))
        if out is None:
            seen = self.fan.visible_cells(self._codes(), r, c, h)
            hidden = m.hidden.get(Pose(r, c, h))
            if hidden is not None:
                seen = np.setdiff1d(seen, hidden)
            idx = belief.index[seen]
            out = m.views[(r, c, h)] = frozenset(idx[idx >= 0].tolist())
        return out

    def _informative(self, graph: TopoGraph, belief: CorrelationalBelief) -> bool:
        """Whether the view now would be worth a Sense: it holds at least ``sense_share`` of the
        belief mass that the best view from a place holds."""
        share = self.options.sense_share
        if share is None:
            return False
        best = float((graph.fans.reshape(-1, belief.flat.size) @ belief.probs).max())
        here = float(belief.probs[self._in_view(belief)].sum())
        return here > 0 and here >= share * best

    @property
    def robot_pose(self):
        return self._mission.robot.pose

    def _codes(self) -> np.ndarray:
        return self._mission.driver.occupancy.visibility_codes()

    def _arrival(self, graph: TopoGraph, place: int, belief: CorrelationalBelief) -> np.ndarray:
        """Arrival poses of a MoveTopo: the place, facing the heading whose view holds most belief
        (the original's MoveTopo arrives facing the target)."""
        r, c = graph.cells[place]
        heading = int(np.argmax(graph.fans[place].astype(float) @ belief.probs))
        goal = np.zeros((*self.space.shape, 8), bool)
        goal[r, c, heading] = True
        return goal

    def _local_step(self, m: _Mission, belief: CorrelationalBelief) -> int | None:
        """One primitive of the local POUCT under Stay (None: it chose Done)."""
        model = LocalModel(m.driver.occupancy.blocked, belief.coords,
                           lambda r, c, h: self._view_of(belief, r, c, h))
        with self.stats.timed("low"):
            planner = POUCT(model, self.options.planner, SearchHooks(rollout_policy=model.rollout))
            action = planner.plan(_LocalRoot(belief.belief, m.robot.pose), m.rng)
            self.stats.simulations.append(planner.last_stats.simulations)
            if action == model.done and not belief.probs[self._in_view(belief)].any():
                # as at the high level: a Done with nothing of the belief in view would only give up
                values = planner.root_action_values()
                values.pop(model.done, None)
                action = max(values, key=values.__getitem__) if values else TURN_LEFT
        return None if action == model.done else action

    def _graph(self, m: _Mission, belief: CorrelationalBelief) -> TopoGraph:
        """Places sampled from the belief (the reseeded sampler), linked, with their views."""
        m.graphs += 1
        driver = m.driver
        stand = driver.stand
        _, (nr, nc) = ndimage.distance_transform_edt(~stand, return_indices=True)
        nearest = nr * stand.shape[1] + nc
        mass = np.zeros(self.space.size)
        mass[belief.flat] = belief.probs
        cells = sample_places(mass.reshape(self.space.shape), nearest, m.robot.pose.cell,
                              self.options.num_places, self.options.place_sep_m / self.cell_m,
                              m.graph_seed)
        flat = cells[:, 0] * self.space.shape[1] + cells[:, 1]
        length = driver.nav.cell_distances(flat)[:, flat]
        length = np.minimum(length, length.T)
        neighbours = link_places(cells, length, self.options.degree)
        codes = self._codes()
        fans = np.zeros((len(cells), 8, belief.flat.size), bool)
        for i, (r, c) in enumerate(cells):
            for h in range(8):
                idx = belief.index[self.fan.visible_cells(codes, int(r), int(c), h)]
                fans[i, h, idx[idx >= 0]] = True
        around = fans.any(axis=1)
        if self.options.cover == "view":
            covered = around.any(axis=0)
        else:  # the original's: the cells mapped to a place (their nearest reachable cell)
            covered = np.isin(nearest.reshape(-1)[belief.flat], flat)
        return TopoGraph(cells, neighbours, length, fans, around, covered)
