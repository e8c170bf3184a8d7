"""The procedural house generator: ProcTHOR schema, determinism, connectivity, observability."""

from __future__ import annotations

import json
import re
from collections import Counter

import numpy as np
import pytest

from interpomdp.errors import ConfigError
from interpomdp.world.assets import default_assets
from interpomdp.world.episode import observable_objects
from interpomdp.world.generator import (
    DEFAULT_SEED,
    GeneratorConfig,
    generate_house,
    generated_house,
)
from interpomdp.world.geometry import points_in_polygon
from interpomdp.world.grid import HouseGrid
from interpomdp.world.procthor import house_from_json, load_house

CAMERA_DEPTH_CELLS = 2.0 / 0.25
SMALL_TYPES = {t for table in default_assets().receptacles().values() for t in table} \
    | {"Television"}
WALL_ID = re.compile(r"^wall\|(\w+)\|(-?\d+\.\d\d)\|(-?\d+\.\d\d)\|(-?\d+\.\d\d)\|(-?\d+\.\d\d)$")


@pytest.fixture(scope="module")
def houses() -> dict[int, dict]:
    return {seed: generate_house(seed) for seed in range(20)}


@pytest.fixture(scope="module")
def loaded(houses) -> dict:
    return {seed: house_from_json(h, name=f"generated-{seed}") for seed, h in houses.items()}


def test_same_seed_gives_the_same_house_byte_for_byte():
    a = json.dumps(generate_house(123), sort_keys=True)
    b = json.dumps(generate_house(123), sort_keys=True)
    assert a == b
    assert a != json.dumps(generate_house(124), sort_keys=True)


@pytest.mark.slow
@pytest.mark.parametrize("first", range(0, 200, 25))  # in eight parts, for the parallel workers
def test_all_200_seeds_load_connected_with_every_object_observable(first):
    """Through the ProcTHOR loader and the occupancy grid, as any real house."""
    for seed in range(first, first + 25):
        house = house_from_json(generate_house(seed), name=f"generated-{seed}")
        grid = HouseGrid.from_house(house)
        reachable = grid.check_connected(grid.free & (grid.obstacle < 0))
        seen = observable_objects(grid, grid.obstacle, reachable, CAMERA_DEPTH_CELLS)
        hidden = [o.id for o, ok in zip(house.objects, seen, strict=True) if not ok]
        assert not hidden, f"seed {seed}: objects seen from nowhere: {hidden}"
        assert house.objects and house.furniture, f"seed {seed}: an empty house"


def test_default_config_gives_8_to_12_rooms_of_the_four_types(houses):
    counts = [len(h["rooms"]) for h in houses.values()]
    assert min(counts) >= 8 and max(counts) <= 12
    assert len(set(counts)) >= 3  # the count varies
    for h in houses.values():
        types = [r["roomType"] for r in h["rooms"]]
        assert set(types) <= {"Kitchen", "LivingRoom", "Bedroom", "Bathroom"}
        assert types.count("Kitchen") == 1
        assert types.count("Bedroom") >= 2 and types.count("Bathroom") >= 1


def test_room_count_is_configurable():
    for n in (1, 3, 5, 15):
        h = generate_house(5, GeneratorConfig(min_rooms=n, max_rooms=n))
        assert len(h["rooms"]) == n
        load = house_from_json(h)
        HouseGrid.from_house(load).check_connected()


def test_bad_config_and_seed_are_refused_with_a_clear_error():
    with pytest.raises(ConfigError, match="min_rooms"):
        generate_house(0, GeneratorConfig(min_rooms=9, max_rooms=8))
    with pytest.raises(ConfigError, match="misplaced_share"):
        generate_house(0, GeneratorConfig(misplaced_share=1.5))
    with pytest.raises(ConfigError, match="seed"):
        generate_house(-1)


