"""Scene graphs (no torch needed) and the learned GATv2 relation model (skipped without torch)."""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np
import pytest

from interpomdp.errors import ConfigError
from interpomdp.knowledge import make_relation_model
from interpomdp.knowledge.learned import (
    LearnedRelationModel,
    TrainConfig,
    learned_available,
    train_relation_model,
)
from interpomdp.knowledge.scene_graph import (
    ADJACENT,
    CONTAINS,
    FURNITURE,
    IN,
    NEAR,
    OBJECT,
    ON,
    ROOM,
    TEXT_DIM,
    UNDER,
    UNKNOWN,
    default_vocabulary,
    scene_graph,
    text_features,
    type_text,
)
from interpomdp.world.house import Connection, House, Item, Room, SmallObject

needs_torch = pytest.mark.skipif(not learned_available(), reason="torch / torch-geometric missing")


def square(x0: float) -> np.ndarray:
    return np.array([[x0, 0.0], [x0 + 4, 0.0], [x0 + 4, 4.0], [x0, 4.0]])


def house(k: int) -> House:
    """A kitchen / bedroom / bathroom house whose objects sit where people keep them; ``k`` varies
    the furniture order and the object set so the houses differ."""
    rooms = (Room("k", "Kitchen", square(0)), Room("b", "Bedroom", square(4)),
             Room("w", "Bathroom", square(8)))
    furniture = [Item("counter", "CounterTop", "a", "k", (1, 1), (1, 1)),
                 Item("fridge", "Fridge", "a", "k", (3, 1), (1, 1)),
                 Item("bed", "Bed", "a", "b", (5, 1), (2, 2)),
                 Item("dresser", "Dresser", "a", "b", (7, 3), (1, 1)),
                 Item("toilet", "Toilet", "a", "w", (9, 1), (1, 1)),
                 Item("sink", "Sink", "a", "w", (11, 1), (1, 1))]
    furniture = furniture[k % 6:] + furniture[:k % 6]
    objects = [SmallObject("egg", "Egg", "a", "k", (3.0, 1.0), 0.5, "fridge"),
               SmallObject("tomato", "Tomato", "a", "k", (3.2, 1.0), 0.5, "fridge"),
               SmallObject("pillow", "Pillow", "a", "b", (5.0, 1.0), 0.5, "bed"),
               SmallObject("watch", "Watch", "a", "b", (7.0, 3.0), 0.9, "dresser"),
               SmallObject("soap", "SoapBar", "a", "w", (11.0, 1.0), 0.8, "sink"),
               SmallObject("paper", "ToiletPaper", "a", "w", (9.0, 1.0), 0.4, "toilet"),
               SmallObject("knife", "Knife", "a", "k", (1.0, 1.0), 0.9, "counter")]
    objects = objects[: 4 + k % 4]
    doors = (Connection(("k", "b"), (4, 1), (4, 2), "door"),
             Connection(("b", "w"), (8, 1), (8, 2), "door"))
    return House(f"h{k}", rooms, (), doors, tuple(furniture), tuple(objects), ())


def test_scene_graph_holds_rooms_furniture_objects_and_typed_edges():
    h = house(3)  # 7 objects
    vocab = default_vocabulary()
    g = scene_graph(h, vocab, h.objects)
    assert g.num_nodes == 3 + 6 + 7
    np.testing.assert_array_equal(g.node_kind[:3], ROOM)
    np.testing.assert_array_equal(g.node_kind[3:9], FURNITURE)
    np.testing.assert_array_equal(g.node_kind[9:], OBJECT)
    edges = {(int(a), int(b), int(r))
             for (a, b), r in zip(g.edge_index.T, g.edge_type, strict=True)}
    fridge = 3 + [f.id for f in h.furniture].index("fridge")
    egg, tomato = 9, 10
    assert (egg, fridge, ON) in edges and (fridge, egg, UNDER) in edges
    assert (0, fridge, CONTAINS) in edges and (fridge, 0, IN) in edges
    assert (egg, tomato, NEAR) in edges and (tomato, egg, NEAR) in edges  # 0.2 m apart
    assert (0, 1, ADJACENT) in edges and (0, 2, ADJACENT) not in edges
    assert vocab[g.node_type[egg]] == "Egg" and vocab[g.node_type[0]] == "Kitchen"


def test_known_map_graph_has_no_objects_and_unknown_types_get_token_zero():
    h = house(0)
    strange = replace(h, furniture=(*h.furniture, Item("x", "Hammock", "a", "b", (6, 3), (1, 1))))
    g = scene_graph(strange, default_vocabulary())
    assert g.num_nodes == 3 + 7 and len(g.objects) == 0
    assert g.node_type[-1] == 0
    assert not np.isin(g.edge_type, [ON, UNDER, NEAR]).any()


