"""The Inter-POMDP agent end to end on a real ProcTHOR house, and its ablation switches."""

from __future__ import annotations

import itertools
import json

import pytest

from house_fixtures import HOUSES_DIR
from interpomdp.cli import main
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.world.houses import load_grid

SMALL = HOUSES_DIR / "zgao_houses_20_house_12.json"

pytestmark = pytest.mark.skipif(not SMALL.exists(), reason=f"{HOUSES_DIR} not found")


@pytest.fixture(scope="module")
def grid():
    return load_grid(SMALL)


def test_finds_all_targets_and_declares(grid):
    outcome = run_episode(grid, "inter-pomdp", seed=1)
    r = outcome.result
    assert r["success"], r["end_reason"]
    assert all(t["found"] for t in r["targets"])
    assert r["total"]["nav_steps"] == sum(t["nav_steps"] for t in r["targets"])
    assert r["decisions"] > 0 and r["planning_time_s"] > 0
    assert set(r["median_latency_s"]) == {"high", "low"}


@pytest.mark.slow
def test_same_seed_same_episode(grid):
    a = run_episode(grid, "inter-pomdp", seed=3).result
    b = run_episode(grid, "inter-pomdp", seed=3).result
    assert a["targets"] == b["targets"] and a["total"] == b["total"]


@pytest.mark.slow
def test_ablation_switches_change_behaviour(grid):
    full = run_episode(grid, "inter-pomdp", seed=2).result
    ablations = [{"tree": "states", "use_q_init": False}, {"use_informed_rollout": False},
                 {"use_particles": False}, {"low_level_pomcp": False}]
    differs = 0
    for options in ablations:
        r = run_episode(grid, "inter-pomdp", seed=2, config=RunConfig(agent_options=options)).result
        assert r["end_reason"]  # ended cleanly, success or a clean failed declare
        differs += (r["total"], r["decisions"]) != (full["total"], full["decisions"])
    assert differs >= 3


def test_unknown_option_is_a_clear_error(grid):
    from interpomdp.errors import ConfigError

    with pytest.raises(ConfigError, match="use_qinit"):
        run_episode(grid, "inter-pomdp", seed=0, config=RunConfig(agent_options={"use_qinit": 1}))


@pytest.mark.slow
def test_run_cli_json_and_render(tmp_path, capsys):
    out = tmp_path / "run.png"
    assert main(["run", "--house", str(SMALL), "--seed", "1", "--json", "--render", str(out)]) == 0
    record = json.loads(capsys.readouterr().out)
    assert set(record) >= {"method", "house", "seed", "success", "targets", "total",
                           "wall_time_s", "planning_time_s", "decisions"}
    assert set(record["targets"][0]) >= {"type", "found", "nav_steps", "collisions", "detections"}
    assert out.stat().st_size > 10_000


def test_run_cli_unknown_target_is_one_line_error(capsys):
    assert main(["run", "--house", str(SMALL), "--targets", "Unicorn"]) != 0
    err = capsys.readouterr().err.strip()
    assert "Unicorn" in err and "\n" not in err


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_episode_animation(grid, tmp_path, suffix):
    from interpomdp.viz.episode import render_episode

    outcome = run_episode(grid, "greedy", seed=1)
    out = render_episode(outcome, tmp_path / f"episode{suffix}", frames=3)
    assert out.stat().st_size > 5_000
    if suffix == ".gif":
        from PIL import Image

        with Image.open(out) as im:
            assert im.n_frames == 3


def test_render_rejects_unknown_format(grid, tmp_path):
    from interpomdp.errors import ConfigError
    from interpomdp.viz.episode import render_episode

    outcome = run_episode(grid, "greedy", seed=1)
    with pytest.raises(ConfigError, match=r"\.png, \.gif or \.mp4"):
        render_episode(outcome, tmp_path / "episode.jpg")


def test_low_level_q_init_follows_the_shortest_path_and_credits_a_sense_with_the_risk_ahead():
    import numpy as np

    from interpomdp.agents.inter_pomdp.agent import InterPOMDPOptions
    from interpomdp.agents.inter_pomdp.low_level import SENSE, GoalField, LowLevelModel
    from interpomdp.maps.navigation import NavGraph
    from interpomdp.robot import MOVE_AHEAD, TURN_LEFT, TURN_RIGHT

    blocked = np.zeros((6, 10), bool)
    goal = np.zeros((6, 10, 8), bool)
    goal[3, 8, :] = True
    field = GoalField(NavGraph(blocked), goal)
    heading_to_goal = next(h for h in range(8) if field.policy[field.state(3, 1, h)] == MOVE_AHEAD)
    s = field.state(3, 1, heading_to_goal)
    layouts = np.zeros((4, 6, 10), bool)
    actions = [MOVE_AHEAD, TURN_LEFT, TURN_RIGHT, SENSE]
    safe = LowLevelModel(field, layouts, 8, np.zeros((6, 10, 8)))
    low = InterPOMDPOptions().low
    q, n = safe.q_init((s, 0, 0, ()), 0, actions, low)
    assert int(np.argmax(q)) == 0 and n > 0  # straight on towards the goal
    risky = LowLevelModel(field, layouts, 8, np.full((6, 10, 8), 1.0))  # one obstacle expected ahead
    q, _ = risky.q_init((s, 0, 0, ()), 0, actions, low)
    assert int(np.argmax(q)) == 3  # a look first: it saves an expected collision for one Sense


