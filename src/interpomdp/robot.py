"""The robot interface: the one window through which every agent sees the world.

An agent is given a :class:`Robot`. At the start it knows the :class:`KnownMap` (walls, doors, rooms,
furniture: what the paper's robot knows) and the target types; then it only learns what its actions
return. The simulator implements this interface for tests and benchmarks; a real robot's driver can
implement it too (pose from localisation, primitives to the base, detections from the camera, obstacle
cells from a scan) without touching an agent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from interpomdp.world.grid import HEADINGS, FloorPlan
from interpomdp.world.visibility import DEPTH_M, FOV_DEG

MOVE_AHEAD, TURN_LEFT, TURN_RIGHT = 0, 1, 2
PRIMITIVES = ("move_ahead", "turn_left", "turn_right")

# The paper's reward model, which every planner and the Gymnasium environment score with.
REWARD_DECLARE_SUCCESS = 100.0  # Declare once every target is found
REWARD_DECLARE_FAILURE = -100.0  # Declare with a target missing
REWARD_ACTION = -1.0  # each Navigate (each primitive, each Sense at the primitive level)
REWARD_COLLISION = -10.0  # each collision with an obstacle


def declare_reward(success: bool) -> float:
    """The reward of a Declare."""
    return REWARD_DECLARE_SUCCESS if success else REWARD_DECLARE_FAILURE


@dataclass(frozen=True)
class Pose:
    """Grid pose: cell (row, col) and heading index (0 = +x, counter-clockwise in 45 degree steps)."""

    row: int
    col: int
    heading: int

    @property
    def cell(self) -> tuple[int, int]:
        return self.row, self.col

    def ahead(self) -> tuple[int, int]:
        dr, dc = HEADINGS[self.heading]
        return self.row + int(dr), self.col + int(dc)

    def turned(self, direction: int) -> Pose:
        """``direction`` +1 turns left (counter-clockwise), -1 right."""
        return Pose(self.row, self.col, (self.heading + direction) % 8)


@dataclass(frozen=True)
class FurnitureInfo:
    index: int  # its value in ``KnownMap.furniture``
    id: str
    type: str
    room: int  # room index, -1 if outside every room
    cells: np.ndarray  # (n, 2)


@dataclass(frozen=True)
class RoomInfo:
    index: int
    id: str
    type: str
    polygon: np.ndarray  # (k, 2) world (x, z)


@dataclass(frozen=True)
class SensorSpec:
    """The camera: a fan of ``fov_deg`` degrees and ``depth_m`` metres; targets count as found when
    detected within ``found_m`` metres by a Sense, or within ``declare_m`` by a ``declare_found``
    (COS-POMDP's Done: its paper's success distance)."""

    fov_deg: float = FOV_DEG
    depth_m: float = DEPTH_M
    found_m: float = DEPTH_M
    declare_m: float = 1.0


@dataclass(frozen=True, eq=False)
class KnownMap:
    """What the robot knows before it moves: the static floor plan, furniture, rooms, its mission."""

    plan: FloorPlan
    furniture: tuple[FurnitureInfo, ...]
    rooms: tuple[RoomInfo, ...]
    target_types: tuple[str, ...]
    sensor: SensorSpec
    step_limit: int

    @property
    def shape(self) -> tuple[int, int]:
        return self.plan.shape

    @property
    def depth_cells(self) -> float:
        return self.sensor.depth_m / self.plan.geometry.cell


@dataclass(frozen=True)
class Detection:
    """An object seen: its type, its cell, and the furniture index it stands on (-1 none)."""

    type: str
    cell: tuple[int, int]
    furniture: int
    distance_m: float


@dataclass(frozen=True, eq=False)
class Observation:
    """What one Sense (or one streamed camera frame) returns."""

    targets: tuple[Detection, ...]  # target types seen within the found distance
    landmarks: tuple[Detection, ...]  # every other small object seen
    seen: np.ndarray  # flat indices of every cell seen
    obstacle_cells: np.ndarray  # flat indices of the seen cells holding a floor obstacle
    newly_found: tuple[str, ...]  # target types found for the first time by this Sense


@dataclass(frozen=True)
class MoveResult:
    pose: Pose
    collided: bool
    blocked_cell: tuple[int, int] | None  # the cell that stopped the move (now known occupied)


@runtime_checkable
class Robot(Protocol):
    """What an agent may call. Every motion primitive counts as a navigation step."""

    @property
    def known(self) -> KnownMap: ...

    @property
    def pose(self) -> Pose: ...

    @property
    def found(self) -> frozenset[str]: ...

    @property
    def done(self) -> bool: ...

    @property
    def steps_left(self) -> int: ...

    def move_ahead(self) -> MoveResult: ...

    def turn_left(self) -> MoveResult: ...

    def turn_right(self) -> MoveResult: ...

    def sense(self) -> Observation: ...

    def frame(self) -> Observation:
        """The camera's current frame, as it streams: no step, no detection, and it finds nothing
        (``newly_found`` is empty); a target in it is reported all the same."""
        ...

    def declare_found(self, target: str) -> bool:
        """Declare ``target`` found here (COS-POMDP's Done): one detection, one step. True when an
        instance is in the camera's view within ``SensorSpec.declare_m``: it is found; else a false
        declaration, counted."""
        ...

    def declare(self) -> bool: ...