def test_saved_json_reopens_with_the_loader(tmp_path):
    data = generate_house(DEFAULT_SEED)
    path = tmp_path / "house.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    reopened = load_house(path)
    direct = generated_house(DEFAULT_SEED)
    assert [r.id for r in reopened.rooms] == [r.id for r in direct.rooms]
    assert [o.id for o in reopened.objects] == [o.id for o in direct.objects]
    assert reopened.agent_start == direct.agent_start
    assert 8 <= len(direct.rooms) <= 12
    assert direct.name == f"generated-{DEFAULT_SEED}"


def test_walls_follow_procthor_ids_and_coincide_in_pairs(houses):
    for h in houses.values():
        room_ids = {r["id"] for r in h["rooms"]}
        by_id = {w["id"]: w for w in h["walls"]}
        assert len(by_id) == len(h["walls"]), "duplicate wall ids"
        for w in h["walls"]:
            m = WALL_ID.match(w["id"])
            assert m, w["id"]
            owner = m.group(1)
            assert w["roomId"] == ("exterior" if owner == "exterior" else f"room|{owner}")
            assert w["roomId"] in room_ids | {"exterior"}
            x0, z0, x1, z1 = map(float, m.groups()[1:])
            bottom = sorted((p["x"], p["z"]) for p in w["polygon"] if p["y"] == 0)
            assert np.allclose(bottom, [(x0, z0), (x1, z1)], atol=0.006)
        empty = [w for w in h["walls"] if w.get("empty")]
        for w in empty:  # an open wall is a pair of coincident empty walls of two rooms
            twins = [v for v in empty if v["id"].split("|", 2)[2] == w["id"].split("|", 2)[2]
                     and v["roomId"] != w["roomId"]]
            assert len(twins) == 1


def test_doors_use_doorway_assets_about_a_metre_wide_on_coincident_walls(houses):
    assets = default_assets()
    widths = []
    for h in houses.values():
        walls = {w["id"]: w for w in h["walls"]}
        for d in h["doors"]:
            assert assets[d["assetId"]].type == "Doorway"
            assert d["wall0"] in walls and d["wall1"] in walls
            assert d["wall0"].split("|", 2)[2] == d["wall1"].split("|", 2)[2]
            lo, hi = d["holePolygon"][0]["x"], d["holePolygon"][1]["x"]
            length = np.hypot(*np.subtract(*[(p["x"], p["z"]) for p in
                                            walls[d["wall0"]]["polygon"][:2]]))
            assert 0.0 < lo < hi < length
            widths.append(hi - lo)
    assert 0.9 <= min(widths) and max(widths) <= 1.2


def test_rooms_join_by_doors_and_by_open_walls(loaded):
    kinds = {"door": 0, "open": 0}
    for house in loaded.values():
        for c in house.connections:
            kinds[c.kind] += 1
    assert kinds["door"] > 0 and kinds["open"] > 0


def test_corridors_narrow_to_two_or_three_free_cells_somewhere(loaded):
    """The paper's narrow passages: corridors 1.25-1.5 m wide that furniture narrows further."""
    corridors, widths = 0, []
    for house in loaded.values():
        grid = HouseGrid.from_house(house)
        passable = grid.free & (grid.obstacle < 0)
        for i, room in enumerate(house.rooms):
            extent = room.polygon.max(0) - room.polygon.min(0)
            if extent.min() > 1.75:
                continue
            corridors += 1
            inside = passable & (grid.room == i)
            # free cells across the corridor at each step along it
            across = inside.sum(axis=0 if extent[0] > extent[1] else 1)
            widths.append(int(across[across > 0].min()))
    assert corridors >= 5
    assert min(widths) >= 1
    assert any(2 <= w <= 3 for w in widths), widths


def test_assets_are_real_and_furniture_is_kinematic_with_children_on_top(houses):
    assets = default_assets()
    for h in houses.values():
        for o in h["objects"]:
            asset = assets[o["assetId"]]  # raises on an unknown assetId
            if o["kinematic"]:
                assert assets.flag("onFloor", asset.type)
            for child in o.get("children", []):
                assert assets[child["assetId"]].type in SMALL_TYPES
                assert child["position"]["y"] > 0.05


