"""One search mission's ground truth: a rasterised house, seeded clutter, the targets and a start pose.

Everything here is drawn from one ``numpy.random.Generator``, so a (house, seed) pair fixes the episode
for every method that is compared on it. A run's seed has three streams (:func:`seed_stream`): the
episode, the agent and the simulator's noise each draw from their own.

The clutter (``EpisodeConfig.clutter_model``, shared by every method) follows
:mod:`interpomdp.world.clutter`: ``clutter`` x the free floor cells get one-cell floor objects (boxes,
bins, plants, toys, boots; a chair where the cell is beside a table or desk), beside furniture, along
walls, a few on the open floor, none at doors and none cutting a room off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from interpomdp.errors import ConfigError, did_you_mean
from interpomdp.world.clutter import clutter_prior, placement_masks
from interpomdp.world.grid import HEADINGS, HouseGrid
from interpomdp.world.house import Item
from interpomdp.world.visibility import DEPTH_M, sees

CLUTTER_TYPES = ("Box", "GarbageCan", "HousePlant", "BasketBall", "Dumbbell", "LaundryHamper",
                 "TeddyBear", "Boots")
SEATED = ("DiningTable", "Desk", "CoffeeTable")  # furniture a chair beside it is pulled up to


@dataclass(frozen=True)
class EpisodeConfig:
    num_targets: int = 3
    target_types: tuple[str, ...] | None = None  # None: drawn from the house's observable objects
    clutter: float = 0.02  # extra one-cell obstacles, as a share of the free floor cells
    clutter_model: str = "placed"  # one of world.clutter.CLUTTER_MODELS
    depth_m: float = DEPTH_M  # camera depth, used to keep every target observable
    start: str = "random"  # "random" reachable cell and heading, or "house" (metadata.agent)


@dataclass(frozen=True, eq=False)
class Episode:
    """Ground truth of one mission. Only the simulator reads it; agents never see it."""

    grid: HouseGrid
    obstacles: tuple[Item, ...]  # the house's floor objects, then the seeded clutter
    obstacle: np.ndarray  # int16 layer: index into ``obstacles``, -1 none
    targets: tuple[str, ...]  # target object types, in the order given to the robot
    target_objects: tuple[tuple[int, ...], ...]  # per target: indices of its instances (house.objects)
    start: tuple[int, int, int]  # (row, col, heading)
    seed: int | None = None

    @property
    def house(self):
        return self.grid.house

    @property
    def passable(self) -> np.ndarray:
        return self.grid.free & (self.obstacle < 0)

    def visibility_codes(self) -> np.ndarray:
        return self.grid.visibility_codes(self.obstacle, len(self.house.furniture))


def observable_objects(grid: HouseGrid, obstacle: np.ndarray, reachable: np.ndarray,
                       depth_cells: float) -> np.ndarray:
    """Bool per small object: seen from some reachable cell with the given obstacles in place."""
    codes = grid.visibility_codes(obstacle, len(grid.house.furniture))
    viewers = np.argwhere(reachable)
    out = np.zeros(len(grid.house.objects), bool)
    for i, cell in enumerate(grid.object_cells):
        r, c = cell
        near = np.abs(viewers[:, 0] - r) + np.abs(viewers[:, 1] - c) <= 2 * depth_cells
        out[i] = bool(sees(codes, viewers[near], (int(r), int(c)), depth_cells).any())
    return out


def make_episode(grid: HouseGrid, rng: np.random.Generator, config: EpisodeConfig = EpisodeConfig(),
                 seed: int | None = None) -> Episode:
    """Draw clutter, targets and a start pose for ``grid``'s house."""
    house = grid.house
    depth = config.depth_m / grid.geometry.cell
    if config.num_targets < 1:
        raise ConfigError(f"num_targets must be at least 1, got {config.num_targets}")
    obstacle = grid.obstacle.copy()
    obstacles = list(house.obstacles)
    reachable = grid.check_connected(grid.free & (obstacle < 0))

    want = round(config.clutter * float(reachable.sum()))
    for r, c, kind in _clutter_spots(grid, reachable, config.clutter_model, config.clutter, rng):
        if want == 0:
            break
        if not reachable[r, c]:
            continue
        trial = obstacle.copy()
        trial[r, c] = len(obstacles)
        passable = grid.free & (trial < 0)
        if not _still_connected(grid, passable, reachable, (r, c)):
            continue
        x, z = grid.geometry.to_world(r, c)
        kind = kind if kind else str(rng.choice(CLUTTER_TYPES))
        obstacles.append(Item(f"Clutter|{len(obstacles)}", kind, "",
                              grid.room_ids[grid.room[r, c]], (x, z),
                              (grid.geometry.cell, grid.geometry.cell)))
        obstacle = trial
        reachable = reachable & passable
        want -= 1
    reachable = grid.check_connected(grid.free & (obstacle < 0))

    observable = observable_objects(grid, obstacle, reachable, depth)
    by_type: dict[str, list[int]] = {}
    for i, o in enumerate(house.objects):
        if observable[i]:
            by_type.setdefault(o.type, []).append(i)
    targets = _choose_targets(house, by_type, config, rng)
    target_objects = tuple(tuple(by_type[t]) for t in targets)

    start = _start_pose(grid, reachable, config, rng)
    return Episode(grid, tuple(obstacles), obstacle, targets, target_objects, start, seed)


