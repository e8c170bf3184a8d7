"""An episode's trace: one JSON object per line (JSONL), enough to replay the episode.

Line 1 is the header (``"kind": "header"``): the house as grid layers (base64 bytes, row 0 at the
lowest z), its rooms and furniture, the ground truth (target instances, obstacles), the start pose.
Then, in order, one line per action the robot took (``"kind": "step"``: pose after it, collision,
and for a Sense what was seen and detected) and, before each high-level decision, the agent's belief
over where the missing targets are (``"kind": "decision"``). The last line is the episode's result
(``"kind": "result"``, the record of ``interpomdp run --json``).

The recorder sees only what every agent shares: it wraps the :class:`~interpomdp.robot.Robot`
the agent drives and hooks :attr:`~interpomdp.agents.base.AgentStats.on_decision`, asking the agent
for :meth:`~interpomdp.agents.base.Agent.belief_heatmap`.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import IO, NamedTuple

import numpy as np

from interpomdp.errors import ConfigError, shown
from interpomdp.robot import KnownMap, MoveResult, Observation, Pose
from interpomdp.world.grid import MAX_CELLS

TRACE_FORMAT = 1
KINDS = {"free": 1, "wall": 2, "opening": 3, "furniture": 4, "obstacle": 5}  # the header's ``kind`` layer


class BeliefSnapshot(NamedTuple):
    """The belief before one high-level decision, as the trace stores it."""

    at: int  # actions taken before the decision
    moves: int  # motion primitives taken before it (an index into the simulator's trajectory)
    missing: tuple[str, ...]  # the targets it is over
    heat: np.ndarray  # uint8 per cell, 255 at the maximum
    top: float  # the belief the maximum stands for


def pack(layer: np.ndarray) -> str:
    """A 2-D layer of small non-negative integers as base64 bytes (uint8, row-major)."""
    return base64.b64encode(np.ascontiguousarray(layer, dtype=np.uint8).tobytes()).decode("ascii")


def unpack(text: str, shape: tuple[int, int]) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype=np.uint8).reshape(shape)


def _pose(p: Pose) -> list[int]:
    return [int(p.row), int(p.col), int(p.heading)]


def _cells(cells) -> list[list[int]]:
    return [[int(r), int(c)] for r, c in cells]


def header(simulator, method: str, seed: int) -> dict:
    """The first line of a trace: the house, the ground truth and the start of the episode."""
    episode = simulator.episode
    grid = episode.grid
    kind = np.zeros(grid.shape, np.uint8)
    kind[grid.room >= 0] = KINDS["free"]
    kind[grid.furniture >= 0] = KINDS["furniture"]
    kind[grid.opening] = KINDS["opening"]
    kind[grid.wall] = KINDS["wall"]
    kind[(episode.obstacle >= 0) & ~grid.wall] = KINDS["obstacle"]
    if len(grid.room_ids) > 254:
        raise ConfigError(f"{grid.name}: more than 254 rooms cannot be traced")
    house = grid.house
    return {
        "kind": "header", "format": TRACE_FORMAT, "method": method, "seed": seed, "house": grid.name,
        "shape": list(grid.shape), "cell_m": grid.geometry.cell, "origin": list(grid.geometry.origin),
        "room": pack(grid.room + 1), "layers": pack(kind), "kinds": KINDS,
        "rooms": [{"id": r.id, "type": r.type,
                   "center": [int(v) for v in grid.geometry.cells_of(r.centroid)[0]]} for r in house.rooms],
        "furniture": [{"id": f.id, "type": f.type, "cells": _cells(np.argwhere(grid.furniture == i))}
                      for i, f in enumerate(house.furniture)],
        "targets": [{"type": t, "cells": _cells(grid.object_cells[list(objs)])}
                    for t, objs in zip(episode.targets, episode.target_objects, strict=True)],
        "start": [int(v) for v in episode.start],
        "step_limit": simulator.config.step_limit,
        "sensor": {"fov_deg": simulator.config.sensor.fov_deg,
                   "depth_m": simulator.config.sensor.depth_m,
                   "found_m": simulator.config.sensor.found_m},
    }


class TraceRecorder:
    """Records one episode's trace as it happens: to the file ``out`` (each line flushed), or, with
    no ``out``, to :attr:`records` alone (what a video of the episode draws its beliefs from)."""

    def __init__(self, out: str | Path | None = None):
        self.path = None if out is None else Path(out)
        self._file: IO[str] | None = None
        if self.path is not None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._file = self.path.open("w", encoding="utf-8")
            except OSError as exc:
                raise ConfigError(f"{self.path}: cannot write the trace ({exc.strerror or exc})") \
                    from None
        self.records: list[dict] = []
        self.beliefs: list[BeliefSnapshot] = []
        self.steps = 0  # actions so far
        self.moves = 0  # motion primitives so far (the index into the simulator's trajectory)
        self.decisions = 0
        self.robot: TracingRobot | None = None

    def write(self, record: dict) -> None:
        self.records.append(record)
        if self._file is not None:
            self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
            self._file.flush()

    def start(self, simulator, method: str, seed: int) -> None:
        self.write(header(simulator, method, seed))

    def wrap(self, robot) -> TracingRobot:
        """``robot``, with every action it takes recorded."""
        self.robot = TracingRobot(robot, self)
        return self.robot

    def watch(self, agent) -> None:
        """Record ``agent``'s belief before each of its high-level decisions."""
        def on_decision(level: str) -> None:
            if level == "high":
                self.decision(agent.belief_heatmap())
        agent.stats.on_decision = on_decision

    def decision(self, heat: np.ndarray | None) -> None:
        self.decisions += 1
        missing = [] if self.robot is None else \
            [t for t in self.robot.known.target_types if t not in self.robot.found]
        record: dict = {"kind": "decision", "decision": self.decisions, "level": "high",
                        "at": self.steps, "moves": self.moves, "missing": missing}
        if heat is not None:
            heat = np.clip(np.nan_to_num(np.asarray(heat, dtype=float)), 0.0, None)
            top = float(heat.max()) if heat.size else 0.0
            u8 = np.rint(255 * heat / top if top > 0 else heat).astype(np.uint8)
            record["belief"] = {"max": top, "u8": pack(u8)}
            self.beliefs.append(BeliefSnapshot(self.steps, self.moves, tuple(missing), u8, top))
        self.write(record)

    def step(self, action: str, pose: Pose, **fields) -> None:
        self.steps += 1
        self.moves += action in ("move_ahead", "turn_left", "turn_right")
        self.write({"kind": "step", "step": self.steps, "action": action, "pose": _pose(pose), **fields})

    def finish(self, result: dict) -> None:
        self.write({"kind": "result", "result": result})
        self.close()

    def close(self) -> None:
        if self._file is not None and not self._file.closed:
            self._file.close()


