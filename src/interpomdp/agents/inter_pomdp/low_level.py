"""The low level: a POMCP over the motion primitives that carries out one Navigate, against the
particle belief over unknown obstacles, its rollouts guided by the shortest-path (A*) field."""

from __future__ import annotations

import functools
from typing import NamedTuple

import numba
import numpy as np

from interpomdp.maps.navigation import NavGraph
from interpomdp.robot import MOVE_AHEAD, REWARD_ACTION, REWARD_COLLISION, TURN_LEFT, TURN_RIGHT
from interpomdp.world.grid import HEADINGS

SENSE = 3  # the low level's fourth action, after the primitives
COLLISION = -REWARD_COLLISION  # the cost of one collision


class LowState(NamedTuple):
    """A low-level model state."""

    pose: int  # pose state ``cell * 8 + heading``
    particle: int  # index of the obstacle layout among the particles
    credit: int  # cells ahead a recent Sense has shown
    bumped: tuple[int, ...]  # flat cells this simulation has collided with


class GoalField:
    """Cost-to-goal of every pose under the expected obstacle costs, and the greedy primitive."""

    def __init__(self, graph: NavGraph, goal: np.ndarray):
        self.shape = graph.shape
        self.dist = graph.goal_distances(np.flatnonzero(goal.reshape(-1)))
        self.goal = goal.reshape(-1)
        rows, cols = self.shape
        self.ahead, left, right = _pose_neighbours(rows, cols)
        move_cost = graph.move_costs()
        self.move_cost = move_cost
        self.can_move = np.isfinite(move_cost)  # the known map allows this move_ahead
        self.policy = _greedy_policy(move_cost, self.dist, self.ahead, left, right)
        self.cols = cols

    def state(self, row: int, col: int, heading: int) -> int:
        return (row * self.cols + col) * 8 + heading

    def reachable(self, s: int) -> bool:
        return bool(np.isfinite(self.dist[s]))


