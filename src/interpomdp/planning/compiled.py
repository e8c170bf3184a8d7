"""POUCT compiled with numba for ``TabularPOMDP`` models: the same search as ``pouct.POUCT``, with
the hooks given as arrays instead of callables.

The tree lives in preallocated arrays (history nodes ``v``, action nodes ``q``, a dense
``q_child[q, o]`` table) that grow by doubling between kernel calls; the root is always node 0.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from interpomdp.belief.histogram import HistogramBelief
from interpomdp.belief.particle import ParticleBelief
from interpomdp.belief.sampling import cumulative
from interpomdp.errors import ConfigError
from interpomdp.planning.options import PlannerOptions, PlanStats
from interpomdp.planning.tabular import TabularPOMDP

logger = logging.getLogger(__name__)

_MIN_BATCH = 64
_MAX_BATCH = 1 << 16


@dataclass(frozen=True)
class TabularHooks:
    """Domain knowledge for ``TabularPOUCT`` as arrays (each optional).

    Attributes:
        q_init_value: initial Q of a new action node, (A,) or (S, A) indexed by the state that
            created the node; default 0.
        q_init_count: pseudo-count n_init, same shapes; default 0.
        rollout_probs: rollout action probabilities, (A,) or (S, A) (0 on illegal actions);
            default uniform over the legal actions.
        leaf_value: (S,) value of a non-terminal state where a simulation is cut off; default 0.
    """

    q_init_value: np.ndarray | None = None
    q_init_count: np.ndarray | None = None
    rollout_probs: np.ndarray | None = None
    leaf_value: np.ndarray | None = None


# -- kernels ----
# ``tree`` = (v_visits, v_first, v_nact, q_action, q_visits, q_value, q_child);
# ``sizes`` = [history nodes in use, action nodes in use];
# ``model`` = (next_states, next_cum, rewards, obs_cum, terminal, legal_lists, legal_counts);
# ``hooks`` = (prior_value, prior_count, rollout_cum, use_rollout_table, leaf_value).


@numba.njit(cache=True, nogil=True)
def _expand(state, tree, sizes, model, hooks):
    """Append a history node for ``state`` with its legal action nodes; return its id."""
    v_visits, v_first, v_nact, q_action, q_visits, q_value, q_child = tree
    legal_lists, legal_counts = model[5], model[6]
    prior_value, prior_count = hooks[0], hooks[1]
    v = sizes[0]
    first = sizes[1]
    k = legal_counts[state]
    total = 0.0
    for i in range(k):
        a = legal_lists[state, i]
        q = first + i
        q_action[q] = a
        q_visits[q] = prior_count[state, a]
        q_value[q] = prior_value[state, a]
        q_child[q, :] = -1
        total += prior_count[state, a]
    v_visits[v] = total
    v_first[v] = first
    v_nact[v] = k
    sizes[0] = v + 1
    sizes[1] = first + k
    return v


@numba.njit(cache=True, nogil=True)
def _sample_row(cum, u):
    i = 0
    while cum[i] <= u:
        i += 1
    return i


@numba.njit(cache=True, nogil=True)
def _rollout(state, depth, model, hooks, max_depth, rollout_steps, gamma, rng):
    """Discounted return of a rollout from ``state`` at ``depth``, leaf value included."""
    next_states, next_cum, rewards, _, terminal, legal_lists, legal_counts = model
    rollout_cum, use_rollout_table, leaf_value = hooks[2], hooks[3], hooks[4]
    end = min(max_depth, depth + rollout_steps)
    ret = 0.0
    scale = 1.0
    while depth < end:
        if use_rollout_table:
            a = _sample_row(rollout_cum[state], rng.random())
        else:
            a = legal_lists[state, int(rng.random() * legal_counts[state])]
        k = _sample_row(next_cum[state, a], rng.random())
        ret += scale * rewards[state, a, k]
        state = next_states[state, a, k]
        scale *= gamma
        depth += 1
        if terminal[state]:
            return ret
    return ret + scale * leaf_value[state]


@numba.njit(cache=True, nogil=True)
def _search(tree, sizes, model, hooks, root_states, root_cum, n_sims, max_depth, rollout_steps,
            gamma, c, rng, path_q, path_v, path_r):  # fmt: skip
    """Run up to ``n_sims`` simulations; stop early when the tree arrays may overflow.

    Returns (simulations run, deepest tree depth).
    """
    v_visits, v_first, v_nact, q_action, q_visits, q_value, q_child = tree
    next_states, next_cum, rewards, obs_cum, terminal, _, _ = model
    leaf_value = hooks[4]
    n_actions = next_states.shape[1]
    sims = 0
    deepest = 0
    while sims < n_sims:
        if sizes[0] + 2 > v_visits.shape[0] or sizes[1] + 2 * n_actions > q_action.shape[0]:
            break
        state = root_states[_sample_row(root_cum, rng.random())]
        if sizes[0] == 0:
            _expand(state, tree, sizes, model, hooks)
        v = 0
        depth = 0
        tail = 0.0
        while True:
            q = ucb_choice(v_first[v], v_nact[v], v_visits[v], q_visits, q_value, c)
            a = q_action[q]
            k = _sample_row(next_cum[state, a], rng.random())
            path_q[depth] = q
            path_v[depth] = v
            path_r[depth] = rewards[state, a, k]
            state = next_states[state, a, k]
            obs = _sample_row(obs_cum[a, state], rng.random())
            depth += 1
            if terminal[state]:
                break
            if depth >= max_depth:
                tail = leaf_value[state]
                break
            child = q_child[q, obs]
            if child < 0:
                q_child[q, obs] = _expand(state, tree, sizes, model, hooks)
                tail = _rollout(state, depth, model, hooks, max_depth, rollout_steps, gamma, rng)
                break
            v = child
        deepest = max(deepest, depth)
        back_up(path_q, path_v, path_r, depth, tail, gamma, q_visits, q_value, v_visits)
        sims += 1
    return sims, deepest


@numba.njit(cache=True, nogil=True)
def ucb_choice(first, n_actions, visits, q_visits, q_value, c):
    """The action node of history node (``first``, ``n_actions``, N(h) = ``visits``) that UCB
    picks: the first one never tried, else the first of the highest Q + c sqrt(log(N + 1) / N(a))."""
    log_n = math.log(visits + 1.0)
    q = first
    best = -np.inf
    for qi in range(first, first + n_actions):
        n = q_visits[qi]
        if n == 0.0:
            return qi
        score = q_value[qi] + c * math.sqrt(log_n / n)
        if score > best:
            best = score
            q = qi
    return q


@numba.njit(cache=True, nogil=True)
def back_up(path_q, path_v, rewards, depth, tail, gamma, q_visits, q_value, v_visits):
    """The running-mean backup of one simulation's discounted return along its path."""
    ret = tail
    for i in range(depth - 1, -1, -1):
        ret = rewards[i] + gamma * ret
        q = path_q[i]
        n = q_visits[q] + 1.0
        q_visits[q] = n
        q_value[q] += (ret - q_value[q]) / n
        v_visits[path_v[i]] += 1.0