def test_learned_backend_without_torch_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "interpomdp.knowledge.gatv2", None)
    assert not learned_available()
    checkpoint = tmp_path / "model.pt"
    checkpoint.write_bytes(b"x")
    with pytest.raises(ConfigError, match="pip install 'interpomdp\\[learned\\]'"):
        LearnedRelationModel.load(checkpoint)


def test_text_features_of_a_type_share_words_with_where_it_is_kept():
    names = ["Faucet", "Sink", "Bed", "CounterTop", UNKNOWN]
    f = text_features(names)
    assert f.shape == (5, TEXT_DIM) and not f[4].any()
    assert np.allclose(np.linalg.norm(f[:4], axis=1), 1.0)
    assert f[0] @ f[1] > f[0] @ f[2]  # a Faucet is "mounted on a sink"
    name_words, attribute_words = type_text("CounterTop")
    assert name_words == ["counter", "top", "countertop"] and "kitchen" in attribute_words
    assert np.array_equal(text_features(names), f)  # deterministic


def test_training_settings_are_validated():
    with pytest.raises(ConfigError, match="epochs"):
        train_relation_model([house(0)], TrainConfig(epochs=0))
    with pytest.raises(ConfigError, match="multiple of heads"):
        train_relation_model([house(0)], TrainConfig(dim=30, heads=4))
    with pytest.raises(ConfigError, match="unknown training features 'glove'"):
        train_relation_model([house(0)], TrainConfig(features="glove"))


TINY = TrainConfig(relations=40, epochs=60, batch_size=8, lr=3e-3, dim=16, heads=2, seed=3,
                   features="words")  # the sentence-encoder features: tests/test_text_encoder.py


@pytest.fixture(scope="module")
def trained():
    if not learned_available():
        pytest.skip("torch / torch-geometric missing")
    houses = [house(k) for k in range(8)]
    return train_relation_model(houses, TINY)


@needs_torch
def test_tiny_training_learns_where_objects_are(trained):
    model, summary = trained
    assert summary["relations"] == 40 and summary["epochs"] == 60
    assert summary["loss_history"][-1] < summary["loss_history"][0]
    h = house(5)
    scores = model.furniture_scores(h, ["Egg", "Pillow", "SoapBar"])
    best = [h.furniture[j].id for j in scores.argmax(axis=1)]
    assert best == ["fridge", "bed", "sink"]
    assert np.all((scores >= 0) & (scores <= 1))


@needs_torch
def test_training_is_reproducible_from_the_seed(trained):
    _, summary = trained
    _, again = train_relation_model([house(k) for k in range(8)], TINY)
    assert again["loss_history"] == summary["loss_history"]


@needs_torch
def test_checkpoint_round_trip_gives_the_same_answers(trained, tmp_path):
    model, _ = trained
    path = model.save(tmp_path / "relations.pt")
    loaded = make_relation_model("learned", path=path)
    h = house(2)
    np.testing.assert_allclose(loaded.furniture_scores(h, ["Watch"]),
                               model.furniture_scores(h, ["Watch"]))
    rel = loaded.relations(["Egg", "Watch"], ["Fridge", "Dresser", "Floor"], ["Tomato"])
    assert rel.c_of.shape == (2, 3) and rel.c_oo.shape == (2, 1) and rel.c_room.shape == (2, 4)
    assert rel.c_of[0, 0] > rel.c_of[0, 1] and rel.c_of[1, 1] > rel.c_of[1, 0]
    assert loaded.summary["relations"] == 40


@needs_torch
def test_csg_tl_loads_a_checkpoint_once_per_process_and_again_when_it_changes(trained, tmp_path):
    import os

    from interpomdp.agents.csg_tl import scene_graph_model

    model, _ = trained
    path = model.save(tmp_path / "relations.pt")
    first = scene_graph_model("learned", str(path))
    assert scene_graph_model("learned", str(path)) is first  # the next episode's
    model.save(path)
    os.utime(path, ns=(1, 1))
    again = scene_graph_model("learned", str(path))
    assert again is not first and again.summary == first.summary


@needs_torch
def test_bad_checkpoint_and_unknown_types_are_clear_errors(trained, tmp_path):
    model, _ = trained
    junk = tmp_path / "junk.pt"
    junk.write_text("not a checkpoint")
    with pytest.raises(ConfigError, match="not a learned relation-model checkpoint"):
        LearnedRelationModel.load(junk)
    with pytest.raises(ConfigError, match="no such relation-model checkpoint"):
        LearnedRelationModel.load(tmp_path / "missing.pt")
    with pytest.raises(ConfigError, match="unknown target type 'Hammock'"):
        model.furniture_scores(house(0), ["Hammock"])
