"""The simulated robot of the paper: a grid pose with 8 headings, three motion primitives, a fan camera.

:class:`Simulator` owns the ground truth (an :class:`~interpomdp.world.episode.Episode`) and keeps the
metrics. Agents never get it: they get :func:`robot_for`'s :class:`SimulatedRobot`, which implements
:class:`~interpomdp.robot.Robot` and exposes nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from interpomdp.errors import InterPOMDPError
from interpomdp.robot import (
    Detection,
    FurnitureInfo,
    KnownMap,
    MoveResult,
    Observation,
    Pose,
    RoomInfo,
    SensorSpec,
)
from interpomdp.sim.metrics import Metrics
from interpomdp.world.episode import Episode
from interpomdp.world.grid import HouseGrid
from interpomdp.world.visibility import DEPTH_M, FOV_DEG, FanSensor


class EpisodeOver(InterPOMDPError):
    """An action was asked of a robot whose mission has ended (declared or out of steps)."""


@dataclass(frozen=True)
class SimConfig:
    sensor: SensorSpec = field(default_factory=SensorSpec)
    step_limit: int = 2000  # motion primitives plus Senses; then the mission ends in failure
    detect_prob: float = 1.0  # < 1: a noisy detector that misses each visible object with 1 - p


def sensor_config(fov_deg: float = FOV_DEG, depth_m: float = DEPTH_M) -> SimConfig:
    """A simulator configuration with a camera of ``fov_deg`` and ``depth_m``, targets found within
    the camera's depth."""
    return SimConfig(sensor=SensorSpec(fov_deg=fov_deg, depth_m=depth_m, found_m=depth_m))


def known_map(grid: HouseGrid, targets: tuple[str, ...], config: SimConfig = SimConfig()) -> KnownMap:
    """What a robot knows of ``grid``'s house before it moves: the static floor plan, the furniture
    and the rooms, with its mission (``targets``) and its camera and step limit from ``config``."""
    house = grid.house
    room_index = {rid: i for i, rid in enumerate(grid.room_ids)}
    furniture = tuple(
        FurnitureInfo(i, f.id, f.type, room_index.get(f.room, -1), np.argwhere(grid.furniture == i))
        for i, f in enumerate(house.furniture))
    rooms = tuple(RoomInfo(i, r.id, r.type, r.polygon.copy()) for i, r in enumerate(house.rooms))
    return KnownMap(grid.floor_plan(), furniture, rooms, tuple(targets), config.sensor, config.step_limit)


