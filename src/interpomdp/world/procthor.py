"""Load ProcTHOR house JSON (real ProcTHOR-10k houses, third-party forks, or our generator's output).

The schema is described in ``interpomdp/data/procthor/README.md``. Every problem with a file is raised as
:class:`~interpomdp.errors.HouseError` naming the file, the field and the value.

What becomes what:

- ``rooms[]`` -> :class:`Room` (type and floor polygon).
- ``walls[]`` that are not ``empty`` -> :class:`Wall`; a pair of coincident empty walls of two rooms and
  every interior door -> :class:`Connection`. Exterior doors lead outside and connect nothing.
- Top-level ``kinematic`` objects standing on the floor -> furniture (:class:`Item`): the search
  locations and static occupancy the robot knows. Wall-mounted kinematic objects (paintings, ...) are
  dropped: they neither block the floor nor hold objects. Kinematic objects standing on other furniture
  (a television on its stand) are small objects on that furniture.
- Top-level non-kinematic objects -> floor obstacles (unknown to the robot); those that can be picked up
  are also small objects lying on the floor.
- ``children`` (recursively) -> :class:`SmallObject` with the top-level receptacle as parent.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from interpomdp.errors import HouseError, shown
from interpomdp.world.assets import AssetDatabase, default_assets
from interpomdp.world.geometry import close, distance_to_polygon, points_in_polygon, self_crossing
from interpomdp.world.house import Connection, House, Item, Room, SmallObject, Wall

log = logging.getLogger(__name__)

ROOM_TYPES = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")
ELEVATED = 0.25  # metres: a kinematic object whose bottom is higher stands on other furniture
MAX_COORD = 1000.0  # metres: no house is larger; beyond it a coordinate is corrupt
MAX_SPAN = 150.0  # metres: the rooms of a house fit in a square this wide (ProcTHOR's: under 35 m)
MAX_VERTICES = 256  # corners of one room's floor polygon
MAX_COUNTS = {"rooms": 200, "walls": 4000, "doors": 1000, "objects": 10_000}  # incl. children
MAX_DEPTH = 32  # levels of objects nested in ``children``
DOOR_TOLERANCE = 0.3  # metres: a door lies on the boundary of both rooms it joins


def load_house(path: str | Path, assets: AssetDatabase | None = None) -> House:
    """Read a ProcTHOR house JSON file into a :class:`House`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise HouseError(f"{path}: cannot read house file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise HouseError(f"{path}: not a text (UTF-8) file") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise HouseError(
            f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}); "
            "truncated or corrupt file?"
        ) from None
    except RecursionError:
        raise HouseError(f"{path}: JSON nested too deeply to be a house file") from None
    except ValueError as exc:  # an integer of thousands of digits
        raise HouseError(f"{path}: not a usable JSON file ({exc})") from None
    return house_from_json(data, name=path.stem, source=str(path), assets=assets)


def house_from_json(
    data: Any, name: str = "house", source: str | None = None, assets: AssetDatabase | None = None
) -> House:
    """Build a :class:`House` from a parsed ProcTHOR house dict."""
    return _Parser(data, source or name, assets or default_assets()).house(name)


