"""Hostile house files: the loader refuses each with a :class:`HouseError` naming the problem, in
bounded time, and ``house validate`` says so in one line."""

from __future__ import annotations

import copy
import json
import time

import pytest

from house_fixtures import TRAIN_1, two_room_house
from interpomdp.cli import main
from interpomdp.errors import HouseError
from interpomdp.world.grid import HouseGrid
from interpomdp.world.procthor import house_from_json, load_house

needs_train_1 = pytest.mark.skipif(not TRAIN_1.exists(), reason=f"{TRAIN_1} not found")


def refused(tmp_path, data_or_text, match: str, capsys=None, seconds: float = 5.0):
    path = tmp_path / "hostile.json"
    path.write_text(data_or_text if isinstance(data_or_text, str) else json.dumps(data_or_text))
    t0 = time.monotonic()
    with pytest.raises(HouseError, match=match):
        HouseGrid.from_house(load_house(path))
    assert main(["house", "validate", str(path)]) == 1
    assert time.monotonic() - t0 < seconds
    if capsys is not None:
        out = capsys.readouterr()
        assert match.split("(")[0].strip() in out.out + out.err and "Traceback" not in out.err


@needs_train_1
def test_a_far_floor_vertex_is_refused_at_once(tmp_path, capsys):
    data = json.loads(TRAIN_1.read_text())
    data["rooms"][0]["floorPolygon"][1]["x"] = 999.9  # under MAX_COORD: once a 1.5 GB hang
    refused(tmp_path, data, "self-intersecting outline", capsys)
    data = json.loads(TRAIN_1.read_text())
    for p in data["rooms"][0]["floorPolygon"]:  # the whole room far away: a simple outline
        p["x"] += 900.0
    refused(tmp_path, data, "wider than any house", capsys)


@needs_train_1
@pytest.mark.parametrize("which, away", [("furniture", 30.0), ("furniture", 900.0), ("child", 30.0),
                                         ("child", 900.0)])
def test_an_object_outside_every_room_is_refused_at_once(tmp_path, capsys, which, away):
    data = json.loads(TRAIN_1.read_text())
    furniture = next(o for o in data["objects"] if o.get("kinematic") and o.get("children"))
    moved = furniture if which == "furniture" else furniture["children"][0]
    x = max(p["x"] for r in data["rooms"] for p in r["floorPolygon"]) + away
    moved["position"].update(x=x)
    refused(tmp_path, data, f"object '{moved['id']}' at .* lies {away:.1f} m outside every room",
            seconds=3.0)


def test_a_duplicate_wall_id_is_refused(tmp_path, capsys):
    data = two_room_house()
    data["walls"][1]["id"] = data["walls"][0]["id"]
    refused(tmp_path, data, "duplicate wall id", capsys)


def test_an_agent_start_outside_the_house_is_warned_about_once(tmp_path, caplog):
    import logging

    data = two_room_house()
    data["metadata"]["agent"]["position"].update(x=40.0, z=1.5)
    path = tmp_path / "far-start.json"
    path.write_text(json.dumps(data))
    with caplog.at_level(logging.WARNING, logger="interpomdp"):
        house = load_house(path)
    assert house.agent_start is None
    assert caplog.text.count("lies outside every room") == 1 and "metadata.agent.position" in caplog.text


def test_deeply_nested_json_is_refused(tmp_path, capsys):
    refused(tmp_path, "[" * 100_000 + "]" * 100_000, "nested too deeply", capsys)


def test_deeply_nested_children_are_refused(tmp_path):
    data = two_room_house()
    obj = data["objects"][0]
    for _ in range(400):
        child = copy.deepcopy(data["objects"][0]["children"][0])
        child["children"] = [obj["children"][0]] if obj.get("children") else []
        obj = {**child, "children": [child]}
    data["objects"][0]["children"] = [obj]
    refused(tmp_path, data, "nested deeper than 32 levels")


def test_a_number_of_thousands_of_digits_is_refused(tmp_path, capsys):
    text = json.dumps(two_room_house()).replace('"x": 0.0', '"x": ' + "9" * 5000, 1)
    assert "9" * 5000 in text
    refused(tmp_path, text, "not a usable JSON file", capsys)
    data = two_room_house()
    data["rooms"][0]["floorPolygon"][0]["x"] = 10 ** 5000  # built in Python: no digit limit
    with pytest.raises(HouseError, match="not a finite number"):
        house_from_json(data)


@needs_train_1
def test_a_self_intersecting_room_is_refused(tmp_path, capsys):
    data = json.loads(TRAIN_1.read_text())
    kitchen = next(r for r in data["rooms"] if r["roomType"] == "Kitchen")
    poly = kitchen["floorPolygon"]
    poly[0], poly[1] = poly[1], poly[0]  # once read as 3 m^2 instead of 34 m^2, "ok"
    refused(tmp_path, data, "self-intersecting outline", capsys)


@needs_train_1
def test_a_door_to_a_room_it_does_not_touch_is_refused(tmp_path, capsys):
    data = json.loads(TRAIN_1.read_text())
    house = load_house(TRAIN_1)
    graph = house.room_graph()
    door = next(d for d in data["doors"] if d["room0"] != d["room1"]
                and not d["wall1"].startswith("wall|exterior"))
    far = next(r.id for r in house.rooms if r.id not in graph[door["room1"]]
               and r.id != door["room1"])
    door["room0"] = far
    refused(tmp_path, data, "does not touch room", capsys)


def test_too_many_objects_are_refused(tmp_path):
    data = two_room_house()
    per_copy = len(data["objects"]) + sum(len(o.get("children", [])) for o in data["objects"])
    data["objects"] = data["objects"] * (10_000 // per_copy + 1)
    refused(tmp_path, data, "more than 10000")


def test_a_wall_polygon_of_many_points_is_refused(tmp_path):
    data = two_room_house()
    data["walls"][0]["polygon"] = data["walls"][0]["polygon"] * 2000  # once a quadratic loop
    refused(tmp_path, data, "not a vertical wall quad")
