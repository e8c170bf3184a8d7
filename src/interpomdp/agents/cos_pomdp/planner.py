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
same closest place (:func:`closest_places`), are one target state (the model cannot tell them apart).

Low level: under Stay, a POUCT over the primitives with the same belief (only moves that change the
pose are legal; rollouts by the original's local action prior), compiled with numba: the search of
:class:`~interpomdp.planning.pouct.POUCT` on a model whose view test is the belief update's camera
(``FanSensor.visible_cells``'s rays on the agent's map, less what a look from that pose missed),
each pose's view cast once and kept until the map changes within its reach (:class:`PoseViews`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, shortest_path

from interpomdp.belief.histogram import HistogramBelief
from interpomdp.belief.sampling import cumulative
from interpomdp.maps.per_house import PerHouse, digest
from interpomdp.planning.compiled import TabularHooks
from interpomdp.planning.tabular import TabularPOMDP
from interpomdp.robot import (
    MOVE_AHEAD,
    REWARD_ACTION,
    REWARD_DECLARE_FAILURE,
    REWARD_DECLARE_SUCCESS,
    TURN_LEFT,
    TURN_RIGHT,
    declare_reward,
)
from interpomdp.world.grid import HARD, HEADINGS
from interpomdp.world.visibility import FanSensor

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


def closest_places(graph: TopoGraph, coords: np.ndarray) -> np.ndarray:
    """(n,) per target cell its closest place on the graph: the Euclidean nearest of the places
    that see it, the Euclidean nearest where none does (the rule a cell's place follows, as the
    original's ``closest_node``, whose unoccluded sensor sees a target from its nearest place)."""
    euclid = np.hypot(coords[:, None, 0] - graph.cells[None, :, 0],
                      coords[:, None, 1] - graph.cells[None, :, 1])
    seen_from = np.where(graph.around.T, euclid, np.inf)
    return np.where(graph.around.any(axis=0), np.argmin(seen_from, axis=1), np.argmin(euclid, axis=1))


class TopoPOMDP:
    """COS-POMDP's high-level POMDP on a topological graph, as a :class:`TabularPOMDP`.

    A state is (place, target class, view): target cells that the same places see (and hold
    within the Done distance) and that have the same closest place are one class (an exact
    lumping: the model treats them alike); view 0 out of view, 1 in view, 2 in view within the Done
    distance. Actions ``0..M-1`` MoveTopo, ``M`` Stay, ``M + 1`` Done (it succeeds in view 2);
    observation 1 when the target is detected. One absorbing terminal state follows Done.
    """

    def __init__(self, graph: TopoGraph, coords: np.ndarray, n_init: float = 0.0,
                 v_init: float = 0.0):
        self.g = graph
        m = self.m = len(graph.cells)
        self.stay, self.done = m, m + 1
        closest = closest_places(graph, coords)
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


# -- low level: the local POUCT under Stay, compiled ----------------------------------------------
# A state is (row, col, heading, target): the robot's pose and the target's belief index; actions
# MOVE_AHEAD, TURN_LEFT, TURN_RIGHT and DONE; observation 1 when the target is in view.

DONE = 3


@numba.njit(cache=True)
def _ahead(blocked, headings, r, c, h):
    """The cell a move ahead reaches on the agent's map ((-1, -1): blocked)."""
    dr, dc = headings[h, 0], headings[h, 1]
    r2, c2 = r + dr, c + dc
    if not (0 <= r2 < blocked.shape[0] and 0 <= c2 < blocked.shape[1]) or blocked[r2, c2]:
        return -1, -1
    if dr != 0 and dc != 0 and (blocked[r, c2] or blocked[r2, c]):
        return -1, -1
    return r2, c2


@numba.njit(cache=True)
def _ray(codes, offsets, within, r, c, h, ray, out):
    """The cells (flat) one ray of the camera at (r, c, h) sees, into ``out``; returns how many:
    ``FanSensor.visible_cells``'s rule (a hard cell stops the ray and is seen, a ray runs across
    the top of the furniture it enters and stops where it leaves it)."""
    rows, cols = codes.shape
    item, entered, n = -100, False, 0
    for k in range(offsets.shape[2]):
        rr, cc = r + offsets[h, ray, k, 0], c + offsets[h, ray, k, 1]
        inside = within[h, ray, k] and 0 <= rr < rows and 0 <= cc < cols
        code = codes[rr, cc] if inside else HARD
        if entered and code != item:
            break
        if not entered and code >= 0:
            entered, item = True, code
        if inside:
            out[n] = rr * cols + cc
            n += 1
        if code == HARD:
            break
    return n


@numba.njit(cache=True)
def _set_bit(bits, b):
    bits[b >> 6] |= np.uint64(1) << np.uint64(b & 63)


@numba.njit(cache=True)
def _has_bit(bits, b):
    return (bits[b >> 6] >> np.uint64(b & 63)) & np.uint64(1) == np.uint64(1)


@numba.njit(cache=True)
def _fill_view(codes, offsets, within, half, r, c, headings, bits):
    """Set in ``bits`` (zeroed first) the cells the camera at (r, c) sees facing each of
    ``headings``, the robot's own cell included: bit ``(dr + half) * (2 half + 1) + dc + half`` for
    the cell at offset (dr, dc)."""
    cols = codes.shape[1]
    side = 2 * half + 1
    bits[:] = 0
    _set_bit(bits, half * side + half)
    buffer = np.empty(offsets.shape[2], np.int64)
    for h in headings:
        for ray in range(offsets.shape[1]):
            for k in range(_ray(codes, offsets, within, r, c, h, ray, buffer)):
                dr, dc = buffer[k] // cols - r, buffer[k] % cols - c
                _set_bit(bits, (dr + half) * side + dc + half)


@numba.njit(cache=True)
def _sees(env, r, c, h, tr, tc):
    """Whether the camera at (r, c, h) sees cell (tr, tc): ``FanSensor.visible_cells`` on the
    agent's map, by the pose's bitset of :class:`PoseViews` (cast on first use), less the cells
    a look from that pose missed (``hidden``: sorted keys ``pose * n_cells + cell``)."""
    codes, offsets, within, hidden = env[1], env[2], env[3], env[4]
    half, known, bits = env[7], env[8], env[9]
    dr, dc = tr - r, tc - c
    if abs(dr) > half or abs(dc) > half:
        return False
    rows, cols = codes.shape
    pose = (r * cols + c) * 8 + h
    if not known[pose]:
        _fill_view(codes, offsets, within, half, r, c, np.array([h]), bits[pose])
        known[pose] = True
    if not _has_bit(bits[pose], (dr + half) * (2 * half + 1) + dc + half):
        return False
    if hidden.size:
        key = pose * (rows * cols) + tr * cols + tc
        i = np.searchsorted(hidden, key)
        if i < hidden.size and hidden[i] == key:
            return False
    return True


@numba.njit(cache=True)
def _mark_view(bits, half, r, c, out):
    """Mark in ``out`` the cells of the bitset ``bits`` of a view from (r, c) (:func:`_fill_view`)."""
    rows, cols = out.shape
    side = 2 * half + 1
    for dr in range(-half, half + 1):
        for dc in range(-half, half + 1):
            if 0 <= r + dr < rows and 0 <= c + dc < cols and \
                    _has_bit(bits, (dr + half) * side + dc + half):
                out[r + dr, c + dc] = True


@numba.njit(cache=True)
def _refresh_nearest(codes, offsets, within, headings, half, stand, dirty, seen, best):
    """:class:`NearestViews`' update: recast the views of the ``dirty`` cells (``seen``: per cell
    its bitset of what a camera there sees facing ``headings``; zero unless it stands in
    ``stand``), then recompute ``best`` for every cell those views held before or hold now."""
    rows, cols = codes.shape
    side = 2 * half + 1
    affected = np.zeros(rows * cols, np.bool_)
    for cell in dirty:
        r, c = cell // cols, cell % cols
        _mark_view(seen[cell], half, r, c, affected.reshape(rows, cols))  # what it saw
        if stand[r, c]:
            _fill_view(codes, offsets, within, half, r, c, headings, seen[cell])
            _mark_view(seen[cell], half, r, c, affected.reshape(rows, cols))  # what it sees now
        else:
            seen[cell, :] = 0
    for t in np.flatnonzero(affected):
        tr, tc = t // cols, t % cols
        nearest, d_best = -1, np.inf
        for r in range(max(tr - half, 0), min(tr + half + 1, rows)):  # row-major: ties to the first
            for c in range(max(tc - half, 0), min(tc + half + 1, cols)):
                if stand[r, c] and _has_bit(seen[r * cols + c], (tr - r + half) * side + tc - c + half):
                    d = (tr - r) ** 2 + (tc - c) ** 2
                    if d < d_best:
                        nearest, d_best = r * cols + c, d
        best[t] = nearest


@numba.njit(cache=True)
def _faces_closer(headings, dr, dc, h2, h):
    """Whether heading ``h2`` points closer (by angle) than ``h`` to the offset (dr, dc) ((0, 0)
    as (0, 1), as ``atan2(0, 0) = 0``): the cosines ``v.u / |u|`` compared as signed squares in
    integers, so never a rounding; the same answer as comparing the angles
    ``|atan2(sin(a - b), cos(a - b))|`` in floating point, whose rounding cannot reach the gap
    between two headings' errors at a grid offset."""
    if dr == 0 and dc == 0:
        dc = 1
    p = dr * headings[h2, 0] + dc * headings[h2, 1]
    q = dr * headings[h, 0] + dc * headings[h, 1]
    norm2 = headings[h2, 0] ** 2 + headings[h2, 1] ** 2
    norm = headings[h, 0] ** 2 + headings[h, 1] ** 2
    return p * abs(p) * norm > q * abs(q) * norm2


@numba.njit(cache=True)
def _succeeds(env, r, c, h, tr, tc):
    """Whether a Done would succeed: the target in view (within ``done_cells`` when >= 0)."""
    done_cells = env[6]
    if done_cells >= 0 and math.hypot(tr - r, tc - c) > done_cells:
        return False
    return _sees(env, r, c, h, tr, tc)


@numba.njit(cache=True)
def _rollout_action(env, r, c, h, tr, tc, rng):
    """The original's rollout policy: a random preferred action, else a random legal one.
    Preferred: Done when it would succeed; the first primitive (move ahead, turn left, turn right)
    that brings the robot closer to the target or turns it towards it; a primitive after which the
    target would be seen."""
    blocked, headings = env[0], env[5]
    options = np.empty(4, np.int64)
    n = 0
    if _succeeds(env, r, c, h, tr, tc):
        options[n] = DONE
        n += 1
    ar, ac = _ahead(blocked, headings, r, c, h)
    if ar >= 0 and math.hypot(tr - ar, tc - ac) < math.hypot(tr - r, tc - c):
        options[n] = MOVE_AHEAD
        n += 1
    else:
        if ar >= 0 and _sees(env, ar, ac, h, tr, tc):
            options[n] = MOVE_AHEAD
            n += 1
        for action in (TURN_LEFT, TURN_RIGHT):
            h2 = (h + 1) % 8 if action == TURN_LEFT else (h + 7) % 8
            if _faces_closer(headings, tr - r, tc - c, h2, h):
                options[n] = action
                n += 1
                break
            if _sees(env, r, c, h2, tr, tc):
                options[n] = action
                n += 1
    if n == 0:  # the legal actions
        if ar >= 0:
            options[n] = MOVE_AHEAD
            n += 1
        for action in (TURN_LEFT, TURN_RIGHT, DONE):
            options[n] = action
            n += 1
    return options[int(rng.random() * n)]


@numba.njit(cache=True)
def _local_step(env, r, c, h, tr, tc, action):
    """One step of the local model: (row, col, heading, observation, reward, terminal)."""
    blocked, headings = env[0], env[5]
    if action == DONE:
        ok = _succeeds(env, r, c, h, tr, tc)
        return r, c, h, 0, REWARD_DECLARE_SUCCESS if ok else REWARD_DECLARE_FAILURE, True
    if action == MOVE_AHEAD:
        ar, ac = _ahead(blocked, headings, r, c, h)
        if ar >= 0:
            r, c = ar, ac
    else:
        h = (h + 1) % 8 if action == TURN_LEFT else (h + 7) % 8
    seen = _sees(env, r, c, h, tr, tc)
    return r, c, h, 1 if seen else 0, -STEP_COST, False


@numba.njit(cache=True)
def _local_search(env, coords, r0, c0, h0, targets, max_depth, gamma, explore, rng):
    """POUCT from the robot's pose, one simulation per root target in ``targets``; returns the
    root's (Q, N) per action (N = -1 for an illegal action). The tree is the one of
    :class:`~interpomdp.planning.pouct.POUCT`: a node per new history, its legal actions fixed at
    its first state (only moves that change the pose, and Done), UCB1, rollouts by
    :func:`_rollout_action`."""
    blocked, headings = env[0], env[5]
    cap = targets.size + 1
    v_visits = np.zeros(cap)
    legal = np.zeros((cap, 4), np.bool_)
    q_n = np.zeros((cap, 4))
    q_v = np.zeros((cap, 4))
    child = np.full((cap, 4, 2), -1, np.int64)
    path_v = np.zeros(max_depth, np.int64)
    path_a = np.zeros(max_depth, np.int64)
    rewards = np.zeros(max_depth)
    legal[0, 1:] = True
    legal[0, 0] = _ahead(blocked, headings, r0, c0, h0)[0] >= 0
    nodes = 1
    for sim in range(targets.size):
        tr, tc = coords[targets[sim], 0], coords[targets[sim], 1]
        r, c, h = r0, c0, h0
        v, depth, tail = 0, 0, 0.0
        while True:
            log_n = math.log(v_visits[v] + 1.0)
            a, best = -1, -np.inf
            for qa in range(4):
                if not legal[v, qa]:
                    continue
                if q_n[v, qa] == 0.0:
                    a = qa
                    break
                score = q_v[v, qa] + explore * math.sqrt(log_n / q_n[v, qa])
                if score > best:
                    best, a = score, qa
            r, c, h, obs, reward, done = _local_step(env, r, c, h, tr, tc, a)
            path_v[depth], path_a[depth], rewards[depth] = v, a, reward
            depth += 1
            if done or depth >= max_depth:
                break
            nxt = child[v, a, obs]
            if nxt < 0:
                child[v, a, obs] = nodes
                legal[nodes, 1:] = True
                legal[nodes, 0] = _ahead(blocked, headings, r, c, h)[0] >= 0
                nodes += 1
                scale, d = 1.0, depth
                while d < max_depth:
                    action = _rollout_action(env, r, c, h, tr, tc, rng)
                    r, c, h, _, reward, done = _local_step(env, r, c, h, tr, tc, action)
                    tail += scale * reward
                    scale *= gamma
                    d += 1
                    if done:
                        break
                break
            v = nxt
        ret = tail
        for i in range(depth - 1, -1, -1):
            ret = rewards[i] + gamma * ret
            v, a = path_v[i], path_a[i]
            q_n[v, a] += 1.0
            q_v[v, a] += (ret - q_v[v, a]) / q_n[v, a]
            v_visits[v] += 1.0
    return q_v[0], np.where(legal[0], q_n[0], -1.0)


def hidden_keys_of(hidden: dict, shape: tuple[int, int]) -> np.ndarray:
    """The sorted keys ``pose * n_cells + cell`` of ``hidden`` (pose -> flat cells) for
    :func:`_sees`."""
    rows, cols = shape
    keys = [((p.row * cols + p.col) * 8 + p.heading) * (rows * cols) + np.asarray(cells, np.int64)
            for p, cells in hidden.items()]
    return np.unique(np.concatenate(keys)).astype(np.int64) if keys else np.zeros(0, np.int64)


def _changed_near(old: np.ndarray, new: np.ndarray, reach: int) -> np.ndarray:
    """(rows, cols) bool: the cells within ``reach`` (Chebyshev) of a cell whose code differs."""
    near = np.zeros(new.shape, bool)
    for r, c in np.argwhere(old != new):
        near[max(r - reach, 0):r + reach + 1, max(c - reach, 0):c + reach + 1] = True
    return near


def _view_window(fan: FanSensor) -> tuple[int, int]:
    """The fan's reach (Chebyshev, cells) and the 64-bit words of a view's bitset over the square
    window of that reach around the camera (:func:`_fill_view`)."""
    half = int(np.abs(fan.offsets[fan.within]).max())
    return half, ((2 * half + 1) ** 2 + 63) // 64


class PoseViews:
    """What the camera sees from each pose on the agent's map, for the local search's view test:
    per pose a bitset over the cells within the fan's reach, cast on first use and kept until a
    cell within that reach changes its visibility code (:meth:`update`)."""

    def __init__(self, fan: FanSensor, codes: np.ndarray):
        self.half, words = _view_window(fan)
        self.codes = np.array(codes)
        self.known = np.zeros(codes.size * 8, np.bool_)
        self.bits = np.zeros((codes.size * 8, words), np.uint64)

    def update(self, codes: np.ndarray) -> None:
        """Forget the poses that a change of ``codes`` since the last update may have altered."""
        if codes.shape != self.codes.shape:
            raise ValueError(f"PoseViews of a {self.codes.shape} map given codes of {codes.shape}")
        near = _changed_near(self.codes, codes, self.half)
        if near.any():
            self.known.reshape(*codes.shape, 8)[near] = False
            self.codes = np.array(codes)


class NearestViews:
    """Per cell, its nearest standing cell (Euclidean; ties to the first in row-major order) whose
    camera sees it facing one of ``headings``, kept as the map changes: an update recasts the views
    of the standing cells within the fan's reach of a changed code (and of those that stopped or
    started standing), and recomputes the cells those views held before or hold now.

    :meth:`of` starts a mission's table from a copy of the one kept for the same known map (a few
    maps per process), so only the first mission in a house casts every view."""

    kept: ClassVar[PerHouse[NearestViews]] = PerHouse()

    def __init__(self, fan: FanSensor, shape: tuple[int, int], headings=(0, 2, 4, 6)):
        self.fan = fan
        self.headings = np.asarray(headings, np.int64)
        self.half, words = _view_window(fan)
        self.codes: np.ndarray | None = None
        self.stand = np.zeros(shape, bool)
        self.seen = np.zeros((shape[0] * shape[1], words), np.uint64)
        self.best = np.full(shape, -1, np.int64)

    @classmethod
    def of(cls, fan: FanSensor, codes: np.ndarray, stand: np.ndarray) -> NearestViews:
        """A table of ``codes`` and ``stand``: a copy of the one kept for them, made if none is."""
        def make() -> NearestViews:
            table = cls(fan, codes.shape)
            table.table(codes, stand)
            return table

        kept = cls.kept.get(digest(fan.fov_deg, fan.depth, codes, stand), make)
        out = cls(fan, codes.shape)
        out.codes, out.stand = kept.codes.copy(), kept.stand.copy()
        out.seen, out.best = kept.seen.copy(), kept.best.copy()
        return out

    def table(self, codes: np.ndarray, stand: np.ndarray) -> np.ndarray:
        """(rows, cols) per cell the flat index of its nearest standing cell that sees it (-1:
        none does), on the map of ``codes`` with the standing cells ``stand``; read-only."""
        if codes.shape != self.stand.shape or stand.shape != self.stand.shape:
            raise ValueError(f"NearestViews of a {self.stand.shape} map given codes of {codes.shape}"
                             f" and standing cells of {stand.shape}")
        moved = self.stand != stand
        if self.codes is not None:
            moved |= _changed_near(self.codes, codes, self.half) & (self.stand | stand)
        else:
            moved |= stand
        if moved.any():
            _refresh_nearest(np.ascontiguousarray(codes), self.fan.offsets, self.fan.within,
                             self.headings, self.half, np.ascontiguousarray(stand),
                             np.flatnonzero(moved), self.seen, self.best.reshape(-1))
        self.codes, self.stand = np.array(codes), np.array(stand, bool)
        out = self.best.view()
        out.flags.writeable = False
        return out


class LocalModel:
    """The low level under Stay: primitives on the agent's map, the same target belief, Done as at
    the high level (the target in view, within ``done_cells`` when given); what a pose sees is
    the belief update's own sensor model (the camera's fan on the agent's map, ``codes``, less the
    cells a look from that pose missed: ``hidden``, pose -> flat cells), read from ``views`` (the
    poses' views cast so far; made afresh when not given)."""

    def __init__(self, blocked: np.ndarray, codes: np.ndarray, fan: FanSensor, coords: np.ndarray,
                 hidden: dict | np.ndarray | None = None, done_cells: float | None = None,
                 views: PoseViews | None = None):
        hidden_keys = hidden if isinstance(hidden, np.ndarray) else hidden_keys_of(hidden or {},
                                                                                   codes.shape)
        if views is None:
            views = PoseViews(fan, codes)
        else:
            views.update(codes)
        self.env = (np.ascontiguousarray(blocked), np.ascontiguousarray(codes), fan.offsets,
                    fan.within, hidden_keys, HEADINGS.astype(np.int64),
                    -1.0 if done_cells is None else float(done_cells), views.half, views.known,
                    views.bits)
        self.coords = np.ascontiguousarray(coords, np.int64)
        self.done = DONE

    def plan(self, pose, belief: HistogramBelief, options, rng: np.random.Generator):
        """One decision: ``options.num_sims`` simulations (root targets drawn from ``belief``);
        returns the best visited root action and the root's values per legal action."""
        targets = np.searchsorted(cumulative(belief.probs), rng.random(options.num_sims),
                                  side="right").astype(np.int64)
        q, n = _local_search(self.env, self.coords, pose.row, pose.col, pose.heading, targets,
                             options.max_depth, options.discount, options.exploration, rng)
        values = {a: float(q[a]) for a in range(4) if n[a] >= 0}
        visited = [a for a in values if n[a] > 0] or list(values)
        return max(visited, key=values.__getitem__), values

    def rollout(self, state, rng: np.random.Generator) -> int:
        """A rollout action at ``state`` = (row, col, heading, target index)."""
        r, c, h, t = state
        return int(_rollout_action(self.env, r, c, h, self.coords[t, 0], self.coords[t, 1], rng))

    def sees(self, r: int, c: int, h: int, t: int) -> bool:
        return bool(_sees(self.env, r, c, h, *self.coords[t]))

