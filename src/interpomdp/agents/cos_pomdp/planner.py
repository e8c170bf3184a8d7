"""COS-POMDP's hierarchical planner (the paper's section IV-C).

High level: POUCT over a topological graph. Places are sampled from the belief mapped to the
nearest reachable cell (20 samples, at least 1 m apart, the robot's cell always a place) by a
sampler reseeded at every resampling, so the same belief gives the same graph; each place is linked
to its nearest 3 (at most 5 links) by shortest paths on the known map, and components the links
leave apart are joined by their shortest link. Actions MoveTopo (cost: path length, arriving facing
the target), Stay (cost 1; a MoveTopo to the same place, so it too turns to face the target), Done
(+100 when the target is in view within the Done distance, else -100). Rollouts prefer Done when it
would succeed, the first move that brings the robot closer to the target on the graph, and Stay when
the target would be seen; as in the original (a pomdp_py POUCT built without an ``action_prior``)
this prior guides the rollouts only. It is planned by the compiled POUCT
(:class:`~interpomdp.planning.compiled.TabularPOUCT`) on an exact lumping of the topological POMDP:
target cells seen from the same places (and within the Done distance of the same places), with the
same nearest place, are one target state (the model cannot tell them apart).

Low level: under Stay, a POUCT over the primitives with the same belief (only moves that change the
pose are legal; rollouts by the original's local action prior).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, shortest_path

from interpomdp.belief.histogram import HistogramBelief
from interpomdp.planning.compiled import TabularHooks
from interpomdp.planning.tabular import TabularPOMDP
from interpomdp.robot import MOVE_AHEAD, REWARD_ACTION, TURN_LEFT, TURN_RIGHT, declare_reward
from interpomdp.world.grid import HEADINGS

STEP_COST = -REWARD_ACTION  # COS-POMDP's step cost; its Done earns ``declare_reward``


@dataclass
class TopoGraph:
    cells: np.ndarray  # (M, 2) place cells; place 0 was the robot's
    neighbours: list[list[int]]
    length: np.ndarray  # (M, M) path length between places, in cells
    fans: np.ndarray  # (M, 8, n_space) bool: what the camera sees from a place per heading
    around: np.ndarray  # (M, n_space) bool: within view of the place, any heading
    covered: np.ndarray  # (n_space,) bool: covered by some place (``COSPOMDPOptions.cover``)
    close: np.ndarray | None = None  # (M, n_space) bool: in view and within the Done distance
    # (None: ``around``, a Done succeeds anywhere in view)

    @property
    def reach(self) -> np.ndarray:
        return self.around if self.close is None else self.close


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

    A state is (place, target class, view): target cells that the same places see (and hold
    within the Done distance) and that have the same nearest place are one class (an exact
    lumping: the model treats them alike); view 0 out of view, 1 in view, 2 in view within the Done
    distance. Actions ``0..M-1`` MoveTopo, ``M`` Stay, ``M + 1`` Done (it succeeds in view 2);
    observation 1 when the target is detected. One absorbing terminal state follows Done.
    """

    def __init__(self, graph: TopoGraph, coords: np.ndarray, n_init: float = 0.0,
                 v_init: float = 0.0):
        self.g = graph
        m = self.m = len(graph.cells)
        self.stay, self.done = m, m + 1
        euclid = np.hypot(coords[:, None, 0] - graph.cells[None, :, 0],
                          coords[:, None, 1] - graph.cells[None, :, 1])
        closest = np.argmin(euclid, axis=1)
        signature = np.concatenate([graph.around.T, graph.reach.T, closest[:, None]], axis=1)
        # the rows as bytes: one sort of n_space keys instead of a lexicographic sort of columns
        keys = np.packbits(np.concatenate([graph.around.T, graph.reach.T], axis=1), axis=1)
        keys = np.concatenate([keys, closest[:, None].astype(">u2").view(np.uint8)], axis=1)
        _, first, self.cell_class = np.unique(keys.view(f"V{keys.shape[1]}").reshape(-1),
                                              return_index=True, return_inverse=True)
        self.cell_class = self.cell_class.reshape(-1)
        classes = signature[first]
        c = self.c = len(classes)
        # (C, M): 0 out of view of a place, 1 in view, 2 in view within the Done distance
        sees = classes[:, :m].astype(np.int64) + classes[:, m:2 * m].astype(np.int64)
        near = classes[:, 2 * m]  # (C,)
        n_states = m * c * 3 + 1
        self.terminal_state = n_states - 1
        n_actions = m + 2
        node, cls, view = np.unravel_index(np.arange(n_states - 1), (m, c, 3))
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
        reward[:-1, self.done] = np.where(view == 2, declare_reward(True), declare_reward(False))
        legal[-1, :] = True
        reward = np.where(np.isfinite(reward), reward, -1e3)  # illegal moves only
        observation = np.zeros((n_actions, n_states), np.int64)
        observation[:m + 1, :-1] = (view > 0)[None, :]
        terminal = np.zeros(n_states, bool)
        terminal[-1] = True
        self.model = TabularPOMDP.deterministic(next_state, reward, observation, 2, terminal, legal)
        # the original's action prior: Done if it would succeed, the first move closer to the
        # target on the graph, Stay if the target would be seen
        geodesic = shortest_path(csr_matrix(np.where(adj, graph.length, 0.0)), directed=False)
        preferred = np.zeros((n_states, n_actions), bool)
        preferred[:-1, self.done] = view == 2
        preferred[:-1, self.stay] = sees[cls, node] > 0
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
        return (np.asarray(node) * self.c + cls) * 3 + np.asarray(view, np.int64)

    def root(self, node: int, probs: np.ndarray, in_view: np.ndarray) -> HistogramBelief:
        """The belief over states at ``node``: the target belief per (class, view now: 0, 1, 2
        as the states')."""
        out = np.zeros(self.model.n_states)
        idx = self.state(node, self.cell_class, in_view)
        np.add.at(out, idx, probs)
        return HistogramBelief(out)


class LocalModel:
    """The low level under Stay: primitives on the agent's map, the same target belief, Done as at
    the high level (the target in view, within ``done_cells`` when given). ``view(row, col,
    heading)``: the target cells (belief indices) the camera sees from a pose, by the same sensor
    model as the belief's update."""

    def __init__(self, blocked: np.ndarray, coords: np.ndarray, view, done_cells: float | None = None):
        self.blocked = blocked
        self.done_cells = done_cells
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

    def _succeeds(self, r, c, h, target) -> bool:
        """Whether a Done would succeed: the target in view (within the Done distance)."""
        if self.done_cells is not None:
            tr, tc = self.xy[target]
            if math.hypot(tr - r, tc - c) > self.done_cells:
                return False
        return self._sees(r, c, h, target)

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
        preferred = [self.done] if self._succeeds(r, c, h, target) else []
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
            ok = self._succeeds(r, c, h, target)
            return state, 0, declare_reward(ok), True
        if action == MOVE_AHEAD:
            r, c = self._ahead(r, c, h) or (r, c)
        else:
            h = (h + (1 if action == TURN_LEFT else -1)) % 8
        return (r, c, h, target), int(self._sees(r, c, h, target)), -STEP_COST, False


class LocalRoot:
    """Root states of the local POUCT: the robot's pose, the target's cell drawn from the belief."""

    def __init__(self, belief: HistogramBelief, pose):
        self.belief, self.pose = belief, pose

    def sample(self, rng):
        return self.pose.row, self.pose.col, self.pose.heading, self.belief.sample(rng)
