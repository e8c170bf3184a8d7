"""The baselines on a real ProcTHOR house: the Oracle's tour is a lower bound, every method ends
CSG-TL follows its scores, COS-POMDP's correlation and belief models (every method's clean declare
inside the step limit and its repeatability are in test_contracts.py, over the registry)."""

from __future__ import annotations

import itertools
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from house_fixtures import HOUSES_DIR
from interpomdp.agents.cos_pomdp import CorrelationalBelief, COSPOMDPAgent
from interpomdp.agents.csg_tl import CSGTLAgent, known_house
from interpomdp.agents.greedy import LOOK_COST, GreedyAgent
from interpomdp.errors import InterPOMDPError
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.knowledge.correlations import CorrelationModel
from interpomdp.maps.vantage import VantagePoints
from interpomdp.robot import Detection, Observation, Pose
from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
from interpomdp.world.episode import EpisodeConfig, episode_for
from interpomdp.world.grid import HEADINGS
from interpomdp.world.house import Item
from interpomdp.world.houses import load_grid

SMALL = HOUSES_DIR / "zgao_houses_20_house_1.json"

pytestmark = pytest.mark.skipif(not SMALL.exists(), reason=f"{HOUSES_DIR} not found")

NO_CORRELATIONS = CorrelationModel({}, {})


@pytest.fixture(scope="module")
def grid():
    return load_grid(SMALL)


def short(step_limit: int, **agent_options) -> RunConfig:
    return RunConfig(sim=SimConfig(step_limit=step_limit), agent_options=agent_options)


def test_oracle_finds_everything_without_collisions_in_the_fewest_steps(grid):
    oracle = run_episode(grid, "oracle", seed=0).result
    assert oracle["success"] and oracle["total"]["collisions"] == 0
    assert oracle["total"]["detections"] <= 3
    for method in ("greedy", "csg-tl", "random"):
        other = run_episode(grid, method, seed=0).result
        assert other["success"] or method == "random", (method, other["end_reason"])  # luck
        assert other["total"]["nav_steps"] >= oracle["total"]["nav_steps"], method


def test_csg_tl_finishes_a_candidate_before_the_next_in_score_order(grid):
    choices = []

    class Recording(CSGTLAgent):
        def choose(self, open_locations):
            previous = self.candidate
            choice = super().choose(open_locations)
            row = self.scores[self.targets.index(self.remaining[0])]
            choices.append((previous, previous in open_locations, choice,
                            int(open_locations[np.argmax(row[open_locations])])))
            return choice

    uniform = EpisodeConfig(clutter_model="uniform")
    sim = Simulator(episode_for(grid, 0, uniform), SimConfig(step_limit=300))
    Recording(relations="commonsense").run(robot_for(sim), np.random.default_rng(0))
    assert sim.done and len(choices) > 3
    for previous, still_open, choice, best in choices:
        if still_open:
            assert choice == previous  # some of it is unseen: stay on it
        else:
            assert choice == best  # finished (or given up): the best-scored open candidate
    assert any(c == p for p, _, c, _ in choices)  # it does look at one candidate more than once


def greedy_decisions(grid, seed, record):
    """Run Greedy on an episode; ``record(agent, open_locations, choice)`` at each decision."""

    class Recording(GreedyAgent):
        def choose(self, open_locations):
            choice = super().choose(open_locations)
            record(self, open_locations, choice)
            return choice

    sim = Simulator(episode_for(grid, seed), SimConfig(step_limit=300))
    Recording().run(robot_for(sim), np.random.default_rng(0))


def test_greedy_goes_where_a_look_finds_the_most_per_step_of_travel(grid):
    picks = []

    def record(agent, open_locations, choice):
        mass, from_robot = agent.belief().sum(axis=0), agent.from_robot()
        rates = {}
        for loc in open_locations:
            best = agent.vantage.best(int(loc), from_robot)
            if best is not None:
                rates[int(loc)] = mass[loc] * best.share / (best.steps + LOOK_COST)
        picks.append((choice, max(rates, key=rates.get)))

    greedy_decisions(grid, 1, record)
    assert picks and all(choice == best for choice, best in picks)


