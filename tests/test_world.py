"""The world: ProcTHOR loading (real and corrupt houses), rasterising, connectivity, visibility."""

from __future__ import annotations

import copy
import json
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from house_fixtures import (
    HOUSES_DIR,
    TRAIN_1,
    asset_types,
    json_paths,
    real_house_params,
    requires_real_houses,
    two_room_house,
)
from interpomdp.errors import HouseError
from interpomdp.world.episode import observable_objects
from interpomdp.world.grid import HouseGrid
from interpomdp.world.procthor import house_from_json, load_house


@pytest.mark.parametrize("path", real_house_params())
def test_every_real_house_loads_rasterises_and_is_connected(path):
    raw = json.loads(path.read_text(encoding="utf-8"))
    house = load_house(path)
    assert [r.id for r in house.rooms] == [r["id"] for r in raw["rooms"]]
    assert {r.type for r in house.rooms} <= {"Kitchen", "LivingRoom", "Bedroom", "Bathroom"}
    grid = HouseGrid.from_house(house)
    reachable = grid.check_connected(grid.free & (grid.obstacle < 0))
    for i in range(len(house.rooms)):
        assert (reachable & (grid.room == i)).any()
    assert house.furniture and house.objects


@requires_real_houses
def test_train_1_has_the_rooms_and_objects_of_its_json():
    raw = json.loads(TRAIN_1.read_text(encoding="utf-8"))
    types = asset_types()
    house = load_house(TRAIN_1)
    assert len(house.rooms) == 10
    assert Counter(r.type for r in house.rooms) == {"Kitchen": 1, "LivingRoom": 3, "Bedroom": 3,
                                                   "Bathroom": 3}
    furniture = {f.id: f.type for f in house.furniture}
    for o in raw["objects"]:
        if o["id"] in furniture:
            assert furniture[o["id"]] == types[o["assetId"]]

    def children(o):
        for c in o.get("children") or []:
            yield c
            yield from children(c)

    parent_of = {o.id: o.parent for o in house.objects}
    for o in raw["objects"]:
        for c in children(o):
            assert parent_of[c["id"]] == (o["id"] if o["id"] in furniture else None)


@requires_real_houses
def test_small_objects_sit_on_their_receptacle_cells():
    house = load_house(TRAIN_1)
    grid = HouseGrid.from_house(house)
    index = {f.id: i for i, f in enumerate(house.furniture)}
    for o, (r, c) in zip(house.objects, grid.object_cells, strict=True):
        if o.parent is not None:
            assert grid.furniture[r, c] == index[o.parent], o.id


def test_the_grid_layers_of_a_known_house():
    grid = HouseGrid.from_house(house_from_json(two_room_house(), name="two-rooms"))
    assert grid.shape == (14, 34) and grid.geometry.cell == 0.25
    assert grid.wall[1, 5] and grid.wall[3, 17] and not grid.wall[6, 17]
    assert grid.opening[5:9, 17].all() and not grid.opening[4, 17]
    assert grid.room[5, 5] == 0 and grid.room[5, 25] == 1 and grid.room[0, 0] == -1
    assert (grid.furniture >= 0).sum() == 8  # two 0.55 m side tables, 2 x 2 cells each
    half = HouseGrid.from_house(grid.house, cell=0.5)
    assert half.shape == (8, 18)


def test_a_house_without_its_door_is_disconnected():
    data = two_room_house()
    data["doors"] = []
    grid = HouseGrid.from_house(house_from_json(data, name="doorless"))
    with pytest.raises(HouseError, match=r"doorless: disconnected house: room\(s\) room"):
        grid.check_connected()


def test_open_walls_connect_rooms_without_a_door():
    data = two_room_house()
    data["doors"] = []
    for w in data["walls"]:
        if w["id"] in ("wall|1|4.00|0.00|4.00|3.00", "wall|2|4.00|3.00|4.00|0.00"):
            w["empty"] = True
    house = house_from_json(data, name="open")
    assert [c.kind for c in house.connections] == ["open"]
    HouseGrid.from_house(house).check_connected()


def test_objects_are_seen_across_rooms_only_through_openings():
    grid = HouseGrid.from_house(house_from_json(two_room_house(), name="two-rooms"))
    reachable = grid.check_connected(grid.free & (grid.obstacle < 0))
    assert observable_objects(grid, grid.obstacle, reachable, 8.0).all()
    mug = [o.type for o in grid.house.objects].index("Mug")  # room 1, at (3, 13)
    room_2 = reachable & (grid.room == 1)
    assert observable_objects(grid, grid.obstacle, room_2, 8.0)[mug]  # through the door
    beside_the_wall = np.zeros_like(reachable)
    beside_the_wall[2:4, 18:21] = True  # 5-7 cells away, the wall in between
    assert not observable_objects(grid, grid.obstacle, beside_the_wall, 8.0)[mug]