def test_children_sit_on_their_receptacles_footprint(loaded):
    for house in list(loaded.values())[:5]:
        furniture = house.furniture_by_id()
        for o in house.objects:
            if o.parent is not None:
                corners = furniture[o.parent].corners()
                assert points_in_polygon(np.array([o.position]), corners)[0], o.id


def test_small_objects_stand_only_on_receptacles_whose_table_lists_them(houses, loaded):
    """As ProcTHOR: every object on a receptacle whose receptacles.json entry lists its type (a
    Television on its TV stand, a Faucet on its sink); a misplaced one is in a room type the
    annotations never give its type."""
    table = default_assets().receptacles()
    placement = default_assets().placement
    key = {"Kitchen": "inKitchens", "LivingRoom": "inLivingRooms", "Bedroom": "inBedrooms",
           "Bathroom": "inBathrooms"}
    total = misplaced = 0
    for seed, h in houses.items():
        house = loaded[seed]
        parent_type = {f.id: f.type for f in house.furniture}
        room_type = {r.id: r.type for r in house.rooms}
        odd = set(h["metadata"]["generator"]["misplaced"])
        for o in house.objects:
            if o.parent is None:
                continue
            total += 1
            listed = o.type in table.get(parent_type[o.parent], {}) \
                or (o.type, parent_type[o.parent]) == ("Television", "TVStand")
            assert listed, f"seed {seed}: {o.id} on {parent_type[o.parent]}, whose table lacks it"
            if o.id in odd:
                misplaced += 1
                assert not placement[key[room_type[o.room]]].get(o.type), \
                    f"{o.id} is listed as misplaced but its room type holds it"
    assert 0.05 <= misplaced / total <= 0.15


def test_faucets_stand_on_sinks_and_mugs_on_dining_tables_among_others(loaded):
    holders: dict[str, Counter] = {}
    for house in loaded.values():
        parent_type = {f.id: f.type for f in house.furniture}
        for o in house.objects:
            holders.setdefault(o.type, Counter())[parent_type.get(o.parent)] += 1
    assert set(holders["Faucet"]) == {"Sink"}
    assert not {"Toilet", "Bed", "Chair"} & set(holders.get("Pot", {}))
    assert "Sofa" not in holders.get("Microwave", {})
    assert holders["Mug"]["DiningTable"] >= 0.15 * sum(holders["Mug"].values())


def test_small_objects_keep_procthor_room_rules(houses, loaded):
    """A type the annotations never put in a room type is not sampled there, and a small object of
    a type that is not ``multiplePerRoom`` appears at most once per room, as in ProcTHOR."""
    placement = default_assets().placement
    key = {"Kitchen": "inKitchens", "LivingRoom": "inLivingRooms", "Bedroom": "inBedrooms",
           "Bathroom": "inBathrooms"}
    for seed, h in houses.items():
        house = loaded[seed]
        room_type = {r.id: r.type for r in house.rooms}
        odd = set(h["metadata"]["generator"]["misplaced"])
        per_room = {}
        for o in house.objects:
            if o.parent is None or o.type == "Television":
                continue
            per_room.setdefault(o.room, []).append(o.type)
            if o.id not in odd:
                assert (placement[key[room_type[o.room]]].get(o.type) or 0) > 0, o.id
        for room, types in per_room.items():
            for t, n in Counter(types).items():
                assert n == 1 or placement["multiplePerRoom"].get(t), f"{n} {t} in {room}"


def test_misplaced_share_is_configurable():
    h = generate_house(4, GeneratorConfig(misplaced_share=0.0))
    assert h["metadata"]["generator"]["misplaced"] == []
    h = generate_house(4, GeneratorConfig(misplaced_share=0.5))
    n_objects = sum(len(o.get("children", [])) for o in h["objects"])
    assert len(h["metadata"]["generator"]["misplaced"]) >= 0.3 * n_objects