@pytest.mark.parametrize("tree", ["beliefs", "states"])
def test_one_step_never_looks_ahead_and_takes_the_best_q_init_action(grid, monkeypatch, tree):
    from interpomdp.agents.inter_pomdp.high_level import BeliefModel, HighLevelModel

    model = BeliefModel if tree == "beliefs" else HighLevelModel

    def no_simulation(*args, **kwargs):
        raise AssertionError("one-step simulated a high-level step")

    chosen = []
    q_init = model.q_init

    def recording(self, state, depth, actions, context):
        values, n = q_init(self, state, depth, actions, context)
        chosen.append(actions[int(values.argmax())])
        return values, n

    for name in ("step", "rollout", "route_values"):
        if hasattr(model, name):
            monkeypatch.setattr(model, name, no_simulation)
    monkeypatch.setattr(model, "q_init", recording)
    config = RunConfig(agent_options={"tree": tree})
    outcome = run_episode(grid, "one-step", seed=1, config=config)
    assert outcome.result["success"], outcome.result["end_reason"]
    stats = outcome.agent.stats
    assert stats.simulations and set(stats.simulations) == {0}
    assert len(chosen) == len(stats.simulations)  # one Q_init look per decision, nothing deeper
    with pytest.raises(AssertionError, match="simulated"):
        run_episode(grid, "inter-pomdp", seed=1, config=config)  # the full method does simulate


@pytest.mark.parametrize("method", ["inter-pomdp", "one-step"])
def test_never_senses_twice_from_the_same_pose(grid, method):
    """A second look from where the robot stands sees nothing new (the low level once looped on
    occluded cells ahead, Sensing until the budget ran out)."""
    for seed in (0, 1):
        sim = run_episode(grid, method, seed=seed).simulator
        looks = [(t, pose) for t, pose, _ in sim.senses]
        assert all(a != b for a, b in itertools.pairwise(looks)), seed


def _two_place_model(objective):
    import numpy as np

    from interpomdp.agents.inter_pomdp.high_level import HighLevelCosts, HighLevelModel

    # node 0 and 1: two places; node 2: where the robot stands. Place 1 may hold both targets.
    cost = np.array([[0.0, 5.0, 10.0], [5.0, 0.0, 20.0], [10.0, 20.0, 0.0]])
    mass = np.array([[0.5, 0.5], [0.0, 1.0]])
    costs = HighLevelCosts(np.array([7, 9]), cost, np.zeros((3, 2), bool), mass,
                           p_sense=np.array([0.9, 0.9]), leaf_cost=np.array([50.0, 80.0]))
    return HighLevelModel(costs, n_targets=2, found=0, objective=objective)


def test_the_time_objective_charges_each_step_once_per_missing_target():
    import numpy as np

    from interpomdp.agents.inter_pomdp.high_level import HighState

    model = _two_place_model("time")
    start = HighState(2, ((0, 1), (1, 1)), 0, 1, 0)
    there, _, reward, done = model.step(start, 1, np.random.default_rng(0))
    assert reward == -2 * 21.0 and not done  # 20 steps and a turn, paid by both missing targets
    assert model.leaf_value(there, 1, None) == -130.0  # the rest of both searches
    rng = np.random.default_rng(1)
    outcomes = [model.step(there, model.sense, rng) for _ in range(200)]
    assert any(done for _, _, _, done in outcomes)  # both found there: nothing left to pay
    assert all(r == -2.0 for _, _, r, _ in outcomes)
    # Q_init: one step then the leaf; place 1 may end both searches, which is worth its extra travel
    values, _ = model.q_init(start, 0, [0, 1], None)
    expected = [0.9 * 50 * 0.5 - 2 * 11 - 130, 0.9 * (50 * 0.5 + 80 * 1.0) - 2 * 21 - 130]
    assert np.allclose(values, expected) and values[1] > values[0]
    finds = _two_place_model("finds")
    assert finds.step(start, 1, rng)[2] == -21.0 and finds.leaf_value(there, 1, None) == 0.0


