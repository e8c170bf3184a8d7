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
        self._reverse: csr_matrix | None = None
        self._cell_graph: csr_matrix | None = None
        self._move_list: list[tuple[np.ndarray, np.ndarray]] | None = None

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

    @property
    def reverse_pose_graph(self) -> csr_matrix:
        """The pose graph with every edge reversed: costs-to-go by Dijkstra from the goals."""
        if self._reverse is None:
            self._reverse = self.pose_graph.T.tocsr()
        return self._reverse

    def move_costs(self) -> np.ndarray:
        """(rows*cols*8,) the cost of ``move_ahead`` from each pose state (inf where illegal)."""
        extra = self.extra.reshape(-1)
        cost = np.full(self.blocked.size * 8, np.inf)
        for h, (src, dst) in enumerate(self._moves()):
            cost[src * 8 + h] = 1.0 + extra[dst]
        return cost

    @property
    def cell_graph(self) -> csr_matrix:
        if self._cell_graph is None:
            n = self.blocked.size
            extra = self.extra.reshape(-1)
            moves = self._moves()
            src = np.concatenate([s for s, _ in moves])
            dst = np.concatenate([d for _, d in moves])
            self._cell_graph = csr_matrix((1.0 + extra[dst], (src, dst)), shape=(n, n))
        return self._cell_graph

    # -- queries --------------------------------------------------------------------------------

    def pose_distances(self, pose: Pose) -> np.ndarray:
        """(rows, cols, 8) cost of reaching every state from ``pose`` (inf where unreachable)."""
        start = (pose.row * self.shape[1] + pose.col) * 8 + pose.heading
        d = dijkstra(self.pose_graph, indices=start)
        return d.reshape(*self.shape, 8)

    def cell_distances(self, sources: np.ndarray) -> np.ndarray:
        """(n_sources, rows*cols) costs from each source cell (inf where unreachable)."""
        flat = np.atleast_1d(np.asarray(sources)).reshape(-1)
        return np.atleast_2d(dijkstra(self.cell_graph, indices=flat))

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