def test_greedy_trades_probability_against_the_steps_of_travel(grid):
    picks = []

    def record(agent, open_locations, choice):
        mass, from_robot = agent.belief().sum(axis=0), agent.from_robot()
        likeliest = int(open_locations[np.argmax(mass[open_locations])])
        steps = {loc: agent.vantage.best(loc, from_robot).steps for loc in (choice, likeliest)}
        picks.append((mass[choice], steps[choice], mass[likeliest], steps[likeliest]))

    greedy_decisions(grid, 2, record)
    # it often passes the likeliest location over for a less likely one nearer by
    nearer = [p for p in picks if p[0] < p[2]]
    assert len(nearer) >= 2 and all(step < far for _, step, _, far in nearer)


@pytest.mark.parametrize("reopen", [True, False])
def test_a_look_blocked_by_clutter_found_near_it_leaves_the_location_open(grid, reopen):
    blocked = []  # (location, obstacles found near it by the look, dropped after it)

    class Recording(GreedyAgent):
        def choose(self, open_locations):
            self.looking = super().choose(open_locations)
            return self.looking

        def _sense(self):
            loc = self.looking
            if loc is None:  # walking up to a sighting
                return super()._sense()
            unseen, near = self.semantic.unseen[loc], self.vantage.near_obstacles(loc)
            obs = super()._sense()
            if self.semantic.unseen[loc] >= unseen:
                blocked.append((loc, self.vantage.near_obstacles(loc) > near))
            return obs

        def _next_visit(self):
            self.looking, n = None, len(blocked)
            more = super()._next_visit()
            if len(blocked) > n:
                blocked[-1] += (bool(self.dead[blocked[-1][0]]),)
            return more

    sim = Simulator(episode_for(grid, 6), SimConfig(step_limit=600))
    agent = Recording(reopen=reopen)
    agent.run(robot_for(sim), np.random.default_rng(0))
    assert sim.metrics.success and any(found for _, found, _ in blocked)
    for _, found, dropped in blocked:
        assert dropped == (not (reopen and found))  # nothing new and no new clutter: dropped


def test_the_location_visitors_look_from_the_vantage_points_inter_pomdp_uses(grid):
    sim = Simulator(episode_for(grid, 0), SimConfig(step_limit=300))
    agent = GreedyAgent()
    goals = []
    original = GreedyAgent.goal

    def goal(self, loc):
        g = original(self, loc)
        best = self.vantage.best(loc, self.from_robot())
        r, c, h = np.argwhere(g)[0]
        fan = self.vantage.fan.visible_cells(self.driver.occupancy.visibility_codes(), r, c, h)
        left = self.semantic.unseen_cells(loc)
        share = np.isin(left[:, 0] * g.shape[1] + left[:, 1], fan).mean()
        goals.append((np.argwhere(g).tolist(), [*divmod(best.cell, g.shape[1]), best.heading],
                      share, best.share))
        return g

    agent.goal = goal.__get__(agent)
    agent.run(robot_for(sim), np.random.default_rng(0))
    assert goals
    for poses, vantage, share, claimed in goals:
        assert poses == [vantage]  # the one vantage pose, heading included
        assert share > 0 and share == pytest.approx(claimed)  # its fan sees what it promised
    assert len(agent.semantic) > len(sim.known.furniture) + len(sim.known.rooms)  # floor tiles


