"""Shortest paths for the robot's primitives on an occupancy grid, by Dijkstra and A* in compiled code.

Two graphs over the same map:

- the *pose graph*: states ``(row, col, heading)``; ``turn_left`` / ``turn_right`` cost 1, ``move_ahead``
  costs 1 plus the cost of entering the next cell (``extra``: e.g. the expected collision cost under an
  obstacle belief). Its shortest paths are exact primitive sequences, turns included.
- the *cell graph*: 8-connected cells, 1 per step plus ``extra``; cheap many-source distances for
  topological maps and tours (turns not counted).

Diagonal moves never squeeze between two blocked orthogonal neighbours, as in the simulator.
"""

from __future__ import annotations

import itertools

import numba
import numpy as np
from scipy.sparse import csr_matrix

from interpomdp.robot import MOVE_AHEAD, TURN_LEFT, TURN_RIGHT, Pose
from interpomdp.world.grid import HEADINGS


class NavGraph:
    """Shortest-path queries on a grid where ``blocked`` cells cannot be entered; ``extra`` (>= 0) is
    the cost of entering each cell on top of the step's 1."""

    def __init__(self, blocked: np.ndarray, extra: np.ndarray | None = None):
        self.shape = blocked.shape
        self.blocked = blocked.astype(bool)
        self.extra = np.zeros(self.shape) if extra is None else np.asarray(extra, float)
        if self.extra.shape != self.shape or not (self.extra >= 0).all():
            raise ValueError(f"entry costs must be a {self.shape} array of numbers >= 0")
        self._pose_graph: csr_matrix | None = None
        self._move_cost: np.ndarray | None = None

    def move_costs(self) -> np.ndarray:
        """(rows*cols*8,) the cost of ``move_ahead`` from each pose state (inf where illegal);
        read-only, computed once."""
        if self._move_cost is None:
            cost = _move_costs(self.blocked, self.extra)
            cost.flags.writeable = False
            self._move_cost = cost
        return self._move_cost

    @property
    def pose_graph(self) -> csr_matrix:
        """The pose graph as a sparse matrix (for searches over products of it, as the Oracle's)."""
        if self._pose_graph is None:
            n = self.blocked.size * 8
            cost = self.move_costs()
            turns = np.flatnonzero(np.repeat(~self.blocked.reshape(-1), 8))
            moves = np.flatnonzero(np.isfinite(cost))
            cell, heading = moves // 8, moves % 8
            ahead = (cell + HEADINGS[heading, 0] * self.shape[1] + HEADINGS[heading, 1]) * 8 + heading
            src = np.concatenate([turns, turns, moves])
            dst = np.concatenate([turns // 8 * 8 + (turns % 8 + 1) % 8,
                                  turns // 8 * 8 + (turns % 8 + 7) % 8, ahead])
            weight = np.concatenate([np.ones(2 * len(turns)), cost[moves]])
            self._pose_graph = csr_matrix((weight, (src, dst)), shape=(n, n))
        return self._pose_graph

    # -- queries --------------------------------------------------------------------------------

    def pose_distances(self, pose: Pose) -> np.ndarray:
        """(rows, cols, 8) cost of reaching every state from ``pose`` (inf where unreachable)."""
        d, _, _ = _pose_search(self.move_costs(), self.blocked.reshape(-1), *self.shape,
                               self._state(pose), np.zeros(self.blocked.size * 8, np.bool_))
        return d.reshape(*self.shape, 8)

    def cell_distances(self, sources: np.ndarray, targets: np.ndarray | None = None) -> np.ndarray:
        """(n_sources, rows*cols) costs from each source cell (inf where unreachable); with
        ``targets`` (flat cells), (n_sources, n_targets): the costs to those cells only, each
        search stopping once it has reached them all."""
        flat = self._cells(sources)
        want = np.zeros(self.blocked.size, np.bool_)
        if targets is not None:
            want[self._cells(targets)] = True
        costs = self.move_costs()
        out = np.empty((len(flat), self.blocked.size))
        for i, c in enumerate(flat.tolist()):
            out[i] = _cell_dijkstra(costs, self.shape[1], c, want)
        return out if targets is None else out[:, self._cells(targets)]

    def _cells(self, cells) -> np.ndarray:
        flat = np.atleast_1d(np.asarray(cells)).reshape(-1).astype(np.int64)
        if flat.size and (flat.min() < 0 or flat.max() >= self.blocked.size):
            raise ValueError(f"cells {flat.tolist()} outside the {self.shape} grid")
        return flat

    def goal_distances(self, goal_states: np.ndarray) -> np.ndarray:
        """(rows*cols*8,) the cost from every pose state to the nearest of ``goal_states`` (flat pose
        states, ``cell * 8 + heading``; inf where none can be reached): Dijkstra on the reversed
        pose graph, in compiled code."""
        goals = np.asarray(goal_states, np.int64).reshape(-1)
        return _reverse_pose_dijkstra(self.move_costs(), self.blocked.reshape(-1), self.shape[0],
                                      self.shape[1], goals)

    def plan(self, pose: Pose, goal: np.ndarray) -> list[int] | None:
        """Cheapest primitive sequence from ``pose`` to any cell of ``goal``.

        ``goal`` is a bool mask (rows, cols) or (rows, cols, 8) for goal headings too. Returns None
        when no goal is reachable; an empty list when ``pose`` already satisfies it. An A* search in
        compiled code; of equally cheap paths and goal poses, the one it settles first (the same on
        every machine).
        """
        goal = np.asarray(goal, bool)
        if goal.ndim == 2:
            goal = np.repeat(goal[:, :, None], 8, axis=2)
        start = self._state(pose)
        _, pred, end = _pose_search(self.move_costs(), self.blocked.reshape(-1), *self.shape, start,
                                    goal.reshape(-1))
        if end < 0:
            return None
        states = [int(end)]
        while states[-1] != start:
            states.append(int(pred[states[-1]]))
        states.reverse()
        return [primitive_between(a, b) for a, b in itertools.pairwise(states)]

    def _state(self, pose: Pose) -> int:
        return (pose.row * self.shape[1] + pose.col) * 8 + pose.heading


def primitive_between(a: int, b: int) -> int:
    """The primitive that takes pose-graph state ``a`` to its neighbour ``b`` (state = cell * 8 + heading)."""
    if a // 8 != b // 8:
        return MOVE_AHEAD
    return TURN_LEFT if (b % 8) == (a % 8 + 1) % 8 else TURN_RIGHT


# Dijkstra and A* on the implicit pose and cell graphs, with a binary heap of (cost, node) entries
# (stale ones skipped). Every edge costs at least 1, so the Dijkstra searches give the same
# floating-point costs as scipy's Dijkstra on `pose_graph` (tested bit for bit); A* stops at the first
# goal it settles, a cheapest one, its ties between equally cheap paths its own.

@numba.njit(cache=True)
def _push(heap_d, heap_n, size, d, node):
    i = size
    heap_d[i], heap_n[i] = d, node
    while i > 0:
        parent = (i - 1) // 2
        if heap_d[parent] <= heap_d[i]:
            break
        heap_d[i], heap_d[parent] = heap_d[parent], heap_d[i]
        heap_n[i], heap_n[parent] = heap_n[parent], heap_n[i]
        i = parent
    return size + 1


@numba.njit(cache=True)
def _pop(heap_d, heap_n, size):
    d, node = heap_d[0], heap_n[0]
    size -= 1
    heap_d[0], heap_n[0] = heap_d[size], heap_n[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and heap_d[child + 1] < heap_d[child]:
            child += 1
        if heap_d[i] <= heap_d[child]:
            break
        heap_d[i], heap_d[child] = heap_d[child], heap_d[i]
        heap_n[i], heap_n[child] = heap_n[child], heap_n[i]
        i = child
    return d, node, size


_DR = HEADINGS[:, 0].copy()
_DC = HEADINGS[:, 1].copy()


@numba.njit(cache=True)
def _move_costs(blocked, extra):
    """(rows*cols*8,) 1 + the entry cost of the cell ahead for each legal move_ahead, inf for the
    rest: off the grid, from or into a blocked cell, or a diagonal between two blocked orthogonal
    neighbours."""
    rows, cols = blocked.shape
    cost = np.full(rows * cols * 8, np.inf)
    for r in range(rows):
        for c in range(cols):
            if blocked[r, c]:
                continue
            for h in range(8):
                r2, c2 = r + _DR[h], c + _DC[h]
                if not (0 <= r2 < rows and 0 <= c2 < cols) or blocked[r2, c2]:
                    continue
                if _DR[h] != 0 and _DC[h] != 0 and (blocked[r2, c] or blocked[r, c2]):
                    continue
                cost[(r * cols + c) * 8 + h] = 1.0 + extra[r2, c2]
    return cost


@numba.njit(cache=True)
def _cell_dijkstra(move_cost, cols, source, want):
    """Costs from ``source`` over the cell graph: the legal move_ahead steps, each at its cost;
    once every cell of ``want`` (if any) is reached, the rest is left unsearched."""
    n = len(move_cost) // 8
    dist = np.full(n, np.inf)
    done = np.zeros(n, np.bool_)
    heap_d = np.empty(len(move_cost) + 1)
    heap_n = np.empty(len(move_cost) + 1, np.int64)
    wanted = np.count_nonzero(want)
    dist[source] = 0.0
    size = _push(heap_d, heap_n, 0, 0.0, source)
    while size:
        d, u, size = _pop(heap_d, heap_n, size)
        if done[u]:
            continue
        done[u] = True
        if want[u]:
            wanted -= 1
            if wanted == 0:
                break
        r, c = u // cols, u % cols
        for h in range(8):
            w = move_cost[u * 8 + h]
            if not np.isfinite(w):
                continue
            v = (r + _DR[h]) * cols + c + _DC[h]
            nd = d + w
            if nd < dist[v]:
                dist[v] = nd
                size = _push(heap_d, heap_n, size, nd, v)
    return dist


@numba.njit(cache=True)
def _reverse_pose_dijkstra(move_cost, blocked, rows, cols, goals):
    """Costs to the nearest goal pose state over the pose graph: turns (1, on a free cell) and the
    legal move_ahead steps, each at its cost."""
    n = len(move_cost)
    dist = np.full(n, np.inf)
    done = np.zeros(n, np.bool_)
    heap_d = np.empty(3 * n + len(goals) + 1)
    heap_n = np.empty(3 * n + len(goals) + 1, np.int64)
    size = 0
    for g in goals:
        if dist[g] > 0.0:
            dist[g] = 0.0
            size = _push(heap_d, heap_n, size, 0.0, g)
    while size:
        d, t, size = _pop(heap_d, heap_n, size)
        if done[t]:
            continue
        done[t] = True
        cell, h = t // 8, t % 8
        if not blocked[cell]:  # the turns that end in t
            for p in (cell * 8 + (h + 1) % 8, cell * 8 + (h + 7) % 8):
                nd = d + 1.0
                if nd < dist[p]:
                    dist[p] = nd
                    size = _push(heap_d, heap_n, size, nd, p)
        r, c = cell // cols - _DR[h], cell % cols - _DC[h]  # the move_ahead that ends in t
        if 0 <= r < rows and 0 <= c < cols:
            p = (r * cols + c) * 8 + h
            w = move_cost[p]
            if np.isfinite(w):
                nd = d + w
                if nd < dist[p]:
                    dist[p] = nd
                    size = _push(heap_d, heap_n, size, nd, p)
    return dist


@numba.njit(cache=True)
def _pose_search(move_cost, blocked, rows, cols, start, goal):
    """Costs from ``start`` over the pose graph (turns, 1 on a free cell, and the legal move_ahead
    steps, each at its cost), each reached state's predecessor on its cheapest path, and the first
    state of ``goal`` settled (-1: none is reachable), where the search stops.

    With a goal, the search is A*: a state is settled in the order of its cost plus its cell's
    chessboard distance to the nearest goal cell (no step costs less than 1 or moves further than
    one cell in either axis, so that bound never overestimates and the first goal settled is a
    cheapest one); without one, Dijkstra over every reachable state."""
    n = len(move_cost)
    dist = np.full(n, np.inf)
    pred = np.full(n, -1, np.int64)
    done = np.zeros(n, np.bool_)
    heap_d = np.empty(3 * n + 1)
    heap_n = np.empty(3 * n + 1, np.int64)
    bound = _chessboard_distances(goal, rows, cols)
    dist[start] = 0.0
    size = _push(heap_d, heap_n, 0, bound[start // 8], start)
    while size:
        _, s, size = _pop(heap_d, heap_n, size)
        if done[s]:
            continue
        done[s] = True
        if goal[s]:
            return dist, pred, s
        d, cell, h = dist[s], s // 8, s % 8
        if not blocked[cell]:
            for t in (cell * 8 + (h + 1) % 8, cell * 8 + (h + 7) % 8):
                if d + 1.0 < dist[t]:
                    dist[t], pred[t] = d + 1.0, s
                    size = _push(heap_d, heap_n, size, d + 1.0 + bound[cell], t)
        w = move_cost[s]
        if w < np.inf:
            to = cell + _DR[h] * cols + _DC[h]
            t = to * 8 + h
            if d + w < dist[t]:
                dist[t], pred[t] = d + w, s
                size = _push(heap_d, heap_n, size, d + w + bound[to], t)
    return dist, pred, -1


@numba.njit(cache=True)
def _chessboard_distances(goal, rows, cols):
    """(rows*cols,) each cell's chessboard distance to the nearest cell with a goal state, ignoring
    walls (two raster passes); all zeros when ``goal`` is empty: no bound, a plain Dijkstra."""
    n = rows * cols
    out = np.zeros(n)
    if not goal.any():
        return out
    far = float(rows + cols)
    for i in range(n):
        out[i] = 0.0 if goal[i * 8:i * 8 + 8].any() else far
    for r in range(rows):
        for c in range(cols):
            i = r * cols + c
            for dr, dc in ((-1, -1), (-1, 0), (-1, 1), (0, -1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < rows and 0 <= cc < cols and out[rr * cols + cc] + 1.0 < out[i]:
                    out[i] = out[rr * cols + cc] + 1.0
    for r in range(rows - 1, -1, -1):
        for c in range(cols - 1, -1, -1):
            i = r * cols + c
            for dr, dc in ((1, 1), (1, 0), (1, -1), (0, 1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < rows and 0 <= cc < cols and out[rr * cols + cc] + 1.0 < out[i]:
                    out[i] = out[rr * cols + cc] + 1.0
    return out
