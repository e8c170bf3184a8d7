"""The low-level POMCP in compiled code: the search ``POMCP(LowLevelModel(...), options, hooks)`` runs
for one primitive, written out for that one model in numba.

It is the same algorithm as :class:`~interpomdp.planning.pouct.POUCT` (the UCB descent, Q_init from the
A* field, the field's rollout, the backup) on the same model (:class:`LowLevelModel`), drawing the same
random numbers from the same generator in the same order, so it returns the same action; the tests
hold the two to that on random fields. Only the chosen action is returned: the low level builds a
fresh tree for every primitive and keeps nothing of it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from interpomdp.agents.inter_pomdp.low_level import COLLISION, SENSE, GoalField, LowLevelModel
from interpomdp.belief.particle import ParticleBelief
from interpomdp.planning.compiled import back_up, ucb_choice
from interpomdp.planning.options import PlannerOptions
from interpomdp.robot import MOVE_AHEAD, REWARD_ACTION, REWARD_COLLISION, TURN_LEFT, TURN_RIGHT

_OBSERVATIONS = 3  # 0: moved or turned, 1: a known obstacle ahead, 2: a collision


def plan_low(model: LowLevelModel, particles: ParticleBelief, s: int, credit: int,
             options: PlannerOptions, q_init: bool, rng: np.random.Generator) -> int:
    """The action ``POMCP(model, options, SearchHooks(q_init=model.q_init if q_init else None,
    rollout_policy=model.rollout, leaf_value=model.leaf_value)).plan(root, rng, context=options)``
    returns, for root states ``LowState(s, particles.sample_index(rng), credit, ())``. ``options``
    must set ``num_sims`` and no time limit."""
    if options.num_sims is None or options.time_limit_s is not None:
        raise ValueError("the compiled low level runs a fixed number of simulations, no time limit")
    f: GoalField = model.f
    cum = particles.cumulative_weights()
    return int(_search(
        f.ahead, f.goal, f.policy, f.can_move, f.move_cost, f.dist, model.layouts, model.risk,
        model.worth_sensing, s, credit, np.empty(0) if cum is None else cum, cum is None,
        rng, options.num_sims, options.max_depth, options.rollout_steps, options.discount,
        options.exploration, model.depth, model.goal_reward, model.sense_cost, model.n_init, q_init))


@njit(cache=True)
def _turned(s, action):
    head = s % 8
    return s - head + (head + (1 if action == TURN_LEFT else 7)) % 8


@njit(cache=True)
def _search(ahead, goal, policy, can_move, move_cost, dist, layouts, risk, worth_sensing, root_s,
            root_credit, cum, uniform, rng, num_sims, max_depth, rollout_steps, gamma, c, depth_cells,
            goal_reward, sense_cost, n_init, use_q_init):
    n_particles = layouts.shape[0]
    cap = num_sims + 1
    v_visits = np.zeros(cap)
    v_first = np.zeros(cap, np.int64)
    v_nact = np.zeros(cap, np.int64)
    q_action = np.zeros(4 * cap, np.int64)
    q_visits = np.zeros(4 * cap)
    q_value = np.zeros(4 * cap)
    q_child = np.full((4 * cap, _OBSERVATIONS), -1, np.int64)
    n_v, n_q = 0, 0
    path_q = np.zeros(max_depth, np.int64)
    path_v = np.zeros(max_depth, np.int64)
    rewards = np.zeros(max_depth)
    bumped = np.zeros(max_depth + rollout_steps + 1, np.int64)
    actions = np.zeros(4, np.int64)
    root = -1
    obs = 0

    for _ in range(num_sims):
        # the root state: the robot's pose and a particle's obstacle layout
        u = rng.random()
        if uniform:
            k = int(u * n_particles)
        else:
            k = np.searchsorted(cum, u, side="right")
        s, credit, n_bumped = root_s, root_credit, 0
        depth = 0
        tail = 0.0
        v = root
        creating = root == -1
        while True:
            if creating:  # a new history node: its legal actions and their Q_init
                n_a = 0
                if can_move[s]:
                    actions[n_a] = MOVE_AHEAD
                    n_a += 1
                actions[n_a] = TURN_LEFT
                actions[n_a + 1] = TURN_RIGHT
                n_a += 2
                if credit == 0 and worth_sensing[s]:
                    actions[n_a] = SENSE
                    n_a += 1
                v_new = n_v
                n_v += 1
                v_first[v_new] = n_q
                v_nact[v_new] = n_a
                total = 0.0
                left = max_depth - depth
                for i in range(n_a):
                    a = actions[i]
                    q_action[n_q + i] = a
                    value, count = 0.0, 0.0
                    if use_q_init:
                        if a == MOVE_AHEAD:
                            nxt, cost = ahead[s], move_cost[s]
                        elif a == SENSE:
                            nxt, cost = s, sense_cost - COLLISION * risk[s]
                        else:
                            nxt, cost = _turned(s, a), 1.0
                        d = dist[nxt]
                        if not np.isfinite(d):
                            value = -100.0
                        else:
                            value = -cost - d + (goal_reward if 1 + d <= left else 0.0)
                        count = n_init
                    q_value[n_q + i] = value
                    q_visits[n_q + i] = count
                    total += count
                v_visits[v_new] = total
                n_q += n_a
                if root == -1:
                    root = v_new
                    v = root
                    creating = False
                else:
                    q_child[path_q[depth - 1], obs] = v_new
                    tail = _rollout(ahead, goal, policy, layouts, dist, rng, s, k, credit, bumped,
                                    n_bumped, depth, min(max_depth, depth + rollout_steps), gamma,
                                    depth_cells, goal_reward, sense_cost)
                    break
            q = ucb_choice(v_first[v], v_nact[v], v_visits[v], q_visits, q_value, c)
            a = q_action[q]
            s, credit, n_bumped, obs, reward, done = _step(ahead, goal, layouts, s, k, credit, bumped,
                                                          n_bumped, a, depth_cells, goal_reward,
                                                          sense_cost)
            path_q[depth] = q
            path_v[depth] = v
            rewards[depth] = reward
            depth += 1
            if done:
                break
            if depth >= max_depth:
                d = dist[s]
                tail = -d if np.isfinite(d) else -100.0
                break
            child = q_child[q, obs]
            if child == -1:
                creating = True
                continue
            v = child

        back_up(path_q, path_v, rewards, depth, tail, gamma, q_visits, q_value, v_visits)

    # the root action of highest Q among those visited (pseudo-counts count), first on ties
    first, n_a = v_first[root], v_nact[root]
    any_visited = False
    for qi in range(first, first + n_a):
        if q_visits[qi] > 0:
            any_visited = True
    best_q = -1
    for qi in range(first, first + n_a):
        if any_visited and not q_visits[qi] > 0:
            continue
        if best_q == -1 or q_value[qi] > q_value[best_q]:
            best_q = qi
    return q_action[best_q]


@njit(cache=True)
def _step(ahead, goal, layouts, s, k, credit, bumped, n_bumped, action, depth_cells, goal_reward,
          sense_cost):
    """:meth:`LowLevelModel.step`: (pose, credit, bumped cells, observation, reward, done)."""
    if action == SENSE:
        return s, depth_cells, n_bumped, 0, -sense_cost, False
    if action == MOVE_AHEAD:
        nxt = ahead[s]
        cell = nxt // 8
        for i in range(n_bumped):
            if bumped[i] == cell:
                return s, credit, n_bumped, 1, REWARD_ACTION, False
        if layouts[k, cell]:
            bumped[n_bumped] = cell
            if credit > 0:
                return s, credit, n_bumped + 1, 1, REWARD_ACTION, False
            return s, credit, n_bumped + 1, 2, REWARD_ACTION + REWARD_COLLISION, False
        s, credit = nxt, max(credit - 1, 0)
    else:
        s = _turned(s, action)
    done = goal[s]
    return s, credit, n_bumped, 0, REWARD_ACTION + (goal_reward if done else 0.0), done


@njit(cache=True)
def _rollout(ahead, goal, policy, layouts, dist, rng, s, k, credit, bumped, n_bumped, depth, end,
             gamma, depth_cells, goal_reward, sense_cost):
    """The A* field's rollout from a new node, closed by the leaf value."""
    ret, scale = 0.0, 1.0
    while depth < end:
        a = policy[s]
        if a == MOVE_AHEAD:
            cell = ahead[s] // 8
            for i in range(n_bumped):
                if bumped[i] == cell:
                    a = TURN_LEFT if rng.random() < 0.5 else TURN_RIGHT
                    break
        s, credit, n_bumped, _, reward, done = _step(ahead, goal, layouts, s, k, credit, bumped,
                                                     n_bumped, a, depth_cells, goal_reward,
                                                     sense_cost)
        ret += scale * reward
        scale *= gamma
        depth += 1
        if done:
            return ret
    d = dist[s]
    return ret + scale * (-d if np.isfinite(d) else -100.0)