@numba.njit(cache=True, nogil=True)
def _subtree_size(root, tree, n_nodes):
    """Number of history nodes in the subtree under ``root``."""
    v_first, v_nact, q_child = tree[1], tree[2], tree[6]
    queue = np.empty(n_nodes, np.int64)
    queue[0] = root
    head = 0
    tail = 1
    while head < tail:
        v = queue[head]
        for q in range(v_first[v], v_first[v] + v_nact[v]):
            for o in range(q_child.shape[1]):
                if q_child[q, o] >= 0:
                    queue[tail] = q_child[q, o]
                    tail += 1
        head += 1
    return tail


@numba.njit(cache=True, nogil=True)
def _compact(new_root, tree, sizes, out):
    """Copy the subtree under ``new_root`` breadth-first into the ``out`` tree; return its sizes."""
    v_visits, v_first, v_nact, q_action, q_visits, q_value, q_child = tree
    o_v_visits, o_v_first, o_v_nact, o_q_action, o_q_visits, o_q_value, o_q_child = out
    queue = np.empty(sizes[0], np.int64)
    queue[0] = new_root
    head = 0
    tail = 1
    n_q = 0
    while head < tail:
        v = queue[head]
        o_v_visits[head] = v_visits[v]
        o_v_first[head] = n_q
        o_v_nact[head] = v_nact[v]
        for q in range(v_first[v], v_first[v] + v_nact[v]):
            o_q_action[n_q] = q_action[q]
            o_q_visits[n_q] = q_visits[q]
            o_q_value[n_q] = q_value[q]
            for o in range(q_child.shape[1]):
                child = q_child[q, o]
                if child >= 0:
                    queue[tail] = child
                    o_q_child[n_q, o] = tail
                    tail += 1
                else:
                    o_q_child[n_q, o] = -1
            n_q += 1
        head += 1
    return tail, n_q


