"""The low level: a POMCP over the motion primitives that carries out one Navigate, against the
particle belief over unknown obstacles, its rollouts guided by the shortest-path (A*) field."""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import dijkstra

from interpomdp.maps.navigation import NavGraph
from interpomdp.sim.robot import MOVE_AHEAD, TURN_LEFT, TURN_RIGHT
from interpomdp.world.grid import HEADINGS

SENSE = 3
COLLISION = 10.0


class GoalField:
    """Cost-to-goal of every pose under the expected obstacle costs, and the greedy primitive."""

    def __init__(self, graph: NavGraph, goal: np.ndarray):
        self.shape = graph.shape
        states = np.flatnonzero(goal.reshape(-1))
        self.dist = dijkstra(graph.pose_graph.T.tocsr(), indices=states, min_only=True)
        self.goal = goal.reshape(-1)
        rows, cols = self.shape
        n = rows * cols * 8
        idx = np.arange(n)
        cell, head = idx // 8, idx % 8
        r, c = cell // cols, cell % cols
        dr, dc = HEADINGS[head, 0], HEADINGS[head, 1]
        r2, c2 = np.clip(r + dr, 0, rows - 1), np.clip(c + dc, 0, cols - 1)
        self.ahead = (r2 * cols + c2) * 8 + head
        move_cost = self._edge(graph, idx, self.ahead)
        self.can_move = np.isfinite(move_cost)  # the known map allows this move_ahead
        options = np.stack([
            move_cost + self.dist[self.ahead],
            1.0 + self.dist[cell * 8 + (head + 1) % 8],
            1.0 + self.dist[cell * 8 + (head - 1) % 8],
        ])
        self.policy = np.argmin(options, axis=0).astype(np.int8)  # MOVE_AHEAD, TURN_LEFT, TURN_RIGHT
        self.cols = cols

    @staticmethod
    def _edge(graph: NavGraph, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
        w = np.asarray(graph.pose_graph[src, dst]).reshape(-1)
        return np.where(w > 0, w, np.inf)

    def state(self, row: int, col: int, heading: int) -> int:
        return (row * self.cols + col) * 8 + heading

    def reachable(self, s: int) -> bool:
        return bool(np.isfinite(self.dist[s]))


class LowLevelModel:
    """State ``(pose state, particle, sense credit, bumped cells)`` against particle obstacle layouts.

    move_ahead into a particle's obstacle is a collision (-10, the robot stays, the cell becomes known in
    that simulation); a Sense (-1) reveals the cells ahead for the next moves, so an obstacle there costs
    a turn instead of a collision. Reaching a goal pose pays ``goal_reward`` and ends the simulation.
    """

    def __init__(self, field: GoalField, layouts: np.ndarray, depth_cells: int,
                 goal_reward: float = 20.0, allow_sense: bool = True):
        self.f = field
        self.layouts = layouts.reshape(len(layouts), -1)
        self.depth = depth_cells
        self.goal_reward = goal_reward
        self.actions = [MOVE_AHEAD, TURN_LEFT, TURN_RIGHT] + ([SENSE] if allow_sense else [])
        self.turns_only = self.actions[1:]

    def legal_actions(self, state):
        return self.actions if self.f.can_move[state[0]] else self.turns_only

    def step(self, state, action, rng):
        s, k, credit, bumped = state
        if action == SENSE:
            return (s, k, self.depth, bumped), 0, -1.0, False
        if action == MOVE_AHEAD:
            nxt = int(self.f.ahead[s])
            cell = nxt // 8
            if cell in bumped:
                return state, 1, -1.0, False
            if self.layouts[k, cell]:
                if credit > 0:
                    return (s, k, credit, (*bumped, cell)), 1, -1.0, False
                return (s, k, credit, (*bumped, cell)), 2, -1.0 - COLLISION, False
            s, credit = nxt, max(credit - 1, 0)
        else:
            head = s % 8
            turn = 1 if action == TURN_LEFT else -1
            s = s - head + (head + turn) % 8
        done = bool(self.f.goal[s])
        return (s, k, credit, bumped), 0, -1.0 + (self.goal_reward if done else 0.0), done

    def rollout(self, state, depth, context, rng):
        s, k, credit, bumped = state
        a = int(self.f.policy[s])
        if a == MOVE_AHEAD and (int(self.f.ahead[s]) // 8) in bumped:
            return TURN_LEFT if rng.random() < 0.5 else TURN_RIGHT
        return a

    def leaf_value(self, state, depth, context) -> float:
        d = self.f.dist[state[0]]
        return -float(d) if np.isfinite(d) else -100.0
