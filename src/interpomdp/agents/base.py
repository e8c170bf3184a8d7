"""What every search agent is: something that drives a :class:`~interpomdp.robot.Robot` to the end
of its mission, and the bookkeeping every agent shares (timings, executing primitive plans)."""

from __future__ import annotations

import dataclasses
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.robot import MOVE_AHEAD, TURN_LEFT, MoveResult, Robot


@dataclass
class AgentStats:
    decisions: int = 0
    planning_time_s: float = 0.0
    latencies: dict[str, list[float]] = field(default_factory=dict)  # per planning level, seconds
    simulations: list[int] = field(default_factory=list)  # per decision, where a planner reports it
    # called with the level as each decision starts, before its planning (e.g. to record the belief)
    on_decision: Callable[[str], None] | None = field(default=None, repr=False, compare=False)

    @contextmanager
    def timed(self, level: str):
        """Time one planning decision at ``level`` (e.g. "high", "low")."""
        if self.on_decision is not None:
            self.on_decision(level)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - t0
            self.latencies.setdefault(level, []).append(dt)
            self.planning_time_s += dt
            self.decisions += 1

    def median_latency(self) -> dict[str, float]:
        return {k: float(np.median(v)) for k, v in self.latencies.items() if v}


def with_overrides(options, overrides: dict, method: str):
    """A copy of the frozen options dataclass ``options`` with ``overrides`` (field -> value); an
    unknown field is a :class:`ConfigError` naming the known ones."""
    known = {f.name for f in dataclasses.fields(options)}
    bad = sorted(set(overrides) - known)
    if bad:
        raise ConfigError(f"unknown {method} option(s) {', '.join(bad)}; "
                          f"known: {', '.join(sorted(known))}")
    return dataclasses.replace(options, **overrides)


class Agent(ABC):
    """A search method. ``run`` acts until ``robot.done`` (it ends the mission with ``declare``)."""

    name: str = "agent"

    def __init__(self) -> None:
        self.stats = AgentStats()

    @abstractmethod
    def run(self, robot: Robot, rng: np.random.Generator) -> None: ...

    def belief_heatmap(self) -> np.ndarray | None:
        """Per grid cell, the agent's current belief that a target still missing is there (any
        non-negative scale), or None for an agent that keeps no such belief."""
        return None


def step(robot: Robot, primitive: int, occupancy: OccupancyMap | None = None) -> MoveResult:
    """Send one primitive to the robot and record a collision in the occupancy map."""
    if primitive == MOVE_AHEAD:
        result = robot.move_ahead()
    elif primitive == TURN_LEFT:
        result = robot.turn_left()
    else:
        result = robot.turn_right()
    if occupancy is not None:
        occupancy.update_move(result)
    return result


def execute(robot: Robot, primitives: Iterable[int], occupancy: OccupancyMap | None = None) -> bool:
    """Run primitives until one collides or the mission ends; True when all ran cleanly."""
    for p in primitives:
        if robot.done:
            return False
        if step(robot, p, occupancy).collided:
            return False
    return True
