"""The belief tree's exact route search in compiled code: :meth:`BeliefModel.route_values` with the
greedy finish (no ``rng``), written out in numba.

The same recursion over the same nodes (memoised on where the robot stands, the looks made and the
depth), with every number computed by the same floating-point operations in the same order as the
model's numpy code: sums as numpy's pairwise summation does them, the products ``worth @ left`` and
``missing @ leaf`` by the same BLAS routines (numba's ``np.dot``), and a Search's ``p_search[node] @
held``, a strided row where the costs' table is in Fortran order, by BLAS's loop for strided vectors
(two partial sums of pairs of products, the rest fused multiply-adds). So the values are the same
floats and the chosen route the same; the tests hold the two to that on random models.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import intrinsic
from numba.typed import Dict

_KEY = types.UniTuple(types.int64, 4)
# the most candidates it takes: the looks' bit masks fit an int64 (a Search's bit for the robot's node
# too); and the most targets: every sum stays within numpy's first pairwise block. More run the
# Python search
MAX_CANDIDATES = 62
MAX_TARGETS = 128


def takes(model) -> bool:
    """Whether the compiled search takes ``model``: at most :data:`MAX_CANDIDATES` candidates and
    :data:`MAX_TARGETS` remaining targets."""
    return model.k <= MAX_CANDIDATES and len(model.remaining) <= MAX_TARGETS


def route_values(model, exhaustive: int, horizon: int, discount: float) -> dict[int, float]:
    """``model.route_values(exhaustive, horizon, discount)`` (the greedy finish) of a
    :class:`~interpomdp.agents.inter_pomdp.high_level.BeliefModel` of at most
    :data:`MAX_CANDIDATES` candidates and :data:`MAX_TARGETS` remaining targets."""
    if not takes(model):
        raise ValueError(f"the compiled route search takes at most {MAX_CANDIDATES} candidates and "
                         f"{MAX_TARGETS} targets, got {model.k} and {len(model.remaining)}")
    root = model.root()
    leaf = model.leaf if model.time else np.zeros(len(model.remaining))
    near = np.asarray(model.c.near, bool).any(1)
    search_p = np.asarray(model.search_p, float)
    if search_p.flags.f_contiguous and not search_p.flags.c_contiguous:  # strided rows, as numpy reads them
        rows, step = search_p.T.reshape(-1), (1, len(search_p))
    else:
        rows, step = np.ascontiguousarray(search_p).reshape(-1), (search_p.shape[1], 1)
    model_ = (model.k, np.ascontiguousarray(model.p_sense, float), rows, step[0], step[1], near,
              np.ascontiguousarray(model.travel, float), np.ascontiguousarray(model._price, float),
              np.ascontiguousarray(model._worth, float), np.ascontiguousarray(leaf, float), model.time,
              float(model.find_reward), float(model.search_price), int(exhaustive), int(horizon),
              float(discount))
    actions, values = _route_values(model_, np.ascontiguousarray(root.left, float),
                                    np.ascontiguousarray(root.missing, float))
    return dict(zip(actions.tolist(), values.tolist(), strict=True))


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c, rounded once."""
    def codegen(context, builder, signature, args):
        return builder.fma(*args)
    return types.float64(types.float64, types.float64, types.float64), codegen


@njit(cache=True)
def _row_dot(rows, start, inc, y):
    """``p @ y`` for the row ``p = rows[start::inc][:len(y)]``, as numpy's BLAS dot computes it."""
    n = len(y)
    if inc == 1:
        return np.dot(rows[start:start + n], y)
    t1, t2, i = 0.0, 0.0, 0
    while i < n - n % 4:
        x = start + i * inc
        t1 += y[i] * rows[x] + y[i + 2] * rows[x + 2 * inc]
        t2 += y[i + 1] * rows[x + inc] + y[i + 3] * rows[x + 3 * inc]
        i += 4
    while i < n:
        t1 = _fma(y[i], rows[start + i * inc], t1)
        i += 1
    return t1 + t2


