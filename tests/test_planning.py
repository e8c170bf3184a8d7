"""The POUCT / POMCP engine: correctness on Tiger and RockSample, hooks, determinism, tree reuse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from interpomdp.belief import HistogramBelief, ParticleBelief
from interpomdp.errors import ConfigError
from interpomdp.planning import (
    POMCP,
    POUCT,
    PlannerOptions,
    SearchHooks,
    TabularHooks,
    TabularPOMDP,
    TabularPOUCT,
)
from interpomdp.planning.problems import (
    CHECK_FIRST,
    HEAR_LEFT,
    LISTEN,
    MOVE_EAST,
    MOVE_NORTH,
    MOVE_WEST,
    OBS_BAD,
    OBS_NONE,
    OPEN_LEFT,
    OPEN_RIGHT,
    SAMPLE,
    TIGER_LEFT,
    rocksample,
    tiger,
)

GAMMA = 0.95
NOISE = 0.15


def exact_tiger_q(p_left: float, horizon: int) -> np.ndarray:
    """Q [open-left, open-right, listen] of the optimal ``horizon``-step policy, by enumeration."""
    if horizon == 0:
        return np.zeros(3)
    v_reset = exact_tiger_q(0.5, horizon - 1).max()
    q_open_left = -100 * p_left + 10 * (1 - p_left) + GAMMA * v_reset
    q_open_right = 10 * p_left - 100 * (1 - p_left) + GAMMA * v_reset
    p_hear_left = p_left * (1 - NOISE) + (1 - p_left) * NOISE
    after_left = p_left * (1 - NOISE) / p_hear_left
    after_right = p_left * NOISE / (1 - p_hear_left)
    q_listen = -1 + GAMMA * (
        p_hear_left * exact_tiger_q(after_left, horizon - 1).max()
        + (1 - p_hear_left) * exact_tiger_q(after_right, horizon - 1).max()
    )
    return np.array([q_open_left, q_open_right, q_listen])


def _values(planner) -> np.ndarray:
    values = planner.last_stats.action_values
    return np.array([values[a] for a in (OPEN_LEFT, OPEN_RIGHT, LISTEN)])


def _check_against_exact(planner, horizon: int, tolerance: float) -> None:
    exact = exact_tiger_q(0.5, horizon)
    action = planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(0))
    values = _values(planner)
    visits = planner.last_stats.action_visits
    assert action == int(np.argmax(exact)) == LISTEN
    assert values[LISTEN] == pytest.approx(exact[LISTEN], abs=tolerance)
    # UCT spends few simulations on the doors, whose Q is the mean return under the exploring tree
    # policy: never above the optimum (beyond sampling noise of the +10 / -100 outcome).
    for a in (OPEN_LEFT, OPEN_RIGHT):
        assert values[a] < values[LISTEN]
        assert values[a] <= exact[a] + 3 * 55 / math.sqrt(visits[a])


@pytest.mark.slow
@pytest.mark.parametrize("horizon", [2, 3])
def test_compiled_pouct_matches_exact_tiger_solution(horizon: int) -> None:
    options = PlannerOptions(
        num_sims=400_000, max_depth=horizon, discount=GAMMA, exploration=100, rollout_depth=0
    )
    _check_against_exact(TabularPOUCT(tiger(NOISE), options), horizon, tolerance=0.25)


def test_python_pouct_matches_exact_tiger_solution() -> None:
    options = PlannerOptions(num_sims=50_000, max_depth=2, discount=GAMMA, exploration=100, rollout_depth=0)
    _check_against_exact(POUCT(tiger(NOISE), options), 2, tolerance=0.6)


def _run_rocksample_episode(instance, choose, rng, steps: int = 40) -> float:
    model = instance.model
    belief = HistogramBelief(instance.initial_belief())
    state = belief.sample(rng)
    total, scale = 0.0, 1.0
    for _ in range(steps):
        action = choose(belief, rng)
        state, obs, reward, done = model.step(state, action, rng)
        total += scale * reward
        scale *= GAMMA
        if done:
            break
        belief = model.belief_update(belief, action, obs)
    return total


def test_pouct_beats_random_policy_on_small_rocksample() -> None:
    instance = rocksample(n=5, rocks=[(1, 1), (3, 2), (2, 4)], start=(0, 2))
    model = instance.model
    options = PlannerOptions(num_sims=3000, max_depth=25, discount=GAMMA, exploration=20)
    planner = TabularPOUCT(model, options)

    def plan(belief, rng):
        planner.reset()
        return planner.plan(belief, rng)

    def random_action(belief, rng):
        actions = model.legal_actions(belief.argmax())
        return int(actions[rng.integers(len(actions))])

    rng = np.random.default_rng(7)
    planned = [_run_rocksample_episode(instance, plan, rng) for _ in range(8)]
    rng = np.random.default_rng(7)
    randomly = [_run_rocksample_episode(instance, random_action, rng) for _ in range(30)]
    assert np.mean(planned) > np.mean(randomly) + 8.0
    assert np.mean(planned) > 8.0


def _prior_for_open_right(value: float, count: float):
    """Q_init that claims opening the right door is worth ``value`` (a misleading prior)."""

    def q_init(state, depth, actions, context):
        values = [value if a == OPEN_RIGHT else 0.0 for a in actions]
        return values, [count if a == OPEN_RIGHT else 0.0 for a in actions]

    return q_init


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_q_init_steers_a_tiny_search_and_washes_out_in_a_large_one(backend: str) -> None:
    model = tiger(NOISE)
    belief = HistogramBelief([0.5, 0.5])

    def planner(num_sims: int, with_prior: bool):
        options = PlannerOptions(
            num_sims=num_sims, max_depth=4, discount=GAMMA, exploration=100, rollout_depth=0
        )
        if backend == "python":
            hooks = SearchHooks(q_init=_prior_for_open_right(50.0, 20.0) if with_prior else None)
            return POUCT(model, options, hooks)
        value = np.where(np.arange(3) == OPEN_RIGHT, 50.0, 0.0)
        count = np.where(np.arange(3) == OPEN_RIGHT, 20.0, 0.0)
        hooks = TabularHooks(q_init_value=value, q_init_count=count) if with_prior else None
        return TabularPOUCT(model, options, hooks)

    assert planner(10, with_prior=True).plan(belief, np.random.default_rng(1)) == OPEN_RIGHT
    assert planner(10, with_prior=False).plan(belief, np.random.default_rng(1)) == LISTEN
    assert planner(20_000, with_prior=True).plan(belief, np.random.default_rng(1)) == LISTEN


def test_q_init_reads_the_context_of_each_decision() -> None:
    seen = []

    def q_init(state, depth, actions, context):
        seen.append(context)
        return [context if a == OPEN_LEFT else 0.0 for a in actions], 10.0

    planner = POUCT(tiger(NOISE), PlannerOptions(num_sims=5, max_depth=3), SearchHooks(q_init))
    belief = HistogramBelief([0.5, 0.5])
    assert planner.plan(belief, np.random.default_rng(0), context=500.0) == OPEN_LEFT
    planner.reset()
    assert planner.plan(belief, np.random.default_rng(0), context=-500.0) != OPEN_LEFT
    assert set(seen) == {500.0, -500.0}


def test_rollout_policy_and_leaf_value_hooks_see_state_depth_and_context() -> None:
    calls = []

    def always_listen(state, depth, context, rng):
        calls.append(("rollout", depth, context))
        return LISTEN

    def leaf(state, depth, context):
        calls.append(("leaf", depth, context))
        return 1000.0

    options = PlannerOptions(num_sims=200, max_depth=4, discount=1.0, exploration=1)
    planner = POUCT(tiger(NOISE), options, SearchHooks(rollout_policy=always_listen, leaf_value=leaf))
    planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(0), context="ctx")
    assert {c for _, _, c in calls} == {"ctx"}
    assert all(0 < d < 4 for kind, d, _ in calls if kind == "rollout")
    assert all(d == 4 for kind, d, _ in calls if kind == "leaf")
    # Every simulation ends in the leaf value (Tiger never terminates), undiscounted here.
    assert min(planner.root_action_values().values()) > 1000.0 - 4 * 100


def test_rollout_depth_zero_values_new_nodes_by_the_leaf_hook_alone() -> None:
    options = PlannerOptions(num_sims=50, max_depth=10, rollout_depth=0)
    rollouts = []
    hooks = SearchHooks(
        rollout_policy=lambda s, d, c, rng: rollouts.append(d) or LISTEN,
        leaf_value=lambda s, d, c: 7.0,
    )
    POUCT(tiger(NOISE), options, hooks).plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(0))
    assert rollouts == []


@pytest.mark.parametrize("planner_type", [POUCT, TabularPOUCT])
def test_same_seed_gives_the_same_tree(planner_type) -> None:
    model = tiger(NOISE)
    options = PlannerOptions(num_sims=3000, max_depth=10, exploration=50)
    runs = []
    for _ in range(2):
        planner = planner_type(model, options)
        planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(42))
        stats = planner.last_stats
        runs.append((stats.action_values, stats.action_visits, planner.tree_size))
    assert runs[0] == runs[1]


@pytest.mark.parametrize("planner_type", [POUCT, TabularPOUCT])
def test_update_reuses_the_real_branch_and_starts_fresh_on_an_unseen_one(planner_type) -> None:
    model = tiger(NOISE)
    belief = HistogramBelief([0.5, 0.5])
    rng = np.random.default_rng(3)
    planner = planner_type(model, PlannerOptions(num_sims=2000, max_depth=6, exploration=100))
    planner.plan(belief, rng)
    full_size = planner.tree_size
    listen_visits = planner.root_action_visits()[LISTEN]
    assert planner.update(LISTEN, HEAR_LEFT) is True
    kept = planner.tree_size
    assert 0 < kept < full_size
    # The new root is the (listen, hear-left) node: visited by part of the listen simulations.
    assert 0 < sum(planner.root_action_visits().values()) < listen_visits
    assert set(planner.root_action_values()) == {OPEN_LEFT, OPEN_RIGHT, LISTEN}
    planner.plan(model.belief_update(belief, LISTEN, HEAR_LEFT), rng)
    assert planner.tree_size > kept
    # The reused root keeps the visits its subtree already had.
    assert sum(planner.last_stats.action_visits.values()) > 2000
    # A branch no simulation took: a fresh tree, no exception.
    assert planner.update(OPEN_LEFT, 99) is False
    assert planner.tree_size == 0
    assert planner.plan(belief, rng) in (OPEN_LEFT, OPEN_RIGHT, LISTEN)


def test_pomcp_root_particles_follow_the_real_history() -> None:
    model = tiger(NOISE)
    planner = POMCP(model, PlannerOptions(num_sims=20_000, max_depth=4, exploration=100))
    planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(0))
    assert planner.update(LISTEN, HEAR_LEFT)
    particles = np.array(planner.root_particles())
    assert len(particles) > 1000
    # Listening keeps the tiger in place, so the states that heard "left" are the Bayes posterior.
    assert np.mean(particles == TIGER_LEFT) == pytest.approx(1 - NOISE, abs=0.03)


def test_time_budget_stops_the_search_and_stats_report_it() -> None:
    options = PlannerOptions(num_sims=None, time_limit_s=0.05, max_depth=10, exploration=100)
    for planner in (POUCT(tiger(NOISE), options), TabularPOUCT(tiger(NOISE), options)):
        planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(1))  # one-time set-up costs
        planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(0))
        stats = planner.last_stats
        assert 0.05 <= stats.elapsed_s < 0.5
        assert stats.simulations > 10
        assert 1 <= stats.max_depth_reached <= 10
        assert stats.sims_per_s > 0


def test_compiled_planner_grows_its_tree_arrays() -> None:
    planner = TabularPOUCT(tiger(NOISE), PlannerOptions(num_sims=5000, max_depth=90), None, 16)
    planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(0))
    assert planner.tree_size > 16
    assert planner.last_stats.simulations == 5000


@pytest.mark.parametrize(
    "kwargs",
    [
        {"num_sims": None, "time_limit_s": None},
        {"num_sims": 0},
        {"max_depth": 0},
        {"discount": 1.5},
        {"exploration": -1.0},
        {"rollout_depth": -2},
    ],
)
def test_invalid_options_are_rejected_with_config_error(kwargs) -> None:
    with pytest.raises(ConfigError, match="PlannerOptions"):
        PlannerOptions(**kwargs)


def test_tabular_model_rejects_probabilities_that_do_not_sum_to_one() -> None:
    transition = np.full((2, 1, 2), 0.5)
    observation = np.array([[[0.7, 0.2], [0.5, 0.5]]])
    with pytest.raises(ConfigError, match=r"obs_probs\[0, 0\] sums to 0.9"):
        TabularPOMDP.from_dense(transition, observation, np.zeros((2, 1)))


def test_bad_hooks_are_rejected_with_config_error() -> None:
    with pytest.raises(ConfigError, match="q_init_value"):
        TabularPOUCT(tiger(NOISE), hooks=TabularHooks(q_init_value=np.zeros(5)))
    with pytest.raises(ConfigError, match="rollout_probs"):
        TabularPOUCT(tiger(NOISE), hooks=TabularHooks(rollout_probs=np.zeros(3)))


def test_a_q_init_hook_of_the_wrong_length_is_reported_not_broadcast() -> None:
    hooks = SearchHooks(q_init=lambda state, depth, actions, context: ([1.0, 2.0], 0.0))
    planner = POUCT(tiger(NOISE), PlannerOptions(num_sims=3), hooks)
    with pytest.raises(ConfigError, match="q_init values must be a number or 3 numbers"):
        planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(0))


def test_array_hooks_and_callable_hooks_compute_the_same_values() -> None:
    model = tiger(NOISE)
    leaf = np.array([5.0, -5.0])  # an arbitrary value per tiger state
    options = PlannerOptions(num_sims=60_000, max_depth=3, discount=GAMMA, exploration=100)
    python = POUCT(
        model,
        options,
        SearchHooks(
            q_init=lambda state, depth, actions, context: (-1.0, 2.0),
            rollout_policy=lambda state, depth, context, rng: LISTEN,
            leaf_value=lambda state, depth, context: leaf[state],
        ),
    )
    compiled = TabularPOUCT(
        model,
        options,
        TabularHooks(
            q_init_value=np.full(3, -1.0),
            q_init_count=np.full(3, 2.0),
            rollout_probs=np.eye(3)[LISTEN],
            leaf_value=leaf,
        ),
    )
    belief = HistogramBelief([0.5, 0.5])
    assert python.plan(belief, np.random.default_rng(0)) == LISTEN
    assert compiled.plan(belief, np.random.default_rng(0)) == LISTEN
    assert python.root_action_values()[LISTEN] == pytest.approx(
        compiled.root_action_values()[LISTEN], abs=0.3
    )


def test_compiled_planner_samples_root_states_from_a_particle_belief() -> None:
    model = tiger(NOISE)
    planner = TabularPOUCT(model, PlannerOptions(num_sims=20_000, max_depth=3, exploration=100))
    certain_left = ParticleBelief(np.array([TIGER_LEFT] * 10))
    assert planner.plan(certain_left, np.random.default_rng(0)) == OPEN_RIGHT
    with pytest.raises(ConfigError, match="state ids"):
        planner.plan(ParticleBelief(np.array([0, 2])), np.random.default_rng(0))


def test_rocksample_model_follows_its_definition() -> None:
    instance = rocksample()  # RockSample(7, 8), rover at (0, 3)
    model = instance.model
    rng = np.random.default_rng(0)
    good_rock_0 = 0b00000001
    # Rock 0 is at (2, 0): north three times, east twice, then sample it.
    state = instance.state_id(0, 3, good_rock_0)
    assert MOVE_WEST not in model.legal_actions(state)
    for action in (MOVE_NORTH, MOVE_NORTH, MOVE_NORTH, MOVE_EAST, MOVE_EAST):
        state, obs, reward, done = model.step(state, action, rng)
        assert (obs, reward, done) == (OBS_NONE, 0.0, False)
    assert state == instance.state_id(2, 0, good_rock_0)
    state, _, reward, _ = model.step(state, SAMPLE, rng)
    assert (state, reward) == (instance.state_id(2, 0, 0), 10.0)
    assert model.step(state, SAMPLE, rng)[2] == -10.0
    # A check next to the rock is nearly exact: eta = (1 + 2**(-0/20)) / 2 = 1.
    assert model.step(state, CHECK_FIRST + 0, rng)[1] == OBS_BAD
    # Leaving the grid eastwards ends the episode with +10.
    edge = instance.state_id(6, 0, 0)
    assert model.step(edge, MOVE_EAST, rng)[2:] == (10.0, True)


def test_deterministic_tabular_model_is_built_from_functions_of_state_and_action() -> None:
    # A 3-cell line: action 0 moves right, reaching cell 2 ends it; observe "at the end".
    next_state = np.array([[1], [2], [2]])
    model = TabularPOMDP.deterministic(
        next_state,
        reward=-np.ones((3, 1)),
        observation=np.array([[0, 0, 1]]),
        n_observations=2,
        terminal=np.array([False, False, True]),
    )
    rng = np.random.default_rng(0)
    assert model.step(0, 0, rng) == (1, 0, -1.0, False)
    assert model.step(1, 0, rng) == (2, 1, -1.0, True)
    with pytest.raises(ConfigError, match="observation has ids outside"):
        TabularPOMDP.deterministic(next_state, -np.ones((3, 1)), np.array([[0, 0, 2]]), 2)


@pytest.mark.parametrize("planner_type", [POUCT, TabularPOUCT])
def test_an_action_no_simulation_tried_is_not_chosen(planner_type) -> None:
    # Two simulations try both doors (-100 or +10 each); listen, untried, keeps its default Q of 0.
    planner = planner_type(tiger(NOISE), PlannerOptions(num_sims=2, max_depth=1))
    action = planner.plan(HistogramBelief([0.5, 0.5]), np.random.default_rng(0))
    assert planner.last_stats.action_visits[LISTEN] == 0
    assert action in (OPEN_LEFT, OPEN_RIGHT)


def test_an_unhashable_observation_is_reported_clearly() -> None:
    class ArrayObservations:
        def legal_actions(self, state):
            return (0,)

        def step(self, state, action, rng):
            return state, np.zeros(2), 0.0, False

    planner = POUCT(ArrayObservations(), PlannerOptions(num_sims=5, max_depth=3))
    with pytest.raises(ConfigError, match="unhashable observation"):
        planner.plan(ParticleBelief(np.array([0])), np.random.default_rng(0))