# -- planner ----


def _state_action_table(
    name: str, values: np.ndarray | None, shape: tuple[int, int], default: float
) -> np.ndarray:
    if values is None:
        return np.full(shape, default)
    array = np.asarray(values, dtype=np.float64)
    if array.shape not in ((shape[1],), shape):
        raise ConfigError(f"TabularHooks.{name} has shape {array.shape}, expected ({shape[1]},) or {shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"TabularHooks.{name} must be finite")
    return np.ascontiguousarray(np.broadcast_to(array, shape))


class TabularPOUCT:
    """POUCT over a ``TabularPOMDP``, compiled with numba (same interface as ``POUCT``).

    Args:
        model: the tabular model.
        options: budget, depth, discount, exploration constant.
        hooks: array-coded Q_init / pseudo-counts, rollout policy, leaf values.
        initial_capacity: history nodes preallocated (grows by doubling).
    """

    def __init__(
        self,
        model: TabularPOMDP,
        options: PlannerOptions | None = None,
        hooks: TabularHooks | None = None,
        initial_capacity: int = 1 << 14,
    ) -> None:
        self.model = model
        self._model_arrays = (
            model.next_states, model.next_cum, model.rewards, model.obs_cum, model.terminal,
            model.legal_lists, model.legal_counts,
        )  # fmt: skip
        self.options = options if options is not None else PlannerOptions()
        self.hooks = hooks if hooks is not None else TabularHooks()
        self.last_stats = PlanStats()
        self._initial_capacity = self._capacity = max(16, initial_capacity)
        self._tree = self._empty_tree(self._capacity)
        self._sizes = np.zeros(2, np.int64)

    @property
    def hooks(self) -> TabularHooks:
        """The array-coded hooks; assign new ones between decisions to change Q_init etc."""
        return self._hooks

    @hooks.setter
    def hooks(self, hooks: TabularHooks) -> None:
        shape = (self.model.n_states, self.model.n_actions)
        prior_value = _state_action_table("q_init_value", hooks.q_init_value, shape, 0.0)
        prior_count = _state_action_table("q_init_count", hooks.q_init_count, shape, 0.0)
        if prior_count.min() < 0:
            raise ConfigError("TabularHooks.q_init_count must be >= 0")
        rollout_cum = np.ones((1, 1))  # unused unless a rollout table is given
        if hooks.rollout_probs is not None:
            probs = _state_action_table("rollout_probs", hooks.rollout_probs, shape, 0.0)
            if probs.min() < 0 or np.any(probs[~self.model.legal] > 0):
                raise ConfigError("TabularHooks.rollout_probs must be >= 0 and 0 on illegal actions")
            sums = probs.sum(axis=1, keepdims=True)
            if np.any(sums <= 0):
                raise ConfigError("TabularHooks.rollout_probs has a state with no probability mass")
            rollout_cum = cumulative(probs)
        if hooks.leaf_value is None:
            leaf_value = np.zeros(self.model.n_states)
        else:
            leaf_value = np.ascontiguousarray(hooks.leaf_value, dtype=np.float64)
            if leaf_value.shape != (self.model.n_states,):
                raise ConfigError(
                    f"TabularHooks.leaf_value has shape {leaf_value.shape}, expected ({self.model.n_states},)"
                )
        use_table = hooks.rollout_probs is not None
        self._hook_arrays = (prior_value, prior_count, rollout_cum, use_table, leaf_value)
        self._hooks = hooks

    def _empty_tree(self, capacity: int) -> tuple[np.ndarray, ...]:
        n_q = capacity * self.model.n_actions
        return (
            np.zeros(capacity),
            np.zeros(capacity, np.int64),
            np.zeros(capacity, np.int64),
            np.zeros(n_q, np.int32),
            np.zeros(n_q),
            np.zeros(n_q),
            np.full((n_q, self.model.n_observations), -1, np.int32),
        )

    def _grow(self) -> None:
        self._capacity *= 2
        bigger = self._empty_tree(self._capacity)
        for old, new in zip(self._tree, bigger, strict=True):
            new[: len(old)] = old
        self._tree = bigger

    def _root_distribution(self, belief: Any) -> tuple[np.ndarray, np.ndarray]:
        if isinstance(belief, HistogramBelief):
            if belief.n != self.model.n_states:
                raise ConfigError(f"belief has {belief.n} outcomes, model has {self.model.n_states} states")
            states = np.flatnonzero(belief.probs)
            weights = belief.probs[states]
        elif isinstance(belief, ParticleBelief) and belief.states.ndim == 1:
            states = belief.states.astype(np.int64)
            weights = belief.weights
            if states.min() < 0 or states.max() >= self.model.n_states:
                raise ConfigError("particle states must be state ids of the model")
        else:
            raise ConfigError(
                "TabularPOUCT needs a HistogramBelief over states or a "
                f"ParticleBelief of state ids, got {type(belief).__name__}"
            )
        cum = cumulative(weights)
        return np.ascontiguousarray(states, dtype=np.int64), cum

    def plan(
        self,
        belief: HistogramBelief | ParticleBelief,
        rng: np.random.Generator,
        context: Any = None,
    ) -> int:
        """Search and return the root action with the highest Q(h, a) (``context`` is unused:
        tabular hooks are arrays)."""
        opts = self.options
        root_states, root_cum = self._root_distribution(belief)
        depth = opts.max_depth
        path_q = np.empty(depth, np.int64)
        path_v = np.empty(depth, np.int64)
        path_r = np.empty(depth)
        budget = opts.num_sims if opts.num_sims is not None else math.inf
        start = time.perf_counter()
        deadline = math.inf if opts.time_limit_s is None else start + opts.time_limit_s
        batch = _MIN_BATCH if opts.time_limit_s is not None else _MAX_BATCH
        sims = deepest = 0
        while sims < budget:
            n = int(min(batch, budget - sims))
            done, reached = _search(
                self._tree, self._sizes, self._model_arrays, self._hook_arrays,
                root_states, root_cum, n, int(depth), int(opts.rollout_steps),
                float(opts.discount), float(opts.exploration), rng, path_q, path_v, path_r,
            )  # fmt: skip
            sims += done
            deepest = max(deepest, reached)
            if done < n:
                self._grow()
            now = time.perf_counter()
            if now >= deadline:
                break
            if opts.time_limit_s is not None and done:
                per_sim = (now - start) / sims
                batch = int(np.clip(0.25 * (deadline - now) / per_sim, _MIN_BATCH, _MAX_BATCH))
        elapsed = time.perf_counter() - start
        values = self.root_action_values()
        self.last_stats = PlanStats(
            simulations=sims,
            max_depth_reached=deepest,
            elapsed_s=elapsed,
            tree_vnodes=int(self._sizes[0]),
            action_values=values,
            action_visits=self.root_action_visits(),
        )
        logger.debug("plan: %d sims in %.4f s, depth %d", sims, elapsed, deepest)
        return self.last_stats.best_action()

    def _root_field(self, index: int) -> dict[int, float]:
        if self._sizes[0] == 0:
            return {}
        _, v_first, v_nact, q_action = self._tree[:4]
        qs = range(int(v_first[0]), int(v_first[0] + v_nact[0]))
        return {int(q_action[q]): float(self._tree[index][q]) for q in qs}

    def root_action_values(self) -> dict[int, float]:
        """Q(h, a) at the root per legal action (empty before the first ``plan``)."""
        return self._root_field(5)

    def root_action_visits(self) -> dict[int, float]:
        """N(h, a) at the root per legal action, pseudo-counts included (empty before ``plan``)."""
        return self._root_field(4)

    @property
    def tree_size(self) -> int:
        """Number of history nodes in the tree."""
        return int(self._sizes[0])

    def update(self, action: int, observation: int) -> bool:
        """Move the root to the child of the real (action, observation); a fresh tree (and False)
        when that branch was never simulated."""
        child = -1
        if self._sizes[0] > 0 and 0 <= observation < self.model.n_observations:
            _, _, v_nact, q_action, _, _, q_child = self._tree
            for q in range(int(v_nact[0])):  # the root's action nodes are 0 .. n - 1
                if q_action[q] == action:
                    child = int(q_child[q, observation])
                    break
        if child < 0:
            logger.debug("update: branch (%r, %r) never simulated; fresh tree", action, observation)
            self.reset()
            return False
        kept = _subtree_size(child, self._tree, int(self._sizes[0]))
        self._capacity = max(self._initial_capacity, 1 << int(2 * kept - 1).bit_length())
        fresh = self._empty_tree(self._capacity)
        self._sizes[:] = _compact(child, self._tree, self._sizes, fresh)
        self._tree = fresh
        return True

    def reset(self) -> None:
        """Drop the whole tree (and memory beyond the initial capacity)."""
        self._sizes[:] = 0
        if self._capacity > self._initial_capacity:
            self._capacity = self._initial_capacity
            self._tree = self._empty_tree(self._capacity)
