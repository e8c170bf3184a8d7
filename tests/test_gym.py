"""The Gymnasium environment: registration, the API checker, spaces, rewards and episode ends."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from house_fixtures import hand_episode, two_room_house
from interpomdp.envs import house_search as gym_env
from interpomdp.envs.house_search import (
    DECLARE,
    ENV_ID,
    FREE_SEEN,
    MOVE_AHEAD,
    OBSTACLE_SEEN,
    SENSE,
    STATIC_OCCUPIED,
    TURN_LEFT,
    UNKNOWN,
    HouseSearchEnv,
)
from interpomdp.errors import ConfigError


@pytest.fixture(scope="module")
def house_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("houses") / "two_rooms.json"
    path.write_text(json.dumps(two_room_house()), encoding="utf-8")
    return path


def make(house_path, **options) -> HouseSearchEnv:
    return HouseSearchEnv(house=house_path, num_targets=1, **options)


def test_the_environment_passes_the_gymnasium_checker_without_warnings(house_path):
    env = gym.make(ENV_ID, house=house_path, num_targets=1, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_the_module_prefixed_id_imports_the_environment():
    env = gym.make(f"interpomdp.envs:{ENV_ID}")
    assert isinstance(env.unwrapped, HouseSearchEnv)


def test_make_finds_the_environment_by_id_with_the_default_house():
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space and len(info["targets"]) == 3
    assert isinstance(env.unwrapped, HouseSearchEnv)
    env.close()


def test_register_envs_is_idempotent():
    gym_env.register_envs()
    gym_env.register_envs()
    assert gym.spec(ENV_ID).entry_point == "interpomdp.envs.house_search:HouseSearchEnv"


def test_the_observation_is_the_robots_knowledge(house_path):
    env = make(house_path)
    obs, info = env.reset(seed=3)
    grid = env.grid
    rows, cols = grid.shape
    assert obs["map"].shape == (rows, cols) and obs["map"].dtype == np.uint8
    assert np.array_equal(obs["map"] == STATIC_OCCUPIED, ~grid.free)
    row, col, _ = obs["pose"]
    assert obs["map"][row, col] == FREE_SEEN
    assert ((obs["map"] == UNKNOWN) == (grid.free & (obs["map"] != FREE_SEEN))).all()
    assert [env.object_types[i] for i in obs["targets"]] == list(info["targets"])
    assert obs["found"].tolist() == [0]
    obs, *_ = env.step(SENSE)
    assert (obs["map"] == FREE_SEEN).sum() > 1


def reset_at(env, start, clutter=()):
    """Reset ``env`` into a hand-made episode: the robot at ``start``, targets the Apple."""
    episode = hand_episode(env.grid, start, clutter=clutter)
    return env.reset(seed=0, options={"episode": episode})


def test_rewards_follow_the_papers_model(house_path):
    env = make(house_path)
    reset_at(env, (7, 21, 0), clutter=[(7, 23)])
    assert env.step(TURN_LEFT)[1] == -1.0
    assert env.step(gym_env.TURN_RIGHT)[1] == -1.0
    assert env.step(MOVE_AHEAD)[1] == -1.0
    obs, reward, terminated, truncated, info = env.step(MOVE_AHEAD)  # into the clutter
    assert reward == -11.0 and info["collided"] and not terminated and not truncated
    assert obs["map"][7, 23] == OBSTACLE_SEEN and obs["pose"].tolist() == [7, 22, 0]
    assert env.step(SENSE)[1] == -1.0


def test_declare_terminates_with_plus_or_minus_100(house_path):
    env = make(house_path)
    _, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(DECLARE)
    assert (reward, terminated, truncated, info["success"]) == (-100.0, True, False, False)

    reset_at(env, (7, 25, 0))  # the Apple is 4 cells ahead
    obs, *_ = env.step(SENSE)
    assert obs["found"].tolist() == [1]
    obs, reward, terminated, truncated, info = env.step(DECLARE)
    assert (reward, terminated, truncated, info["success"]) == (100.0, True, False, True)
    assert info["metrics"]["targets"][0]["found"]


def test_the_step_limit_truncates_the_episode(house_path):
    env = make(house_path, step_limit=4)
    env.reset(seed=1)
    ends = [env.step(TURN_LEFT)[2:4] for _ in range(4)]
    assert ends == [(False, False)] * 3 + [(False, True)]


def test_the_same_seed_gives_the_same_episode(house_path):
    env = make(house_path)
    first = env.reset(seed=5)
    a = [env.step(k % 5 if k % 5 != DECLARE else SENSE) for k in range(30)]
    second = env.reset(seed=5)
    b = [env.step(k % 5 if k % 5 != DECLARE else SENSE) for k in range(30)]
    assert first[1] == second[1]
    for (oa, *ra), (ob, *rb) in zip(a, b, strict=True):
        assert all(np.array_equal(oa[k], ob[k]) for k in oa) and ra == rb


def test_reset_refuses_an_episode_of_another_shape(house_path):
    env = make(house_path)
    episode = hand_episode(env.grid, (7, 25, 0), targets=("Apple", "Mug"))
    with pytest.raises(ConfigError, match="does not match"):
        env.reset(options={"episode": episode})


def test_constructor_options_shape_the_spaces_and_sensor(house_path):
    env = HouseSearchEnv(house=house_path, num_targets=2, fov_deg=60, depth_m=1.5, cell=0.5)
    assert env.observation_space["map"].shape == env.grid.shape == (8, 18)
    assert env.observation_space["found"].n == 2
    env.reset(seed=0)
    assert env.unwrapped._sim.config.sensor.fov_deg == 60
    assert env.unwrapped._sim.config.sensor.depth_m == 1.5


def test_render_returns_a_top_down_picture(house_path):
    env = make(house_path, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(SENSE)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 0
    assert make(house_path).render() is None
