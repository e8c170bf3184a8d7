"""The furnished house written in ProcTHOR's house JSON schema: rooms, walls, doors, objects, agent."""

from __future__ import annotations

from typing import Any

import numpy as np

from interpomdp.world.generator.config import UNIT
from interpomdp.world.generator.floor_plan import DOOR_CELLS, Segment
from interpomdp.world.generator.furnish import Furnisher

WALL_HEIGHT = 2.6


def house_json(f: Furnisher, misplaced: list[str]) -> dict:
    """The furnished house in ProcTHOR's house JSON schema."""
    plan = f.plan
    rid = [f"room|{i + 2}" for i in range(len(plan.types))]
    rooms = [{
        "id": rid[i],
        "roomType": t,
        "floorPolygon": [{"x": _m(s.start[0]), "y": 0, "z": _m(s.start[1])}
                         for s in plan.segments[i]],
        "children": [],
        "ceilings": [],
    } for i, t in enumerate(plan.types)]
    empty = {seg.key() for _a, _b, kind, seg, _ in plan.connections if kind == "open"}
    walls = []
    for i, segs in enumerate(plan.segments):
        for s in segs:
            walls.append(_wall(_wall_id(str(i + 2), s), rid[i], s.start, s.end,
                               s.key() in empty))
            if s.neighbour == -1:
                walls.append(_wall(_wall_id("exterior", s), "exterior", s.end, s.start, False))
    doors = []
    for a, b, kind, seg, cell in plan.connections:
        if kind != "door":
            continue
        doors.append(_door(f, f"door|{a + 2}|{b + 2}", rid[a], rid[b], seg,
                                _wall_id(str(b + 2), seg), cell))
    if plan.exterior_door is not None:
        seg, cell = plan.exterior_door
        doors.append(_door(f, f"door|1|{seg.room + 2}", rid[seg.room], rid[seg.room], seg,
                                _wall_id("exterior", seg), cell))
    objects = []
    counters = [0] * len(plan.types)
    for part in f.parts + f.clutter:
        number = counters[part.room]
        counters[part.room] += 1
        obj = {
            "assetId": part.asset.asset_id,
            "id": f"{part.asset.type}|{part.room + 2}|{number}",
            "kinematic": part.kinematic,
            "position": xyz(part.center[0], part.asset.size[1] / 2, part.center[1]),
            "rotation": xyz(0, part.yaw, 0),
        }
        if part.children:
            obj["children"] = part.children
        objects.append(obj)
    return {
        "doors": doors,
        "metadata": {
            "agent": _agent(f),
            "roomSpecId": f"generated-{len(plan.types)}-room",
            "schema": "1.0.0",
            "generator": {"misplaced": misplaced},
        },
        "objects": objects,
        "proceduralParameters": {"ceilingMaterial": {"name": "PureWhite"},
                                 "floorColliderThickness": 1.0, "lights": []},
        "rooms": rooms,
        "walls": walls,
        "windows": [],
    }

def _door(f: Furnisher, did: str, room0: str, room1: str, seg: Segment, wall1: str,
          cell: int) -> dict:
    asset = f.cat.doorways[int(f.rng.integers(len(f.cat.doorways)))]
    width = asset.size[0]
    axis = 0 if seg.horizontal else 1
    forward = seg.end[axis] > seg.start[axis]
    first = cell if forward else seg.length - cell - DOOR_CELLS  # from wall0's first vertex
    lo = first * UNIT - (width - DOOR_CELLS * UNIT) / 2
    return {
        "assetId": asset.asset_id,
        "id": did,
        "openable": True,
        "openness": 1,
        "room0": room0,
        "room1": room1,
        "wall0": _wall_id(room0.split("|")[1], seg),
        "wall1": wall1,
        "holePolygon": [{"x": round(lo, 4), "y": 0, "z": 0},
                        {"x": round(lo + width, 4), "y": round(asset.size[1], 4), "z": 0}],
        "assetPosition": {"x": round(lo + width / 2, 4), "y": round(asset.size[1] / 2, 4),
                          "z": 0},
    }

def _agent(f: Furnisher) -> dict:
    """Start in the hub room: the free cell nearest its middle, away from doors."""
    hub = f.plan.corridor if f.plan.corridor is not None else int(
        np.argmax(np.bincount(f.plan.labels[f.plan.labels >= 0].ravel())))
    cells = np.argwhere((f.room == hub) & f.floor() & ~f.reserved)
    if not len(cells):
        cells = np.argwhere(f.floor())
    middle = np.argwhere(f.room == hub).mean(0)
    r, c = cells[int(np.argmin(np.hypot(*(cells - middle).T)))]
    x, z = f.geo.to_world(r, c)
    return {"horizon": 30, "position": xyz(x, 0.95, z),
            "rotation": xyz(0, 90.0 * int(f.rng.integers(4)), 0), "standing": True}


def _m(units: float) -> float:
    return round(units * UNIT, 4)


def xyz(x: float, y: float, z: float) -> dict:
    return {"x": round(float(x), 4), "y": round(float(y), 4), "z": round(float(z), 4)}


def _wall_id(owner: str, seg: Segment) -> str:
    (x0, z0), (x1, z1) = seg.key()
    return f"wall|{owner}|{x0 * UNIT:.2f}|{z0 * UNIT:.2f}|{x1 * UNIT:.2f}|{z1 * UNIT:.2f}"


def _wall(wid: str, room: str, start, end, empty: bool) -> dict:
    (x0, z0), (x1, z1) = start, end
    wall: dict[str, Any] = {
        "id": wid,
        "roomId": room,
        "polygon": [{"x": _m(x0), "y": 0, "z": _m(z0)}, {"x": _m(x1), "y": 0, "z": _m(z1)},
                    {"x": _m(x0), "y": WALL_HEIGHT, "z": _m(z0)},
                    {"x": _m(x1), "y": WALL_HEIGHT, "z": _m(z1)}],
        "material": {"name": "PureWhite"},
    }
    if empty:
        wall["empty"] = True
    return wall
