"""The semantic map M_s: floor tiles, the location prior, and which locations the high level offers."""

from __future__ import annotations

import numpy as np
import pytest

from house_fixtures import TRAIN_1, requires_real_houses
from interpomdp.agents.inter_pomdp import InterPOMDPAgent
from interpomdp.knowledge.commonsense import CommonsenseModel
from interpomdp.knowledge.household import FLOOR
from interpomdp.maps.semantic import SemanticMap, floor_tiles
from interpomdp.sim.simulator import SimConfig, Simulator, robot_for
from interpomdp.world.episode import episode_for
from interpomdp.world.grid import HEADINGS
from interpomdp.world.houses import load_grid

pytestmark = requires_real_houses


@pytest.fixture(scope="module")
def grid():
    return load_grid(TRAIN_1)


def test_floor_tiles_partition_the_floor_without_slivers():
    room = np.argwhere(np.ones((23, 17), bool))
    tiles = floor_tiles(room, 6)
    cells = np.concatenate(tiles)
    assert len(cells) == len(room) and len({tuple(c) for c in cells}) == len(room)
    assert min(len(t) for t in tiles) >= 12 and max(len(t) for t in tiles) <= 6 * 6 + 2 * 6 * 5
    assert len(floor_tiles(room, None)) == 1
    assert len(floor_tiles(np.argwhere(np.ones((1, 40), bool)), 6)) == 1  # a 1-cell-wide corridor


def test_tiling_keeps_each_rooms_floor_prior(grid):
    known = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0))).known
    model = CommonsenseModel()
    targets = ["Plunger", "Spoon"]
    whole, tiled = SemanticMap(known), SemanticMap(known, floor_tile=6)
    assert len(tiled) > len(whole)
    p_whole, p_tiled = whole.prior(model, targets), tiled.prior(model, targets)
    for room in range(len(known.rooms)):
        a = [loc.index for loc in whole.locations if loc.type == FLOOR and loc.room == room]
        b = [loc.index for loc in tiled.locations if loc.type == FLOOR and loc.room == room]
        np.testing.assert_allclose(p_whole[:, a].sum(1), p_tiled[:, b].sum(1))
    # the floor weighs what the relation model says of each type: plungers live there, spoons do not
    floor = np.array([loc.type == FLOOR for loc in whole.locations])
    share = p_whole[:, floor].sum(1) / p_whole.sum(1)
    assert share[0] > 5 * share[1]


def test_a_location_with_one_unseen_cell_is_still_offered(grid):
    """A one-cell side table, or the last unseen cell of a toilet, is often where the target is."""
    sim = Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0))
    robot = robot_for(sim)
    agent = InterPOMDPAgent()
    m = agent._start(robot, np.random.default_rng(0))
    here = robot.pose.row * robot.known.shape[1] + robot.pose.col
    graph = m.nav_graph()
    dist = graph.cell_distances(np.array([here]))[0]
    small = next(loc for loc in m.sem.locations
                 if loc.type != FLOOR and len(loc.cells) >= 3
                 and m.vantage.standing(loc.index).reshape(-1)[np.isfinite(dist)].any())
    m.sem.seen[small.cells[1:, 0], small.cells[1:, 1]] = True
    m.sem.unseen[small.index] = 1.0
    m.beliefs.prior[:, small.index] *= 1e6  # every target is almost surely on its last cell
    action, _ = agent._plan_high(m, list(range(len(m.targets))))
    kind, (where, vantage) = action
    assert (kind, where) == ("navigate", small.index)
    assert m.vantage.standing(small.index).reshape(-1)[vantage]  # it sees that cell


def test_vantage_points_move_when_an_obstacle_turns_up_near_the_location(grid):
    from interpomdp.maps.occupancy import OccupancyMap
    from interpomdp.maps.vantage import VantagePoints

    known = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0))).known
    sem, occ = SemanticMap(known, floor_tile=6), OccupancyMap(known)
    vantage = VantagePoints(sem, occ)
    loc = next(loc.index for loc in sem.locations if loc.type == "Fridge")
    mask, _ = vantage.views(loc)
    # clutter found on the free cell nearest the fridge hides it from the cells behind
    free = np.argwhere(mask & ~occ.static_blocked)
    cells = sem.locations[loc].cells
    near = free[np.argmin(np.abs(free[:, None] - cells[None]).sum(-1).min(1))]
    far = np.argwhere(~occ.static_blocked)[0]
    assert np.abs(far - cells).sum(1).min() > 3 * known.depth_cells
    # a pose two cells from that clutter, facing it
    pose = next((r, c, h) for h, (dr, dc) in enumerate(HEADINGS)
                for r, c in [tuple(near - 2 * np.array([dr, dc]))]
                if not occ.static_blocked[r, c] and not occ.static_blocked[tuple(near - (dr, dc))])
    fan = vantage.seen_from(*pose)
    occ.obstacle[tuple(far)] = True
    occ.version += 1
    assert vantage.views(loc)[0] is mask  # far away: nothing to recompute
    assert vantage.seen_from(*pose) is fan  # nor to recast
    occ.obstacle[tuple(near)] = True
    occ.version += 1
    moved, _ = vantage.views(loc)
    assert vantage.near_obstacles(loc) == 1 and moved.sum() < mask.sum()
    assert len(vantage.seen_from(*pose)) < len(fan)  # the clutter hides what is behind it