# -- corrupt input: every failure is a HouseError naming where ------------------------------------

CASES = {
    "no rooms": (lambda d: d.update(rooms=[]), "the house has no rooms"),
    "rooms not a list": (lambda d: d.update(rooms={}), "house.rooms: expected list"),
    "walls missing": (lambda d: d.__delitem__("walls"), "missing field 'walls'"),
    "objects null": (lambda d: d.update(objects=None), "house.objects: expected list"),
    "room type a number": (lambda d: d["rooms"][0].update(roomType=3), "rooms[0].roomType"),
    "unknown room type": (lambda d: d["rooms"][1].update(roomType="Garage"), "'Garage'"),
    "two-vertex polygon": (lambda d: d["rooms"][0].update(floorPolygon=d["rooms"][0][
        "floorPolygon"][:2]), "rooms[0].floorPolygon: fewer than 3 vertices"),
    "coordinate a string": (lambda d: d["rooms"][0]["floorPolygon"][1].update(x="4"),
                            "rooms[0].floorPolygon[1].x: expected int/float"),
    "coordinate NaN": (lambda d: d["rooms"][0]["floorPolygon"][1].update(x=float("nan")),
                       "not a finite number"),
    "coordinate huge": (lambda d: d["rooms"][0]["floorPolygon"][1].update(z=1e12),
                        "rooms[0].floorPolygon[1]: point"),
    "integer overflow": (lambda d: d["objects"][0]["position"].update(x=10**400),
                         "objects[0].position.x: not a finite number"),
    "degenerate room": (lambda d: d["rooms"][0].update(floorPolygon=[
        {"x": 1.0, "z": p["z"]} for p in d["rooms"][0]["floorPolygon"]]), "degenerate room"),
    "wall quad collapsed": (lambda d: d["walls"][0].update(polygon=d["walls"][0]["polygon"][:1]),
                            "walls[0].polygon: not a vertical wall quad"),
    "wall of an unknown room": (lambda d: d["walls"][2].update(roomId="room|9"), "'room|9'"),
    "unknown assetId": (lambda d: d["objects"][0].update(assetId="NoSuchAsset_1"),
                        "objects[0]: unknown assetId 'NoSuchAsset_1'"),
    "unknown child assetId": (lambda d: d["objects"][1]["children"][0].update(assetId="Nope"),
                              "objects[1].children[0]: unknown assetId 'Nope'"),
    "position missing": (lambda d: d["objects"][2].__delitem__("position"),
                         "objects[2]: missing field 'position'"),
    "rotation a string": (lambda d: d["objects"][2].update(rotation="left"), "objects[2].rotation"),
    "yaw a list": (lambda d: d["objects"][0]["rotation"].update(y=[90]), "rotation.y"),
    "height a string": (lambda d: d["objects"][0]["position"].update(y="up"), "position.y"),
    "children a dict": (lambda d: d["objects"][0].update(children={"a": 1}),
                        "children: expected a list"),
    "door names a missing wall": (lambda d: d["doors"][0].update(wall0="wall|1|9|9|9|9"),
                                  "door 'door|1|2' names unknown wall 'wall|1|9|9|9|9'"),
    "door names a missing room": (lambda d: d["doors"][0].update(room1="room|7"), "'room|7'"),
    "door hole too long": (lambda d: d["doors"][0]["holePolygon"][1].update(x=9.0),
                           "does not fit wall"),
    "doors not a list": (lambda d: d.update(doors={}), "doors: expected a list"),
    "metadata a list": (lambda d: d.update(metadata=[1]), "metadata: expected an object"),
    "agent rotation a list": (lambda d: d["metadata"]["agent"].update(rotation=[1]),
                              "metadata.agent.rotation: expected an object"),
    "agent position missing": (lambda d: d["metadata"]["agent"].__delitem__("position"),
                               "metadata.agent: missing field 'position'"),
    "duplicate room id": (lambda d: d["rooms"][1].update(id="room|1"), "duplicate room id"),
    "duplicate object id": (lambda d: d["objects"][1].update(id="SideTable|1|0"),
                            "duplicate object id"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_corrupt_house_raises_a_house_error_naming_the_problem(case):
    corrupt, message = CASES[case]
    data = two_room_house()
    corrupt(data)
    with pytest.raises(HouseError) as info:
        HouseGrid.from_house(house_from_json(data, source="bad.json")).check_connected()
    assert str(info.value).startswith("bad.json: ") and message in str(info.value)


def test_a_house_that_is_not_an_object_is_refused():
    with pytest.raises(HouseError, match=r"bad\.json: top level: expected a house object"):
        house_from_json([two_room_house()], source="bad.json")


def test_a_house_too_large_to_rasterise_is_refused():
    data = two_room_house()
    for room in data["rooms"]:
        for p in room["floorPolygon"]:
            p["x"], p["z"] = p["x"] * 100, p["z"] * 200  # 800 m x 600 m
    with pytest.raises(HouseError, match="wider than any house"):
        house_from_json(data, name="huge")
    house = house_from_json(two_room_house(), name="huge")
    wide = replace(house, rooms=tuple(replace(r, polygon=r.polygon * [15, 40]) for r in house.rooms))
    with pytest.raises(HouseError, match="too large for a grid"):  # 120 m x 120 m at 5 cm
        HouseGrid.from_house(wide, cell=0.05)


FUZZ_VALUES = [None, "abc", -1, 0, 1e308, float("nan"), [], {}, [1, 2], {"x": 1}, True, 10**400,
               "", [{}]]


@pytest.mark.slow
@requires_real_houses
def test_random_corruptions_of_a_real_house_fail_only_with_house_errors():
    base = json.loads((HOUSES_DIR / "zgao_houses_20_house_1.json").read_text(encoding="utf-8"))
    paths = list(json_paths(base))
    rng = np.random.default_rng(2)
    for _ in range(80):
        data = copy.deepcopy(base)
        path = paths[rng.integers(len(paths))]
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        if rng.random() < 0.3:
            del parent[path[-1]]
        else:
            parent[path[-1]] = copy.deepcopy(FUZZ_VALUES[rng.integers(len(FUZZ_VALUES))])
        try:
            grid = HouseGrid.from_house(house_from_json(data, source="fuzz.json"))
            reachable = grid.check_connected()
            observable_objects(grid, grid.obstacle, reachable, 8.0)
        except HouseError as exc:
            assert str(exc).startswith(("fuzz.json: ", "house: ")), (path, str(exc))


def test_the_compiled_rays_follow_the_array_rule_of_visibility():
    """The fan and the line-of-sight test walk each ray in compiled code; on random grids of walls,
    furniture and free cells they see exactly what :func:`visible_along` says on the same rays."""
    from interpomdp.world.grid import FREE, HARD
    from interpomdp.world.visibility import STEP, FanSensor, sees, visible_along

    rng = np.random.default_rng(0)
    fan = FanSensor.make(90.0, 8.0)
    for _ in range(40):
        codes = rng.choice([FREE, FREE, FREE, HARD, 0, 1], size=(24, 30)).astype(np.int32)
        row, col, h = int(rng.integers(24)), int(rng.integers(30)), int(rng.integers(8))
        off = fan.offsets[h]
        r, c = off[..., 0] + row, off[..., 1] + col
        inside = (r >= 0) & (r < 24) & (c >= 0) & (c < 30) & fan.within[h]
        rc, cc = np.where(inside, r, 0), np.where(inside, c, 0)
        seen = visible_along(np.where(inside, codes[rc, cc], HARD)) & inside
        expected = np.unique(np.append(rc[seen] * 30 + cc[seen], row * 30 + col))
        assert np.array_equal(fan.visible_cells(codes, row, col, h), expected)
        # line of sight from every cell within range to one target cell
        tr, tc = int(rng.integers(24)), int(rng.integers(30))
        viewers = np.argwhere(np.ones(codes.shape, bool))
        ok = np.hypot(viewers[:, 0] - tr, viewers[:, 1] - tc) <= 6.0
        s = np.linspace(0, 1, int(np.ceil(6.0 / STEP)) + 2)[1:]
        v = viewers[ok].astype(float)
        pr = np.floor(0.5 + v[:, :1] + (tr - v[:, :1]) * s)
        pc = np.floor(0.5 + v[:, 1:] + (tc - v[:, 1:]) * s)
        ray = codes[pr.astype(int), pc.astype(int)]
        ray = np.where((pr == v[:, :1]) & (pc == v[:, 1:]), FREE, ray)
        want = np.zeros(len(viewers), bool)
        want[ok] = visible_along(ray)[:, -1]
        assert np.array_equal(sees(codes, viewers, (tr, tc), 6.0), want)