def test_a_viewpoint_whose_fan_misses_the_location_is_no_vantage_pose(grid):
    """Line of sight sees part of a floor tile from a cell, but the fan facing the nearest part of
    it (behind clutter) sees none: Greedy looks from elsewhere, with a fan that does see it; with
    ``vantage_views=0`` (line of sight only) it would stand there."""
    known = robot_for(Simulator(episode_for(grid, 0), SimConfig())).known

    def blind_setup(agent):
        """Start ``agent``, then leave two cells of a floor tile unseen: ``b`` two cells east of a
        viewpoint, behind a known obstacle, and ``a`` three cells north-west of it, in sight."""
        def start():
            agent.start(robot_for(Simulator(episode_for(grid, 0), SimConfig())),
                        np.random.default_rng(0))

        start()
        for loc in [loc for loc in agent.semantic.locations if loc.furniture < 0]:
            inside = {tuple(cell) for cell in loc.cells}
            for r, c in loc.cells:
                a, block, b = (r - 3, c - 3), (r, c + 1), (r, c + 2)
                if not {a, block, b, (r - 1, c - 1), (r - 2, c - 2)} <= inside:
                    continue
                start()
                sem, occ = agent.semantic, agent.driver.occupancy
                cols = known.shape[1]
                rest = [x * cols + y for x, y in inside - {a, b}]
                sem.observe(np.array(rest))
                occ.obstacle[block] = True
                occ.version += 1
                here = r * cols + c
                far = np.where(occ.blocked.reshape(-1), np.inf, 1000.0)
                far[here] = 0.0
                agent.from_robot = lambda far=far: far
                los = VantagePoints(sem, occ, 0).best(loc.index, far)
                if los.cell == here and los.share > 0 and all(  # the fans near facing it
                        agent.vantage.fan_share(loc.index, r, c, (los.heading + d) % 8) == 0
                        for d in (-1, 0, 1)):
                    return loc.index, here, (a, b)
        pytest.skip("no floor tile of this house has room for the blind viewpoint")

    agent = GreedyAgent()
    loc, blind, (a, b) = blind_setup(agent)
    assert agent.choose(np.array([loc])) == loc
    (r, c, h), = np.argwhere(agent.goal(loc))
    assert r * known.shape[1] + c != blind
    fan = agent.vantage.fan.visible_cells(agent.driver.occupancy.visibility_codes(), r, c, h)
    assert {a[0] * known.shape[1] + a[1], b[0] * known.shape[1] + b[1]} & set(fan.tolist())

    los_only = GreedyAgent(vantage_views=0)
    assert blind_setup(los_only)[1] == blind
    assert los_only.choose(np.array([loc])) == loc
    (r, c, _), = np.argwhere(los_only.goal(loc))
    assert r * known.shape[1] + c == blind


def test_correlation_model_measures_to_footprints_in_the_same_room_per_scene_type():
    def house(objects, furniture=()):
        rooms = [SimpleNamespace(id="k", type="Kitchen"), SimpleNamespace(id="b", type="Bedroom")]
        return SimpleNamespace(
            rooms=rooms,
            objects=[SimpleNamespace(type=t, position=p, room=r) for t, p, r in objects],
            furniture=[Item(f"{t}{i}", t, "", r, c, size) for i, (t, c, size, r)
                       in enumerate(furniture)])

    houses = [house([("Mug", (0, 0), "k"), ("Coffee", (1, 0), "k"), ("Coffee", (9, 0), "b"),
                     ("Book", (5, 5), "b")],
                    [("CounterTop", (0, 2), (2, 2), "k"), ("Bed", (5, 0), (2, 2), "b")]),
              house([("Mug", (0, 0), "k"), ("Coffee", (0, 3), "k"), ("Book", (6, 1), "b")],
                    [("CounterTop", (3, 0), (2, 2), "k"), ("Bed", (6, 0), (2, 2), "b")])]
    model = CorrelationModel.fit(houses)
    assert model.distance[("Mug", "CounterTop")] == pytest.approx(1.5)  # to the rectangle's edge
    assert model.distance[("Mug", "Coffee")] == pytest.approx(2.0)  # the nearest, in its room
    assert ("Mug", "Bed") not in model.distance  # never in the same room
    assert model.scene_type("Mug") == "Kitchen" and model.scene_type("Book") == "Bedroom"
    assert model.scene_classes("Kitchen") == ["Coffee", "CounterTop", "Mug"]  # in every kitchen
    assert model.scene_classes("Bedroom", k=1) == ["Bed"]  # in both bedrooms, Coffee in one
    # close (< 2 m) and far pairs alike, in the scene type's order
    assert model.correlated("Mug") == [("Coffee", pytest.approx(2.0)),
                                       ("CounterTop", pytest.approx(1.5))]
    assert model.correlated("Mug", min_support=3) == []
    both = CorrelationModel.fit(houses[:1]).merged(CorrelationModel.fit(houses[1:]))
    assert both.distance == pytest.approx(model.distance) and both.presence == model.presence
    assert CorrelationModel.from_json(model.to_json()) == model


