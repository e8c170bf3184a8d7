"""The simulator and the robot interface: motion, collisions, the camera, metrics, mission end,
determinism, and that no ground truth leaks to an agent."""

from __future__ import annotations

import ast

import numpy as np
import pytest

from house_fixtures import REPO, TRAIN_1, hand_episode, requires_real_houses, two_room_house
from interpomdp.errors import ConfigError
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.robot import KnownMap, Robot, SensorSpec
from interpomdp.sim.simulator import EpisodeOver, SimConfig, Simulator, robot_for
from interpomdp.world.episode import SIM_STREAM, Episode, EpisodeConfig, episode_for, seed_stream
from interpomdp.world.grid import FloorPlan, HouseGrid
from interpomdp.world.house import House
from interpomdp.world.houses import load_grid
from interpomdp.world.procthor import house_from_json

# cells of two_room_house() at 0.25 m: room 1 is columns 2-16, room 2 columns 18-32, rows 2-12;
# the wall between them is column 17 with the door in rows 5-8.
MUG, APPLE, BOOK_OBSTACLE = (3, 13), (7, 29), (3, 20)  # the Book covers (3, 20) and (3, 21)
EAST, NORTH_EAST, WEST, SOUTH_WEST = 0, 1, 4, 5  # heading indices: 0 = +x, counter-clockwise


@pytest.fixture(scope="module")
def grid() -> HouseGrid:
    g = HouseGrid.from_house(house_from_json(two_room_house(), name="two-rooms"))
    g.check_connected()
    return g


def simulate(grid, start, targets=("Apple",), clutter=(), **config) -> Simulator:
    return Simulator(hand_episode(grid, start, targets, clutter), SimConfig(**config),
                     np.random.default_rng(0))


def test_fixture_geometry_is_what_the_tests_assume(grid):
    cells = {o.type: tuple(int(v) for v in grid.object_cells[i])
             for i, o in enumerate(grid.house.objects)}
    assert cells["Mug"] == MUG and cells["Apple"] == APPLE
    assert grid.obstacle[BOOK_OBSTACLE] >= 0
    assert grid.wall[3, 17] and grid.opening[6, 17] and grid.free[6, 17]
    assert grid.free[2:13, 18:33].sum() == 11 * 15 - (grid.furniture[2:13, 18:33] >= 0).sum()


# -- motion ----------------------------------------------------------------------------------------


def test_move_ahead_moves_one_cell_along_the_heading(grid):
    sim = simulate(grid, (7, 20, EAST))
    result = robot_for(sim).move_ahead()
    assert (result.pose.cell, result.pose.heading, result.collided) == ((7, 21), EAST, False)
    sim_ne = simulate(grid, (7, 20, NORTH_EAST))
    assert robot_for(sim_ne).move_ahead().pose.cell == (8, 21)
    assert sim.metrics.nav_steps == 1 and sim.metrics.collisions == 0


def test_turns_rotate_by_45_degrees_in_place(grid):
    sim = simulate(grid, (7, 20, EAST))
    robot = robot_for(sim)
    assert robot.turn_left().pose.heading == 1
    robot.turn_right()
    assert robot.turn_right().pose.heading == 7
    assert robot.pose.cell == (7, 20) and sim.metrics.nav_steps == 3


def test_collision_with_an_unknown_obstacle_keeps_the_pose_counts_and_reveals_it(grid):
    sim = simulate(grid, (7, 21, EAST), clutter=[(7, 22)])
    robot = robot_for(sim)
    known = OccupancyMap(robot.known)
    assert not known.blocked[7, 22]  # the robot did not know about it
    result = robot.move_ahead()
    assert result.collided and result.blocked_cell == (7, 22)
    assert robot.pose.cell == (7, 21) and robot.pose.heading == EAST
    assert sim.metrics.collisions == 1 and sim.metrics.nav_steps == 1
    known.update_move(result)
    assert known.blocked[7, 22]


def test_walls_block_moves_like_obstacles(grid):
    sim = simulate(grid, (7, 32, EAST))
    result = robot_for(sim).move_ahead()
    assert result.collided and result.blocked_cell == (7, 33) and result.pose.cell == (7, 32)


def test_a_diagonal_move_cannot_squeeze_past_a_blocked_corner(grid):
    for side in [(4, 21), (5, 20)]:
        sim = simulate(grid, (4, 20, NORTH_EAST), clutter=[side])
        result = robot_for(sim).move_ahead()
        assert result.collided and result.blocked_cell == side and result.pose.cell == (4, 20)
    assert robot_for(simulate(grid, (4, 20, NORTH_EAST))).move_ahead().pose.cell == (5, 21)


# -- the camera ------------------------------------------------------------------------------------