def test_floor_clutter_becomes_obstacles_and_doors_stay_clear(loaded):
    obstacles = 0
    for seed in list(loaded)[:10]:
        house = loaded[seed]
        grid = HouseGrid.from_house(house)
        obstacles += len(house.obstacles)
        assert not np.any(grid.opening & ((grid.furniture >= 0) | (grid.obstacle >= 0)))
    assert obstacles >= 10


def test_every_room_type_gets_its_core_furniture(loaded):
    core = {"Kitchen": {"CounterTop", "Fridge"}, "Bedroom": {"Bed"},
            "Bathroom": {"Toilet"}, "LivingRoom": set()}
    missing = present = 0
    for house in loaded.values():
        for room in house.rooms:
            have = {f.type for f in house.furniture if f.room == room.id}
            missing += len(core[room.type] - have)
            present += len(core[room.type] & have)
    assert missing <= 0.05 * (missing + present)


def test_agent_starts_on_a_reachable_cell(loaded):
    for house in list(loaded.values())[:5]:
        grid = HouseGrid.from_house(house)
        reachable = grid.check_connected(grid.free & (grid.obstacle < 0))
        x, z, yaw = house.agent_start
        r, c = grid.geometry.to_cell(x, z)
        assert reachable[r, c]
        assert yaw % 90 == 0


@pytest.mark.slow
def test_houses_do_not_depend_on_the_interpreter_hash_seed():
    import hashlib
    import os
    import subprocess
    import sys

    code = ("import json, hashlib; from interpomdp.world.generator import generate_house; "
            "print(hashlib.sha256(json.dumps(generate_house(11), sort_keys=True).encode())"
            ".hexdigest())")
    digests = set()
    for hash_seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
        digests.add(out.stdout.strip())
    here = hashlib.sha256(json.dumps(generate_house(11), sort_keys=True).encode()).hexdigest()
    assert digests == {here}


def test_the_generator_plans_on_exactly_the_grid_the_loader_builds():
    """The guarantees rest on this: the generator's own raster is HouseGrid's, cell for cell."""
    from interpomdp.world.generator.catalogue import catalogue
    from interpomdp.world.generator.floor_plan import floor_plan
    from interpomdp.world.generator.furnish import Furnisher
    from interpomdp.world.generator.objects import place_objects
    from interpomdp.world.generator.writer import house_json

    tables = catalogue(default_assets())
    for seed in (0, 12, 57):
        rng = np.random.default_rng(seed)
        config = GeneratorConfig()
        furnisher = Furnisher(floor_plan(rng, config), tables, config, rng)
        furnisher.run()
        grid = HouseGrid.from_house(house_from_json(house_json(furnisher, place_objects(furnisher))))
        for layer in ("room", "wall", "opening", "furniture", "obstacle"):
            mine, theirs = getattr(furnisher, layer), getattr(grid, layer)
            assert mine.shape == theirs.shape, layer
            assert np.array_equal(mine, theirs), f"seed {seed}: {layer} layers differ"


def test_compare_finds_a_set_identical_to_itself_and_reports_the_split_half_noise(loaded):
    from interpomdp.world.compare import compare, tv_distance

    houses = list(loaded.values())[:6]
    result = compare(houses, houses)
    assert result["coverage"] == 1.0 and result["missing_types"] == []
    assert result["type_tv_distance"] == 0.0 and result["objects_per_house_ratio"] == 1.0
    assert result["real_split_half_tv"]["splits"] == 10  # the 3 + 3 splits of 6 houses
    assert result["real_split_half_tv"]["sampled"] is False
    assert 0.0 < result["real_split_half_tv"]["mean"] < 1.0
    assert result["placement_tv_distance"] == 0.0
    assert 0.0 < result["real_split_half_placement_tv"]["mean"] < 1.0
    assert result["house_area"]["ratio"] == 1.0
    for t in ("Kitchen", "Bedroom"):
        area = result["room_area"][t]
        assert area["ratio"] == 1.0 and area["real"] == area["generated"]
        assert area["real"]["q25"] <= area["real"]["median"] <= area["real"]["q75"]
    n_rooms = {len(h.rooms) for h in houses}
    assert set(result["house_area"]["by_rooms"]) == n_rooms
    assert tv_distance(Counter(a=1), Counter(b=1)) == 1.0
    with pytest.raises(ConfigError, match="at least 2"):
        compare(houses[:1], houses)