def test_correlational_belief_clears_seen_cells_and_moves_mass_near_a_close_landmark():
    space = np.ones((20, 20), bool)
    belief = CorrelationalBelief(space, [("Coffee", 1.0)], cell_m=0.25)
    seen = np.arange(0, 40)  # the first two rows
    nothing = Observation((), (), seen, np.zeros(0, int), ())
    belief.update(nothing, "Mug")
    p = belief.belief.probs.reshape(20, 20)
    assert np.all(p[:2] == 0) and p[2:].sum() == pytest.approx(1.0)
    coffee = Detection("Coffee", (15, 15), -1, 1.0)
    belief.update(Observation((), (coffee,), np.array([15 * 20 + 15]), np.zeros(0, int), ()),
                  "Mug")
    p = belief.belief.probs.reshape(20, 20)
    near = p[12:19, 12:19].sum()
    assert near > 0.5  # within d = 4 cells of the landmark holds most of the mass now
    sighting = Detection("Mug", (5, 6), -1, 3.0)  # seen beyond the found distance
    belief.update(Observation((), (sighting,), np.zeros(0, int), np.zeros(0, int), ()), "Mug")
    assert belief.belief.probs.reshape(20, 20)[5, 6] == pytest.approx(1.0)


@pytest.mark.slow
@pytest.mark.parametrize("observe", ["frame", "sense"])
def test_cos_pomdp_finds_targets_on_a_small_house(grid, observe):
    config = replace(short(1500, correlations=NO_CORRELATIONS, num_sims=60, observe=observe))
    r = run_episode(grid, "cos-pomdp", seed=0, config=config).result
    assert sum(t["found"] for t in r["targets"]) >= 2, r
    assert r["decisions"] > 0 and "high" in r["median_latency_s"]
    again = run_episode(grid, "cos-pomdp", seed=0, config=config).result
    assert again["total"] == r["total"] and again["targets"] == r["targets"]  # same seed, same run


def _target_in_view(sim, within_m, beyond_m=-1.0):
    """A pose whose camera sees an instance of the first target within ``within_m`` (and beyond
    ``beyond_m``), or None."""
    grid, cell = sim.episode.grid, sim.episode.grid.geometry.cell
    for i in sim.episode.target_objects[0]:
        tr, tc = (int(v) for v in grid.object_cells[i])
        for r, c in np.argwhere(sim.passable):
            if not beyond_m < np.hypot(r - tr, c - tc) * cell <= within_m:
                continue
            for h in range(8):
                if tr * grid.shape[1] + tc in sim.fan.visible_cells(sim.codes, int(r), int(c), h):
                    return Pose(int(r), int(c), h)
    return None


def test_a_done_declares_the_target_found_in_view_within_reach_else_counts_false(grid):
    sim = Simulator(episode_for(grid, 0))
    robot = robot_for(sim)
    target = sim.episode.targets[0]
    frame = robot.frame()  # free: no step, no detection, finds nothing
    assert sim.metrics.nav_steps == sim.metrics.detections == 0 and not frame.newly_found
    left = robot.steps_left
    assert _target_in_view(sim, 10.0) is not None
    if target not in {d.type for d in frame.targets}:
        assert not robot.declare_found(target)  # a Done on nothing
        assert sim.metrics.false_declarations == 1 and sim.metrics.detections == 1
        assert robot.steps_left == left - 1 and target not in robot.found
    sim.pose = _target_in_view(sim, sim.config.sensor.declare_m)
    seen = robot.frame()
    assert target in {d.type for d in seen.targets} and target not in robot.found
    assert robot.declare_found(target) and target in robot.found
    assert sim.metrics.found_order[0].type == target
    assert sim.metrics.as_dict()["total"]["false_declarations"] == sim.metrics.false_declarations
    # in view but beyond the paper's success distance: a false declaration too
    far = Simulator(episode_for(grid, 0))
    far.pose = _target_in_view(far, far.config.sensor.found_m, far.config.sensor.declare_m + 0.3)
    assert target in {d.type for d in robot_for(far).frame().targets}
    assert not robot_for(far).declare_found(target) and far.metrics.false_declarations == 1
    with pytest.raises(InterPOMDPError, match="not a target"):
        robot.declare_found("NoSuchThing")


