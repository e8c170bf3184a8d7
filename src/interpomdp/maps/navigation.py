"""Shortest paths for the robot's primitives on an occupancy grid, by Dijkstra in compiled code.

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
from scipy.sparse.csgraph import dijkstra

from interpomdp.robot import MOVE_AHEAD, TURN_LEFT, TURN_RIGHT, Pose
from interpomdp.world.grid import HEADINGS


class NavGraph:
    """Shortest-path queries on a grid where ``blocked`` cells cannot be entered."""

    def __init__(self, blocked: np.ndarray, extra: np.ndarray | None = None):
        self.shape = blocked.shape
        self.blocked = blocked.astype(bool)
        self.extra = np.zeros(self.shape) if extra is None else np.asarray(extra, float)
        self._pose_graph: csr_matrix | None = None
        self._move_list: list[tuple[np.ndarray, np.ndarray]] | None = None
        self._move_cost: np.ndarray | None = None
        self._base: NavGraph | None = None  # a graph with fewer blocked cells to derive the pose graph from

    def with_extra(self, extra: np.ndarray) -> NavGraph:
        """The graph of the same blocked cells under other entry costs (sharing the legal moves)."""
        graph = NavGraph(self.blocked, extra)
        graph._move_list = self._move_list
        return graph

    def blocking(self, blocked: np.ndarray) -> NavGraph:
        """The graph of ``blocked`` under the same entry costs. Where ``blocked`` only adds cells to
        those of this graph (or of the graph this one's pose graph would come from), the new pose
        graph, when first needed, is that one's without the edges that touch an added cell: the
        same matrix, entry for entry, as a fresh build."""
        graph = NavGraph(blocked, self.extra)
        base = self if self._pose_graph is not None else self._base
        if base is not None and not (base.blocked & ~graph.blocked).any():
            graph._base = base
        return graph

    def _pose_graph_of(self, base: NavGraph) -> csr_matrix:
        """``base``'s pose graph without the edges that touch a cell blocked here."""
        old = base.pose_graph
        indptr, indices, data = _kept_edges(old.indptr, old.indices, old.data,
                                            ~self.blocked.reshape(-1), self.shape[1])
        return csr_matrix((data, indices, indptr), shape=old.shape)

    # -- moves ----------------------------------------------------------------------------------

    def _moves(self):
        """For each heading: (source flat cells, target flat cells) of legal move_ahead steps."""
        if self._move_list is None:
            self._move_list = self._legal_moves()
        return self._move_list

    def _legal_moves(self):
        rows, cols = self.shape
        r, c = np.mgrid[0:rows, 0:cols]
        free = ~self.blocked
        out = []
        for dr, dc in HEADINGS:
            r2, c2 = r + dr, c + dc
            ok = free & (r2 >= 0) & (r2 < rows) & (c2 >= 0) & (c2 < cols)
            r2c, c2c = np.clip(r2, 0, rows - 1), np.clip(c2, 0, cols - 1)
            ok &= free[r2c, c2c]
            if dr and dc:  # diagonal: both orthogonal neighbours must be free
                ok &= free[np.clip(r + dr, 0, rows - 1), c] & free[r, np.clip(c + dc, 0, cols - 1)]
            src = (r * cols + c)[ok]
            dst = (r2c * cols + c2c)[ok]
            out.append((src, dst))
        return out

    @property
    def pose_graph(self) -> csr_matrix:
        if self._pose_graph is None and self._base is not None:
            self._pose_graph, self._base = self._pose_graph_of(self._base), None
        if self._pose_graph is None:
            n = self.blocked.size
            extra = self.extra.reshape(-1)
            src, dst, w = [], [], []
            states = np.arange(n * 8)
            cells, heads = states // 8, states % 8
            keep = ~self.blocked.reshape(-1)[cells]
            for turn in (1, -1):
                src.append(states[keep])
                dst.append(cells[keep] * 8 + (heads[keep] + turn) % 8)
                w.append(np.ones(keep.sum()))
            for h, (s, d) in enumerate(self._moves()):
                src.append(s * 8 + h)
                dst.append(d * 8 + h)
                w.append(1.0 + extra[d])
            self._pose_graph = csr_matrix(
                (np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), shape=(n * 8, n * 8))
        return self._pose_graph

    def move_costs(self) -> np.ndarray:
        """(rows*cols*8,) the cost of ``move_ahead`` from each pose state (inf where illegal);
        read-only, computed once."""
        if self._move_cost is None:
            extra = self.extra.reshape(-1)
            cost = np.full(self.blocked.size * 8, np.inf)
            for h, (src, dst) in enumerate(self._moves()):
                cost[src * 8 + h] = 1.0 + extra[dst]
            cost.flags.writeable = False
            self._move_cost = cost
        return self._move_cost

    # -- queries --------------------------------------------------------------------------------

    def pose_distances(self, pose: Pose) -> np.ndarray:
        """(rows, cols, 8) cost of reaching every state from ``pose`` (inf where unreachable)."""
        start = (pose.row * self.shape[1] + pose.col) * 8 + pose.heading
        d = dijkstra(self.pose_graph, indices=start)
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
        when no goal is reachable; an empty list when ``pose`` already satisfies it.
        """
        start = (pose.row * self.shape[1] + pose.col) * 8 + pose.heading
        dist, pred = dijkstra(self.pose_graph, indices=start, return_predecessors=True)
        goal = np.asarray(goal, bool)
        if goal.ndim == 2:
            goal = np.repeat(goal[:, :, None], 8, axis=2)
        cost = np.where(goal.reshape(-1), dist, np.inf)
        end = int(np.argmin(cost))
        if not np.isfinite(cost[end]):
            return None
        states = [end]
        while states[-1] != start:
            states.append(int(pred[states[-1]]))
        states.reverse()
        return [primitive_between(a, b) for a, b in itertools.pairwise(states)]


def primitive_between(a: int, b: int) -> int:
    """The primitive that takes pose-graph state ``a`` to its neighbour ``b`` (state = cell * 8 + heading)."""
    if a // 8 != b // 8:
        return MOVE_AHEAD
    return TURN_LEFT if (b % 8) == (a % 8 + 1) % 8 else TURN_RIGHT


# Dijkstra on the implicit graphs, with a binary heap of (cost, node) entries (stale ones skipped).
# Every edge costs at least 1, so the costs are the same floating-point sums, path by path, as
# scipy's Dijkstra on the sparse graphs above gives.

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
def _kept_edges(indptr, indices, data, free, cols):
    """The pose graph's (indptr, indices, data) without the edges that touch a cell not ``free``:
    a turn's cell, a move's two cells and, for a diagonal move, both orthogonal neighbours."""
    n = len(indptr) - 1
    out_ptr = np.zeros(n + 1, indptr.dtype)
    out_idx = np.empty(len(indices), indices.dtype)
    out_data = np.empty(len(data), data.dtype)
    k = 0
    for s in range(n):
        cell, h = s // 8, s % 8
        for j in range(indptr[s], indptr[s + 1]):
            to = indices[j] // 8
            keep = free[cell] and free[to]
            if keep and to != cell and _DR[h] != 0 and _DC[h] != 0:
                keep = free[cell + _DR[h] * cols] and free[cell + _DC[h]]
            if keep:
                out_idx[k], out_data[k] = indices[j], data[j]
                k += 1
        out_ptr[s + 1] = k
    return out_ptr, out_idx[:k].copy(), out_data[:k].copy()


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
