"""A Gymnasium environment around the simulator: ``gymnasium.make("interpomdp/HouseSearch-v0")``.

Importing :mod:`interpomdp.envs` registers the environment (Gymnasium 1.x loads no plugins by itself),
or name the module in the id: ``gymnasium.make("interpomdp.envs:interpomdp/HouseSearch-v0")``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from interpomdp.errors import ConfigError
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.robot import (
    REWARD_ACTION,
    REWARD_COLLISION,
    MoveResult,
    Observation,
    declare_reward,
)
from interpomdp.sim.simulator import SimConfig, Simulator, robot_for, sensor_config
from interpomdp.world.assets import default_assets
from interpomdp.world.episode import SIM_STREAM, EpisodeConfig, episode_for, seed_stream
from interpomdp.world.grid import CELL_M
from interpomdp.world.houses import load_grid
from interpomdp.world.visibility import DEPTH_M, FOV_DEG

ENV_ID = "interpomdp/HouseSearch-v0"

MOVE_AHEAD, TURN_LEFT, TURN_RIGHT, SENSE, DECLARE = range(5)
ACTIONS = ("move_ahead", "turn_left", "turn_right", "sense", "declare")

# codes of the observation's "map" layer
UNKNOWN, FREE_SEEN, STATIC_OCCUPIED, OBSTACLE_SEEN = range(4)




class HouseSearchEnv(gym.Env):
    """Multi-object search in one house, the paper's problem as a Gymnasium environment.

    Each :meth:`reset` starts a new mission (clutter, targets, start pose) in the same house,
    drawn by :func:`interpomdp.world.episode.episode_for` from the reset seed; the spaces are fixed
    by the house and ``num_targets``.

    **Actions** (``Discrete(5)``): 0 move_ahead, 1 turn_left, 2 turn_right (45 degrees), 3 sense,
    4 declare.

    **Observation** (``Dict``), only what the robot itself knows (no ground truth):

    - ``"pose"``: ``MultiDiscrete([rows, cols, 8])``: the robot's cell and heading (0 = +x, counter-
      clockwise in 45 degree steps).
    - ``"map"``: ``Box(0, 3, (rows, cols), uint8)``: 0 unknown (free on the static map, never seen),
      1 seen free, 2 static occupied (wall, furniture, outside the house: known from the start),
      3 obstacle discovered (seen by a Sense or bumped into).
    - ``"targets"``: ``MultiDiscrete([n_types] * num_targets)``: the target object types, as indices
      into :attr:`object_types`.
    - ``"found"``: ``MultiBinary(num_targets)``: which targets have been found.

    **Reward** (the paper's model): -1 for every motion primitive and every Sense, a further -10
    when a move collides with an obstacle, +100 for a Declare once every target is found, -100 for a
    Declare before that.

    **Episode end**: ``terminated`` on Declare; ``truncated`` when the simulator's step limit
    (primitives plus Senses) runs out before a Declare.

    **Info**: ``targets`` (type names), ``steps_left``; after a move ``collided``; after a Sense
    ``newly_found``; at the end ``success`` and ``metrics`` (the paper's metrics, per target in the
    order found).

    Args:
        house: a ProcTHOR house JSON path (neither this nor ``generate``: the default house).
        generate: a house-generator seed instead of a file.
        num_targets: targets per mission.
        fov_deg: camera field of view, degrees.
        depth_m: camera depth, metres (targets count as found within it).
        step_limit: primitives plus Senses before the mission is truncated.
        clutter: extra one-cell floor obstacles, as a share of the free floor cells.
        cell: grid cell size, metres.
        render_mode: ``None`` or ``"rgb_array"`` (a top-down picture).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, house: str | Path | None = None, generate: int | None = None,
                 num_targets: int = 3, fov_deg: float = FOV_DEG, depth_m: float = DEPTH_M,
                 step_limit: int = 500, clutter: float = 0.02, cell: float = CELL_M,
                 render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if step_limit < 1:
            raise ConfigError(f"step_limit must be at least 1, got {step_limit}")
        self.render_mode = render_mode
        self.num_targets = num_targets
        self.grid = load_grid(house, generate, cell)
        self.sim_config: SimConfig = replace(sensor_config(fov_deg, depth_m), step_limit=step_limit)
        self.episode_config = EpisodeConfig(num_targets=num_targets, clutter=clutter, depth_m=depth_m)
        self.object_types: tuple[str, ...] = tuple(sorted(default_assets().types))
        self._type_index = {t: i for i, t in enumerate(self.object_types)}
        rows, cols = self.grid.shape
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.observation_space = spaces.Dict({
            "pose": spaces.MultiDiscrete([rows, cols, 8]),
            "map": spaces.Box(0, OBSTACLE_SEEN, (rows, cols), np.uint8),
            "targets": spaces.MultiDiscrete([len(self.object_types)] * num_targets),
            "found": spaces.MultiBinary(num_targets),
        })
        self._sim: Simulator | None = None

    # -- Gymnasium API ---------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start a mission. ``options={"episode": episode}`` replays a given
        :class:`~interpomdp.world.episode.Episode` of this house instead of drawing one."""
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31 - 1)) if seed is None else int(seed)
        episode = (options or {}).get("episode")
        if episode is None:
            episode = episode_for(self.grid, episode_seed, self.episode_config)
        elif (episode.grid.name, episode.grid.shape) != (self.grid.name, self.grid.shape) or len(
                episode.targets) != self.num_targets:
            raise ConfigError(f"the episode's house or target count ({len(episode.targets)}) "
                              "does not match this environment's")
        self._sim = Simulator(episode, self.sim_config, seed_stream(episode_seed, SIM_STREAM))
        self._robot = robot_for(self._sim)
        self._map = OccupancyMap(self._robot.known)
        self._mark_standing()
        return self._observation(), self._info()

    def step(self, action):
        if self._sim is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        action = int(action)
        if not 0 <= action < len(ACTIONS):
            raise ConfigError(f"action must be in 0..{len(ACTIONS) - 1}, got {action}")
        robot = self._robot
        info: dict[str, Any] = {}
        reward = 0.0
        terminated = False
        if action == DECLARE:
            success = robot.declare()
            reward = declare_reward(success)
            terminated = True
        elif action == SENSE:
            obs: Observation = robot.sense()
            self._map.update_sense(obs)
            reward = REWARD_ACTION
            info["newly_found"] = obs.newly_found
        else:
            result: MoveResult = (robot.move_ahead, robot.turn_left, robot.turn_right)[action]()
            self._map.update_move(result)
            self._mark_standing()
            reward = REWARD_ACTION + (REWARD_COLLISION if result.collided else 0.0)
            info["collided"] = result.collided
        truncated = robot.done and not terminated
        info.update(self._info())
        return self._observation(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An (H, W, 3) uint8 top-down picture with its legend: the house with every obstacle of the
        episode, the cells seen (blue), the target instances (stars, gold once found), the
        trajectory, the collisions and the robot."""
        if self.render_mode is None or self._sim is None:
            return None
        return self._render_array()

    # -- internals -------------------------------------------------------------------------------

    def _mark_standing(self) -> None:
        """The cell the robot stands on is known free."""
        self._map.seen[self._robot.pose.cell] = True

    def _observation(self) -> dict[str, np.ndarray]:
        pose = self._robot.pose
        known = np.full(self.grid.shape, UNKNOWN, np.uint8)
        known[self._map.seen] = FREE_SEEN
        known[self._map.static_blocked] = STATIC_OCCUPIED
        known[self._map.obstacle] = OBSTACLE_SEEN
        targets = self._robot.known.target_types
        found = self._robot.found
        return {
            "pose": np.array([pose.row, pose.col, pose.heading], np.int64),
            "map": known,
            "targets": np.array([self._type_index[t] for t in targets], np.int64),
            "found": np.array([t in found for t in targets], np.int8),
        }

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = {"targets": self._robot.known.target_types,
                                "steps_left": self._robot.steps_left}
        if self._robot.done:
            info["success"] = self._sim.metrics.success
            info["metrics"] = self._sim.metrics.as_dict()
        return info

    def _render_array(self) -> np.ndarray:
        import matplotlib.pyplot as plt
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        from interpomdp.viz.episode import COLLISION_STYLE, PATH_COLOUR, count
        from interpomdp.viz.house import ZORDER, add_legend, draw_house, house_figure, legend_handles

        grid, sim = self.grid, self._sim
        geo = grid.geometry
        obstacles = sim.episode.obstacles  # the house's and the episode's clutter
        fig, ax = house_figure(grid.house, legend=True)
        try:
            draw_house(ax, grid.house, grid, show_objects=False, show_agent=False, obstacles=obstacles)
            x0, z0 = geo.origin
            extent = (x0, x0 + geo.shape[1] * geo.cell, z0, z0 + geo.shape[0] * geo.cell)
            seen = np.ma.masked_where(~(self._map.seen & ~self._map.blocked), self._map.seen)
            ax.imshow(seen, origin="lower", extent=extent, cmap="Blues", vmin=0, vmax=3,
                      alpha=0.45, zorder=ZORDER["overlay"], interpolation="nearest")
            for k, instances in enumerate(sim.episode.target_objects):
                found = sim.episode.targets[k] in sim.found
                pts = np.array([geo.to_world(*grid.object_cells[i]) for i in instances])
                ax.scatter(pts[:, 0], pts[:, 1], marker="*", s=160, edgecolor="k",
                           color="gold" if found else "white", zorder=ZORDER["overlay"] + 2)
            path = np.array([geo.to_world(p.row, p.col) for p in sim.trajectory])
            ax.plot(path[:, 0], path[:, 1], color=PATH_COLOUR, lw=1.4, zorder=ZORDER["overlay"] + 1)
            if sim.collisions:
                bumps = np.array([geo.to_world(*cell) for _, cell in sim.collisions])
                ax.scatter(bumps[:, 0], bumps[:, 1], zorder=ZORDER["overlay"] + 3, **COLLISION_STYLE)
            pose = sim.trajectory[-1]
            ax.scatter(*path[-1], marker=(3, 0, -90 + 45 * pose.heading), s=110, color=PATH_COLOUR,
                       edgecolor="k", zorder=ZORDER["overlay"] + 3)
            add_legend(fig, ax, [
                Line2D([], [], ls="", marker=(3, 0, -90), ms=9, mfc=PATH_COLOUR, mec="k",
                       label="robot (points where it faces)"),
                Line2D([], [], color=PATH_COLOUR, lw=1.4, label="trajectory"),
                Patch(fc=plt.get_cmap("Blues")(1 / 3), alpha=0.6, label="cells seen"),
                Line2D([], [], ls="", marker="*", ms=11, mfc="white", mec="k",
                       label="target instance (gold once found)"),
                Line2D([], [], ls="", marker="X", ms=8, mfc="black", mec="white",
                       label="collision (the cell that stopped it)"),
                *legend_handles(grid.house, show_objects=False, show_agent=False, obstacles=obstacles)])
            m = sim.metrics
            ax.set_title(f"{grid.name}: found {len(sim.found)} of {len(sim.episode.targets)}; "
                         f"step {m.nav_steps + m.detections}: {m.nav_steps} navigation steps, "
                         f"{m.detections} Senses, {count(m.collisions, 'collision')}", fontsize=9)
            fig.canvas.draw()
            return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        finally:
            plt.close(fig)


def register_envs() -> None:
    """Register ``interpomdp/HouseSearch-v0`` with Gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="interpomdp.envs.house_search:HouseSearchEnv")


register_envs()
