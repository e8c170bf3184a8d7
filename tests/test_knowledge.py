"""Relation-model interface, the commonsense backend, receptacle evaluation and the memory map."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from interpomdp.errors import ConfigError
from interpomdp.knowledge import (
    CommonsenseModel,
    MemoryMap,
    RelationModel,
    evaluate_receptacles,
    make_relation_model,
    rank_credit,
)
from interpomdp.knowledge.household import FLOOR, HOUSEHOLD, ROOM_TYPES
from interpomdp.world.assets import default_assets
from interpomdp.world.house import House, Item, Room, SmallObject


def square(x0: float, z0: float, size: float = 4.0) -> np.ndarray:
    return np.array([[x0, z0], [x0 + size, z0], [x0 + size, z0 + size], [x0, z0 + size]])


def small_house() -> House:
    rooms = (Room("kitchen", "Kitchen", square(0, 0)), Room("bedroom", "Bedroom", square(4, 0)),
             Room("bathroom", "Bathroom", square(8, 0)))
    furniture = (
        Item("counter", "CounterTop", "a", "kitchen", (1, 1), (1, 1)),
        Item("fridge", "Fridge", "a", "kitchen", (3, 1), (1, 1)),
        Item("bed", "Bed", "a", "bedroom", (5, 1), (2, 2)),
        Item("dresser", "Dresser", "a", "bedroom", (7, 3), (1, 1)),
        Item("toilet", "Toilet", "a", "bathroom", (9, 1), (1, 1)),
        Item("sink", "Sink", "a", "bathroom", (11, 1), (1, 1)),
    )
    objects = (
        SmallObject("o1", "Egg", "a", "kitchen", (3, 1), 0.5, "fridge"),
        SmallObject("o2", "Pillow", "a", "bedroom", (5, 1), 0.5, "bed"),
        SmallObject("o3", "SoapBar", "a", "bathroom", (11, 1), 0.8, "sink"),
        SmallObject("o4", "Boots", "a", "bedroom", (6, 3), 0.0, None),  # on the floor: skipped
    )
    return House("small", rooms, (), (), furniture, objects, ())


class Uninformed(RelationModel):
    name = "uninformed"

    def _relations(self, targets, furniture, landmarks, rooms):
        return CommonsenseModel().relations(targets, furniture, landmarks, rooms)

    def attributes(self, object_type):
        return CommonsenseModel().attributes(object_type)

    def furniture_scores(self, house, targets, use_rooms=True):
        return np.ones((len(targets), len(house.furniture)))


@pytest.fixture(scope="module")
def model() -> CommonsenseModel:
    return CommonsenseModel()


def test_table_covers_every_procthor_type_as_target_furniture_and_landmark(model):
    types = sorted(default_assets().types)
    rel = model.relations(types, [*types, FLOOR], types, ROOM_TYPES)
    assert rel.c_of.shape == (len(types), len(types) + 1)
    assert rel.c_oo.shape == (len(types), len(types)) and rel.c_room.shape == (len(types), 4)
    for array in (rel.c_of, rel.c_oo, rel.c_room):
        assert np.all((array > 0) & (array <= 1))
    assert all(a.category and a.location and a.usage for a in rel.attributes)


def test_columns_follow_the_order_asked_and_arrays_are_read_only(model):
    a = model.relations(["Mug", "Pillow"], ["Bed", "CounterTop"])
    b = model.relations(["Pillow", "Mug"], ["CounterTop", "Bed"])
    np.testing.assert_array_equal(a.c_of, b.c_of[::-1, ::-1])
    with pytest.raises(ValueError):
        a.c_of[0, 0] = 0.5


def test_commonsense_puts_things_where_people_keep_them(model):
    rel = model.relations(["Mug", "Pillow", "ToiletPaper", "Egg"],
                          ["CounterTop", "Bed", "Toilet", "Fridge", "Sofa"],
                          ["Fork", "Book"], ROOM_TYPES)
    best = [rel.furniture[j] for j in rel.c_of.argmax(axis=1)]
    assert best[0] == "CounterTop" and best[1] in ("Bed", "Sofa") and best[3] == "Fridge"
    assert rel.c_of[2, 2] > rel.c_of[2, 1]  # toilet paper: toilet over bed
    assert rel.c_room[2].argmax() == ROOM_TYPES.index("Bathroom")
    spoon = model.relations(["Spoon", "Pillow"], [], ["Fork"])
    assert spoon.c_oo[0, 0] > 0.8 > spoon.c_oo[1, 0]


def test_near_relation_is_symmetric_between_types(model):
    rel = model.relations(["Book", "Candle", "Apple"], [], ["Book", "Candle", "Apple"])
    np.testing.assert_allclose(rel.c_oo, rel.c_oo.T)
    np.testing.assert_array_equal(np.diag(rel.c_oo), 1.0)


def test_unknown_types_are_errors_by_default_and_uninformed_when_lenient(model):
    with pytest.raises(ConfigError, match="'Mugg'"):
        model.relations(["Mugg"], ["CounterTop"])
    with pytest.raises(ConfigError, match="furniture type 'Counter'"):
        model.relations(["Mug"], ["Counter"])
    lenient = CommonsenseModel(strict=False).relations(["Mugg", "Mug"], ["Counter", "CounterTop"])
    np.testing.assert_array_equal(lenient.c_of[0], 0.5)
    assert lenient.c_of[1, 0] < lenient.c_of[1, 1]


def test_duplicate_or_bad_names_are_rejected(model):
    with pytest.raises(ConfigError, match="'Mug' listed twice"):
        model.relations(["Mug", "Mug"], ["Sofa"])
    with pytest.raises(ConfigError, match="non-empty"):
        model.relations([""], ["Sofa"])


def test_repeated_query_is_served_from_cache(model):
    first = model.relations(("Mug",), ("Sofa", "CounterTop"))
    assert model.relations(("Mug",), ("Sofa", "CounterTop")) is first


def test_make_relation_model_by_name():
    assert isinstance(make_relation_model("commonsense"), CommonsenseModel)
    with pytest.raises(ConfigError, match="unknown relation backend 'oracle'"):
        make_relation_model("oracle")


def test_furniture_scores_use_only_the_known_map(model):
    house = small_house()
    scores = model.furniture_scores(house, ["Egg", "SoapBar"])
    assert scores.shape == (2, len(house.furniture))
    no_objects = replace(house, objects=())
    np.testing.assert_array_equal(scores, model.furniture_scores(no_objects, ["Egg", "SoapBar"]))
    assert scores[0].argmax() == 1 and scores[1].argmax() == 5  # fridge, bathroom sink


def test_room_affinity_separates_furniture_of_the_same_type(model):
    house = small_house()
    kitchen_sink = Item("ksink", "Sink", "a", "kitchen", (2, 3), (1, 1))
    house = replace(house, furniture=(*house.furniture, kitchen_sink))
    with_rooms = model.furniture_scores(house, ["DishSponge"])
    by_type = model.furniture_scores(house, ["DishSponge"], use_rooms=False)
    assert by_type[0, 5] == by_type[0, 6]
    assert with_rooms[0, 6] > with_rooms[0, 5]  # the kitchen sink, not the bathroom one


def test_rank_credit_splits_ties_evenly():
    scores = np.array([0.9, 0.5, 0.5, 0.5, 0.1])
    assert rank_credit(scores, 0, 1) == (1.0, 1.0)
    p1, rr = rank_credit(scores, 2, 1)
    p3, _ = rank_credit(scores, 2, 3)
    assert p1 == 0.0 and p3 == pytest.approx(2 / 3)
    assert rr == pytest.approx((1 / 2 + 1 / 3 + 1 / 4) / 3)


def test_evaluation_scores_the_true_receptacle_and_the_uniform_baseline(model):
    house = small_house()
    score = evaluate_receptacles(model, [house])
    assert (score.n, score.skipped, score.houses) == (3, 1, 1)
    assert score.top1 == 1.0 and score.mrr == 1.0
    assert score.uniform_top1 == pytest.approx(1 / 6) and score.uniform_top3 == pytest.approx(0.5)
    flat = evaluate_receptacles(Uninformed(), [house])
    assert flat.top1 == pytest.approx(flat.uniform_top1)
    assert flat.mrr == pytest.approx(flat.uniform_mrr)
    assert set(score.as_dict()) >= {"top1", "top3", "mrr", "n"}


def test_memory_map_biases_the_house_it_learned_and_persists(tmp_path):
    path = tmp_path / "memory.json"
    memory = MemoryMap(path, strength=2.0)
    memory.record("house_a", "Mug", "desk|1")
    memory.record("house_a", "Mug", "desk|1")
    memory.record("house_a", "Mug", "counter|2")
    np.testing.assert_array_equal(
        memory.prior_weights("house_a", "Mug", ["desk|1", "counter|2", "sofa|3"]), [5.0, 3.0, 1.0])
    np.testing.assert_array_equal(memory.prior_weights("house_b", "Mug", ["desk|1"]), [1.0])
    memory.save()
    again = MemoryMap(path, strength=2.0)
    assert again.counts("house_a", "Mug") == {"desk|1": 2, "counter|2": 1}
    again.forget("house_a")
    assert again.counts("house_a", "Mug") == {}


def test_disabled_memory_records_and_biases_nothing(tmp_path):
    path = tmp_path / "memory.json"
    on = MemoryMap(path)
    on.record("h", "Mug", "desk")
    on.save()
    off = MemoryMap(path, enabled=False)
    off.record("h", "Mug", "sofa")
    np.testing.assert_array_equal(off.prior_weights("h", "Mug", ["desk", "sofa"]), [1.0, 1.0])
    assert off.counts("h", "Mug") == {"desk": 1}


@pytest.mark.parametrize("content, problem", [
    ("{not json", "unreadable memory map"),
    (json.dumps({"version": 99, "houses": {}}), "expected version 1"),
    (json.dumps({"version": 1, "houses": {"h": {"Mug": {"desk": -1}}}}), "houses.h.Mug"),
])
def test_corrupt_memory_file_is_a_clear_error(tmp_path, content, problem):
    path = tmp_path / "memory.json"
    path.write_text(content)
    with pytest.raises(ConfigError, match=problem):
        MemoryMap(path)


def test_household_table_only_names_known_types():
    types = default_assets().types
    for name, knowledge in HOUSEHOLD.items():
        assert set(knowledge.places) <= types | {FLOOR}, name
        assert set(knowledge.rooms) <= set(ROOM_TYPES), name


def test_models_pickle_for_worker_processes(model):
    import pickle

    from interpomdp.knowledge.llm import LLMConfig, LLMRelationModel

    again = pickle.loads(pickle.dumps(model))
    np.testing.assert_array_equal(again.relations(["Mug"], ["Sofa"]).c_of,
                                  model.relations(["Mug"], ["Sofa"]).c_of)
    llm = LLMRelationModel(LLMConfig(api_key="k", cache_path=None))
    llm._http()
    assert pickle.loads(pickle.dumps(llm)).config.model == "gpt-4o"
    llm.close()


def test_procthor_tables_backend_reads_the_placement_tables_and_is_never_the_default():
    from interpomdp.agents.inter_pomdp import InterPOMDPOptions
    from interpomdp.knowledge.procthor_tables import UNLIKELY

    tables = make_relation_model("procthor-tables")
    rel = tables.relations(["Apple", "Plunger", "NoSuchThing"], ["Fridge", "Toilet", FLOOR],
                           ["Bread"], ["Kitchen", "Bathroom"])
    receptacles = default_assets().receptacles()
    best = max(v["p"] for spawns in receptacles.values() for t, v in spawns.items() if t == "Apple")
    assert rel.c_of[0, 0] == pytest.approx(receptacles["Fridge"]["Apple"]["p"] / best)
    assert rel.c_of[1, 2] == 1.0 > rel.c_of[1, 1]  # ProcTHOR puts plungers on floors
    assert rel.c_room[0, 0] > rel.c_room[0, 1]
    assert np.all(rel.c_of[2] == UNLIKELY) and np.all(rel.c_room[2] == UNLIKELY)
    assert rel.c_oo[0, 0] > UNLIKELY  # apples and bread share receptacles
    assert make_relation_model().name == InterPOMDPOptions().relations == "commonsense"