def test_a_bad_choice_of_objective_tree_or_obstacle_prior_is_a_clear_error():
    from interpomdp.agents import make_agent
    from interpomdp.errors import ConfigError

    for name, value in (("objective", "tme"), ("obstacle_prior", "x"), ("tree", "forest")):
        with pytest.raises(ConfigError, match=f"option {name}="):
            make_agent("inter-pomdp", **{name: value})
    with pytest.raises(ConfigError, match="tree=states"):  # the belief tree has no Q to initialise
        make_agent("inter-pomdp", use_q_init=False)
    make_agent("inter-pomdp", use_q_init=False, tree="states")


def _cluster_and_far_place(objective):
    """One target; a cluster of three near places (each a little likely, two steps apart) and one
    far place (likely); node 4 is where the robot stands."""
    import numpy as np

    from interpomdp.agents.inter_pomdp.high_level import BeliefModel, HighLevelCosts

    cost = np.full((5, 5), 2.0)
    cost[4, :3] = cost[:3, 4] = 10.0  # the cluster, 10 steps away
    cost[4, 3] = cost[3, 4] = 30.0  # the far place
    cost[:3, 3] = cost[3, :3] = 35.0
    np.fill_diagonal(cost, 0.0)
    mass = np.array([[0.15, 0.15, 0.15, 0.5]])
    costs = HighLevelCosts(np.arange(4), cost, np.zeros((5, 4), bool), mass,
                           p_sense=np.full(4, 0.9), leaf_cost=np.array([200.0]))
    return BeliefModel(costs, [0], objective=objective)


def test_a_failed_look_in_the_belief_tree_removes_the_mass_it_covered():
    import numpy as np

    model = _cluster_and_far_place("finds")
    root = model.root()
    there, obs, reward, done = model.step(root, 3, None)
    assert obs == 0 and not done
    assert np.isclose(there.missing[0], 1 - 0.9 * 0.5)  # the look finds it there with 0.45
    assert np.isclose(there.left[0, 3], 0.05)  # what is left there if it failed
    assert np.isclose(reward, 100 * 0.45 - 32.0)  # 30 steps, a turn and the Sense
    assert 3 not in model.legal_actions(there)  # a route looks at a place once
    # the next look's worth is what remains: the cluster keeps its mass, the far place lost 90%
    q, _ = model.q_init(there, 1, [0, 1, 2], None)
    assert np.allclose(q, 100 * 0.9 * 0.15 - 37.0)
    time = _cluster_and_far_place("time")
    there, _, reward, _ = time.step(time.root(), 3, None)
    assert np.isclose(reward, -32.0) and np.isclose(time.leaf_value(there, 1, None), -0.55 * 200)


@pytest.mark.parametrize("objective", ["finds", "time"])
def test_the_belief_tree_tours_the_near_cluster_where_one_step_drives_to_the_far_place(objective):
    import numpy as np

    model = _cluster_and_far_place(objective)
    actions = model.legal_actions(model.root())
    q, _ = model.q_init(model.root(), 0, actions, None)
    assert actions[int(np.argmax(q))] == 3  # one step ahead, the far place looks best
    values = model.route_values(2, 8, 0.95 if objective == "finds" else 1.0)
    assert max(values, key=values.__getitem__) in (0, 1, 2)  # the cluster first finds it sooner
    if objective == "time":  # the expected find time of the route through the cluster, then on
        assert np.isclose(values[0], -(12 + 0.865 * 4 + 0.73 * 4 + 0.595 * 37 + 0.145 * 200))


def test_view_mass_is_what_a_sense_from_a_pose_would_take_in_of_the_belief(grid):
    import numpy as np

    from interpomdp.agents.inter_pomdp import InterPOMDPAgent
    from interpomdp.robot import Pose
    from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
    from interpomdp.world.episode import episode_for

    robot = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0)))
    m = InterPOMDPAgent()._start(robot, np.random.default_rng(0))
    everyone = list(range(len(m.targets)))
    p = robot.pose
    looks = [m.view_mass(Pose(p.row, p.col, h), everyone) for h in range(8)]
    assert max(looks) > 0 and m.view_mass(p, []) == 0.0
    # counted in one batch, each pose's mass is the same float as on its own
    far = [Pose(int(r), int(c), i % 8) for i, (r, c) in enumerate(np.argwhere(~m.occ.blocked)[::97][:12])]
    poses = [Pose(p.row, p.col, h) for h in range(8)] + far
    assert m.view_masses([(q.row, q.col, q.heading) for q in poses], everyone) == \
        looks + [m.view_mass(q, everyone) for q in far]
    best = Pose(p.row, p.col, int(np.argmax(looks)))
    seen = m.fan.visible_cells(m.occ.visibility_codes(), best.row, best.col, best.heading)
    m.sem.observe(seen)  # once what that view takes in has been seen, it is worth nothing more
    assert m.view_mass(best, everyone) == 0.0