def test_cos_pomdp_detections_are_its_dones_and_a_sense_keeps_its_own_count(grid):
    config = short(1500, correlations=NO_CORRELATIONS, num_sims=60)
    episode = episode_for(grid, 0)
    sim = Simulator(episode, config.sim)
    agent = COSPOMDPAgent(correlations=NO_CORRELATIONS, num_sims=60)
    dones = []
    robot = robot_for(sim)
    declare_found = robot.declare_found

    class Counting:
        def __getattr__(self, name):
            return getattr(robot, name)

        def declare_found(self, target):
            dones.append(target)
            return declare_found(target)

        def sense(self):
            raise AssertionError("observe=frame never senses")

    agent.run(Counting(), np.random.default_rng(0))
    assert dones and sim.metrics.detections == len(dones)
    assert sim.metrics.false_declarations == len(dones) - len(sim.metrics.found_order)
    assert sim.senses and all(found in ((), (t,)) for (_, _, found), t in
                              zip(sim.senses, dones, strict=True))
    # observe=sense: its looks are Senses, each a detection, as every method's
    r = run_episode(grid, "cos-pomdp", seed=0, config=short(600, correlations=NO_CORRELATIONS,
                                                            num_sims=40, observe="sense")).result
    assert r["total"]["detections"] > 0 and r["total"]["false_declarations"] == 0


def test_csg_tl_scene_graph_of_the_known_map_has_the_true_rooms_furniture_and_passages(grid):
    known = Simulator(episode_for(grid, 0)).known
    house = known_house(known)
    assert [r.type for r in house.rooms] == [r.type for r in grid.house.rooms]
    assert [(f.type, f.room) for f in house.furniture] == [
        (f.type, f.room) for f in grid.house.furniture]
    assert not house.objects  # the robot knows no small object at the start
    joined = {tuple(sorted(c.rooms)) for c in house.connections}
    assert joined == {tuple(sorted(c.rooms)) for c in grid.house.connections}


def _cos_events(grid, monkeypatch, seed=0, step_limit=400, **options):
    """Run COS-POMDP, logging its decisions, primitives and Senses (with whether they detected)."""
    import interpomdp.agents.cos_pomdp.agent as cos
    from interpomdp.agents.base import step as primitive

    events = []
    options.setdefault("observe", "sense")
    agent = cos.COSPOMDPAgent(correlations=NO_CORRELATIONS, num_sims=40, **options)
    decide, sense = agent._decide, agent._sense

    def logged_decide(*args):
        events.append("decide")
        return decide(*args)

    def logged_sense(*args):
        detected = sense(*args)
        events.append(f"sense:{detected}")
        return detected

    def logged_step(*args):
        events.append("step")
        return primitive(*args)

    agent._decide, agent._sense = logged_decide, logged_sense
    monkeypatch.setattr(cos, "step", logged_step)
    sim = Simulator(episode_for(grid, seed), SimConfig(step_limit=step_limit))
    agent.run(robot_for(sim), np.random.default_rng(seed))
    return events, sim


@pytest.mark.slow
def test_cos_pomdp_replans_after_every_primitive_with_an_observation(grid, monkeypatch):
    events, sim = _cos_events(grid, monkeypatch, replan_every_primitive=True)
    assert sim.done and events.count("step") > 20
    for a, b in itertools.pairwise(events):
        if a == "step":
            assert b in ("decide", "sense:True", "sense:False")  # never two primitives unplanned
    # by default a primitive that brought no observation keeps the subgoal: the same problem
    events, _ = _cos_events(grid, monkeypatch)
    assert events.count("decide") < events.count("step") / 2