def test_missions_in_one_house_share_only_what_the_known_map_decides(grid):
    from interpomdp.maps.occupancy import OccupancyMap
    from interpomdp.maps.vantage import HouseViews, VantagePoints

    HouseViews.kept.clear()
    known = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0))).known
    first = VantagePoints(SemanticMap(known, floor_tile=6), OccupancyMap(known))
    loc = next(loc.index for loc in first.sem.locations if loc.type == "Fridge")
    mask, share = first.views(loc)
    pose = (*(int(v) for v in np.argwhere(mask & ~first.occ.static_blocked)[0]), 0)
    fan = first.seen_from(*pose)
    assert not (mask.flags.writeable or share.flags.writeable or fan.flags.writeable)
    # another episode of the house: its known map is the same, so it starts from those views
    known_2 = robot_for(Simulator(episode_for(grid, 1), SimConfig(), np.random.default_rng(1))).known
    second = VantagePoints(SemanticMap(known_2, floor_tile=6), OccupancyMap(known_2))
    assert second.views(loc)[0] is mask and second.seen_from(*pose) is fan
    # what the mission itself has found is never shared: an obstacle near the location, a look at it
    second.occ.obstacle[tuple(np.argwhere(mask & ~second.occ.static_blocked)[1])] = True
    second.occ.version += 1
    assert second.views(loc)[0] is not mask and first.views(loc)[0] is mask
    second.sem.observe(np.ravel_multi_index(second.sem.locations[loc].cells[:1].T, known.shape))
    assert second.views(loc)[0] is not mask
    # another tiling is another set of locations: nothing shared
    third = VantagePoints(SemanticMap(known, floor_tile=None), OccupancyMap(known))
    assert third._house is not first._house


def test_a_partly_seen_locations_viewpoints_from_the_shared_cells_seen_from_are_viewpoints(grid):
    from interpomdp.maps.occupancy import OccupancyMap
    from interpomdp.maps.vantage import MAX_VIEW_TARGETS, VantagePoints
    from interpomdp.maps.viewpoints import viewpoints

    known = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0))).known
    sem, occ = SemanticMap(known, floor_tile=6), OccupancyMap(known)
    rng = np.random.default_rng(0)
    occ.obstacle[tuple(np.argwhere(~occ.static_blocked)[0])] = True  # one obstacle, far from most
    occ.version += 1
    sem.observe(np.flatnonzero(rng.random(known.shape) < 0.3))
    vantage = VantagePoints(sem, occ)
    partly = [loc.index for loc in sem.locations if 0 < sem.unseen[loc.index] < sem.size[loc.index]]
    assert len(partly) > 5
    for loc in partly:
        cells = sem.unseen_cells(loc)
        mask, coverage = viewpoints(occ.visibility_codes(), cells, ~occ.static_blocked,
                                    known.depth_cells, max_targets=MAX_VIEW_TARGETS)
        got_mask, got_share = vantage.views(loc)
        assert np.array_equal(got_mask, mask)
        assert np.array_equal(got_share, coverage / min(len(cells), MAX_VIEW_TARGETS))


def test_facing_is_the_heading_of_least_wrapped_angle_to_the_nearest_targets_mean_offset():
    from interpomdp.maps.viewpoints import _ANGLES, facing

    rng = np.random.default_rng(0)
    for _ in range(2000):
        targets = rng.integers(0, 30, (int(rng.integers(1, 40)), 2))
        cell = tuple(int(v) for v in rng.integers(0, 30, 2))
        d = targets - np.asarray(cell, float)
        dist = np.hypot(d[:, 0], d[:, 1])
        near = d[dist <= dist.min() + 2.0]
        angle = np.arctan2(near[:, 0].mean(), near[:, 1].mean())
        expected = int(np.argmin(np.abs(np.angle(np.exp(1j * (_ANGLES - angle))))))
        assert facing(cell, targets) == expected


def test_a_locations_fan_checked_headings_are_shared_per_house_only_while_none_of_it_is_seen(grid):
    from interpomdp.maps.occupancy import OccupancyMap
    from interpomdp.maps.vantage import HouseViews, VantagePoints

    HouseViews.kept.clear()
    known = robot_for(Simulator(episode_for(grid, 0), SimConfig(), np.random.default_rng(0))).known
    first = VantagePoints(SemanticMap(known, floor_tile=6), OccupancyMap(known))
    loc = next(loc.index for loc in first.sem.locations if loc.type == "Fridge")
    everywhere = np.zeros(known.shape[0] * known.shape[1])  # every cell one step away
    poses = first.poses(loc, everywhere)
    assert poses and all(v.share > 0 for v in poses)
    second = VantagePoints(SemanticMap(known, floor_tile=6), OccupancyMap(known))
    assert second.poses(loc, everywhere) == poses
    assert second._looks_at(loc) is first._looks_at(loc)
    second.sem.observe(np.ravel_multi_index(second.sem.locations[loc].cells[:1].T, known.shape))
    assert second._looks_at(loc) is not first._looks_at(loc)
