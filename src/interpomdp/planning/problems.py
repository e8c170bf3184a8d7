"""Classic POMDPs as ``TabularPOMDP`` arrays, for testing and benchmarking the engine.

Both follow the definitions used by pomdp-py's examples, so their speed can be compared one-to-one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.planning.tabular import TabularPOMDP

TIGER_LEFT, TIGER_RIGHT = 0, 1
OPEN_LEFT, OPEN_RIGHT, LISTEN = 0, 1, 2
HEAR_LEFT, HEAR_RIGHT = 0, 1


def tiger(noise: float = 0.15) -> TabularPOMDP:
    """Tiger: listen (-1, hears the tiger's side with prob 1 - noise) or open a door (+10 / -100).

    Opening a door resets the tiger uniformly and yields an uninformative observation; the problem
    never terminates (Kaelbling, Littman & Cassandra 1998).
    """
    if not 0.0 <= noise <= 0.5:
        raise ConfigError(f"tiger noise must be in [0, 0.5], got {noise}")
    transition = np.zeros((2, 3, 2))
    transition[:, OPEN_LEFT, :] = transition[:, OPEN_RIGHT, :] = 0.5
    transition[:, LISTEN, :] = np.eye(2)
    observation = np.full((3, 2, 2), 0.5)
    observation[LISTEN] = [[1 - noise, noise], [noise, 1 - noise]]
    reward = np.array([[-100.0, 10.0, -1.0], [10.0, -100.0, -1.0]])
    return TabularPOMDP.from_dense(transition, observation, reward)


MOVE_NORTH, MOVE_SOUTH, MOVE_EAST, MOVE_WEST, SAMPLE = 0, 1, 2, 3, 4
CHECK_FIRST = 5
OBS_NONE, OBS_GOOD, OBS_BAD = 0, 1, 2

#: The RockSample(7, 8) instance of Smith & Simmons (2004): rover start and rock cells as (x, y).
ROCKSAMPLE_7_8_START = (0, 3)
ROCKSAMPLE_7_8_ROCKS = ((2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4), (5, 5), (1, 6))


@dataclass(frozen=True)
class RockSample:
    """A RockSample(n, k) instance: the model plus the maps between state ids and (x, y, rocks).

    State id ``((y * n + x) << k) | rocks`` (bit i set: rock i is good); ``n * n << k`` is the
    terminal state reached by moving east off the grid (+10). Actions: north, south, east, west,
    sample, check_0 .. check_{k-1}; observations: none, good, bad. Check accuracy decays with
    distance: ``eta = (1 + 2 ** (-d / half_efficiency_dist)) / 2``.
    """

    model: TabularPOMDP
    n: int
    rocks: tuple[tuple[int, int], ...]
    start: tuple[int, int]

    @property
    def k(self) -> int:
        """Number of rocks."""
        return len(self.rocks)

    def state_id(self, x: int, y: int, rock_bits: int) -> int:
        """The id of the state with the rover at (x, y) and the given good-rock bit mask."""
        return ((y * self.n + x) << self.k) | rock_bits

    def initial_belief(self) -> np.ndarray:
        """Probabilities over states: rover at ``start``, each rock good or bad with prob 1/2."""
        probs = np.zeros(self.model.n_states)
        x, y = self.start
        probs[self.state_id(x, y, 0) : self.state_id(x, y, 0) + (1 << self.k)] = 1.0 / (1 << self.k)
        return probs


def rocksample(
    n: int = 7,
    rocks: Sequence[tuple[int, int]] = ROCKSAMPLE_7_8_ROCKS,
    start: tuple[int, int] = ROCKSAMPLE_7_8_START,
    half_efficiency_dist: float = 20.0,
) -> RockSample:
    """Build RockSample(n, len(rocks)) as in pomdp-py (moves off the grid are not legal)."""
    k = len(rocks)
    if len(set(rocks)) != k or not all(0 <= x < n and 0 <= y < n for x, y in (*rocks, start)):
        raise ConfigError(f"rocksample: rocks {rocks} / start {start} must be distinct cells of {n}x{n}")
    n_cells, n_configs = n * n, 1 << k
    terminal_id = n_cells * n_configs
    n_states, n_actions = terminal_id + 1, 5 + k

    ids = np.arange(terminal_id)
    cell, bits = ids >> k, ids & (n_configs - 1)
    x, y = cell % n, cell // n
    rock_at = -np.ones(n_cells, np.int64)
    for i, (rx, ry) in enumerate(rocks):
        rock_at[ry * n + rx] = i

    next_states = np.empty((n_states, n_actions, 1), np.int64)
    rewards = np.zeros((n_states, n_actions, 1))
    next_states[:, :, 0] = np.arange(n_states)[:, None]
    for action, (dx, dy) in {
        MOVE_NORTH: (0, -1),
        MOVE_SOUTH: (0, 1),
        MOVE_EAST: (1, 0),
        MOVE_WEST: (-1, 0),
    }.items():
        nx, ny = np.clip(x + dx, 0, n - 1), np.clip(y + dy, 0, n - 1)
        target = ((ny * n + nx) << k) | bits
        exits = x + dx >= n
        next_states[:terminal_id, action, 0] = np.where(exits, terminal_id, target)
        rewards[:terminal_id, action, 0] = np.where(exits, 10.0, 0.0)
    rock_here = rock_at[cell]
    has_rock = rock_here >= 0
    good = has_rock & ((bits >> np.maximum(rock_here, 0)) & 1 == 1)
    rewards[:terminal_id, SAMPLE, 0] = np.where(has_rock, np.where(good, 10.0, -10.0), 0.0)
    next_states[:terminal_id, SAMPLE, 0] = np.where(good, ids & ~(1 << np.maximum(rock_here, 0)), ids)

    obs_probs = np.zeros((n_actions, n_states, 3))
    obs_probs[:, :, OBS_NONE] = 1.0
    for i, (rx, ry) in enumerate(rocks):
        eta = (1.0 + 2.0 ** (-np.hypot(x - rx, y - ry) / half_efficiency_dist)) / 2.0
        is_good = (bits >> i) & 1 == 1
        p_good = np.where(is_good, eta, 1.0 - eta)
        a = CHECK_FIRST + i
        obs_probs[a, :terminal_id] = np.stack([np.zeros_like(eta), p_good, 1.0 - p_good], axis=1)

    legal = np.ones((n_states, n_actions), bool)
    legal[:terminal_id, MOVE_WEST] = x > 0
    legal[:terminal_id, MOVE_NORTH] = y > 0
    legal[:terminal_id, MOVE_SOUTH] = y < n - 1
    terminal = np.zeros(n_states, bool)
    terminal[terminal_id] = True
    model = TabularPOMDP(
        next_states=next_states,
        next_probs=np.ones((n_states, n_actions, 1)),
        rewards=rewards,
        obs_probs=obs_probs,
        terminal=terminal,
        legal=legal,
    )
    return RockSample(model=model, n=n, rocks=tuple(map(tuple, rocks)), start=tuple(start))
