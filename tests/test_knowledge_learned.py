"""Scene graphs and the learned GATv2 relation model: its numpy inference and checkpoints (no torch
needed), its training and the numpy network against torch's (skipped without torch)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from dataclasses import replace

import numpy as np
import pytest

from house_fixtures import HOUSES_DIR
from interpomdp.errors import ConfigError
from interpomdp.knowledge import make_relation_model
from interpomdp.knowledge.gatv2_numpy import NumpyRelationNet
from interpomdp.knowledge.learned import (
    SHIPPED_MODEL,
    LearnedRelationModel,
    TrainConfig,
    train_relation_model,
    training_available,
)
from interpomdp.knowledge.scene_graph import (
    ADJACENT,
    CONTAINS,
    FURNITURE,
    IN,
    NEAR,
    NUM_RELATIONS,
    OBJECT,
    ON,
    ROOM,
    TEXT_DIM,
    UNDER,
    UNKNOWN,
    SceneGraph,
    default_vocabulary,
    scene_graph,
    text_features,
    type_text,
)
from interpomdp.world.house import Connection, House, Item, Room, SmallObject
from interpomdp.world.procthor import load_house

needs_torch = pytest.mark.skipif("not training_available()", reason="torch / torch-geometric missing")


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


def test_training_without_torch_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "interpomdp.knowledge.gatv2", None)
    assert not training_available()
    with pytest.raises(ConfigError, match="pip install 'interpomdp\\[learned\\]'"):
        train_relation_model([house(0)], TrainConfig(features="words"))


def test_the_shipped_checkpoint_scores_links_without_torch():
    script = """
import sys
sys.modules["torch"] = sys.modules["torch_geometric"] = None  # any import of them fails
from interpomdp.agents.csg_tl import scene_graph_model
from interpomdp.knowledge.learned import LearnedRelationModel
from interpomdp.world.generator import generated_house
model = scene_graph_model("learned")
assert isinstance(model, LearnedRelationModel), model
house = generated_house(0)
scores = model.furniture_scores(house, ["Mug", "Pillow"])
assert scores.shape == (2, len(house.furniture)) and ((scores > 0) & (scores < 1)).all()
assert not [name for name, m in sys.modules.items() if "torch" in name and m is not None]
print(model.summary["relations"])
"""
    env = {**os.environ, "INTERPOMDP_RELATION_MODEL": ""}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1500"] and "commonsense table instead" not in done.stderr


def test_a_bad_checkpoint_is_a_clear_error_naming_the_file(tmp_path):
    shipped = LearnedRelationModel.load(SHIPPED_MODEL)
    state = {f"net/{name}": a for name, a in shipped.net.state.items()}
    meta = {"format": "interpomdp-relations-gatv2/4", "vocabulary": list(shipped.vocabulary)}
    tables = {"c_of_table": shipped.c_of_table, "c_room_table": shipped.c_room_table}
    cases = {
        "text.npz": None,
        "foreign.npz": {"weights": np.zeros(3)},
        "future.npz": {"meta": json.dumps({**meta, "format": "interpomdp-relations-gatv2/9"}),
                       **tables, **state},
        "missing.npz": {"meta": json.dumps(meta), **tables,
                        **{k: v for k, v in state.items() if k != "net/convs.1.att"}},
        "shape.npz": {"meta": json.dumps(meta), **tables, **state,
                      "net/scorer.0.weight": np.zeros((32, 95), np.float32)},
        "tables.npz": {"meta": json.dumps(meta), **state, "c_of_table": shipped.c_of_table[1:],
                       "c_room_table": shipped.c_room_table},
        "truncated.npz": SHIPPED_MODEL.read_bytes()[:100_000],
    }
    why = {"text.npz": "not a zip file", "foreign.npz": "no 'meta' array",
           "future.npz": "format 'interpomdp-relations-gatv2/9'",
           "missing.npz": "no array 'convs.1.att'", "shape.npz": "'scorer.0.weight' has shape",
           "tables.npz": "c_of_table has size", "truncated.npz": ""}
    for name, content in cases.items():
        path = tmp_path / name
        if content is None:
            path.write_text("not a checkpoint")
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            np.savez(path, **content)
        with pytest.raises(ConfigError, match=f"{path}: not a learned relation-model checkpoint") as err:
            LearnedRelationModel.load(path)
        assert why[name] in str(err.value)
    with pytest.raises(ConfigError, match="no such relation-model checkpoint"):
        LearnedRelationModel.load(tmp_path / "missing.pt")


def test_a_torch_checkpoint_without_torch_names_the_conversion(tmp_path, monkeypatch):
    path = tmp_path / "old.pt"
    with zipfile.ZipFile(path, "w") as archive:  # the layout torch.save writes
        archive.writestr("old/data.pkl", b"")
    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(ConfigError, match=f"{path}: .*former torch format.*pip install torch==2.13.0"
                                          f".*interpomdp relations convert {path} --out FILE.npz"):
        LearnedRelationModel.load(path)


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
    if not training_available():
        pytest.skip("torch / torch-geometric missing")
    houses = [house(k) for k in range(8)]
    return train_relation_model(houses, TINY)


@pytest.fixture(scope="module")
def shipped():
    return LearnedRelationModel.load(SHIPPED_MODEL)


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


def torch_net(net: NumpyRelationNet):
    """The torch network of ``net``'s weights."""
    import torch

    from interpomdp.knowledge.gatv2 import RelationNet

    s = net.state
    out = RelationNet(s["features"], net.dim, net.heads, net.layers, s["relation_features"])
    out.load_state_dict({name: torch.from_numpy(a) for name, a in s.items()})
    return out.eval()