class TracingRobot:
    """A :class:`~interpomdp.robot.Robot` that passes every call on and records the actions."""

    def __init__(self, robot, recorder: TraceRecorder):
        self._robot = robot
        self._recorder = recorder

    @property
    def known(self) -> KnownMap:
        return self._robot.known

    @property
    def pose(self) -> Pose:
        return self._robot.pose

    @property
    def found(self) -> frozenset[str]:
        return self._robot.found

    @property
    def done(self) -> bool:
        return self._robot.done

    @property
    def steps_left(self) -> int:
        return self._robot.steps_left

    def _move(self, action: str, result: MoveResult) -> MoveResult:
        blocked = None if result.blocked_cell is None else [int(v) for v in result.blocked_cell]
        self._recorder.step(action, result.pose, collided=bool(result.collided), blocked=blocked)
        return result

    def move_ahead(self) -> MoveResult:
        return self._move("move_ahead", self._robot.move_ahead())

    def turn_left(self) -> MoveResult:
        return self._move("turn_left", self._robot.turn_left())

    def turn_right(self) -> MoveResult:
        return self._move("turn_right", self._robot.turn_right())

    def sense(self) -> Observation:
        obs = self._robot.sense()
        detections = [[d.type, int(d.cell[0]), int(d.cell[1]), round(d.distance_m, 3)]
                      for d in (*obs.targets, *obs.landmarks)]
        self._recorder.step("sense", self._robot.pose, seen=[int(i) for i in obs.seen],
                            targets=[d.type for d in obs.targets], detections=detections,
                            obstacles=[int(i) for i in obs.obstacle_cells],
                            newly_found=list(obs.newly_found))
        return obs

    def frame(self) -> Observation:
        return self._robot.frame()  # free and finding nothing: not an action of the trace

    def declare_found(self, target: str) -> bool:
        success = self._robot.declare_found(target)
        self._recorder.step("declare_found", self._robot.pose, target=target, success=bool(success),
                            newly_found=[target] if success else [])
        return success

    def declare(self) -> bool:
        success = self._robot.declare()
        self._recorder.step("declare", self._robot.pose, success=bool(success))
        return success


