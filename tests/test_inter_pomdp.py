"""The Inter-POMDP agent end to end on a real ProcTHOR house, and its ablation switches."""

from __future__ import annotations

import json

import pytest

from house_fixtures import HOUSES_DIR
from interpomdp.cli import main
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.world.houses import load_grid

SMALL = HOUSES_DIR / "zgao_houses_20_house_12.json"

pytestmark = pytest.mark.skipif(not SMALL.exists(), reason=f"{HOUSES_DIR} not found")


@pytest.fixture(scope="module")
def grid():
    return load_grid(SMALL)


def test_finds_all_targets_and_declares(grid):
    outcome = run_episode(grid, "inter-pomdp", seed=1)
    r = outcome.result
    assert r["success"], r["end_reason"]
    assert all(t["found"] for t in r["targets"])
    assert r["total"]["nav_steps"] == sum(t["nav_steps"] for t in r["targets"])
    assert r["decisions"] > 0 and r["planning_time_s"] > 0
    assert set(r["median_latency_s"]) == {"high", "low"}


def test_same_seed_same_episode(grid):
    a = run_episode(grid, "inter-pomdp", seed=3).result
    b = run_episode(grid, "inter-pomdp", seed=3).result
    assert a["targets"] == b["targets"] and a["total"] == b["total"]


def test_ablation_switches_change_behaviour(grid):
    full = run_episode(grid, "inter-pomdp", seed=2).result
    ablations = [{"use_q_init": False}, {"use_informed_rollout": False},
                 {"use_particles": False}, {"low_level_pomcp": False}]
    differs = 0
    for options in ablations:
        r = run_episode(grid, "inter-pomdp", seed=2, config=RunConfig(agent_options=options)).result
        assert r["end_reason"]  # ended cleanly, success or a clean failed declare
        differs += (r["total"], r["decisions"]) != (full["total"], full["decisions"])
    assert differs >= 3


def test_unknown_option_is_a_clear_error(grid):
    from interpomdp.errors import ConfigError

    with pytest.raises(ConfigError, match="use_qinit"):
        run_episode(grid, "inter-pomdp", seed=0, config=RunConfig(agent_options={"use_qinit": 1}))


def test_run_cli_json_and_render(tmp_path, capsys):
    out = tmp_path / "run.png"
    assert main(["run", "--house", str(SMALL), "--seed", "1", "--json", "--render", str(out)]) == 0
    record = json.loads(capsys.readouterr().out)
    assert set(record) >= {"method", "house", "seed", "success", "targets", "total",
                           "wall_time_s", "planning_time_s", "decisions"}
    assert set(record["targets"][0]) >= {"type", "found", "nav_steps", "collisions", "detections"}
    assert out.stat().st_size > 10_000


def test_run_cli_unknown_target_is_one_line_error(capsys):
    assert main(["run", "--house", str(SMALL), "--targets", "Unicorn"]) != 0
    err = capsys.readouterr().err.strip()
    assert "Unicorn" in err and "\n" not in err


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_episode_animation(grid, tmp_path, suffix):
    from interpomdp.viz.episode import render_episode

    outcome = run_episode(grid, "greedy", seed=1)
    out = render_episode(outcome, tmp_path / f"episode{suffix}", frames=3)
    assert out.stat().st_size > 5_000
    if suffix == ".gif":
        from PIL import Image

        with Image.open(out) as im:
            assert im.n_frames == 3


def test_render_rejects_unknown_format(grid, tmp_path):
    from interpomdp.errors import ConfigError
    from interpomdp.viz.episode import render_episode

    outcome = run_episode(grid, "greedy", seed=1)
    with pytest.raises(ConfigError, match=r"\.png, \.gif or \.mp4"):
        render_episode(outcome, tmp_path / "episode.jpg")


def test_low_level_q_init_follows_the_shortest_path_and_credits_a_sense_with_the_risk_ahead():
    import numpy as np

    from interpomdp.agents.inter_pomdp.agent import InterPOMDPOptions
    from interpomdp.agents.inter_pomdp.low_level import SENSE, GoalField, LowLevelModel
    from interpomdp.maps.navigation import NavGraph
    from interpomdp.robot import MOVE_AHEAD, TURN_LEFT, TURN_RIGHT

    blocked = np.zeros((6, 10), bool)
    goal = np.zeros((6, 10, 8), bool)
    goal[3, 8, :] = True
    field = GoalField(NavGraph(blocked), goal)
    heading_to_goal = next(h for h in range(8) if field.policy[field.state(3, 1, h)] == MOVE_AHEAD)
    s = field.state(3, 1, heading_to_goal)
    layouts = np.zeros((4, 6, 10), bool)
    actions = [MOVE_AHEAD, TURN_LEFT, TURN_RIGHT, SENSE]
    safe = LowLevelModel(field, layouts, 8, np.zeros((6, 10, 8)))
    low = InterPOMDPOptions().low
    q, n = safe.q_init((s, 0, 0, ()), 0, actions, low)
    assert int(np.argmax(q)) == 0 and n > 0  # straight on towards the goal
    risky = LowLevelModel(field, layouts, 8, np.full((6, 10, 8), 1.0))  # one obstacle expected ahead
    q, _ = risky.q_init((s, 0, 0, ()), 0, actions, low)
    assert int(np.argmax(q)) == 3  # a look first: it saves an expected collision for one Sense