def torch_probabilities(net, graph: SceneGraph, targets: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """``RelationNet``'s link probabilities as training computes its logits."""
    import torch

    from interpomdp.knowledge.gatv2 import to_torch

    with torch.no_grad():
        h = net.encode(to_torch(graph))[torch.from_numpy(nodes)]
        logits = net.link_logits(torch.from_numpy(np.repeat(targets, len(nodes))),
                                 h.repeat(len(targets), 1))
    return torch.sigmoid(logits).reshape(len(targets), len(nodes)).numpy()


def random_graph(rng: np.random.Generator, num_types: int, nodes: int, edges: int) -> SceneGraph:
    """Random node types and kinds, random typed edges: self-loops, repeated edges and nodes
    without incoming edges included."""
    none = np.zeros(0, dtype=np.int64)
    return SceneGraph(rng.integers(0, num_types, nodes), rng.integers(0, 3, nodes),
                      rng.integers(0, nodes, (2, edges)), rng.integers(0, NUM_RELATIONS, edges),
                      none, np.arange(nodes), none)


@needs_torch
def test_the_numpy_network_computes_what_torch_does_on_random_graphs():
    import torch

    from interpomdp.knowledge.gatv2 import RelationNet, to_numpy

    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    for dim, heads, layers in ((16, 4, 3), (8, 1, 1)):
        net = RelationNet(rng.normal(size=(30, 24)), dim, heads, layers, rng.normal(size=(6, 5)))
        with torch.no_grad():  # away from the initial zeros (biases) and small weights
            for p in net.parameters():
                p.add_(torch.randn_like(p) * 0.5)
        numpy_net = to_numpy(net.eval())
        for nodes, edges in ((1, 0), (2, 3), (12, 0), (25, 60), (40, 300)):
            graph = random_graph(rng, 30, nodes, edges)
            targets, candidates = rng.integers(0, 30, 7), rng.permutation(nodes)[:9]
            np.testing.assert_allclose(numpy_net.link_probabilities(graph, targets, candidates),
                                       torch_probabilities(net, graph, targets, candidates),
                                       rtol=0, atol=1e-5)


@needs_torch
@pytest.mark.skipif(not HOUSES_DIR.exists(), reason=f"{HOUSES_DIR} not found")
def test_the_shipped_network_in_numpy_answers_as_in_torch_on_real_houses(shipped):
    net = torch_net(shipped.net)
    targets = np.arange(len(shipped.vocabulary))
    for path in sorted(HOUSES_DIR.glob("*.json"))[:3]:
        real = load_house(path)
        for objects in ((), real.objects):
            graph = scene_graph(real, shipped.vocabulary, objects)
            nodes = np.arange(graph.num_nodes)
            np.testing.assert_allclose(shipped.net.link_probabilities(graph, targets, nodes),
                                       torch_probabilities(net, graph, targets, nodes),
                                       rtol=0, atol=1e-5)


def test_checkpoint_round_trip_gives_the_same_answers(shipped, tmp_path):
    path = shipped.save(tmp_path / "relations.npz")
    loaded = make_relation_model("learned", path=path)
    for name, a in shipped.net.state.items():
        np.testing.assert_array_equal(loaded.net.state[name], a)
    h = house(2)
    np.testing.assert_array_equal(loaded.furniture_scores(h, ["Watch"]),
                                  shipped.furniture_scores(h, ["Watch"]))
    rel = loaded.relations(["Egg", "Watch"], ["Fridge", "Dresser", "Floor"], ["Tomato"])
    assert rel.c_of.shape == (2, 3) and rel.c_oo.shape == (2, 1) and rel.c_room.shape == (2, 4)
    assert rel.c_of[0, 0] > rel.c_of[0, 1]
    assert loaded.summary == shipped.summary and loaded.vocabulary == shipped.vocabulary


@needs_torch
def test_a_trained_model_saved_and_loaded_answers_the_same(trained, tmp_path):
    model, summary = trained
    loaded = LearnedRelationModel.load(model.save(tmp_path / "relations.npz"))
    h = house(2)
    np.testing.assert_array_equal(loaded.furniture_scores(h, ["Watch", "Egg"]),
                                  model.furniture_scores(h, ["Watch", "Egg"]))
    assert loaded.summary["loss_history"] == summary["loss_history"]


@needs_torch
def test_a_torch_checkpoint_loads_and_converts_with_torch(shipped, tmp_path, capsys):
    import torch

    from interpomdp.cli import main

    old = tmp_path / "old.pt"
    torch.save({"hyperparameters": shipped.net.hyperparameters(),
                "state_dict": {name: torch.from_numpy(a) for name, a in shipped.net.state.items()},
                "format": "interpomdp-relations-gatv2/3", "vocabulary": list(shipped.vocabulary),
                "c_of_table": torch.from_numpy(shipped.c_of_table),
                "c_room_table": torch.from_numpy(shipped.c_room_table), "summary": shipped.summary},
               old)
    h = house(1)
    expected = shipped.furniture_scores(h, ["Egg", "Pillow"])
    np.testing.assert_array_equal(LearnedRelationModel.load(old).furniture_scores(h, ["Egg", "Pillow"]),
                                  expected)
    assert main(["relations", "convert", str(old), "--out", str(tmp_path / "new.npz")]) == 0
    assert "new.npz" in capsys.readouterr().out
    converted = LearnedRelationModel.load(tmp_path / "new.npz")
    np.testing.assert_array_equal(converted.furniture_scores(h, ["Egg", "Pillow"]), expected)


def test_csg_tl_loads_a_checkpoint_once_per_process_and_again_when_it_changes(shipped, tmp_path):
    from interpomdp.agents.csg_tl import scene_graph_model

    path = shipped.save(tmp_path / "relations.npz")
    first = scene_graph_model("learned", str(path))
    assert scene_graph_model("learned", str(path)) is first  # the next episode's
    shipped.save(path)
    os.utime(path, ns=(1, 1))
    again = scene_graph_model("learned", str(path))
    assert again is not first and again.summary == first.summary


def test_unknown_types_are_clear_errors(shipped):
    with pytest.raises(ConfigError, match="unknown target type 'Hammock'"):
        shipped.furniture_scores(house(0), ["Hammock"])
