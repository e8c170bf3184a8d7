"""Contracts every registered method and every registered relation backend keeps, parametrised over
the registries (``AGENTS``, ``RELATION_MODELS``), so that a new entry is tested the day it is added."""

from __future__ import annotations

import numpy as np
import pytest

from house_fixtures import two_room_house
from interpomdp.agents import AGENTS, make_agent
from interpomdp.errors import ConfigError
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.knowledge import RELATION_MODELS, RelationModel, make_relation_model
from interpomdp.knowledge.correlations import CorrelationModel
from interpomdp.sim.simulator import SimConfig
from interpomdp.world.episode import EpisodeConfig
from interpomdp.world.grid import HouseGrid
from interpomdp.world.procthor import house_from_json

STEP_LIMIT = 80
AGENT_OPTIONS = {"cos-pomdp": {"correlations": CorrelationModel({}, {}), "num_sims": 40}}


@pytest.fixture(scope="module")
def grid() -> HouseGrid:
    g = HouseGrid.from_house(house_from_json(two_room_house(), name="two-rooms"))
    g.check_connected()
    return g


def _config(method: str) -> RunConfig:
    return RunConfig(episode=EpisodeConfig(num_targets=2, clutter=0.0),
                     sim=SimConfig(step_limit=STEP_LIMIT),
                     agent_options=AGENT_OPTIONS.get(method, {}))


@pytest.mark.parametrize("method", list(AGENTS))
def test_every_method_ends_its_mission_with_a_declare_inside_the_budget_and_repeats_it(grid, method):
    first = run_episode(grid, method, seed=3, config=_config(method))
    sim = first.simulator
    assert sim.done and sim.metrics.declared, sim.metrics.end_reason
    assert sim.metrics.nav_steps + sim.metrics.detections <= STEP_LIMIT
    assert first.result["success"] == (len(sim.found) == len(sim.episode.targets))
    assert first.result["decisions"] > 0
    again = run_episode(grid, method, seed=3, config=_config(method)).result
    assert (again["targets"], again["total"]) == (first.result["targets"], first.result["total"])


def test_make_agent_builds_every_method_and_names_the_choices_for_an_unknown_one(grid):
    from interpomdp.world.episode import episode_for

    episode = episode_for(grid, 0, _config("oracle").episode_config)
    for method in AGENTS:
        assert make_agent(method, episode, **AGENT_OPTIONS.get(method, {})).name == method
    with pytest.raises(ConfigError, match="choose from inter-pomdp"):
        make_agent("no-such-method")
    with pytest.raises(ConfigError, match="ground truth"):
        make_agent("oracle")


def _backend_options(name: str) -> dict:
    """What each backend needs to build here, offline: an endpoint that refuses at once (the llm
    backend then answers from its commonsense fallback), the shipped checkpoint."""
    if name == "llm":
        from interpomdp.knowledge.llm import LLMConfig

        return {"config": LLMConfig(base_url="http://127.0.0.1:9/v1", api_key="k", timeout_s=1.0,
                                    max_retries=0, cache_path=None)}
    if name == "learned":
        from interpomdp.knowledge.learned import SHIPPED_MODEL

        return {"path": SHIPPED_MODEL}
    return {}


@pytest.mark.parametrize("backend", list(RELATION_MODELS))
def test_every_relation_backend_answers_with_affinities_in_the_asked_order(backend):
    model = make_relation_model(backend, **_backend_options(backend))
    assert isinstance(model, RelationModel)
    targets, furniture = ("Mug", "Apple"), ("CounterTop", "Sofa", "Bed")
    rel = model.relations(targets, furniture, ("Book",), ("Kitchen", "Bedroom"))
    assert (rel.targets, rel.furniture) == (targets, furniture)
    assert rel.c_of.shape == (2, 3) and rel.c_oo.shape == (2, 1) and rel.c_room.shape == (2, 2)
    for array in (rel.c_of, rel.c_oo, rel.c_room):
        assert np.all((array >= 0) & (array <= 1))
    prior = model.prior(targets, ["Sofa", "CounterTop", "Sofa"], [0, 1, -1], ["Bedroom", "Kitchen"])
    assert prior.shape == (2, 3)
    np.testing.assert_array_equal(prior[:, 2], rel.c_of[:, 1])  # in no room: C_of alone
    np.testing.assert_allclose(prior[:, 0], rel.c_of[:, 1] * rel.c_room[:, 1])


def test_an_unknown_relation_backend_names_the_choices():
    with pytest.raises(ConfigError, match="choose from commonsense, llm, learned"):
        make_relation_model("oracle")
