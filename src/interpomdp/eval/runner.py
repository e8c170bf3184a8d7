"""Run one episode: a house, a seed and a method in, the paper's metrics out.

Seeding: the episode (clutter, targets, start pose) comes from ``seed`` alone, so every method meets the
same episode; the agent and the simulator's noise draw from their own streams of the same seed.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from interpomdp.agents import agent_class
from interpomdp.errors import ConfigError
from interpomdp.eval.trace import TraceRecorder
from interpomdp.sim.robot import SensorSpec
from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
from interpomdp.world.episode import Episode, EpisodeConfig, make_episode
from interpomdp.world.grid import HouseGrid
from interpomdp.world.procthor import load_house

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunConfig:
    """Everything but the house, method and seed that shapes an episode."""

    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    cell: float = 0.25
    agent_options: dict = field(default_factory=dict)


@dataclass
class EpisodeOutcome:
    result: dict  # the JSON record of ``interpomdp run --json``
    simulator: Simulator
    agent: object
    trace: TraceRecorder | None = None  # what was recorded, when a trace was asked for


def load_grid(house: str | Path | None = None, generate: int | None = None,
              cell: float = 0.25) -> HouseGrid:
    """The rasterised house: a ProcTHOR JSON path, a generator seed, or (neither) the default house."""
    if house is not None and generate is not None:
        raise ConfigError("give a house file or a generator seed, not both")
    if house is not None:
        h = load_house(house)
    else:
        from interpomdp.world.generator import DEFAULT_SEED, generated_house

        h = generated_house(DEFAULT_SEED if generate is None else generate)
    grid = HouseGrid.from_house(h, cell)
    grid.check_connected()
    return grid


def episode_for(grid: HouseGrid, seed: int, config: RunConfig = RunConfig()) -> Episode:
    ep_config = replace(config.episode, depth_m=config.sim.sensor.depth_m)
    return make_episode(grid, np.random.default_rng([seed, 0]), ep_config, seed=seed)


def run_episode(grid: HouseGrid, method: str, seed: int = 0, config: RunConfig = RunConfig(),
                episode: Episode | None = None,
                trace: str | Path | TraceRecorder | None = None) -> EpisodeOutcome:
    """Run ``method`` on one seeded episode of ``grid``'s house until it declares or runs out;
    with ``trace`` (a file, or a recorder), record the episode's trace (:mod:`interpomdp.eval.trace`)."""
    cls = agent_class(method)
    episode = episode if episode is not None else episode_for(grid, seed, config)
    sim = Simulator(episode, config.sim, np.random.default_rng([seed, 2]))
    options = dict(config.agent_options)
    if getattr(cls, "privileged", False):  # the Oracle: told the ground truth, by design
        options["episode"] = episode
    agent = cls(**options)
    robot = robot_for(sim)
    recorder = trace if isinstance(trace, TraceRecorder) or trace is None else TraceRecorder(trace)
    if recorder is not None:
        recorder.start(sim, method, seed)
        robot = recorder.wrap(robot)
        recorder.watch(agent)
    t0 = time.perf_counter()
    try:
        agent.run(robot, np.random.default_rng([seed, 1]))
        if not sim.done:
            log.warning("%s returned without declaring; declaring for it", method)
            robot.declare()
    except BaseException:
        if recorder is not None:
            recorder.close()
        raise
    wall = time.perf_counter() - t0
    m = sim.metrics.as_dict()
    stats = agent.stats
    result = {
        "method": method,
        "house": grid.name,
        "seed": seed,
        "success": m["success"],
        "end_reason": m["end_reason"],
        "targets": m["targets"],
        "total": m["total"],
        "wall_time_s": round(wall, 4),
        "planning_time_s": round(stats.planning_time_s, 4),
        "decisions": stats.decisions,
        "median_latency_s": {k: round(v, 5) for k, v in stats.median_latency().items()},
    }
    if recorder is not None:
        recorder.finish(result)
    return EpisodeOutcome(result, sim, agent, recorder)


def sensor_config(fov_deg: float = 90.0, depth_m: float = 2.0) -> SimConfig:
    return SimConfig(sensor=SensorSpec(fov_deg=fov_deg, depth_m=depth_m, found_m=depth_m))
