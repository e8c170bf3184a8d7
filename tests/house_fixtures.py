"""Houses for the world, simulator, Gymnasium and CLI tests.

The real ProcTHOR houses live in ``../shared/procthor/houses/`` beside the repository (CI clones
the repository with ``../shared`` next to it); tests that need them skip with a message when absent.
``two_room_house()`` is a small synthetic ProcTHOR house whose geometry the tests know exactly.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HOUSES_DIR = REPO.parent / "shared" / "procthor" / "houses"
TRAIN_1 = HOUSES_DIR / "procthor10k_train_1.json"
ASSET_DATABASE = REPO / "src" / "interpomdp" / "data" / "procthor" / "asset-database.json"

requires_real_houses = pytest.mark.skipif(
    not TRAIN_1.is_file(), reason=f"real ProcTHOR houses not found in {HOUSES_DIR}")


def real_house_paths() -> list[Path]:
    return sorted(HOUSES_DIR.glob("*.json")) if HOUSES_DIR.is_dir() else []


def real_house_params():
    """pytest parameters, one per real house (one skipped placeholder when there are none)."""
    paths = real_house_paths()
    if not paths:
        return [pytest.param(None, marks=pytest.mark.skip(
            reason=f"real ProcTHOR houses not found in {HOUSES_DIR}"))]
    return [pytest.param(p, id=p.stem) for p in paths]


def asset_types() -> dict[str, str]:
    """assetId -> objectType, read straight from the vendored asset database."""
    raw = json.loads(ASSET_DATABASE.read_text(encoding="utf-8"))
    return {a["assetId"]: t for t, assets in raw.items() for a in assets}


def _wall(room: str, x0: float, z0: float, x1: float, z1: float) -> dict:
    corners = [(x0, 0.0, z0), (x1, 0.0, z1), (x0, 2.5, z0), (x1, 2.5, z1)]
    return {"id": f"wall|{room}|{x0:.2f}|{z0:.2f}|{x1:.2f}|{z1:.2f}", "roomId": f"room|{room}",
            "polygon": [{"x": x, "y": y, "z": z} for x, y, z in corners]}


def _rectangle(x0: float, z0: float, x1: float, z1: float) -> list[dict]:
    return [{"x": x, "y": 0.0, "z": z} for x, z in ((x0, z0), (x0, z1), (x1, z1), (x1, z0))]


def _table(oid: str, x: float, z: float, children: list[dict]) -> dict:
    return {"id": oid, "assetId": "RoboTHOR_side_table_fornbro", "kinematic": True,
            "position": {"x": x, "y": 0.26, "z": z}, "rotation": {"x": 0, "y": 0, "z": 0},
            "children": children}


def _small(oid: str, asset: str, x: float, z: float) -> dict:
    return {"id": oid, "assetId": asset, "position": {"x": x, "y": 0.6, "z": z},
            "rotation": {"x": 0, "y": 0, "z": 0}}


def two_room_house() -> dict:
    """Two 4 m x 3 m rooms side by side (x 0-4 and 4-8, z 0-3) joined by a 1 m door at x = 4,
    z 1-2. Room 1 has a side table at (3.0, 0.6) holding a Mug; room 2 one at (7.0, 1.5) holding
    an Apple, and a Book lies on room 2's floor at (5.0, 0.6)."""
    walls = []
    for room, (x0, x1) in (("1", (0.0, 4.0)), ("2", (4.0, 8.0))):
        walls += [_wall(room, x0, 0.0, x1, 0.0), _wall(room, x1, 0.0, x1, 3.0),
                  _wall(room, x1, 3.0, x0, 3.0), _wall(room, x0, 3.0, x0, 0.0)]
    door = {"id": "door|1|2", "assetId": "Doorway_6", "room0": "room|1", "room1": "room|2",
            "wall0": "wall|1|4.00|0.00|4.00|3.00", "wall1": "wall|2|4.00|3.00|4.00|0.00",
            "holePolygon": [{"x": 1.0, "y": 0.0, "z": 0}, {"x": 2.0, "y": 2.1, "z": 0}]}
    objects = [
        _table("SideTable|1|0", 3.0, 0.6, [_small("Mug|1|0|0", "Mug_1", 3.0, 0.6)]),
        _table("SideTable|2|0", 7.0, 1.5, [_small("Apple|2|0|0", "Apple_1", 7.0, 1.5)]),
        {**_small("Book|2|1", "Book_1", 5.0, 0.6), "kinematic": False},
    ]
    return {
        "rooms": [{"id": "room|1", "roomType": "Kitchen", "floorPolygon": _rectangle(0, 0, 4, 3)},
                  {"id": "room|2", "roomType": "LivingRoom",
                   "floorPolygon": _rectangle(4, 0, 8, 3)}],
        "walls": walls,
        "doors": [door],
        "objects": objects,
        "windows": [],
        "metadata": {"agent": {"position": {"x": 1.0, "y": 0.9, "z": 1.5},
                               "rotation": {"x": 0, "y": 90, "z": 0}}},
    }


def hand_episode(grid, start, targets=("Apple",), clutter=()):
    """An episode set by hand: the house's own floor obstacles plus one-cell ``clutter`` cells."""
    from interpomdp.world.episode import Episode
    from interpomdp.world.house import Item

    obstacle = grid.obstacle.copy()
    obstacles = list(grid.house.obstacles)
    for r, c in clutter:
        obstacle[r, c] = len(obstacles)
        obstacles.append(Item(f"Clutter|{len(obstacles)}", "Box", "", None,
                              grid.geometry.to_world(r, c), (grid.geometry.cell,) * 2))
    objects = grid.house.objects
    target_objects = tuple(tuple(i for i, o in enumerate(objects) if o.type == t) for t in targets)
    return Episode(grid, tuple(obstacles), obstacle, tuple(targets), target_objects, tuple(start))


def json_paths(x, prefix=()):
    """Every key path into parsed JSON ``x`` (for mutating one field of a house)."""
    if prefix:
        yield prefix
    items = x.items() if isinstance(x, dict) else enumerate(x) if isinstance(x, list) else ()
    for k, v in items:
        yield from json_paths(v, (*prefix, k))
