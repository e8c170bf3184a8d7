"""``interpomdp house info / validate / render`` on real, generated and corrupt houses."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter

import pytest

from house_fixtures import (
    TRAIN_1,
    asset_types,
    real_house_params,
    requires_real_houses,
    two_room_house,
)
from interpomdp.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["house", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def info_json(capsys, *argv) -> dict:
    code, out, err = run(capsys, "info", "--json", *argv)
    assert code == 0, err
    return json.loads(out)


def write(tmp_path, name: str, content) -> str:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content if isinstance(content, str) else json.dumps(content),
                        encoding="utf-8")
    return str(path)


# -- real houses -----------------------------------------------------------------------------------


@requires_real_houses
def test_info_reports_the_ten_rooms_of_train_1(capsys):
    info = info_json(capsys, TRAIN_1)
    assert info["num_rooms"] == 10 and len(info["rooms"]) == 10
    assert {"rooms", "connections", "furniture", "objects_on", "obstacles", "grid"} <= set(info)
    assert Counter(r["type"] for r in info["rooms"]) == {"Kitchen": 1, "LivingRoom": 3,
                                                        "Bedroom": 3, "Bathroom": 3}
    assert info["grid"]["rows"] == 73 and info["grid"]["cols"] == 66
    assert info["grid"]["cell_m"] == 0.25
    kinds = Counter(c["kind"] for c in info["connections"])
    assert kinds == {"door": 7, "open": 2}


@requires_real_houses
def test_info_lists_the_object_types_on_each_receptacle_as_in_the_json(capsys):
    raw = json.loads(TRAIN_1.read_text(encoding="utf-8"))
    types = asset_types()
    info = info_json(capsys, TRAIN_1)
    furniture = {f["id"] for f in info["furniture"]}
    raw_ids = {o["id"] for o in raw["objects"]}

    def children(o):
        for c in o.get("children") or []:
            yield c
            yield from children(c)

    on_json = {o["id"]: Counter(types[c["assetId"]] for c in children(o))
               for o in raw["objects"] if o["id"] in furniture}
    assert set(info["objects_on"]) == furniture == set(on_json)
    # Beside its JSON children a receptacle may also hold a kinematic object standing on it
    # (a television on its stand): a top-level object, never one of another receptacle's children.
    standing = Counter(types[o["assetId"]] for o in raw["objects"]
                       if o.get("kinematic") and o["id"] not in furniture)
    extra_total = Counter()
    for fid, listed in info["objects_on"].items():
        listed = Counter(listed)
        assert listed & on_json[fid] == on_json[fid], fid  # every JSON child is listed
        extra = listed - on_json[fid]
        assert extra <= standing, (fid, extra)
        extra_total += extra
    assert extra_total <= standing
    assert raw_ids >= furniture and sum(on_json.values(), Counter()).total() > 100
    listed_total = sum(map(len, info["objects_on"].values())) + len(info["objects_on_floor"])
    assert listed_total == info["num_objects"]


@pytest.mark.parametrize("path", real_house_params())
def test_every_real_house_validates_and_reports_its_room_count(capsys, path):
    code, out, err = run(capsys, "validate", path)
    assert code == 0 and err == ""
    assert out.startswith(f"{path}: ok (") and out.count("\n") == 1
    raw = json.loads(path.read_text(encoding="utf-8"))
    assert info_json(capsys, path)["num_rooms"] == len(raw["rooms"])


@requires_real_houses
def test_info_prints_a_readable_summary(capsys):
    code, out, _ = run(capsys, "info", TRAIN_1)
    assert code == 0
    lines = out.splitlines()
    assert lines[0] == (f"{TRAIN_1}: 10 rooms (3 Bathroom, 3 Bedroom, 1 Kitchen, "
                        "3 LivingRoom)")
    assert any("CounterTop|2|0" in line and "Kettle" in line for line in lines)
    assert "connections (9):" in lines


@requires_real_houses
def test_strict_validation_fails_on_objects_no_reachable_cell_sees(capsys):
    code, out, _ = run(capsys, "validate", TRAIN_1)
    assert code == 0 and "not observable: AlarmClock|surface|6|63" in out
    code, _, err = run(capsys, "validate", "--strict", TRAIN_1)
    assert code == 1 and err.startswith(f"{TRAIN_1}: 2 object(s) cannot be seen")


# -- corrupt houses --------------------------------------------------------------------------------


def _doorless():
    d = two_room_house()
    d["doors"] = []
    return d


def _mutated(change):
    d = two_room_house()
    change(d)
    return d


CORRUPT = {
    "truncated": lambda: json.dumps(two_room_house())[:700],
    "empty file": lambda: "",
    "not text": lambda: b"\x89PNG\r\n\x1a\n\x00\xff\xfe",
    "a list": lambda: [two_room_house()],
    "rooms empty": lambda: _mutated(lambda d: d.update(rooms=[])),
    "walls wrong type": lambda: _mutated(lambda d: d.update(walls="none")),
    "room field missing": lambda: _mutated(lambda d: d["rooms"][1].__delitem__("roomType")),
    "bad polygon": lambda: _mutated(lambda d: d["rooms"][0].update(floorPolygon=[{"x": 0}])),
    "unknown assetId": lambda: _mutated(lambda d: d["objects"][0].update(assetId="Nope_1")),
    "door names a missing wall": lambda: _mutated(lambda d: d["doors"][0].update(wall0="w|9")),
    "disconnected": _doorless,
    "no small objects": lambda: _mutated(lambda d: d.update(objects=[])),
}
MESSAGES = {
    "truncated": "not valid JSON", "empty file": "not valid JSON", "not text": "not a text",
    "a list": "expected a house object", "rooms empty": "the house has no rooms",
    "walls wrong type": "house.walls: expected list", "room field missing": "'roomType'",
    "bad polygon": "rooms[0].floorPolygon[0]: missing field 'z'",
    "unknown assetId": "unknown assetId 'Nope_1'", "door names a missing wall": "'w|9'",
    "disconnected": "disconnected house: room(s) room|",
    "no small objects": "no small objects",
}


@pytest.mark.parametrize("case", list(CORRUPT))
def test_validate_names_the_file_and_the_problem_on_one_line(capsys, tmp_path, case):
    path = write(tmp_path, "bad house.json", CORRUPT[case]())
    code, out, err = run(capsys, "validate", path)
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"{path}: ")
    assert MESSAGES[case] in err and "Traceback" not in err


@pytest.mark.parametrize("case", [c for c in CORRUPT if c != "no small objects"])
def test_info_refuses_a_corrupt_house_on_one_line(capsys, tmp_path, case):
    path = write(tmp_path, "bad.json", CORRUPT[case]())
    code, out, err = run(capsys, "info", "--json", path)
    assert code == 1 and out == ""
    assert err == f"interpomdp: error: {path}: {err.split(f'{path}: ', 1)[1]}"
    assert err.count("\n") == 1 and MESSAGES[case] in err


def test_a_missing_file_is_named(capsys, tmp_path):
    code, _, err = run(capsys, "info", tmp_path / "nowhere.json")
    assert code == 1 and f"{tmp_path / 'nowhere.json'}: cannot read house file" in err


def test_validate_checks_every_file_and_fails_if_any_is_bad(capsys, tmp_path):
    good = write(tmp_path, "good.json", two_room_house())
    bad = write(tmp_path, "bad.json", _doorless())
    code, out, err = run(capsys, "validate", good, bad)
    assert code == 1
    assert out.startswith(f"{good}: ok (2 rooms") and err.startswith(f"{bad}: disconnected")


def test_obstacles_that_cut_a_room_off_are_reported(capsys, tmp_path):
    d = two_room_house()
    d["objects"].append({"id": "Box|1|9", "assetId": "Box_1", "kinematic": False,
                         "position": {"x": 4.0, "y": 0.2, "z": 1.5}, "rotation": {"y": 90},
                         "children": []})  # a 0.5 m box turned across the 1 m door ...
    d["objects"].append({"id": "Box|1|10", "assetId": "Box_1", "kinematic": False,
                         "position": {"x": 4.0, "y": 0.2, "z": 1.1}, "rotation": {"y": 90}})
    d["objects"].append({"id": "Box|1|11", "assetId": "Box_1", "kinematic": False,
                         "position": {"x": 4.0, "y": 0.2, "z": 1.9}, "rotation": {"y": 90}})
    path = write(tmp_path, "blocked.json", d)
    code, _, err = run(capsys, "validate", path)
    assert code == 1 and "with its floor objects in place: disconnected house" in err


def test_the_command_line_prints_no_traceback(tmp_path):
    path = write(tmp_path, "cut.json", json.dumps(two_room_house())[:300])
    proc = subprocess.run([sys.executable, "-m", "interpomdp.cli", "house", "validate", path],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(f"{path}: not valid JSON")


# -- generated houses and render -------------------------------------------------------------------


def test_info_and_validate_a_generated_house(capsys):
    info = info_json(capsys, "--generate", 3)
    assert info["house"] == "generated house 3" and 8 <= info["num_rooms"] <= 12
    assert info["num_rooms"] == len(info["rooms"])
    code, out, _ = run(capsys, "validate", "--strict", "--generate", 3, 4)
    assert code == 0 and out.count(": ok (") == 2


def test_render_writes_a_png(capsys, tmp_path):
    out_file = tmp_path / "pictures" / "house.png"
    house = write(tmp_path, "two.json", two_room_house())
    code, out, _ = run(capsys, "render", house, "--out", out_file)
    assert code == 0 and out.strip() == str(out_file)
    assert out_file.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_render_of_a_corrupt_house_fails_on_one_line(capsys, tmp_path):
    bad = write(tmp_path, "bad.json", _doorless())
    code, _, err = run(capsys, "render", bad, "--out", tmp_path / "x.png")
    assert code == 1 and err.count("\n") == 1 and "disconnected" in err
    assert not (tmp_path / "x.png").exists()
