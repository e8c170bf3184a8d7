"""Run one episode: a house, a seed and a method in, the paper's metrics out.

Seeding: the episode (clutter, targets, start pose) comes from ``seed`` alone, so every method meets the
same episode; the agent and the simulator's noise draw from their own streams of the same seed.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from interpomdp.agents import agent_class, make_agent
from interpomdp.eval.trace import TraceRecorder
from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
from interpomdp.world.episode import (
    AGENT_STREAM,
    SIM_STREAM,
    Episode,
    EpisodeConfig,
    episode_for,
    seed_stream,
)
from interpomdp.world.grid import CELL_M, HouseGrid

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunConfig:
    """Everything but the house, method and seed that shapes an episode."""

    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    cell: float = CELL_M
    agent_options: dict = field(default_factory=dict)

    @property
    def episode_config(self) -> EpisodeConfig:
        """The episode's settings, its camera depth the simulator's (targets stay observable)."""
        return replace(self.episode, depth_m=self.sim.sensor.depth_m)


@dataclass
class EpisodeOutcome:
    result: dict  # the JSON record of ``interpomdp run --json``
    simulator: Simulator
    agent: object
    trace: TraceRecorder | None = None  # what was recorded, when a trace was asked for


def run_episode(grid: HouseGrid, method: str, seed: int = 0, config: RunConfig = RunConfig(),
                episode: Episode | None = None,
                trace: str | Path | TraceRecorder | None = None,
                progress: bool = False) -> EpisodeOutcome:
    """Run ``method`` on one seeded episode of ``grid``'s house until it declares or runs out;
    with ``trace`` (a file, or a recorder), record the episode's trace (:mod:`interpomdp.eval.trace`);
    with ``progress``, count the steps and finds on stderr while it runs, when stderr is a terminal."""
    agent_class(method)  # an unknown method fails before any work
    episode = episode if episode is not None else episode_for(grid, seed, config.episode_config)
    sim = Simulator(episode, config.sim, seed_stream(seed, SIM_STREAM))
    agent = make_agent(method, episode, **config.agent_options)
    robot = robot_for(sim)
    recorder = trace if isinstance(trace, TraceRecorder) or trace is None else TraceRecorder(trace)
    if recorder is not None:
        recorder.start(sim, method, seed)
        robot = recorder.wrap(robot)
        recorder.watch(agent)
    bar = _progress_bar(sim, method, grid.name, progress)
    if bar is not None:
        robot = _CountingRobot(robot, lambda: _advance(bar, sim))
    t0 = time.perf_counter()
    try:
        agent.run(robot, seed_stream(seed, AGENT_STREAM))
        if not sim.done:
            log.warning("%s returned without declaring; declaring for it", method)
            robot.declare()
    except BaseException:
        if recorder is not None:
            recorder.close()
        raise
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    result = episode_record(method, grid.name, seed, sim.metrics.as_dict(), wall, agent.stats)
    if recorder is not None:
        recorder.finish(result)
    return EpisodeOutcome(result, sim, agent, recorder)


def episode_record(method: str, house: str, seed: int, metrics: dict, wall_s: float, stats) -> dict:
    """The JSON record of one mission (``interpomdp run --json``): the simulator's metrics
    (:meth:`~interpomdp.sim.metrics.Metrics.as_dict`), the wall time and the agent's planning stats."""
    return {
        "method": method,
        "house": house,
        "seed": seed,
        "success": metrics["success"],
        "end_reason": metrics["end_reason"],
        "targets": metrics["targets"],
        "total": metrics["total"],
        "wall_time_s": round(wall_s, 4),
        "planning_time_s": round(stats.planning_time_s, 4),
        "decisions": stats.decisions,
        "median_latency_s": {k: round(v, 5) for k, v in stats.median_latency().items()},
    }


def _progress_bar(sim: Simulator, method: str, house: str, enabled: bool):
    """A tqdm bar on stderr counting the steps, or None (not asked for, or stderr no terminal)."""
    if not enabled:
        return None
    from tqdm import tqdm

    # the finds from the first line on: a mission shorter than tqdm's redraw interval shows no other
    bar = tqdm(total=sim.config.step_limit, desc=f"{method} on {house}", unit="step", leave=False,
               disable=None, bar_format="{desc}: step {n} (limit {total}){postfix} [{elapsed}]",
               postfix=_finds(sim))
    return None if bar.disable else bar


def _finds(sim: Simulator) -> str:
    return f"{len(sim.found)} of {len(sim.episode.targets)} targets found"


def _advance(bar, sim: Simulator) -> None:
    m = sim.metrics
    bar.set_postfix_str(_finds(sim), refresh=False)
    bar.update(m.nav_steps + m.detections - bar.n)  # redraws at most ten times a second


class _CountingRobot:
    """A robot that passes every call on and calls ``after`` once each action is done."""

    def __init__(self, robot, after):
        self._robot, self._after = robot, after

    def __getattr__(self, name):  # known, pose, found, done, steps_left
        return getattr(self._robot, name)

    def _then(self, result):
        self._after()
        return result

    def move_ahead(self):
        return self._then(self._robot.move_ahead())

    def turn_left(self):
        return self._then(self._robot.turn_left())

    def turn_right(self):
        return self._then(self._robot.turn_right())

    def sense(self):
        return self._then(self._robot.sense())

    def declare(self):
        return self._then(self._robot.declare())