def test_split_halves_are_all_splits_when_few_and_a_seeded_sample_when_many():
    from math import comb

    from interpomdp.world.compare import placement_tv, split_halves

    assert len(split_halves(6)) == 10 and len(split_halves(5)) == comb(5, 2)
    halves = split_halves(40, max_splits=50, rng=np.random.default_rng(3))
    assert len(halves) == 50 == len(set(halves))
    assert all(len(h) == 20 and 0 in h for h in halves)  # each split once, named by its 0 half
    assert halves == split_halves(40, max_splits=50, rng=np.random.default_rng(3))
    assert halves != split_halves(40, max_splits=50, rng=np.random.default_rng(4))
    with pytest.raises(ConfigError, match="at least 2"):
        split_halves(1)
    # weighted by the reference side's counts, over the types both sides have
    real = {"Mug": Counter(DiningTable=3, Desk=1), "Faucet": Counter(Sink=1)}
    assert placement_tv(real, {"Mug": Counter(DiningTable=1), "Faucet": Counter(Sink=5)}) \
        == pytest.approx(0.25 * 4 / 5)


def test_compare_of_40_houses_samples_its_splits_quickly(loaded):
    import time

    from interpomdp.world.compare import compare

    houses = [loaded[i % len(loaded)] for i in range(40)]
    start = time.perf_counter()
    result = compare(houses, houses[:5], max_splits=20)
    assert time.perf_counter() - start < 30
    h = result["real_split_half_tv"]
    assert h["splits"] == 20 and h["sampled"] is True and h["of"] == 68923264410
    assert result["real_split_half_placement_tv"]["splits"] == 20


def test_house_compare_prints_a_table_and_json(capsys, tmp_path):
    from interpomdp.cli import main

    for seed in (1, 2, 3):
        (tmp_path / f"h{seed}.json").write_text(json.dumps(generate_house(100 + seed)))
    assert main(["house", "compare", "--generate", "3", "--houses", str(tmp_path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert {"coverage", "type_tv_distance", "real_split_half_tv", "receptacles",
            "objects_per_house_ratio_by_room_type", "room_area", "house_area",
            "placement_tv_distance", "real_split_half_placement_tv"} <= set(result)
    assert result["settings"]["splits"] == 200
    assert result["generated"]["rooms_per_house"] == result["real"]["rooms_per_house"]
    assert main(["house", "compare", "--generate", "3", "--houses", str(tmp_path),
                 "--rooms", "default"]) == 0
    out = capsys.readouterr().out
    assert "coverage" in out and "Bedroom objects per room" in out
    assert "placement TV distance" in out and "whole house" in out and "3 splits" in out
    assert main(["house", "compare", "--generate", "1", "--houses", str(tmp_path),
                 "--splits", "0"]) == 1
    assert "--splits must be at least 1" in capsys.readouterr().err
    assert main(["house", "compare", "--generate", "0", "--houses", str(tmp_path)]) == 1
    assert "--generate must be at least 1" in capsys.readouterr().err
    assert main(["house", "compare", "--generate", "1", "--houses", str(tmp_path),
                 "--rooms", "reel"]) == 1
    assert "did you mean 'real'?" in capsys.readouterr().err