@pytest.mark.slow
def test_cos_pomdp_a_detection_on_the_way_ends_the_subgoal(grid, monkeypatch):
    detections = 0
    for seed in range(4):
        events, _ = _cos_events(grid, monkeypatch, seed=seed, step_limit=600)
        for i, e in enumerate(events):
            if e == "sense:True":
                detections += 1
                assert events[i + 1:i + 2] in ([], ["decide"])  # next comes a new decision
    assert detections


def test_cos_pomdp_topological_pomdp_lumps_cells_exactly_and_its_sampler_is_steady():
    from interpomdp.agents.cos_pomdp import TopoGraph, TopoPOMDP, sample_places

    cells = np.array([[0, 0], [0, 10], [10, 0]])
    coords = np.array([[0, 1], [0, 2], [0, 9], [9, 0], [5, 5]])
    around = np.array([[1, 1, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 1, 0]], bool)
    length = np.array([[0, 10, 10], [10, 0, 14], [10, 14, 0]], float)
    graph = TopoGraph(cells, [[1, 2], [0], [0]], length, around[:, None].repeat(8, 1),
                      around, around.any(0))
    topo = TopoPOMDP(graph, coords, n_init=10, v_init=100)
    assert topo.cell_class[0] == topo.cell_class[1]  # seen from the same places, same nearest
    assert len(set(topo.cell_class.tolist())) == 4
    model = topo.model
    s = int(topo.state(0, topo.cell_class[2], 0))
    nxt, obs, reward, _ = model.step(s, 1, np.random.default_rng(0))  # MoveTopo to place 1
    assert obs == 1 and reward == -10 and nxt == topo.state(1, topo.cell_class[2], 2)
    rng = np.random.default_rng(0)
    assert model.step(nxt, topo.done, rng)[2] == 100  # Done with it in view
    assert model.step(s, topo.done, rng)[2] == -100
    assert model.legal[s, 2] and not model.legal[nxt, 2]  # only along the graph's links
    root = topo.root(0, np.full(5, 0.2), np.zeros(5, bool))
    assert root.probs.sum() == pytest.approx(1.0)
    # the reseeded sampler: the same belief gives the same places, the robot's cell first
    mass = np.random.default_rng(1).random((20, 20))
    nearest = np.arange(400).reshape(20, 20)
    a = sample_places(mass, nearest, (3, 3), 20, 4.0, seed=7)
    assert np.array_equal(a, sample_places(mass, nearest, (3, 3), 20, 4.0, seed=7))
    assert tuple(a[0]) == (3, 3)
    d = np.hypot(a[:, None, 0] - a[None, :, 0], a[:, None, 1] - a[None, :, 1])
    assert d[~np.eye(len(a), dtype=bool)].min() >= 4.0
    mass[15, 15] += 1e-3  # a small change of the belief moves few places
    b = sample_places(mass, nearest, (3, 3), 20, 4.0, seed=7)
    assert len({tuple(p) for p in a} & {tuple(p) for p in b}) >= len(a) - 2


def test_cos_pomdp_a_target_cells_closest_place_is_the_nearest_that_sees_it():
    """Behind a wall the Euclidean nearest place does not see the target: the rollouts' "closer to
    the target" and the lumping use the nearest place that does."""
    from interpomdp.agents.cos_pomdp import TopoGraph, TopoPOMDP
    from interpomdp.agents.cos_pomdp.planner import closest_places

    cells = np.array([[0, 0], [0, 4], [0, 20]])
    coords = np.array([[0, 3], [0, 12], [9, 9]])  # next to place 1 but seen from place 2 only
    around = np.array([[0, 0, 0], [0, 0, 0], [1, 1, 0]], bool)
    length = np.array([[0, 4, 30], [4, 0, 26], [30, 26, 0]], float)
    graph = TopoGraph(cells, [[1], [0, 2], [1]], length, around[:, None].repeat(8, 1), around,
                      around.any(0))
    assert closest_places(graph, coords).tolist() == [2, 2, 1]  # unseen: the Euclidean nearest
    topo = TopoPOMDP(graph, coords)
    s = int(topo.state(0, topo.cell_class[0], 0))
    assert topo.hooks.rollout_probs[s, 1] > 0  # the rollouts head to place 2 through place 1
    s = int(topo.state(1, topo.cell_class[0], 0))
    assert topo.hooks.rollout_probs[s, 2] > 0 and topo.hooks.rollout_probs[s, 0] == 0