def test_sense_finds_a_target_in_the_fan_within_range(grid):
    sim = simulate(grid, (7, 25, EAST))
    robot = robot_for(sim)
    obs = robot.sense()
    assert obs.newly_found == ("Apple",) and robot.found == {"Apple"}
    (det,) = obs.targets
    assert det.cell == APPLE and det.distance_m == pytest.approx(1.0)
    table = next(f.index for f in robot.known.furniture if f.id == "SideTable|2|0")
    assert det.furniture == table
    assert sim.metrics.detections == 1 and sim.metrics.nav_steps == 0


def test_sense_misses_a_target_behind_the_camera(grid):
    obs = robot_for(simulate(grid, (7, 25, WEST))).sense()
    assert not obs.targets and not obs.newly_found
    assert all(d.type != "Apple" for d in obs.landmarks)


def test_sense_misses_a_target_beyond_the_camera_depth(grid):
    # 9 cells = 2.25 m, the default depth is 2 m
    obs = robot_for(simulate(grid, (7, 20, EAST))).sense()
    assert not obs.targets and all(d.type != "Apple" for d in obs.landmarks)
    deeper = SensorSpec(depth_m=2.5, found_m=2.5)
    assert robot_for(simulate(grid, (7, 20, EAST), sensor=deeper)).sense().newly_found == ("Apple",)


def test_a_target_seen_beyond_the_found_distance_is_only_a_landmark(grid):
    sim = simulate(grid, (7, 25, EAST), sensor=SensorSpec(depth_m=2.0, found_m=0.75))
    obs = robot_for(sim).sense()
    assert not obs.targets and not sim.found
    assert [d.type for d in obs.landmarks] == ["Apple"]


def test_walls_occlude_the_camera(grid):
    # the Mug is 6 cells (1.5 m) straight ahead, behind the wall between the rooms
    behind_wall = robot_for(simulate(grid, (3, 19, WEST), targets=("Mug",))).sense()
    assert not behind_wall.targets and all(d.type != "Mug" for d in behind_wall.landmarks)
    assert 3 * grid.shape[1] + 17 in behind_wall.seen  # the wall itself is seen
    assert 3 * grid.shape[1] + 16 not in behind_wall.seen
    same_room = robot_for(simulate(grid, (3, 8, EAST), targets=("Mug",))).sense()
    assert same_room.newly_found == ("Mug",)


def test_sense_reports_the_floor_obstacles_and_free_cells_in_view(grid):
    robot = robot_for(simulate(grid, (3, 18, EAST)))
    obs = robot.sense()
    book = np.flatnonzero(grid.obstacle.reshape(-1) >= 0)  # the Book lying on the floor
    assert book.size and set(book) <= set(obs.obstacle_cells)
    assert book.max() + 1 not in obs.seen  # the obstacle hides the cell behind it
    assert 3 * grid.shape[1] + 19 in obs.seen


def test_the_noisy_detector_misses_some_detections_reproducibly(grid):
    def first_sense_finds(seed: int) -> bool:
        sim = Simulator(hand_episode(grid, (7, 25, EAST)), SimConfig(detect_prob=0.3),
                        np.random.default_rng(seed))
        return bool(robot_for(sim).sense().newly_found)

    runs = [first_sense_finds(s) for s in range(20)]
    assert runs == [first_sense_finds(s) for s in range(20)]
    assert any(runs) and not all(runs)


# -- metrics and mission end -----------------------------------------------------------------------

APPLE_THEN_MUG = [  # from (7, 25) facing east, with a box at (7, 23)
    "move_ahead", "sense",  # Apple found: 1 step, 0 collisions, 1 detection
    "turn_left", "turn_left", "turn_left", "turn_left", "move_ahead", "move_ahead",
    "move_ahead",  # bumps into the box at (7, 23)
    "turn_right", "turn_right", "move_ahead",  # heading south (-z) to (6, 24)
    "turn_left", "turn_left", *["move_ahead"] * 9,  # west through the door to (6, 15)
    "turn_left", "sense",  # heading south-west: Mug found
]


def run_script(robot: Robot, script: list[str]) -> None:
    for action in script:
        getattr(robot, action)()


def test_metrics_count_per_target_in_the_order_found(grid):
    sim = simulate(grid, (7, 25, EAST), targets=("Mug", "Apple"), clutter=[(7, 23)])
    robot = robot_for(sim)
    run_script(robot, APPLE_THEN_MUG)
    assert robot.found == {"Mug", "Apple"}
    first, second = sim.metrics.per_target()
    second_part = APPLE_THEN_MUG[2:]
    assert (first.type, first.nav_steps, first.collisions, first.detections) == ("Apple", 1, 0, 1)
    assert (second.type, second.collisions, second.detections) == ("Mug", 1, 1)
    assert second.nav_steps == sum(a != "sense" for a in second_part)
    total = sim.metrics.as_dict()["total"]
    assert total == {"nav_steps": sum(a != "sense" for a in APPLE_THEN_MUG), "collisions": 1,
                     "detections": 2, "false_declarations": 0}