class _Parser:
    def __init__(self, data: Any, source: str, assets: AssetDatabase):
        self._room_cache: dict[tuple[float, float], str] = {}
        self.data = data
        self.source = source
        self.assets = assets

    def fail(self, where: str, problem: str) -> HouseError:
        return HouseError(f"{self.source}: {where}: {problem}")

    def field(self, obj: Any, key: str, kind: type | tuple[type, ...], where: str) -> Any:
        if not isinstance(obj, dict):
            raise self.fail(where, f"expected an object, got {type(obj).__name__}")
        if key not in obj:
            raise self.fail(where, f"missing field {key!r}")
        value = obj[key]
        if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
            want = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
            raise self.fail(f"{where}.{key}", f"expected {want}, got {shown(value)}")
        return value

    def number(self, obj: Any, key: str, where: str) -> float:
        raw = self.field(obj, key, (int, float), where)
        try:
            value = float(raw)
        except OverflowError:
            value = float("inf")
        if not np.isfinite(value):
            raise self.fail(f"{where}.{key}", f"not a finite number: {shown(raw)}")
        return value

    def optional_number(self, obj: dict, key: str, where: str, default: float = 0.0) -> float:
        return self.number(obj, key, where) if obj.get(key) is not None else default

    def point(self, obj: Any, where: str) -> tuple[float, float]:
        x, z = self.number(obj, "x", where), self.number(obj, "z", where)
        if max(abs(x), abs(z)) > MAX_COORD:
            raise self.fail(where, f"point ({x:g}, {z:g}) lies over {MAX_COORD:g} m from origin")
        return x, z

    # -- sections -----------------------------------------------------------------------------

    def house(self, name: str) -> House:
        if not isinstance(self.data, dict):
            raise self.fail("top level", f"expected a house object, got {type(self.data).__name__}")
        self.check_counts()
        rooms = self.rooms()
        walls_raw = self.field(self.data, "walls", list, "house")
        walls, open_connections = self.walls(walls_raw, {r.id for r in rooms})
        doors = self.doors(self.data.get("doors", []), walls_raw, rooms)
        furniture, objects, obstacles = self.objects(rooms)
        return House(
            name=name,
            rooms=rooms,
            walls=walls,
            connections=tuple(doors + open_connections),
            furniture=furniture,
            objects=objects,
            obstacles=obstacles,
            agent_start=self.agent_start(rooms),
        )

    def check_counts(self) -> None:
        """Refuse a file with more rooms, walls, doors or objects than any house has (the work
        of every later step is bounded by these counts)."""
        for key, most in MAX_COUNTS.items():
            items = self.data.get(key)
            if not isinstance(items, list):
                continue
            count, stack, depth = 0, [(items, 0)], 0
            while stack:
                level, depth = stack.pop()
                count += len(level)
                if depth >= MAX_DEPTH:
                    raise self.fail(key, f"children nested deeper than {MAX_DEPTH} levels")
                stack.extend((o["children"], depth + 1) for o in level
                             if isinstance(o, dict) and isinstance(o.get("children"), list))
            if count > most:
                raise self.fail(key, f"{count} {key}: more than {most}, no house this loader takes")

    def rooms(self) -> tuple[Room, ...]:
        raw = self.field(self.data, "rooms", list, "house")
        if not raw:
            raise self.fail("rooms", "the house has no rooms")
        rooms, seen = [], set()
        for i, r in enumerate(raw):
            where = f"rooms[{i}]"
            rid = self.field(r, "id", str, where)
            if rid in seen:
                raise self.fail(where, f"duplicate room id {rid!r}")
            seen.add(rid)
            rtype = self.field(r, "roomType", str, where)
            if rtype not in ROOM_TYPES:
                raise self.fail(f"{where}.roomType", f"unknown room type {rtype!r}")
            poly_raw = self.field(r, "floorPolygon", list, where)
            if len(poly_raw) > MAX_VERTICES:
                raise self.fail(f"{where}.floorPolygon",
                                f"{len(poly_raw)} vertices, more than {MAX_VERTICES}")
            poly = np.array([self.point(p, f"{where}.floorPolygon[{j}]")
                             for j, p in enumerate(poly_raw)], dtype=float).reshape(-1, 2)
            if len(poly) >= 2 and np.allclose(poly[0], poly[-1]):
                poly = poly[:-1]
            if len(poly) < 3:
                raise self.fail(f"{where}.floorPolygon", "fewer than 3 vertices")
            crossing = self_crossing(poly)
            if crossing is not None:
                raise self.fail(f"{where}.floorPolygon", f"self-intersecting outline (edges "
                                f"{crossing[0]} and {crossing[1]} cross)")
            room = Room(rid, rtype, poly)
            if room.area < 0.5:
                raise self.fail(f"{where}.floorPolygon", f"degenerate room (area {room.area:.2f} m²)")
            rooms.append(room)
        corners = np.concatenate([r.polygon for r in rooms])
        span = corners.max(0) - corners.min(0)
        if span.max() > MAX_SPAN:
            raise self.fail("rooms", f"the rooms span {span[0]:.1f} x {span[1]:.1f} m, wider than "
                                     f"any house ({MAX_SPAN:g} m): a corrupt coordinate?")
        return tuple(rooms)

    def wall_segment(self, w: Any, where: str) -> tuple[tuple[float, float], tuple[float, float]]:
        poly = self.field(w, "polygon", list, where)
        if len(poly) > 8:
            raise self.fail(f"{where}.polygon", "not a vertical wall quad")
        pts = [self.point(p, f"{where}.polygon[{j}]") for j, p in enumerate(poly)]
        # the quad's bottom edge, in the order given: door hole x runs from its first vertex
        uniq: list[tuple[float, float]] = []
        for p in pts:
            if not any(close(p, q, atol=1e-4) for q in uniq):
                uniq.append(p)
        if len(uniq) != 2:
            raise self.fail(f"{where}.polygon", "not a vertical wall quad")
        return uniq[0], uniq[1]

    def walls(self, raw: list, room_ids: set[str]) -> tuple[tuple[Wall, ...], list[Connection]]:
        solid, empty, seen = [], [], set()
        for i, w in enumerate(raw):
            where = f"walls[{i}]"
            wid = self.field(w, "id", str, where)
            if wid in seen:
                raise self.fail(where, f"duplicate wall id {shown(wid)}")
            seen.add(wid)
            room = self.field(w, "roomId", str, where)
            if room not in room_ids and room != "exterior":
                raise self.fail(where, f"wall {wid!r} names unknown room {room!r}")
            start, end = self.wall_segment(w, where)
            (empty if w.get("empty") else solid).append(Wall(wid, room, start, end))
        connections = []
        ends = np.array([(*w.start, *w.end) for w in empty], dtype=float).reshape(-1, 4)
        flipped = ends[:, [2, 3, 0, 1]]
        for i, a in enumerate(empty):  # one vectorised comparison per empty wall
            later = ends[i + 1:]
            same = (np.abs(later - ends[i]).max(1) <= 1e-3) | (np.abs(later - flipped[i]).max(1) <= 1e-3)
            for j in np.flatnonzero(same):
                b = empty[i + 1 + j]
                if a.room != b.room:
                    connections.append(Connection((a.room, b.room), a.start, a.end, "open",
                                                  f"open|{a.room}|{b.room}"))
        return tuple(solid), connections

    def doors(self, raw: Any, walls_raw: list, rooms: tuple[Room, ...]) -> list[Connection]:
        if not isinstance(raw, list):
            raise self.fail("doors", f"expected a list, got {type(raw).__name__}")
        walls_by_id = {w.get("id"): (j, w) for j, w in enumerate(walls_raw) if isinstance(w, dict)}
        room_by_id = {r.id: r for r in rooms}
        doors = []
        for i, d in enumerate(raw):
            where = f"doors[{i}]"
            did = self.field(d, "id", str, where)
            r0 = self.field(d, "room0", str, where)
            r1 = self.field(d, "room1", str, where)
            wall0 = self.field(d, "wall0", str, where)
            wall1 = d.get("wall1", "")
            if r0 == r1 or str(wall1).startswith("wall|exterior"):
                continue  # the front door: leads outside
            for r in (r0, r1):
                if r not in room_by_id:
                    raise self.fail(where, f"door {did!r} names unknown room {r!r}")
            if wall0 not in walls_by_id:
                raise self.fail(where, f"door {did!r} names unknown wall {wall0!r}")
            j, w = walls_by_id[wall0]
            start, end = self.wall_segment(w, f"walls[{j}]")
            hole = self.field(d, "holePolygon", list, where)
            if len(hole) != 2:
                raise self.fail(f"{where}.holePolygon", "expected [min, max] corners")
            h0 = self.number(hole[0], "x", f"{where}.holePolygon[0]")
            h1 = self.number(hole[1], "x", f"{where}.holePolygon[1]")
            p0, p1 = np.asarray(start), np.asarray(end)
            length = float(np.linalg.norm(p1 - p0))
            lo, hi = sorted((h0, h1))
            if lo < -0.05 or hi > length + 0.05 or hi - lo < 0.3:
                raise self.fail(f"{where}.holePolygon",
                                f"hole [{lo:.2f}, {hi:.2f}] m does not fit wall of {length:.2f} m")
            u = (p1 - p0) / length
            a, b = p0 + u * max(lo, 0.0), p0 + u * min(hi, length)
            for r in (r0, r1):
                gap = distance_to_polygon((a + b) / 2, room_by_id[r].polygon)
                if gap > DOOR_TOLERANCE:
                    raise self.fail(where, f"door {did!r} does not touch room {r!r} (it lies "
                                           f"{gap:.2f} m from that room's outline)")
            doors.append(Connection((r0, r1), (float(a[0]), float(a[1])),
                                    (float(b[0]), float(b[1])), "door", did))
        return doors

    def objects(self, rooms: tuple[Room, ...]):
        raw = self.field(self.data, "objects", list, "house")
        self._prefill_rooms(raw, rooms)
        furniture, objects, obstacles, elevated = [], [], [], []
        for i, o in enumerate(raw):
            where = f"objects[{i}]"
            oid, asset, center, yaw = self.pose(o, where)
            bottom = self.height(o, where) - asset.size[1] / 2
            if o.get("kinematic") and self.assets.flag("onWall", asset.type):
                continue
            room = self.room_within(center, rooms, where, oid)
            if o.get("kinematic") and bottom > ELEVATED:
                # a television on its stand, a microwave on a counter: an object, not floor furniture
                elevated.append((oid, asset, center, self.height(o, where), room))
            elif o.get("kinematic"):
                item = Item(oid, asset.type, asset.asset_id, room, center,
                            (asset.size[0], asset.size[2]), yaw, asset.size[1])
                furniture.append(item)
                objects.extend(self.children(o, item.id, where, rooms))
            elif not o.get("kinematic"):
                item = Item(oid, asset.type, asset.asset_id, room, center,
                            (asset.size[0], asset.size[2]), yaw, asset.size[1])
                obstacles.append(item)
                if asset.pickupable:
                    objects.append(SmallObject(oid, asset.type, asset.asset_id, room, center,
                                               self.height(o, where), None))
                objects.extend(self.children(o, None, where, rooms))
        centers = np.array([e[2] for e in elevated], dtype=float).reshape(-1, 2)
        parents: list[str | None] = [None] * len(elevated)
        smallest = np.full(len(elevated), np.inf)
        for f in furniture:  # the smallest piece of furniture under each elevated object
            area = f.size[0] * f.size[1]
            under = points_in_polygon(centers, f.corners()) & (area < smallest)
            smallest[under] = area
            for k in np.flatnonzero(under):
                parents[k] = f.id
        for (oid, asset, center, height, room), parent in zip(elevated, parents, strict=True):
            objects.append(SmallObject(oid, asset.type, asset.asset_id, room, center, height, parent))
        ids = [x.id for x in (*furniture, *objects)]
        if len(set(ids)) != len(ids):
            dup = next(x for x in ids if ids.count(x) > 1)
            raise self.fail("objects", f"duplicate object id {dup!r}")
        return tuple(furniture), tuple(objects), tuple(obstacles)

    def children(self, o: dict, parent: str | None, where: str, rooms) -> list[SmallObject]:
        kids = o.get("children") or []
        if not isinstance(kids, list):
            raise self.fail(f"{where}.children", "expected a list")
        out = []
        for j, c in enumerate(kids):
            cw = f"{where}.children[{j}]"
            cid, asset, pos, _ = self.pose(c, cw)
            out.append(SmallObject(cid, asset.type, asset.asset_id, self.room_within(pos, rooms, cw, cid),
                                   pos, self.height(c, cw), parent))
            out.extend(self.children(c, parent, cw, rooms))
        return out

    def pose(self, o: Any, where: str):
        oid = self.field(o, "id", str, where)
        asset_id = self.field(o, "assetId", str, where)
        if asset_id not in self.assets:
            raise self.fail(where, f"unknown assetId {asset_id!r} of object {oid!r} "
                                   "(not in asset-database.json)")
        center = self.point(self.field(o, "position", dict, where), f"{where}.position")
        rotation = o.get("rotation") or {}
        if not isinstance(rotation, dict):
            raise self.fail(f"{where}.rotation", f"expected an object, got {shown(rotation)}")
        yaw = self.optional_number(rotation, "y", f"{where}.rotation")
        return oid, self.assets[asset_id], center, yaw

    def height(self, o: dict, where: str) -> float:
        return self.optional_number(o["position"], "y", f"{where}.position")

    def _prefill_rooms(self, raw: list, rooms: tuple[Room, ...]) -> None:
        """One vectorised point-in-polygon pass per room over every well-formed object position."""
        points: list[tuple[float, float]] = []
        stack = list(raw)
        while stack:
            o = stack.pop()
            if not isinstance(o, dict):
                continue
            pos = o.get("position")
            try:
                point = (float(pos["x"]), float(pos["z"]))
            except (TypeError, KeyError, ValueError, OverflowError):
                point = None  # the object's own parse reports what is wrong with it
            if point is not None and np.isfinite(point).all():
                points.append(point)
            kids = o.get("children")
            if isinstance(kids, list):
                stack.extend(kids)
        if not points:
            return
        pts = np.asarray(points)
        found = np.full(len(pts), -1)
        for i in range(len(rooms) - 1, -1, -1):  # the first room listed wins, as in room_of
            found[points_in_polygon(pts, rooms[i].polygon)] = i
        for p, k in zip(points, found, strict=True):
            if k >= 0:
                self._room_cache[p] = rooms[k].id

    def room_within(self, point: tuple[float, float], rooms: tuple[Room, ...], where: str,
                    oid: str) -> str:
        """The room an object stands in; an object outside every room is refused (a corrupt
        position: the robot could never reach it, and the grid would clip it onto the border)."""
        room = self.room_of(point, rooms)
        if room is None:
            gap = min(distance_to_polygon(np.asarray(point), r.polygon) for r in rooms)
            raise self.fail(where, f"object {shown(oid)} at ({point[0]:g}, {point[1]:g}) lies "
                                   f"{gap:.1f} m outside every room")
        return room

    def room_of(self, point: tuple[float, float], rooms: tuple[Room, ...]) -> str | None:
        if point in self._room_cache:
            return self._room_cache[point]
        p = np.asarray([point])
        for r in rooms:
            if points_in_polygon(p, r.polygon)[0]:
                return r.id
        # on a boundary or just outside (objects hanging over a wall): the nearest room within 0.5 m
        dist = [distance_to_polygon(p[0], r.polygon) for r in rooms]
        k = int(np.argmin(dist))
        return rooms[k].id if dist[k] < 0.5 else None

    def agent_start(self, rooms: tuple[Room, ...]) -> tuple[float, float, float] | None:
        metadata = self.data.get("metadata") or {}
        if not isinstance(metadata, dict):
            raise self.fail("metadata", f"expected an object, got {type(metadata).__name__}")
        agent = metadata.get("agent")
        if agent is None:
            return None
        where = "metadata.agent"
        x, z = self.point(self.field(agent, "position", dict, where), f"{where}.position")
        rotation = agent.get("rotation") or {}
        if not isinstance(rotation, dict):
            raise self.fail(f"{where}.rotation", f"expected an object, got {shown(rotation)}")
        yaw = self.optional_number(rotation, "y", f"{where}.rotation")
        if self.room_of((x, z), rooms) is None:
            log.warning("%s: %s.position (%g, %g) lies outside every room: its episodes start at a "
                        "random pose instead", self.source, where, x, z)
            return None
        return x, z, yaw
