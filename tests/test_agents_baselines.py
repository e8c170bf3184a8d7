"""The baselines on a real ProcTHOR house: the Oracle's tour is a lower bound, every method ends
CSG-TL follows its scores, COS-POMDP's correlation and belief models (every method's clean declare
inside the step limit and its repeatability are in test_contracts.py, over the registry)."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from house_fixtures import HOUSES_DIR
from interpomdp.agents.cos_pomdp import CorrelationalBelief
from interpomdp.agents.csg_tl import CSGTLAgent, known_house
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.knowledge.correlations import CorrelationModel
from interpomdp.robot import Detection, Observation
from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
from interpomdp.world.episode import EpisodeConfig, episode_for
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


def test_csg_tl_visits_the_best_scored_candidate_first(grid):
    choices = []

    class Recording(CSGTLAgent):
        def choose(self, open_locations):
            choice = super().choose(open_locations)
            row = self.scores[self.targets.index(self.remaining[0])]
            choices.append((choice, open_locations[np.argmax(row[open_locations])]))
            return choice

    # open floor clutter: none stands at a candidate's viewpoint, which would make CSG-TL come back
    uniform = EpisodeConfig(clutter_model="uniform")
    sim = Simulator(episode_for(grid, 0, uniform), SimConfig(step_limit=200))
    Recording(relations="commonsense").run(robot_for(sim), np.random.default_rng(0))
    assert sim.done and choices
    first, best = choices[0]
    assert first == best
    picked = [c for c, _ in choices[:5]]
    assert len(set(picked)) == len(picked)  # one Sense per candidate in a pass


def test_correlation_model_learns_mean_distances_and_keeps_close_pairs():
    def house(points, furniture=()):
        return SimpleNamespace(objects=[SimpleNamespace(type=t, position=p) for t, p in points],
                               furniture=[SimpleNamespace(type=t, center=c) for t, c in furniture])

    houses = [house([("Mug", (0, 0)), ("Coffee", (1, 0)), ("Book", (5, 0)), ("Coffee", (9, 0))],
                    [("CounterTop", (0, 0.5))]),
              house([("Mug", (0, 0)), ("Coffee", (0, 1.5)), ("Book", (0, 7))],
                    [("CounterTop", (0.5, 0))])]
    model = CorrelationModel.fit(houses)
    assert model.distance[("Mug", "Coffee")] == pytest.approx(1.25)  # to the nearest Coffee
    assert model.distance[("Mug", "Book")] == pytest.approx(6.0)
    assert model.correlated("Mug") == [("CounterTop", pytest.approx(0.5)),
                                       ("Coffee", pytest.approx(1.25))]
    assert [c for c, _ in model.correlated("Mug", max_m=None)] == ["CounterTop", "Coffee", "Book"]
    both = CorrelationModel.fit(houses[:1]).merged(CorrelationModel.fit(houses[1:]))
    assert both.distance == pytest.approx(model.distance)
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


def test_cos_pomdp_finds_targets_on_a_small_house(grid):
    config = replace(short(1500, correlations=NO_CORRELATIONS, num_sims=60))
    r = run_episode(grid, "cos-pomdp", seed=0, config=config).result
    assert sum(t["found"] for t in r["targets"]) >= 2, r
    assert r["decisions"] > 0 and "high" in r["median_latency_s"]


def test_csg_tl_scene_graph_of_the_known_map_has_the_true_rooms_furniture_and_passages(grid):
    known = Simulator(episode_for(grid, 0)).known
    house = known_house(known)
    assert [r.type for r in house.rooms] == [r.type for r in grid.house.rooms]
    assert [(f.type, f.room) for f in house.furniture] == [
        (f.type, f.room) for f in grid.house.furniture]
    assert not house.objects  # the robot knows no small object at the start
    joined = {tuple(sorted(c.rooms)) for c in house.connections}
    assert joined == {tuple(sorted(c.rooms)) for c in grid.house.connections}
