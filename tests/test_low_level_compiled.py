"""The compiled low level is the Python one: the POMCP over LowLevelModel decision for decision, the
Dijkstra searches cost for cost."""

from __future__ import annotations

import numpy as np
import pytest

from interpomdp.agents.inter_pomdp.agent import InterPOMDPOptions, _LowRoot
from interpomdp.agents.inter_pomdp.low_level import GoalField, LowLevelModel
from interpomdp.agents.inter_pomdp.low_level_compiled import plan_low
from interpomdp.belief.particle import ParticleBelief
from interpomdp.maps.navigation import NavGraph
from interpomdp.planning.model import SearchHooks
from interpomdp.planning.options import PlannerOptions
from interpomdp.planning.pouct import POMCP


class _Obstacles:
    def __init__(self, belief: ParticleBelief):
        self.belief = belief

    def sample(self, rng):
        return self.belief.sample_index(rng)


def _case(seed: int):
    rng = np.random.default_rng(seed)
    rows, cols = 7, 9
    blocked = rng.random((rows, cols)) < 0.15
    free = np.argwhere(~blocked)
    goal = np.zeros((rows, cols, 8), bool)
    gr, gc = free[rng.integers(len(free))]
    goal[gr, gc, rng.integers(8)] = True
    p = np.where(blocked, 0.0, rng.random((rows, cols)) * 0.3)
    field = GoalField(NavGraph(blocked, 10.0 * p), goal)
    layouts = (rng.random((16, rows, cols)) < p) & ~blocked
    weights = None if seed % 2 else rng.random(16) + 0.01
    risk = rng.random((rows, cols, 8)) * 0.6
    model = LowLevelModel(field, layouts, 3, risk, min_risk=0.2)
    r, c = free[rng.integers(len(free))]
    s = field.state(int(r), int(c), int(rng.integers(8)))
    return model, ParticleBelief(layouts, weights), s, int(rng.integers(0, 4)) * (seed % 3 == 0)


@pytest.mark.parametrize("q_init", [True, False])
def test_compiled_low_level_takes_the_python_searchs_action_with_the_same_draws(q_init):
    low = InterPOMDPOptions().low
    actions = set()
    for seed in range(40):
        model, belief, s, credit = _case(seed)
        options = low if seed % 4 else PlannerOptions(num_sims=60, max_depth=9, discount=0.9,
                                                      exploration=3.0, rollout_depth=4)
        hooks = SearchHooks(q_init=model.q_init if q_init else None, rollout_policy=model.rollout,
                            leaf_value=model.leaf_value)
        py_rng, nb_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        expected = POMCP(model, options, hooks).plan(_LowRoot(s, _Obstacles(belief), credit), py_rng,
                                                     context=options)
        got = plan_low(model, belief, s, credit, options, q_init, nb_rng)
        assert got == expected, seed
        assert py_rng.random() == nb_rng.random(), seed  # the same number of draws
        actions.add(got)
    assert len(actions) >= 3  # the cases are not all alike


def test_compiled_low_level_refuses_a_time_limit():
    model, belief, s, _ = _case(1)
    with pytest.raises(ValueError, match="time limit"):
        plan_low(model, belief, s, 0, PlannerOptions(num_sims=None, time_limit_s=0.01), True,
                 np.random.default_rng(0))