def _finite(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):
        raise ValueError(f"a number out of range: {text[:20]}")
    return value


def _no_constant(text: str):
    raise ValueError(f"{text} is not a number a trace holds")


def read_trace(path: str | Path) -> dict:
    """A trace file as ``{"header": ..., "events": [...], "result": ... or None}``, checked like a
    house file: every field the replay draws is there and in range, else one :class:`ConfigError`."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the trace ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text (UTF-8) file, so no trace") from None
    records = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line, parse_float=_finite, parse_constant=_no_constant)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}:{number}: not a JSON line ({exc.msg})") from None
        except RecursionError:
            raise ConfigError(f"{path}:{number}: JSON nested too deeply to be a trace record") from None
        except ValueError as exc:  # NaN, 1e999 or an integer of thousands of digits
            raise ConfigError(f"{path}:{number}: not a usable JSON line ({str(exc)[:80]})") \
                from None
        if not isinstance(record, dict) or "kind" not in record:
            raise ConfigError(f"{path}:{number}: not a trace record (no \"kind\")")
        records.append((number, record))
    if not records or records[0][1]["kind"] != "header":
        raise ConfigError(f"{path}: not an interpomdp trace (its first line is no header); "
                          "write one with `interpomdp run --trace FILE.jsonl`")
    head = records[0][1]
    if head.get("format") != TRACE_FORMAT:
        raise ConfigError(f"{path}: trace format {shown(head.get('format'))}, this version reads "
                          f"{TRACE_FORMAT}")
    check = _TraceCheck(path)
    check.header(head)
    events, result = [], None
    for number, record in records[1:]:
        check.line = number
        if record["kind"] in ("step", "decision"):
            getattr(check, record["kind"])(record)
            events.append(record)
        elif record["kind"] == "result":
            result = check.result(record)
    return {"header": head, "events": events, "result": result}


class _TraceCheck:
    """The checks of one trace's records; each failure names the file, line and field."""

    def __init__(self, path: Path):
        self.path = path
        self.line = 1
        self.shape = (0, 0)
        self.targets: set[str] = set()

    def fail(self, where: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.path}:{self.line}: {where}: {problem}")

    def field(self, obj, key: str, kind, where: str):
        if not isinstance(obj, dict):
            raise self.fail(where, f"expected an object, got {shown(obj)}")
        if key not in obj:
            raise self.fail(where, f"missing field {key!r}")
        value = obj[key]
        if not isinstance(value, kind) or (isinstance(value, bool) and kind not in (bool, (bool,))):
            want = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
            raise self.fail(f"{where}.{key}", f"expected {want}, got {shown(value)}")
        return value

    def integers(self, obj, key: str, where: str, n: int, high: tuple[int, ...] | None = None) -> list:
        value = self.field(obj, key, list, where)
        if len(value) != n or not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise self.fail(f"{where}.{key}", f"expected {n} integers, got {shown(value)}")
        if high is not None and not all(0 <= v < h for v, h in zip(value, high, strict=False)):
            raise self.fail(f"{where}.{key}", f"{shown(value)} lies outside the {self.shape[0]} x "
                                              f"{self.shape[1]} grid")
        return value

    def cells(self, value, where: str) -> None:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a list of cells, got {shown(value)}")
        for i, cell in enumerate(value):
            self.integers({"cell": cell}, "cell", f"{where}[{i}]", 2, self.shape)

    def layer(self, obj, key: str, where: str) -> bytes:
        text = self.field(obj, key, str, where)
        try:
            cells = base64.b64decode(text, validate=True)
        except ValueError:
            raise self.fail(f"{where}.{key}", "not base64") from None
        if len(cells) != self.shape[0] * self.shape[1]:
            raise self.fail(f"{where}.{key}", f"{len(cells)} cells, the {self.shape[0]} x "
                                              f"{self.shape[1]} grid has {self.shape[0] * self.shape[1]}")
        return cells

    def number(self, obj, key: str, where: str) -> float:
        return self.field(obj, key, (int, float), where)

    def header(self, head: dict) -> None:
        where = "header"
        for key in ("method", "house"):
            self.field(head, key, str, where)
        self.field(head, "seed", int, where)
        self.field(head, "step_limit", int, where)
        rows, cols = self.integers(head, "shape", where, 2)
        if not (rows > 0 and cols > 0 and rows * cols <= MAX_CELLS):
            raise self.fail(f"{where}.shape", f"{rows} x {cols} cells: not a grid of 1 to {MAX_CELLS}")
        self.shape = (rows, cols)
        room = self.layer(head, "room", where)
        self.layer(head, "layers", where)
        kinds = self.field(head, "kinds", dict, where)
        for kind in KINDS:
            self.field(kinds, kind, int, f"{where}.kinds")
        if self.number(head, "cell_m", where) <= 0:
            raise self.fail(f"{where}.cell_m", f"not a positive size: {shown(head['cell_m'])}")
        sensor = self.field(head, "sensor", dict, where)
        for key in ("fov_deg", "depth_m"):
            self.number(sensor, key, f"{where}.sensor")
        rooms = self.field(head, "rooms", list, where)
        if len(rooms) > 254:
            raise self.fail(f"{where}.rooms", f"{len(rooms)} rooms, a trace holds at most 254")
        for i, entry in enumerate(rooms):
            self.field(entry, "type", str, f"{where}.rooms[{i}]")
            self.integers(entry, "center", f"{where}.rooms[{i}]", 2)
        if max(room) > len(rooms):  # the layer holds 1 + the index of a cell's room, 0 outside
            raise self.fail(f"{where}.room", f"room number {max(room)}, the header lists "
                                             f"{len(rooms)} rooms")
        targets = self.field(head, "targets", list, where)
        if not targets:
            raise self.fail(f"{where}.targets", "no targets")
        for i, target in enumerate(targets):
            self.targets.add(self.field(target, "type", str, f"{where}.targets[{i}]"))
            self.cells(self.field(target, "cells", list, f"{where}.targets[{i}]"),
                       f"{where}.targets[{i}].cells")
        self.integers(head, "start", where, 3, (*self.shape, 8))

    def step(self, record: dict) -> None:
        where = f"step {shown(record.get('step'))}"
        self.field(record, "step", int, "step")
        action = self.field(record, "action", str, where)
        self.integers(record, "pose", where, 3, (*self.shape, 8))
        if record.get("collided"):
            self.integers(record, "blocked", where, 2, self.shape)
        if action == "declare_found":
            target = self.field(record, "target", str, where)
            if target not in self.targets:
                raise self.fail(f"{where}.target", f"{shown(target)} names no target of the header")
        if action == "sense":
            seen = self.field(record, "seen", list, where)
            if not all(isinstance(k, int) and 0 <= k < self.shape[0] * self.shape[1] for k in seen):
                raise self.fail(f"{where}.seen", "a cell index outside the grid")
            self.field(record, "detections", list, where)
        if action in ("sense", "declare_found"):  # the page counts what they found
            found = self.field(record, "newly_found", list, where)
            if not all(isinstance(t, str) and t in self.targets for t in found):
                raise self.fail(f"{where}.newly_found", f"{shown(found)} names no target of the header")

    def decision(self, record: dict) -> None:
        where = f"decision {shown(record.get('decision'))}"
        self.field(record, "decision", int, "decision")
        self.field(record, "at", int, where)
        missing = self.field(record, "missing", list, where)
        if not all(isinstance(t, str) for t in missing):
            raise self.fail(f"{where}.missing", f"expected target types, got {shown(missing)}")
        if "belief" in record:
            self.number(self.field(record, "belief", dict, where), "max", f"{where}.belief")
            self.layer(record["belief"], "u8", f"{where}.belief")

    def result(self, record: dict) -> dict:
        result = self.field(record, "result", dict, "result")
        self.field(result, "success", bool, "result")
        total = self.field(result, "total", dict, "result")
        for key in ("nav_steps", "collisions", "detections"):
            self.field(total, key, int, "result.total")
        return result