class Simulator:
    """Ground truth, robot state and metrics of one episode."""

    def __init__(self, episode: Episode, config: SimConfig = SimConfig(),
                 rng: np.random.Generator | None = None):
        if not 0.0 < config.detect_prob <= 1.0:
            raise InterPOMDPError(f"detect_prob must be in (0, 1], got {config.detect_prob}")
        self.episode = episode
        self.config = config
        self.rng = rng if rng is not None else np.random.default_rng(episode.seed)
        grid = episode.grid
        cell = grid.geometry.cell
        self.fan = FanSensor.make(config.sensor.fov_deg, config.sensor.depth_m / cell)
        self.codes = episode.visibility_codes()
        self.passable = episode.passable
        self.pose = Pose(*episode.start)
        self.found: set[str] = set()
        self.done = False
        self.metrics = Metrics(list(episode.targets))
        self.trajectory: list[Pose] = [self.pose]
        self.senses: list[tuple[int, Pose, tuple[str, ...]]] = []  # (trajectory index, pose, found)
        self.collisions: list[tuple[int, tuple[int, int]]] = []  # (trajectory index, blocking cell)

        objects = grid.house.objects
        self._object_flat = grid.flat(grid.object_cells)
        self._object_type = np.array([o.type for o in objects], dtype=object)
        self._object_target = np.full(len(objects), -1)
        for k, instances in enumerate(episode.target_objects):
            self._object_target[list(instances)] = k
        self.known = known_map(grid, episode.targets, config)

    # -- actions ----------------------------------------------------------------------------------

    def _act(self) -> None:
        if self.done:
            raise EpisodeOver("the mission has ended; no more actions")

    def _tick(self) -> None:
        if self.steps_left == 0 and not self.done:
            self._end(False, f"step limit of {self.config.step_limit} reached")

    def move_ahead(self) -> MoveResult:
        self._act()
        blocked = self._blocking_cell(self.pose)
        self.metrics.count(step=True, collision=blocked is not None)
        if blocked is None:
            self.pose = Pose(*self.pose.ahead(), self.pose.heading)
        self.trajectory.append(self.pose)
        if blocked is not None:
            self.collisions.append((len(self.trajectory) - 1, blocked))
        self._tick()
        return MoveResult(self.pose, blocked is not None, blocked)

    def turn(self, direction: int) -> MoveResult:
        self._act()
        self.pose = self.pose.turned(direction)
        self.metrics.count(step=True)
        self.trajectory.append(self.pose)
        self._tick()
        return MoveResult(self.pose, False, None)

    def _blocking_cell(self, pose: Pose) -> tuple[int, int] | None:
        r, c = pose.ahead()
        rows, cols = self.passable.shape
        if not (0 <= r < rows and 0 <= c < cols) or not self.passable[r, c]:
            return (r, c)
        if r != pose.row and c != pose.col:  # diagonal: no squeezing between two blocked corners
            for side in ((pose.row, c), (r, pose.col)):
                if not self.passable[side]:
                    return side
        return None

    def sense(self) -> Observation:
        self._act()
        self.metrics.count(detection=True)
        p = self.pose
        obs, hit = self._look(self.config.sensor.found_m)
        newly = []
        for i in hit:
            t = self.episode.targets[self._object_target[i]]
            if t not in self.found:
                self.found.add(t)
                newly.append(t)
                self.metrics.target_found(t)
        self.senses.append((len(self.trajectory) - 1, p, tuple(newly)))
        self._tick()
        return Observation(obs.targets, obs.landmarks, obs.seen, obs.obstacle_cells, tuple(newly))

    def frame(self) -> Observation:
        """The camera's frame at the current pose: free, and it finds nothing."""
        self._act()
        return self._look(self.config.sensor.found_m)[0]

    def declare_found(self, target: str) -> bool:
        """COS-POMDP's Done: ``target`` is found when an instance of it is in view within
        ``declare_m``; else a false declaration. One detection, one step, either way."""
        self._act()
        if target not in self.episode.targets:
            raise InterPOMDPError(f"declare_found: {target!r} is not a target of this mission "
                                  f"({', '.join(self.episode.targets)})")
        self.metrics.count(detection=True)
        k = self.episode.targets.index(target)
        _, hit = self._look(self.config.sensor.declare_m)
        success = bool(np.any(self._object_target[hit] == k))
        newly = ()
        if not success:
            self.metrics.false_declarations += 1
        elif target not in self.found:
            self.found.add(target)
            self.metrics.target_found(target)
            newly = (target,)
        self.senses.append((len(self.trajectory) - 1, self.pose, newly))
        self._tick()
        return success

    def _look(self, within_m: float) -> tuple[Observation, np.ndarray]:
        """What the camera sees from the current pose (``newly_found`` empty), and the indices of
        the target instances among it within ``within_m``."""
        p = self.pose
        seen = self.fan.visible_cells(self.codes, p.row, p.col, p.heading)
        in_view = np.zeros(self.codes.size, bool)
        in_view[seen] = True
        hit = np.flatnonzero(in_view[self._object_flat])
        if self.config.detect_prob < 1.0 and hit.size:
            hit = hit[self.rng.random(hit.size) < self.config.detect_prob]
        grid = self.episode.grid
        cell_m = grid.geometry.cell
        targets, landmarks, near = [], [], []
        for i in hit:
            r, c = (int(v) for v in grid.object_cells[i])
            dist = float(np.hypot(r - p.row, c - p.col)) * cell_m
            det = Detection(str(self._object_type[i]), (r, c), int(grid.furniture[r, c]), dist)
            if self._object_target[i] >= 0 and dist <= within_m:
                targets.append(det)
                near.append(i)
            else:
                landmarks.append(det)
        obstacle_cells = seen[self.episode.obstacle.reshape(-1)[seen] >= 0]
        return Observation(tuple(targets), tuple(landmarks), seen, obstacle_cells, ()), \
            np.array(near, int)

    def declare(self) -> bool:
        self._act()
        success = self.found == set(self.episode.targets)
        missing = [t for t in self.episode.targets if t not in self.found]
        self._end(success, "declared" if success else f"declared with {', '.join(missing)} not found")
        self.metrics.declared = True
        return success

    def _end(self, success: bool, reason: str) -> None:
        self.done = True
        self.metrics.success = success
        self.metrics.end_reason = reason

    @property
    def steps_left(self) -> int:
        return max(0, self.config.step_limit - self.metrics.nav_steps - self.metrics.detections)


class SimulatedRobot:
    """The :class:`~interpomdp.robot.Robot` of a simulator: actions and what they return, no more."""

    __slots__ = ("__sim",)

    def __init__(self, simulator: Simulator):
        self.__sim = simulator

    @property
    def known(self) -> KnownMap:
        return self.__sim.known

    @property
    def pose(self) -> Pose:
        return self.__sim.pose

    @property
    def found(self) -> frozenset[str]:
        return frozenset(self.__sim.found)

    @property
    def done(self) -> bool:
        return self.__sim.done

    @property
    def steps_left(self) -> int:
        return self.__sim.steps_left

    def move_ahead(self) -> MoveResult:
        return self.__sim.move_ahead()

    def turn_left(self) -> MoveResult:
        return self.__sim.turn(+1)

    def turn_right(self) -> MoveResult:
        return self.__sim.turn(-1)

    def sense(self) -> Observation:
        return self.__sim.sense()

    def frame(self) -> Observation:
        return self.__sim.frame()

    def declare_found(self, target: str) -> bool:
        return self.__sim.declare_found(target)

    def declare(self) -> bool:
        return self.__sim.declare()


def robot_for(simulator: Simulator) -> SimulatedRobot:
    return SimulatedRobot(simulator)