def test_compiled_dijkstra_gives_scipys_costs_bit_for_bit_on_random_grids():
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from interpomdp.world.grid import HEADINGS

    for seed in range(12):
        rng = np.random.default_rng(seed)
        rows, cols = rng.integers(3, 14, size=2)
        blocked = rng.random((rows, cols)) < 0.25
        graph = NavGraph(blocked, rng.random((rows, cols)) * 7.3)
        goals = rng.choice(rows * cols * 8, size=int(rng.integers(1, 4)), replace=False)
        expected = dijkstra(graph.pose_graph.T.tocsr(), indices=goals, min_only=True)
        assert np.array_equal(graph.goal_distances(goals), expected), seed
        cost = graph.move_costs()
        legal = np.flatnonzero(np.isfinite(cost))
        src, head = legal // 8, legal % 8
        dst = (src // cols + HEADINGS[head, 0]) * cols + src % cols + HEADINGS[head, 1]
        cells = csr_matrix((cost[legal], (src, dst)), shape=(rows * cols, rows * cols))
        sources = rng.choice(rows * cols, size=3, replace=False)
        full = dijkstra(cells, indices=sources)
        assert np.array_equal(graph.cell_distances(sources), full), seed
        some = rng.choice(rows * cols, size=4)
        assert np.array_equal(graph.cell_distances(sources, some), full[:, some]), seed
    with pytest.raises(ValueError, match="outside"):
        NavGraph(np.zeros((3, 3), bool)).cell_distances(np.array([9]))


def test_plan_is_a_cheapest_legal_path_to_a_goal_and_pose_distances_are_scipys():
    from scipy.sparse.csgraph import dijkstra

    from interpomdp.robot import MOVE_AHEAD, TURN_LEFT, Pose
    from interpomdp.world.grid import HEADINGS

    checked = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        rows, cols = rng.integers(3, 14, size=2)
        blocked = rng.random((rows, cols)) < 0.25
        extra = np.where(rng.random((rows, cols)) < 0.5, 0.0, rng.random((rows, cols)) * 4.0)
        graph = NavGraph(blocked, extra)
        free = np.argwhere(~blocked)
        if len(free) < 2:
            continue
        r, c = free[rng.integers(len(free))]
        start = Pose(int(r), int(c), int(rng.integers(8)))
        origin = (start.row * cols + start.col) * 8 + start.heading
        dist = graph.pose_distances(start).reshape(-1)
        assert np.array_equal(dist, dijkstra(graph.pose_graph, indices=origin)), seed
        goal = rng.random((rows, cols, 8)) < rng.choice([0.02, 0.2])
        path = graph.plan(start, goal)
        best = np.where(goal.reshape(-1), dist, np.inf).min()
        if not np.isfinite(best):
            assert path is None, seed
            continue
        state, spent = origin, 0.0
        for step in path:  # follow it on the graph: legal steps, each state at its cheapest cost
            cell, h = state // 8, state % 8
            if step == MOVE_AHEAD:
                spent += graph.move_costs()[state]
                state = (cell + HEADINGS[h, 0] * cols + HEADINGS[h, 1]) * 8 + h
            else:
                spent += 1.0
                state = cell * 8 + (h + (1 if step == TURN_LEFT else 7)) % 8
            assert np.isfinite(spent) and spent == dist[state], seed
        assert goal.reshape(-1)[state] and spent == best, seed
        checked += 1
    assert checked >= 20
    assert NavGraph(np.zeros((2, 2), bool)).plan(Pose(0, 0, 0), np.ones((2, 2), bool)) == []
    assert NavGraph(np.zeros((2, 2), bool)).plan(Pose(0, 0, 0), np.zeros((2, 2), bool)) is None


def test_entry_costs_must_be_a_grid_of_non_negative_numbers():
    with pytest.raises(ValueError, match=">= 0"):
        NavGraph(np.zeros((3, 3), bool), -np.ones((3, 3)))
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        NavGraph(np.zeros((3, 3), bool), np.zeros((2, 2)))


def test_blob_growth_by_shifts_is_scipys_2x2_dilation():
    from scipy import ndimage

    from interpomdp.agents.inter_pomdp.beliefs import grown_2x2

    rng = np.random.default_rng(3)
    for _ in range(50):
        seeds = rng.random((int(rng.integers(1, 4)), *rng.integers(1, 10, size=2))) < rng.random()
        want = ndimage.binary_dilation(seeds, np.ones((1, 2, 2), bool))
        assert np.array_equal(grown_2x2(seeds), want)


def test_risk_ahead_sums_the_obstacle_chances_up_to_the_first_known_wall():
    from interpomdp.agents.inter_pomdp.low_level import risk_ahead

    p = np.array([[0.0, 0.1, 0.2, 0.0, 0.4, 0.5]])
    blocked = np.array([[False, False, False, True, False, False]])
    east, west = 0, 4
    risk = risk_ahead(p, blocked, 4)
    assert risk[0, 0, east] == 0.1 + 0.2  # the wall at column 3 hides what lies behind it
    assert risk[0, 5, west] == 0.4  # the wall stops the look west too
    p[0, 3] = 0.7  # an obstacle found there (blocked, yet only probably): the look goes on
    assert np.isclose(risk_ahead(p, blocked, 4)[0, 0, east], 0.1 + 0.2 + 0.7 + 0.4)
    assert risk[0, 0, 2] == 0.0  # south: the grid's edge