@njit(cache=True)
def _sum(a):
    """``a.sum()`` of a contiguous 1-D array of at most 128 numbers, as numpy sums it (eight partial
    sums)."""
    n = len(a)
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r = a[:8].copy()
    i = 8
    while i < n - n % 8:
        for j in range(8):
            r[j] += a[i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[i]
        i += 1
    return res


@njit(cache=True)
def _legal(k, node, visited, searched, near):
    out = np.empty(k + 2, np.int64)
    n = 0
    for a in range(k):
        if not (visited >> a) & 1 and a != node:
            out[n] = a
            n += 1
    if near[node] and not (searched >> node) & 1:
        out[n] = k + 1  # Search
        n += 1
    out[n] = k + 2  # Declare
    return out[:n + 1]


@njit(cache=True)
def _leaf(missing, leaf, time):
    return -np.dot(missing, leaf) if time else 0.0


@njit(cache=True)
def _rollout(k, node, visited, searched, left, p_sense, rows, s0, s1, near, price, worth):
    """BeliefModel.rollout: the action of most expected finds per step (Declare when none)."""
    actions = _legal(k, node, visited, searched, near)
    held = np.dot(worth, left)
    best, best_score, best_gain = 0, 0.0, 0.0
    for j in range(len(actions)):
        a = actions[j]
        if a < k:
            gain = p_sense[a] * held[a]
        elif a == k + 1:
            gain = _row_dot(rows, node * s0, s1, held)
        else:
            gain = 0.0
        score = gain / max(price[node, a], 1e-9)
        if j == 0 or score > best_score:
            best, best_score, best_gain = j, score, gain
    return actions[best] if best_gain > 0 else k + 2


@njit(cache=True)
def _look(m, node, visited, searched, left, missing, action):
    """``BeliefModel.step`` for a Navigate or a Search: the next node, its bit masks and belief, and
    the step's expected reward."""
    k, p_sense, rows, s0, s1, travel, find_reward, search_price, time = (
        m[0], m[1], m[2], m[3], m[4], m[6], m[11], m[12], m[10])
    nxt = left.copy()
    gone = np.empty(left.shape[0])
    if action == k + 1:  # a Search: every candidate, with p_search from the node
        p = np.empty(k)
        for a in range(k):
            p[a] = rows[node * s0 + a * s1]
        for i in range(left.shape[0]):
            seen = left[i] * p
            gone[i] = _sum(seen)
            nxt[i] = left[i] - seen
        price = search_price
        node2, visited2, searched2 = node, visited, searched | 1 << node
    else:  # a look at one candidate: only its column changes
        for i in range(left.shape[0]):
            gone[i] = left[i, action] * p_sense[action]
            nxt[i, action] -= gone[i]
        price = travel[node, action]
        node2, visited2, searched2 = action, visited | 1 << action, searched
    reward = -price * _sum(missing) if time else find_reward * _sum(gone) - price
    return node2, visited2, searched2, nxt, missing - gone, reward


@njit(cache=True)
def _finish(m, node, visited, searched, left, missing, depth, memo):
    """``value`` of a node at or past the exhaustive depth: the greedy rule's route from it, each
    node on it memoised."""
    k, rows, s0, s1, near, price, worth, leaf, time = m[0], m[2], m[3], m[4], m[5], m[7], m[8], m[9], m[10]
    horizon, discount = m[14], m[15]
    n = horizon - depth + 1
    keys = np.empty((n, 4), np.int64)
    rewards = np.empty(n)
    steps = 0
    while True:
        key = (node, visited, searched, depth)
        if key in memo:
            v = memo[key]
            break
        keys[steps] = key
        if depth >= horizon:
            v = _leaf(missing, leaf, time)
            memo[key] = v
            break
        action = _rollout(k, node, visited, searched, left, m[1], rows, s0, s1, near, price, worth)
        if action == k + 2:  # Declare: the leaf
            v = _leaf(missing, leaf, time)
            memo[key] = v
            break
        node, visited, searched, left, missing, rewards[steps] = _look(m, node, visited, searched, left,
                                                                      missing, action)
        depth += 1
        steps += 1
    for i in range(steps - 1, -1, -1):
        v = rewards[i] + discount * v
        memo[(keys[i, 0], keys[i, 1], keys[i, 2], keys[i, 3])] = v
    return v


@njit(cache=True)
def _route_values(m, left, missing):
    """Per root action, ``first(root, a, 0)``: the exhaustive levels walked depth first in the order
    the recursion takes (each node's value memoised once complete, looked up on entry), the levels past
    them by :func:`_finish`."""
    k, near, leaf, time, exhaustive, horizon, discount = m[0], m[5], m[9], m[10], m[13], m[14], m[15]
    memo = Dict.empty(_KEY, types.float64)  # made in compiled code: nothing to compile per process
    levels = max(exhaustive, 0) + 1
    r, kk = left.shape
    lefts = np.empty((levels, r, kk))
    missings = np.empty((levels, r))
    nodes = np.empty((levels, 3), np.int64)  # node, visited, searched
    actions = np.empty((levels, k + 2), np.int64)
    n_actions = np.empty(levels, np.int64)
    next_j = np.zeros(levels, np.int64)
    best = np.empty(levels)
    rewards = np.empty(levels)
    lefts[0], missings[0] = left, missing
    nodes[0] = (k, 0, 0)
    root = _legal(k, k, 0, 0, near)
    n_actions[0] = len(root)
    actions[0, :len(root)] = root
    values = np.empty(len(root))
    lvl = 0
    while True:
        j = next_j[lvl]
        if j == n_actions[lvl]:  # every action of this node tried: its value is the best
            if lvl == 0:
                return root, values
            v = best[lvl]
            memo[(nodes[lvl, 0], nodes[lvl, 1], nodes[lvl, 2], lvl)] = v
            lvl -= 1
            q = rewards[lvl] + discount * v
        else:
            a = actions[lvl, j]
            if a == k + 2:
                q = _leaf(missings[lvl], leaf, time)
            else:
                node, visited, searched, nxt, miss, rewards[lvl] = _look(
                    m, nodes[lvl, 0], nodes[lvl, 1], nodes[lvl, 2], lefts[lvl], missings[lvl], a)
                key = (node, visited, searched, lvl + 1)
                if key in memo:
                    q = rewards[lvl] + discount * memo[key]
                elif lvl + 1 >= horizon or lvl + 1 >= exhaustive:
                    v = _finish(m, node, visited, searched, nxt, miss, lvl + 1, memo)
                    q = rewards[lvl] + discount * v
                else:  # one level down
                    lvl += 1
                    lefts[lvl], missings[lvl] = nxt, miss
                    nodes[lvl] = (node, visited, searched)
                    below = _legal(k, node, visited, searched, near)
                    n_actions[lvl] = len(below)
                    actions[lvl, :len(below)] = below
                    next_j[lvl] = 0
                    continue
        j = next_j[lvl]
        if lvl == 0:
            values[j] = q
        elif j == 0 or q > best[lvl]:  # the first of equals, as max() keeps
            best[lvl] = q
        next_j[lvl] = j + 1