def test_cos_pomdp_local_rollouts_follow_the_original_action_prior():
    from interpomdp.agents.cos_pomdp import LocalModel
    from interpomdp.robot import MOVE_AHEAD, TURN_LEFT, TURN_RIGHT
    from interpomdp.world.grid import FREE
    from interpomdp.world.visibility import FanSensor

    blocked = np.zeros((20, 20), bool)
    codes = np.full((20, 20), FREE, np.int32)  # an open room
    coords = np.array([[10, 19], [10, 12], [10, 11]])  # out of view ahead; in view; just ahead
    model = LocalModel(blocked, codes, FanSensor.make(90.0, 8.0), coords, done_cells=1.5)
    rng = np.random.default_rng(0)
    east = next(h for h in range(8) if tuple(HEADINGS[h]) == (0, 1))
    west = (east + 4) % 8
    assert not model.sees(10, 10, east, 0) and model.sees(10, 10, east, 1)
    # the target far ahead: the move that brings the robot closer, never a turn
    assert {model.rollout((10, 10, east, 0), rng) for _ in range(30)} == {MOVE_AHEAD}
    # in view beyond the Done distance: only the move closer; within it, Done too
    assert {model.rollout((10, 10, east, 1), rng) for _ in range(30)} == {MOVE_AHEAD}
    assert {model.rollout((10, 10, east, 2), rng) for _ in range(50)} == {model.done, MOVE_AHEAD}
    # behind the robot: a turn towards it
    assert {model.rollout((10, 10, west, 2), rng) for _ in range(30)} <= {TURN_LEFT, TURN_RIGHT}
    # the search walks up to a target in view and declares it
    from interpomdp.belief.histogram import HistogramBelief
    from interpomdp.planning import PlannerOptions
    from interpomdp.robot import Pose

    options = PlannerOptions(num_sims=150, max_depth=20, discount=0.95, exploration=100.0)
    near = HistogramBelief(np.array([0.0, 0.0, 1.0]))
    assert model.plan(Pose(10, 10, east), near, options, rng)[0] == model.done
    ahead = HistogramBelief(np.array([0.0, 1.0, 0.0]))
    assert model.plan(Pose(10, 10, east), ahead, options, rng)[0] == MOVE_AHEAD


