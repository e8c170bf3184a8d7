"""A finite POMDP stored as arrays: the compiled planner's input, and a Python generative model.

Transitions are sparse with a fixed branching ``K``: from state ``s`` under action ``a`` the next
state is ``next_states[s, a, k]`` with probability ``next_probs[s, a, k]`` and reward
``rewards[s, a, k]``.
Observations depend on the action and the next state: ``obs_probs[a, s', o]``. Reaching a state with
``terminal[s']`` ends a simulation.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

from interpomdp.belief.histogram import HistogramBelief
from interpomdp.belief.sampling import cumulative
from interpomdp.errors import BeliefError, ConfigError

_PROB_TOL = 1e-6


def _check_distribution(name: str, probs: np.ndarray) -> None:
    if not np.all(np.isfinite(probs)) or probs.min(initial=0.0) < 0.0:
        raise ConfigError(f"TabularPOMDP.{name}: probabilities must be finite and >= 0")
    sums = probs.sum(axis=-1)
    bad = np.argwhere(np.abs(sums - 1.0) > _PROB_TOL)
    if len(bad):
        idx = tuple(int(i) for i in bad[0])
        raise ConfigError(f"TabularPOMDP.{name}{list(idx)} sums to {sums[idx]:.6g}, expected 1 (last axis)")


@dataclass(frozen=True)
class TabularPOMDP:
    """A finite POMDP with integer states ``0..S-1``, actions ``0..A-1``, observations ``0..O-1``.

    Attributes:
        next_states: (S, A, K) int64, the possible next states.
        next_probs: (S, A, K) float64, their probabilities (each [s, a, :] sums to 1).
        rewards: (S, A, K) float64, the reward of each transition.
        obs_probs: (A, S, O) float64, P(o | a, s') (each [a, s', :] sums to 1).
        terminal: (S,) bool, states that end a simulation when reached.
        legal: (S, A) bool, the legal actions per state (at least one per state).
    """

    next_states: np.ndarray
    next_probs: np.ndarray
    rewards: np.ndarray
    obs_probs: np.ndarray
    terminal: np.ndarray
    legal: np.ndarray
    next_cum: np.ndarray = field(init=False, repr=False)
    obs_cum: np.ndarray = field(init=False, repr=False)
    legal_lists: np.ndarray = field(init=False, repr=False)
    legal_counts: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        arrays = {
            "next_states": np.ascontiguousarray(self.next_states, dtype=np.int64),
            "next_probs": np.ascontiguousarray(self.next_probs, dtype=np.float64),
            "rewards": np.ascontiguousarray(self.rewards, dtype=np.float64),
            "obs_probs": np.ascontiguousarray(self.obs_probs, dtype=np.float64),
            "terminal": np.ascontiguousarray(self.terminal, dtype=np.bool_),
            "legal": np.ascontiguousarray(self.legal, dtype=np.bool_),
        }
        for name, value in arrays.items():
            object.__setattr__(self, name, value)
        ns = self.next_states
        if ns.ndim != 3:
            raise ConfigError(f"TabularPOMDP.next_states must be (S, A, K), got shape {ns.shape}")
        n_states, n_actions, _ = ns.shape
        for name in ("next_probs", "rewards"):
            if arrays[name].shape != ns.shape:
                raise ConfigError(f"TabularPOMDP.{name} has shape {arrays[name].shape}, expected {ns.shape}")
        if self.obs_probs.ndim != 3 or self.obs_probs.shape[:2] != (n_actions, n_states):
            raise ConfigError(
                f"TabularPOMDP.obs_probs has shape {self.obs_probs.shape}, "
                f"expected ({n_actions}, {n_states}, O)"
            )
        if self.terminal.shape != (n_states,):
            raise ConfigError(
                f"TabularPOMDP.terminal has shape {self.terminal.shape}, expected ({n_states},)"
            )
        if self.legal.shape != (n_states, n_actions):
            raise ConfigError(
                f"TabularPOMDP.legal has shape {self.legal.shape}, expected ({n_states}, {n_actions})"
            )
        if ns.min() < 0 or ns.max() >= n_states:
            raise ConfigError(f"TabularPOMDP.next_states has ids outside 0..{n_states - 1}")
        if not np.all(np.isfinite(self.rewards)):
            raise ConfigError("TabularPOMDP.rewards must be finite")
        no_action = np.flatnonzero(~self.legal.any(axis=1))
        if len(no_action):
            raise ConfigError(f"TabularPOMDP.legal: state {int(no_action[0])} has no legal action")
        _check_distribution("next_probs", self.next_probs)
        _check_distribution("obs_probs", self.obs_probs)
        order = np.argsort(~self.legal, axis=1, kind="stable")
        object.__setattr__(self, "next_cum", cumulative(self.next_probs))
        object.__setattr__(self, "obs_cum", cumulative(self.obs_probs))
        object.__setattr__(self, "legal_lists", np.ascontiguousarray(order, dtype=np.int64))
        object.__setattr__(self, "legal_counts", self.legal.sum(axis=1).astype(np.int64))

    @classmethod
    def from_dense(
        cls,
        transition: np.ndarray,
        observation: np.ndarray,
        reward: np.ndarray,
        terminal: np.ndarray | None = None,
        legal: np.ndarray | None = None,
    ) -> TabularPOMDP:
        """Build from dense tables: T[s, a, s'], Z[a, s', o], R[s, a] or R[s, a, s']."""
        transition = np.asarray(transition, dtype=np.float64)
        if transition.ndim != 3 or transition.shape[0] != transition.shape[2]:
            raise ConfigError(f"transition must be (S, A, S), got shape {transition.shape}")
        n_states, n_actions, _ = transition.shape
        reward = np.asarray(reward, dtype=np.float64)
        if reward.shape == (n_states, n_actions):
            reward = np.broadcast_to(reward[:, :, None], transition.shape)
        elif reward.shape != transition.shape:
            raise ConfigError(f"reward must be (S, A) or (S, A, S), got shape {reward.shape}")
        branching = max(1, int((transition > 0).sum(axis=2).max()))
        order = np.argsort(-transition, axis=2, kind="stable")[:, :, :branching]
        return cls(
            next_states=order,
            next_probs=np.take_along_axis(transition, order, axis=2),
            rewards=np.take_along_axis(reward, order, axis=2),
            obs_probs=observation,
            terminal=np.zeros(n_states, bool) if terminal is None else terminal,
            legal=np.ones((n_states, n_actions), bool) if legal is None else legal,
        )

    @classmethod
    def deterministic(
        cls,
        next_state: np.ndarray,
        reward: np.ndarray,
        observation: np.ndarray,
        n_observations: int,
        terminal: np.ndarray | None = None,
        legal: np.ndarray | None = None,
    ) -> TabularPOMDP:
        """Build a model whose transitions and observations are functions of (s, a) and (a, s'):
        ``next_state[s, a]``, ``reward[s, a]``, ``observation[a, s']`` (below ``n_observations``).
        """
        next_state = np.asarray(next_state, dtype=np.int64)
        if next_state.ndim != 2:
            raise ConfigError(f"next_state must be (S, A), got shape {next_state.shape}")
        n_states, n_actions = next_state.shape
        observation = np.asarray(observation, dtype=np.int64)
        if observation.shape != (n_actions, n_states):
            raise ConfigError(
                f"observation has shape {observation.shape}, expected ({n_actions}, {n_states})"
            )
        if observation.min() < 0 or observation.max() >= n_observations:
            raise ConfigError(f"observation has ids outside 0..{n_observations - 1}")
        obs_probs = np.zeros((n_actions, n_states, n_observations))
        np.put_along_axis(obs_probs, observation[:, :, None], 1.0, axis=2)
        return cls(
            next_states=next_state[:, :, None],
            next_probs=np.ones((n_states, n_actions, 1)),
            rewards=np.asarray(reward, dtype=np.float64).reshape(n_states, n_actions, 1),
            obs_probs=obs_probs,
            terminal=np.zeros(n_states, bool) if terminal is None else terminal,
            legal=np.ones((n_states, n_actions), bool) if legal is None else legal,
        )

    @property
    def n_states(self) -> int:
        """Number of states S."""
        return self.next_states.shape[0]

    @property
    def n_actions(self) -> int:
        """Number of actions A."""
        return self.next_states.shape[1]

    @property
    def n_observations(self) -> int:
        """Number of observations O."""
        return self.obs_probs.shape[2]

    def legal_actions(self, state: int) -> tuple[int, ...]:
        """The legal actions of ``state``, ascending."""
        return self._python_tables()[5][state]

    def belief_update(self, belief: HistogramBelief, action: int, observation: int) -> HistogramBelief:
        """Exact Bayes filter: ``b'(s') ~ P(o | a, s') * sum_s T(s' | s, a) b(s)`` as a new belief.

        Raises ``BeliefError`` when the observation is impossible under ``belief``.
        """
        if belief.n != self.n_states:
            raise BeliefError(f"belief has {belief.n} outcomes, model has {self.n_states} states")
        mass = belief.probs[:, None] * self.next_probs[:, action, :]
        predicted = np.bincount(
            self.next_states[:, action, :].ravel(), weights=mass.ravel(), minlength=self.n_states
        )
        posterior = HistogramBelief(predicted)
        posterior.update(self.obs_probs[action, :, observation])
        return posterior

    def step(self, state: int, action: int, rng: np.random.Generator) -> tuple[int, int, float, bool]:
        """Sample ``(next_state, observation, reward, done)`` (the Python generative model)."""
        next_cum, next_states, rewards, obs_cum, terminal, _ = self._python_tables()
        k = bisect_right(next_cum[state][action], rng.random())
        next_state = next_states[state][action][k]
        obs = bisect_right(obs_cum[action][next_state], rng.random())
        return next_state, obs, rewards[state][action][k], terminal[next_state]

    def _python_tables(self) -> tuple[list, ...]:
        # Nested lists: indexing them from Python is several times faster than numpy scalar access.
        tables = self.__dict__.get("_lists")
        if tables is None:
            arrays = (self.next_cum, self.next_states, self.rewards, self.obs_cum, self.terminal)
            legal = [
                tuple(row[:n])
                for row, n in zip(self.legal_lists.tolist(), self.legal_counts.tolist(), strict=True)
            ]
            tables = (*(t.tolist() for t in arrays), legal)
            object.__setattr__(self, "_lists", tables)
        return tables