class LowLevelModel:
    """State :class:`LowState` ``(pose, particle, credit, bumped)`` against particle obstacle layouts.

    move_ahead into a particle's obstacle is a collision (-10, the robot stays, the cell becomes known in
    that simulation); a Sense (``-sense_cost``: detections are a metric too) reveals the cells ahead for
    the next moves, so an obstacle there costs a turn instead of a collision. Sense is offered only
    where the expected number of obstacles on the cells ahead reaches ``min_risk``. Reaching a goal
    pose pays ``goal_reward`` and ends the simulation.
    """

    def __init__(self, field: GoalField, layouts: np.ndarray, depth_cells: int,
                 risk_ahead: np.ndarray, goal_reward: float = 20.0, sense_cost: float = 2.0,
                 min_risk: float = 0.15, n_init: float = 10.0):
        self.f = field
        self.layouts = layouts.reshape(len(layouts), -1)
        self.depth = depth_cells
        self.goal_reward = goal_reward
        self.sense_cost = sense_cost
        self.n_init = n_init
        self.risk = risk_ahead.reshape(-1)  # expected obstacles straight ahead, per pose state
        self.worth_sensing = self.risk >= min_risk
        self._legal = {}

    def legal_actions(self, state):
        """Turns always; move_ahead where the known map allows; Sense where obstacles may be ahead."""
        s, _, credit, _ = state
        key = (bool(self.f.can_move[s]), credit == 0 and bool(self.worth_sensing[s]))
        if key not in self._legal:
            self._legal[key] = ([MOVE_AHEAD] if key[0] else []) + [TURN_LEFT, TURN_RIGHT] + \
                ([SENSE] if key[1] else [])
        return self._legal[key]

    def step(self, state, action, rng):
        s, k, credit, bumped = state
        if action == SENSE:
            return LowState(s, k, self.depth, bumped), 0, -self.sense_cost, False
        if action == MOVE_AHEAD:
            nxt = int(self.f.ahead[s])
            cell = nxt // 8
            if cell in bumped:
                return state, 1, REWARD_ACTION, False
            if self.layouts[k, cell]:
                if credit > 0:
                    return LowState(s, k, credit, (*bumped, cell)), 1, REWARD_ACTION, False
                return LowState(s, k, credit, (*bumped, cell)), 2, REWARD_ACTION + REWARD_COLLISION, False
            s, credit = nxt, max(credit - 1, 0)
        else:
            s = turned(s, action)
        done = bool(self.f.goal[s])
        return LowState(s, k, credit, bumped), 0, REWARD_ACTION + (self.goal_reward if done else 0.0), done

    def rollout(self, state, depth, context, rng):
        s, _, _, bumped = state
        a = int(self.f.policy[s])
        if a == MOVE_AHEAD and (int(self.f.ahead[s]) // 8) in bumped:
            return TURN_LEFT if rng.random() < 0.5 else TURN_RIGHT
        return a

    def q_init(self, state, depth, actions, context):
        """Q_init from the A* field: each primitive's cost plus the cost-to-goal after it (the goal's
        reward where it lies within the horizon; for a Sense, less the expected collisions ahead that
        it avoids), so that a few noisy simulations do not turn the robot off the shortest path."""
        s = state[0]
        f = self.f
        left = context.max_depth - depth  # context: the low level's PlannerOptions
        values = []
        for a in actions:
            if a == MOVE_AHEAD:
                nxt, cost = int(f.ahead[s]), float(f.move_cost[s])
            elif a == SENSE:  # what it saves: the expected collisions on the cells ahead
                nxt, cost = s, self.sense_cost - COLLISION * float(self.risk[s])
            else:
                nxt, cost = turned(s, a), 1.0
            d = float(f.dist[nxt])
            if not np.isfinite(d):
                values.append(-100.0)
                continue
            values.append(-cost - d + (self.goal_reward if 1 + d <= left else 0.0))
        return values, self.n_init

    def leaf_value(self, state, depth, context) -> float:
        d = self.f.dist[state[0]]
        return -float(d) if np.isfinite(d) else -100.0


@functools.lru_cache(maxsize=8)
def _pose_neighbours(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pose state of a ``rows`` x ``cols`` grid: the state one cell ahead (clipped to the grid),
    and the states after turn_left and turn_right. Read-only, shared by every field of that shape."""
    idx = np.arange(rows * cols * 8)
    cell, head = idx // 8, idx % 8
    r, c = cell // cols, cell % cols
    r2 = np.clip(r + HEADINGS[head, 0], 0, rows - 1)
    c2 = np.clip(c + HEADINGS[head, 1], 0, cols - 1)
    out = ((r2 * cols + c2) * 8 + head, cell * 8 + (head + 1) % 8, cell * 8 + (head - 1) % 8)
    for a in out:
        a.flags.writeable = False
    return out


@numba.njit(cache=True)
def _greedy_policy(move_cost, dist, ahead, left, right):
    """Per pose state, the primitive of least cost-to-goal after it (MOVE_AHEAD, TURN_LEFT,
    TURN_RIGHT; the first of equals)."""
    policy = np.zeros(len(dist), np.int8)
    for s in range(len(dist)):
        best = move_cost[s] + dist[ahead[s]]
        turn = 1.0 + dist[left[s]]
        if turn < best:
            best, policy[s] = turn, TURN_LEFT
        if 1.0 + dist[right[s]] < best:
            policy[s] = TURN_RIGHT
    return policy


def turned(s: int, action: int) -> int:
    """The pose state after ``turn_left`` or ``turn_right`` in pose state ``s`` (``cell * 8 + heading``)."""
    head = s % 8
    return s - head + (head + (1 if action == TURN_LEFT else -1)) % 8


def risk_ahead(p_obstacle: np.ndarray, blocked: np.ndarray, depth: int) -> np.ndarray:
    """(rows, cols, 8): expected obstacles on the ``depth`` cells straight ahead of each pose, up to
    the first cell known to be blocked (walls, furniture, the grid's edge)."""
    return _risk_ahead(np.asarray(p_obstacle, float), np.asarray(blocked, bool), int(depth),
                       HEADINGS[:, 0].copy(), HEADINGS[:, 1].copy())


@numba.njit(cache=True)
def _risk_ahead(p, blocked, depth, dr, dc):
    rows, cols = p.shape
    out = np.zeros((rows, cols, 8))
    for r in range(rows):
        for c in range(cols):
            for h in range(8):
                total = 0.0
                for t in range(1, depth + 1):
                    rr, cc = r + t * dr[h], c + t * dc[h]
                    if not (0 <= rr < rows and 0 <= cc < cols):
                        break  # the edge is a wall
                    p_cell = p[rr, cc]
                    if blocked[rr, cc] and not p_cell > 0:
                        break
                    total += p_cell
                out[r, c, h] = total
    return out
