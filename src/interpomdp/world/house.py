"""The house model: what a ProcTHOR house (real or generated) holds, in metres, on the floor plane.

Coordinates are ProcTHOR's floor plane ``(x, z)``; yaw is ProcTHOR's ``rotation.y`` in degrees.
The model is plain frozen data. :mod:`interpomdp.world.procthor` builds it from house JSON and
:mod:`interpomdp.world.grid` rasterises it onto an occupancy grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

Point = tuple[float, float]


@dataclass(frozen=True)
class Room:
    id: str
    type: str  # Kitchen | LivingRoom | Bedroom | Bathroom
    polygon: np.ndarray = field(repr=False)  # (k, 2) floor polygon (x, z), not closed

    @property
    def area(self) -> float:
        x, z = self.polygon[:, 0], self.polygon[:, 1]
        return float(abs(np.dot(x, np.roll(z, -1)) - np.dot(z, np.roll(x, -1))) / 2)

    @property
    def centroid(self) -> Point:
        return float(self.polygon[:, 0].mean()), float(self.polygon[:, 1].mean())


@dataclass(frozen=True)
class Wall:
    id: str
    room: str
    start: Point
    end: Point


@dataclass(frozen=True)
class Connection:
    """A passage between two rooms: a door hole or a pair of coincident empty walls."""

    rooms: tuple[str, str]
    start: Point  # the opening as a segment on the shared wall line
    end: Point
    kind: str  # "door" | "open"
    id: str = ""

    @property
    def width(self) -> float:
        return float(np.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1]))


@dataclass(frozen=True)
class Item:
    """A physical object with a floor footprint: furniture or a floor obstacle."""

    id: str
    type: str
    asset_id: str
    room: str | None
    center: Point
    size: Point  # footprint (width along local x, depth along local z), metres
    yaw: float = 0.0
    height: float = 0.0

    def corners(self) -> np.ndarray:
        """(4, 2) footprint corners in world (x, z)."""
        hw, hd = self.size[0] / 2, self.size[1] / 2
        local = np.array([[-hw, -hd], [hw, -hd], [hw, hd], [-hw, hd]])
        t = np.deg2rad(self.yaw)
        # Unity yaw turns local +z towards +x: (0, 1) -> (sin t, cos t), (1, 0) -> (cos t, -sin t)
        rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        return local @ rot + np.asarray(self.center)


@dataclass(frozen=True)
class SmallObject:
    """A small object (target or landmark candidate), on a receptacle or on the floor."""

    id: str
    type: str
    asset_id: str
    room: str | None
    position: Point
    height: float
    parent: str | None  # id of the furniture it rests on/in; None on the floor


@dataclass(frozen=True)
class House:
    name: str
    rooms: tuple[Room, ...]
    walls: tuple[Wall, ...]  # solid walls only (empty walls become connections)
    connections: tuple[Connection, ...]
    furniture: tuple[Item, ...]
    objects: tuple[SmallObject, ...]
    obstacles: tuple[Item, ...]  # movable floor objects: unknown to the agent
    agent_start: tuple[float, float, float] | None = None  # (x, z, yaw) from the house metadata

    def furniture_by_id(self) -> dict[str, Item]:
        return {f.id: f for f in self.furniture}

    def bounds(self) -> tuple[float, float, float, float]:
        """(min_x, min_z, max_x, max_z) over all room polygons."""
        pts = np.concatenate([r.polygon for r in self.rooms])
        return (float(pts[:, 0].min()), float(pts[:, 1].min()),
                float(pts[:, 0].max()), float(pts[:, 1].max()))

    def room_graph(self) -> dict[str, set[str]]:
        """Room adjacency through connections."""
        graph: dict[str, set[str]] = {r.id: set() for r in self.rooms}
        for c in self.connections:
            a, b = c.rooms
            graph.setdefault(a, set()).add(b)
            graph.setdefault(b, set()).add(a)
        return graph