@pytest.mark.slow
def test_a_search_only_where_its_view_is_worth_it(grid):
    choosy = run_episode(grid, "inter-pomdp", seed=1,
                         config=RunConfig(agent_options={"min_view_mass": 10.0}))
    assert choosy.result["success"]
    assert choosy.agent.senses["search"] == 0  # no view was worth a look: no Search Senses
    looks = [(t, pose) for t, pose, _ in choosy.simulator.senses]
    assert all(a != b for a, b in itertools.pairwise(looks))


def test_vantage_views_pick_a_pose_whose_fan_sees_the_location(grid):
    """The all-round line-of-sight share can promise a view the fan, facing the place, does not
    give; with ``vantage_views`` each shortlisted place's vantage pose is checked with the fan."""
    import numpy as np

    from interpomdp.agents.inter_pomdp import InterPOMDPAgent
    from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
    from interpomdp.world.episode import episode_for

    robot = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0)))
    m = InterPOMDPAgent()._start(robot, np.random.default_rng(0))
    cols = robot.known.shape[1]
    here = robot.pose.row * cols + robot.pose.col
    from_robot = m.nav_graph().cell_distances(np.array([here]))[0]
    mass = m.beliefs.refined().sum(0)
    codes = m.occ.visibility_codes()
    candidates, reps = m.shortlist(mass, from_robot, 8, by_belief=True)
    assert candidates and all(loc in m.view_pose for loc in candidates)
    for loc, cell in zip(candidates, reps, strict=True):
        r, c = divmod(cell, cols)
        seen = m.fan.visible_cells(codes, r, c, m.heading_at(loc, cell))
        cells = m.sem.unseen_cells(loc)
        share = np.isin(cells[:, 0] * cols + cells[:, 1], seen).mean()
        assert share > 0 and m.view_share(loc, cell) == share


def test_the_paper_s_start_look_z0_and_none(grid):
    runs = {start: run_episode(grid, "inter-pomdp", seed=1,
                               config=RunConfig(agent_options={"start_sense": start}))
            for start in (False, True)}
    assert all(r.result["success"] for r in runs.values())
    assert "start" not in runs[False].agent.senses and runs[True].agent.senses["start"] == 1


def test_a_look_for_obstacles_only_where_it_spares_collisions(grid):
    import numpy as np

    from interpomdp.agents.inter_pomdp import InterPOMDPAgent
    from interpomdp.agents.inter_pomdp.agent import _collisions_spared
    from interpomdp.agents.inter_pomdp.low_level import GoalField
    from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
    from interpomdp.world.episode import episode_for

    robot = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0)))
    m = InterPOMDPAgent()._start(robot, np.random.default_rng(0))
    free = np.argwhere(~m.occ.blocked)
    far = free[np.argmax(np.abs(free - np.array(robot.pose.cell)).sum(1))]
    goal = np.zeros((*m.occ.blocked.shape, 8), bool)
    goal[far[0], far[1], :] = True
    field = GoalField(m.nav_graph(), goal)
    p = robot.pose
    s = field.state(p.row, p.col, p.heading)
    spared = _collisions_spared(m, field, s, int(robot.known.depth_cells))
    # the route's first moves run through unseen floor the look would take in
    assert 0 < spared <= len(m.seen_from(p)) * float(m.obstacles.probability().max())
    m.p_unknown = np.zeros(m.occ.blocked.shape)  # the graph's obstacle chances: no clutter expected
    assert _collisions_spared(m, field, s, int(robot.known.depth_cells)) == 0
    runs = {worth: run_episode(grid, "inter-pomdp", seed=4,
                               config=RunConfig(agent_options={"low_sense_worth": worth}))
            for worth in (None, 100.0)}
    assert all(r.result["success"] for r in runs.values())
    assert runs[None].agent.senses["low"] > 0 and runs[100.0].agent.senses["low"] == 0


def test_dearer_collisions_price_routes_through_unseen_floor_higher(grid):
    import numpy as np

    from interpomdp.agents.inter_pomdp import InterPOMDPAgent
    from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
    from interpomdp.world.episode import episode_for

    robot = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0)))
    p = robot.pose
    here = np.array([p.row * robot.known.shape[1] + p.col])
    dist = {}
    for cost in (10.0, 20.0):
        m = InterPOMDPAgent(collision_cost=cost)._start(robot, np.random.default_rng(0))
        d = m.nav_graph().cell_distances(here)[0]
        dist[cost] = d[np.isfinite(d)]
    assert np.all(dist[20.0] >= dist[10.0] - 1e-9) and np.any(dist[20.0] > dist[10.0])