def test_declare_succeeds_once_every_target_is_found(grid):
    sim = simulate(grid, (7, 25, EAST))
    robot = robot_for(sim)
    robot.sense()
    assert robot.declare() is True
    assert robot.done and sim.metrics.success and sim.metrics.declared
    with pytest.raises(EpisodeOver):
        robot.move_ahead()


def test_declare_fails_while_a_target_is_missing(grid):
    sim = simulate(grid, (7, 25, EAST), targets=("Mug", "Apple"))
    robot = robot_for(sim)
    robot.sense()
    assert robot.declare() is False
    assert robot.done and not sim.metrics.success and "Mug" in sim.metrics.end_reason
    with pytest.raises(EpisodeOver):
        robot.sense()


def test_the_step_limit_ends_the_mission_cleanly(grid):
    sim = simulate(grid, (7, 20, EAST), targets=("Mug",), step_limit=3)
    robot = robot_for(sim)
    robot.turn_left()
    robot.move_ahead()
    assert not robot.done and robot.steps_left == 1
    robot.sense()
    assert robot.done and robot.steps_left == 0
    assert not sim.metrics.success and "step limit" in sim.metrics.end_reason
    with pytest.raises(EpisodeOver):
        robot.declare()
    (missed,) = sim.metrics.as_dict()["targets"]
    assert missed == {"type": "Mug", "found": False, "nav_steps": 2, "collisions": 0,
                      "detections": 1}


# -- determinism -----------------------------------------------------------------------------------


def _episode_bytes(ep: Episode) -> tuple:
    return (ep.obstacle.tobytes(), ep.targets, ep.target_objects, ep.start,
            tuple((o.id, o.type, o.center) for o in ep.obstacles))


def _replay(ep: Episode, seed: int) -> list:
    sim = Simulator(ep, SimConfig(detect_prob=0.7), seed_stream(seed, SIM_STREAM))
    robot = robot_for(sim)
    record = []
    for k in range(60):
        if k % 5 == 4:
            obs = robot.sense()
            record.append((obs.seen.tobytes(), obs.obstacle_cells.tobytes(),
                           tuple(d.cell for d in obs.targets + obs.landmarks)))
        else:
            record.append(robot.turn_left() if k % 7 == 0 else robot.move_ahead())
    return [*record, sim.metrics.as_dict()]


@pytest.mark.parametrize("source",
                         ["two-rooms", pytest.param("train_1", marks=requires_real_houses)])
def test_the_same_seed_gives_the_same_episode_byte_for_byte(grid, source):
    g = grid if source == "two-rooms" else load_grid(TRAIN_1)
    config = EpisodeConfig(num_targets=1 if source == "two-rooms" else 3)
    a, b = episode_for(g, 11, config), episode_for(g, 11, config)
    assert _episode_bytes(a) == _episode_bytes(b)
    assert _replay(a, 11) == _replay(b, 11)
    others = [_episode_bytes(episode_for(g, s, config)) for s in (12, 13, 14)]
    assert any(o != _episode_bytes(a) for o in others)


@requires_real_houses
def test_placed_clutter_keeps_doors_clear_and_stands_beside_furniture_and_walls():
    from scipy import ndimage

    from interpomdp.world.clutter import DOOR_CLEAR, clutter_prior

    g = load_grid(TRAIN_1)
    ring = np.ones((3, 3), bool)
    beside = ndimage.binary_dilation((g.furniture >= 0) | g.wall | (g.room < 0), ring)
    doors = ndimage.binary_dilation(g.opening, iterations=DOOR_CLEAR)
    placed, chairs = [], 0
    for seed in range(4):
        e = episode_for(g, seed)
        extra = e.obstacles[len(g.house.obstacles):]
        cells = np.argwhere(e.obstacle >= len(g.house.obstacles))
        assert len(cells) == round(0.02 * g.check_connected(g.free & (g.obstacle < 0)).sum())
        assert not doors[cells[:, 0], cells[:, 1]].any()
        placed.extend(beside[cells[:, 0], cells[:, 1]])
        chairs += sum(o.type == "Chair" for o in extra)
    free_beside = (beside & g.free & ~doors).sum() / (g.free & ~doors).sum()
    assert np.mean(placed) > 0.7 > free_beside  # most pieces beside something, unlike the floor
    assert chairs > 0  # train_1 has tables
    prior = clutter_prior(g, 0.02)
    assert prior.sum() == pytest.approx(0.02 * g.free.sum())
    assert prior[beside & g.free].mean() > 3 * prior[~beside & g.free & ~doors].mean()