def _clutter_spots(grid: HouseGrid, reachable: np.ndarray, model: str, density: float,
                   rng: np.random.Generator):
    """Cells to try for clutter pieces, in order: ``(row, col, type or "")`` ("" draws a type).

    "placed": a weighted random order (Efraimidis-Spirakis keys) by :func:`clutter_prior`, so the
    pieces land where the prior expects them; a chair where the cell is beside a table or desk.
    "uniform": a plain random order over the cells clear of doors.
    """
    if model == "uniform":
        spots = np.argwhere(reachable & placement_masks(grid, model)["open"])
        for r, c in spots[rng.permutation(len(spots))]:
            yield int(r), int(c), ""
        return
    weight = clutter_prior(grid, max(density, 1e-3), model) * reachable
    spots = np.argwhere(weight > 0)
    keys = rng.exponential(size=len(spots)) / weight[spots[:, 0], spots[:, 1]]
    seated = [i for i, f in enumerate(grid.house.furniture) if f.type in SEATED]
    at_table = ndimage.binary_dilation(np.isin(grid.furniture, seated), np.ones((3, 3), bool))
    for r, c in spots[np.argsort(keys, kind="stable")]:
        yield int(r), int(c), "Chair" if at_table[r, c] else ""


def _choose_targets(house, by_type: dict[str, list[int]], config: EpisodeConfig,
                    rng: np.random.Generator) -> tuple[str, ...]:
    if config.target_types is not None:
        present = {o.type for o in house.objects}
        for t in config.target_types:
            if t not in present:
                known = ", ".join(sorted(present))
                raise ConfigError(f"target type {t!r} is not in house {house.name}"
                                  f"{did_you_mean(t, present)}; its object types: {known}")
            if t not in by_type:
                raise ConfigError(f"target type {t!r} cannot be seen from anywhere the robot can "
                                  f"reach in house {house.name}")
        if len(set(config.target_types)) != len(config.target_types):
            raise ConfigError(f"duplicate target types in {config.target_types}")
        return tuple(config.target_types)
    types = sorted(by_type)
    if len(types) < config.num_targets:
        raise ConfigError(f"house {house.name} has only {len(types)} observable object types, "
                          f"fewer than the {config.num_targets} targets asked for")
    picks = rng.choice(len(types), size=config.num_targets, replace=False)
    return tuple(types[i] for i in picks)


def _start_pose(grid: HouseGrid, reachable: np.ndarray, config: EpisodeConfig,
                rng: np.random.Generator) -> tuple[int, int, int]:
    if config.start == "house" and grid.house.agent_start is not None:
        x, z, yaw = grid.house.agent_start
        r, c = grid.geometry.to_cell(x, z)
        if grid.geometry.inside(r, c) and reachable[r, c]:
            # Unity yaw 0 faces +z, 90 faces +x; our heading 0 faces +x, counter-clockwise
            heading = round((90.0 - yaw) / 45.0) % 8
            return int(r), int(c), heading
    elif config.start not in ("random", "house"):
        raise ConfigError(f"start must be 'random' or 'house', got {config.start!r}")
    cells = np.argwhere(reachable & ~_near(grid.opening, 1))
    r, c = cells[rng.integers(len(cells))]
    return int(r), int(c), int(rng.integers(len(HEADINGS)))


def _near(mask: np.ndarray, radius: int) -> np.ndarray:
    return ndimage.binary_dilation(mask, iterations=radius) if radius else mask


def _still_connected(grid: HouseGrid, passable: np.ndarray, reachable: np.ndarray,
                     cell: tuple[int, int]) -> bool:
    """Whether removing ``cell`` keeps the reachable region in one piece (checked locally first)."""
    r, c = cell
    ring = [(r + dr, c + dc) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0))]
    ring = [(a, b) for a, b in ring if passable[a, b]]
    if len(ring) <= 1:
        return True
    labels, _ = grid.components(passable & reachable)
    return len({labels[a, b] for a, b in ring}) == 1


EPISODE_STREAM, AGENT_STREAM, SIM_STREAM = 0, 1, 2  # the streams of a run's seed


def seed_stream(seed: int, stream: int) -> np.random.Generator:
    """The Generator of one stream of a run's seed (``EPISODE_STREAM``, ``AGENT_STREAM``,
    ``SIM_STREAM``), so a method's own draws never shift the episode another method meets."""
    return np.random.default_rng([seed, stream])


def episode_for(grid: HouseGrid, seed: int, config: EpisodeConfig = EpisodeConfig()) -> Episode:
    """The episode of ``seed`` in ``grid``'s house: the same for every method given that seed."""
    return make_episode(grid, seed_stream(seed, EPISODE_STREAM), config, seed=seed)
