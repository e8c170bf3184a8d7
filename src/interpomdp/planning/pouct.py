"""POUCT and POMCP (Silver & Veness 2010) for any Python generative model, with domain knowledge.

The tree is a structure of flat lists indexed by node id, not an object graph: history node ``v``
owns the action nodes ``first[v] .. first[v] + n_actions[v] - 1``; action node ``q`` maps an
observation to its child history node through a dict created on its first child.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Hashable
from typing import Any

import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.planning.model import GenerativeModel, RootSampler, SearchHooks
from interpomdp.planning.options import PlannerOptions, PlanStats

logger = logging.getLogger(__name__)

_NO_NODE = -1


def _per_action(name: str, value: Any, k: int) -> list[float]:
    """``value`` (a number, or k numbers) as k finite floats."""
    if isinstance(value, (int, float)):
        values = [float(value)] * k
    else:
        values = np.asarray(value, dtype=float).ravel().tolist()
        if len(values) == 1:
            values *= k
        elif len(values) != k:
            raise ConfigError(f"q_init {name} must be a number or {k} numbers, got {len(values)}")
    if not all(map(math.isfinite, values)):
        raise ConfigError(f"q_init {name} must be finite, got {values}")
    return values


class POUCT:
    """Partially observable UCT: Monte-Carlo tree search over histories, root states from a belief.

    Args:
        model: the generative model (``legal_actions``, ``step``).
        options: budget, depth, discount, exploration constant.
        hooks: optional ``q_init``, ``rollout_policy``, ``leaf_value``; may be replaced between
            decisions (``planner.hooks = ...``).

    Use ``plan(belief, rng, context)`` to pick an action, then ``update(action, observation)`` after
    executing it: the subtree under the real (action, observation) becomes the new root.
    """

    _keep_particles = False

    def __init__(
        self,
        model: GenerativeModel,
        options: PlannerOptions | None = None,
        hooks: SearchHooks | None = None,
    ) -> None:
        self.model = model
        self.options = options if options is not None else PlannerOptions()
        self.hooks = hooks if hooks is not None else SearchHooks()
        self.last_stats = PlanStats()
        self._clear_tree()

    # -- public API -------------------------------------------------------------------------------

    def plan(self, belief: RootSampler, rng: np.random.Generator, context: Any = None) -> int:
        """Search from the current root and return the action with the highest Q(h, a).

        Args:
            belief: where root states are drawn from (``belief.sample(rng)``).
            rng: the only source of randomness of the search.
            context: passed unchanged to every hook call of this decision.
        """
        opts = self.options
        max_sims = opts.num_sims if opts.num_sims is not None else math.inf
        start = time.perf_counter()
        deadline = start + opts.time_limit_s if opts.time_limit_s is not None else math.inf
        sims = 0
        deepest = 0
        while True:
            deepest = max(deepest, self._simulate(belief.sample(rng), rng, context))
            sims += 1
            if sims >= max_sims or time.perf_counter() >= deadline:
                break
        elapsed = time.perf_counter() - start
        values, visits = self.root_action_values(), self.root_action_visits()
        self.last_stats = PlanStats(
            simulations=sims,
            max_depth_reached=deepest,
            elapsed_s=elapsed,
            tree_vnodes=len(self._v_visits),
            action_values=values,
            action_visits=visits,
        )
        logger.debug("plan: %d sims in %.4f s, depth %d", sims, elapsed, deepest)
        return self.last_stats.best_action()

    def update(self, action: int, observation: Hashable) -> bool:
        """Move the root to the child reached by the real (action, observation).

        Returns True when that subtree existed and is reused; otherwise the tree is cleared (the
        next ``plan`` starts fresh) and False is returned.
        """
        child = self._child_of_root(action, observation)
        if child == _NO_NODE:
            logger.debug("update: branch (%r, %r) never simulated; fresh tree", action, observation)
            self._clear_tree()
            return False
        self._compact(child)
        return True

    def reset(self) -> None:
        """Drop the whole tree (e.g. when the belief changed for reasons the tree cannot know)."""
        self._clear_tree()

    def root_action_values(self) -> dict[int, float]:
        """Q(h, a) at the root per legal action (empty before the first ``plan``)."""
        if self._root == _NO_NODE:
            return {}
        first = self._v_first[self._root]
        qs = range(first, first + self._v_nact[self._root])
        return {self._q_action[q]: self._q_value[q] for q in qs}

    @property
    def tree_size(self) -> int:
        """Number of history nodes in the tree."""
        return len(self._v_visits)

    # -- tree ----

    def _clear_tree(self) -> None:
        self._v_visits: list[float] = []
        self._v_first: list[int] = []
        self._v_nact: list[int] = []
        self._v_particles: list[list[Any]] = []
        self._q_action: list[int] = []
        self._q_visits: list[float] = []
        self._q_value: list[float] = []
        self._q_children: list[dict[Hashable, int] | None] = []
        self._root = _NO_NODE

    def root_action_visits(self) -> dict[int, float]:
        """N(h, a) at the root per legal action, pseudo-counts included (empty before ``plan``)."""
        if self._root == _NO_NODE:
            return {}
        first = self._v_first[self._root]
        qs = range(first, first + self._v_nact[self._root])
        return {self._q_action[q]: self._q_visits[q] for q in qs}

    def _child_of_root(self, action: int, observation: Hashable) -> int:
        if self._root == _NO_NODE:
            return _NO_NODE
        first = self._v_first[self._root]
        for q in range(first, first + self._v_nact[self._root]):
            if self._q_action[q] == action:
                children = self._q_children[q]
                return _NO_NODE if children is None else children.get(observation, _NO_NODE)
        return _NO_NODE

    def _new_vnode(self, state: Any, depth: int, context: Any) -> int:
        actions = [int(a) for a in self.model.legal_actions(state)]
        if not actions:
            raise ConfigError(f"model.legal_actions returned no action for state {state!r}")
        k = len(actions)
        if self.hooks.q_init is None:
            values, counts = [0.0] * k, [0.0] * k
        else:
            v, n = self.hooks.q_init(state, depth, actions, context)
            values, counts = _per_action("values", v, k), _per_action("n_init", n, k)
            if min(counts) < 0:
                raise ConfigError(f"q_init returned a negative n_init {min(counts)}")
        v_id = len(self._v_visits)
        self._v_visits.append(float(sum(counts)))
        self._v_first.append(len(self._q_action))
        self._v_nact.append(k)
        self._v_particles.append([state] if self._keep_particles else [])
        self._q_action.extend(actions)
        self._q_visits.extend(counts)
        self._q_value.extend(values)
        self._q_children.extend([None] * k)
        return v_id

    def _compact(self, new_root: int) -> None:
        """Keep only the subtree under ``new_root``, renumbered breadth-first (root 0)."""
        v_visits, v_first, v_nact, v_particles = (
            self._v_visits, self._v_first, self._v_nact, self._v_particles
        )  # fmt: skip
        q_action, q_visits, q_value, q_children = (
            self._q_action, self._q_visits, self._q_value, self._q_children
        )  # fmt: skip
        self._clear_tree()
        queue = deque([new_root])
        n_queued = 1  # the new id of a node is its position in the breadth-first order
        while queue:
            v = queue.popleft()
            self._v_visits.append(v_visits[v])
            self._v_first.append(len(self._q_action))
            self._v_nact.append(v_nact[v])
            self._v_particles.append(v_particles[v])
            for q in range(v_first[v], v_first[v] + v_nact[v]):
                self._q_action.append(q_action[q])
                self._q_visits.append(q_visits[q])
                self._q_value.append(q_value[q])
                children = q_children[q]
                if children is not None:
                    renumbered = {}
                    for obs, child in children.items():
                        renumbered[obs] = n_queued
                        n_queued += 1
                        queue.append(child)
                    children = renumbered
                self._q_children.append(children)
        self._root = 0

    # -- search ----

    def _simulate(self, state: Any, rng: np.random.Generator, context: Any) -> int:
        """Run one simulation from root state ``state``; return the depth of the deepest node."""
        opts = self.options
        gamma, c, max_depth = opts.discount, opts.exploration, opts.max_depth
        step = self.model.step
        v_visits, v_first, v_nact = self._v_visits, self._v_first, self._v_nact
        q_visits, q_value, q_children = self._q_visits, self._q_value, self._q_children
        q_action = self._q_action
        keep_particles = self._keep_particles

        if self._root == _NO_NODE:
            self._root = self._new_vnode(state, 0, context)
        v = self._root
        path_q: list[int] = []
        path_v: list[int] = []
        rewards: list[float] = []
        push_q, push_v, push_r = path_q.append, path_v.append, rewards.append
        log, sqrt = math.log, math.sqrt
        depth = 0
        tail = 0.0
        while True:
            first, k = v_first[v], v_nact[v]
            log_n = log(v_visits[v] + 1.0)
            q = first
            best = -math.inf
            for qi in range(first, first + k):
                n = q_visits[qi]
                if n == 0.0:
                    q = qi
                    break
                score = q_value[qi] + c * sqrt(log_n / n)
                if score > best:
                    best, q = score, qi
            state, obs, reward, done = step(state, q_action[q], rng)
            push_q(q)
            push_v(v)
            push_r(reward)
            depth += 1
            if done:
                break
            if depth >= max_depth:
                tail = self._leaf(state, depth, context)
                break
            children = q_children[q]
            if children is None:
                children = q_children[q] = {}
            try:
                child = children.get(obs, _NO_NODE)
            except TypeError:
                raise ConfigError(f"model.step returned an unhashable observation {obs!r}") from None
            if child == _NO_NODE:
                children[obs] = self._new_vnode(state, depth, context)
                tail = self._rollout(state, depth, rng, context)
                break
            v = child
            if keep_particles:
                self._v_particles[v].append(state)

        ret = tail
        for i in range(len(path_q) - 1, -1, -1):
            ret = rewards[i] + gamma * ret
            q = path_q[i]
            n = q_visits[q] + 1.0
            q_visits[q] = n
            q_value[q] += (ret - q_value[q]) / n
            v_visits[path_v[i]] += 1.0
        return depth

    def _leaf(self, state: Any, depth: int, context: Any) -> float:
        leaf_value = self.hooks.leaf_value
        return 0.0 if leaf_value is None else float(leaf_value(state, depth, context))

    def _rollout(self, state: Any, depth: int, rng: np.random.Generator, context: Any) -> float:
        opts = self.options
        gamma = opts.discount
        end = min(opts.max_depth, depth + opts.rollout_steps)
        step = self.model.step
        policy = self.hooks.rollout_policy
        legal_actions = self.model.legal_actions
        random = rng.random
        ret, scale = 0.0, 1.0
        while depth < end:
            if policy is None:
                actions = legal_actions(state)
                action = actions[int(random() * len(actions))]
            else:
                action = policy(state, depth, context, rng)
            state, _, reward, done = step(state, action, rng)
            ret += scale * reward
            scale *= gamma
            depth += 1
            if done:
                return ret
        return ret + scale * self._leaf(state, depth, context)


class POMCP(POUCT):
    """POUCT that also stores, in every history node, the simulated states that reached it.

    After ``update(action, observation)``, ``root_particles()`` are the states consistent with the
    real history, the particle belief of Silver & Veness's POMCP (use it, or your own particle
    filter, as the next ``belief``).
    """

    _keep_particles = True

    def root_particles(self) -> list[Any]:
        """States that simulations brought to the current root (empty for a fresh tree)."""
        return [] if self._root == _NO_NODE else list(self._v_particles[self._root])