def test_uniform_clutter_is_the_older_model_and_a_bad_model_is_refused(grid):
    e = episode_for(grid, 3, EpisodeConfig(num_targets=1, clutter_model="uniform"))
    near_door = np.argwhere(grid.opening)
    assert (e.obstacle >= 0).sum() >= (grid.obstacle >= 0).sum()
    assert near_door.size == 0 or not (e.obstacle[grid.opening] >= len(grid.house.obstacles)).any()
    with pytest.raises(ConfigError, match="clutter_model"):
        episode_for(grid, 3, EpisodeConfig(num_targets=1, clutter_model="x"))


# -- no ground truth through the robot interface ---------------------------------------------------

GROUND_TRUTH = (Simulator, Episode, HouseGrid, House)
ATOMS = (str, bytes, int, float, complex, bool, type(None), np.generic, type)


def reachable(root) -> list:
    """Everything reachable from ``root`` through public attributes and container items."""
    seen, stack, out = set(), [root], []
    while stack:
        obj = stack.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        out.append(obj)
        if isinstance(obj, ATOMS):
            continue
        if isinstance(obj, np.ndarray):
            if obj.dtype == object:
                stack.extend(obj.reshape(-1).tolist())
            continue
        if isinstance(obj, dict):
            stack.extend([*obj.keys(), *obj.values()])
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack.extend(obj)
        for name in dir(obj):
            if not name.startswith("_"):
                try:
                    stack.append(getattr(obj, name))
                except Exception:  # a property refusing to answer is not a leak
                    pass
    return out


def test_the_robot_and_what_it_returns_reach_no_ground_truth(grid):
    sim = simulate(grid, (7, 25, EAST), clutter=[(7, 27)])
    robot = robot_for(sim)
    assert isinstance(robot, Robot)
    returned = [robot.known, robot.sense(), robot.move_ahead(), robot.move_ahead(),
                robot.turn_left(), robot.sense()]
    leaks = [type(o).__name__ for o in reachable([robot, *returned]) if isinstance(o, GROUND_TRUTH)]
    assert leaks == []


def test_the_known_map_holds_no_obstacle_or_object_layer(grid):
    sim = simulate(grid, (7, 25, EAST), clutter=[(7, 27)])
    known: KnownMap = robot_for(sim).known
    assert type(known.plan) is FloorPlan
    for name in ("obstacle", "object_cells", "house"):
        assert not hasattr(known.plan, name)
    obstacle_cells = (sim.episode.obstacle >= 0) & grid.free
    assert obstacle_cells.any() and known.plan.free[obstacle_cells].all()
    arrays = [v for o in reachable(known) if isinstance(v := o, np.ndarray)]
    for layer in (grid.obstacle, sim.episode.obstacle, grid.object_cells):
        assert not any(np.shares_memory(a, layer) for a in arrays)
    assert not any(a.shape == grid.object_cells.shape and np.array_equal(a, grid.object_cells)
                   for a in arrays)


FORBIDDEN = {"interpomdp.world.episode", "interpomdp.sim.simulator", "interpomdp.world.procthor",
             "interpomdp.world.generator"}


def imported_modules(source: str, package: str) -> set[str]:
    """Every module ``source`` imports (as a module of ``package``), relative imports resolved,
    ``from a import b`` counted as both ``a`` and ``a.b``."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parent = parts[: len(parts) - node.level + 1]
                base = ".".join([*parent, base] if base else parent)
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)
    return names


def test_agents_other_than_the_oracle_import_no_ground_truth_module():
    agents = sorted((REPO / "src" / "interpomdp" / "agents").glob("**/*.py"))
    assert agents, "no agent modules found"
    offenders = {}
    for path in agents:
        if path.name == "oracle.py":
            continue
        package = ".".join(path.relative_to(REPO / "src").parent.parts)
        bad = imported_modules(path.read_text(encoding="utf-8"), package) & FORBIDDEN
        if bad:
            offenders[str(path.relative_to(REPO))] = sorted(bad)
    assert offenders == {}


def test_the_import_check_catches_absolute_relative_and_from_imports():
    source = ("from ..world import episode\nfrom interpomdp.sim.simulator import Simulator\n"
              "import interpomdp.world.procthor\nfrom .base import Agent\n")
    names = imported_modules(source, "interpomdp.agents")
    assert names & FORBIDDEN == {"interpomdp.world.episode", "interpomdp.sim.simulator",
                                 "interpomdp.world.procthor"}
    assert "interpomdp.agents.base" in names