def test_cos_pomdp_tree_holds_no_action_prior_by_default(grid, monkeypatch):
    """The original's POUCT is built without an action prior: it guides rollouts only."""
    import interpomdp.agents.cos_pomdp as cos

    made = []
    original = cos.TopoPOMDP.__init__

    def record(self, *args, **kwargs):
        original(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(cos.TopoPOMDP, "__init__", record)
    _cos_events(grid, monkeypatch, step_limit=60)
    assert made and all(not m.hooks.q_init_count.any() for m in made)
    assert all(m.hooks.rollout_probs is not None for m in made)


@pytest.mark.parametrize("cover", ["nearest", "view"])
def test_cos_pomdp_place_covers_the_cells_mapped_to_it_as_the_original(grid, cover):
    from scipy import ndimage

    from interpomdp.agents.cos_pomdp import COSPOMDPAgent

    agent = COSPOMDPAgent(correlations=NO_CORRELATIONS, cover=cover)
    robot = robot_for(Simulator(episode_for(grid, 0)))
    m = agent._mission = agent._start(robot, np.random.default_rng(0))
    belief = CorrelationalBelief(agent.space, [], agent.cell_m)
    graph = agent._graph(m, belief)
    if cover == "view":  # within view of some place
        assert np.array_equal(graph.covered, graph.around.any(axis=0))
        return
    # the original's TopoNode covers the search cells mapped to it: here a cell's nearest reachable
    # cell that sees it (the original's unoccluded sensor sees every cell from its nearest one)
    stand, cols = m.driver.stand, grid.shape[1]
    places = set((graph.cells[:, 0] * cols + graph.cells[:, 1]).tolist())
    mapped = m.nearest.reshape(-1)[belief.flat]
    assert np.array_equal(graph.covered, np.isin(mapped, list(places)))
    assert 0 < belief.probs[graph.covered].sum() < belief.probs[graph.around.any(axis=0)].sum()
    codes = m.driver.occupancy.visibility_codes()
    cells = np.argwhere(stand)
    views = [set(np.concatenate([agent.fan.visible_cells(codes, int(r), int(c), h)
                                 for h in (0, 2, 4, 6)]).tolist()) | {int(r * cols + c)}
             for r, c in cells]
    _, (nr, nc) = ndimage.distance_transform_edt(~stand, return_indices=True)
    behind_walls = 0
    for f, to in zip(belief.flat[::7], mapped[::7], strict=True):
        seers = [i for i, v in enumerate(views) if int(f) in v]
        if not seers:  # seen from nowhere: its nearest reachable cell, as the original's
            assert to == nr.flat[f] * cols + nc.flat[f]
            continue
        d = [np.hypot(*(cells[i] - divmod(int(f), cols))) for i in seers]
        assert stand.flat[to] and int(f) in views[int(np.flatnonzero(
            (cells[:, 0] * cols + cells[:, 1]) == to)[0])]
        assert np.hypot(*(np.array(divmod(int(to), cols)) - divmod(int(f), cols))) == min(d)
        behind_walls += int(to != nr.flat[f] * cols + nc.flat[f])
    assert behind_walls > 0  # some cells' nearest reachable cell does not see them


def test_cos_pomdp_frames_put_the_obstacles_in_view_on_its_map_and_it_drives_around_them(grid):
    sim = Simulator(episode_for(grid, 1), SimConfig(step_limit=300))
    agent = COSPOMDPAgent(correlations=NO_CORRELATIONS, num_sims=40)
    agent.run(robot_for(sim), np.random.default_rng(1))
    occupancy = agent._mission.driver.occupancy
    obstacle = sim.episode.obstacle.reshape(-1) >= 0
    framed = np.zeros(obstacle.size, bool)
    for p in sim.trajectory[:-1]:  # a frame after every primitive, and one where it started
        seen = sim.fan.visible_cells(sim.codes, p.row, p.col, p.heading)
        framed[seen[obstacle[seen]]] = True
    assert framed.any() and occupancy.obstacle.reshape(-1)[framed].all()
    cols = grid.shape[1]
    for i, cell in sim.collisions:  # never into an obstacle a frame had shown
        seen_before = any(cell[0] * cols + cell[1] in sim.fan.visible_cells(
            sim.codes, p.row, p.col, p.heading) for p in sim.trajectory[:i])
        assert not seen_before


def test_cos_pomdp_compiled_camera_sees_what_the_fan_sensor_sees(grid):
    from interpomdp.agents.cos_pomdp.planner import LocalModel
    from interpomdp.world.visibility import FanSensor

    sim = Simulator(episode_for(grid, 0))
    codes, fan = sim.codes, FanSensor.make(90.0, 8.0)
    cells = np.argwhere(sim.passable)[::97]
    coords = np.argwhere(np.ones(grid.shape, bool))
    model = LocalModel(~sim.passable, codes, fan, coords)
    for r, c in cells[:12]:
        for h in (0, 3, 6):
            expected = fan.visible_cells(codes, int(r), int(c), h)
            near = [i for i in range(coords.shape[0])
                    if np.abs(coords[i] - (r, c)).max() <= 9][::3]
            assert [model.sees(int(r), int(c), h, i) for i in near] == [
                int(coords[i, 0] * grid.shape[1] + coords[i, 1]) in set(expected) for i in near]
