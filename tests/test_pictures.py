"""What the pictures of an episode show: every obstacle of the episode, its collisions, rooms by name,
a belief that reads apart from floors and furniture on one scale, labels that keep off each other, a
metre scale; and the video drawn from one house picture with only the changing layers redrawn."""

from __future__ import annotations

import re
from importlib import resources

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from interpomdp.eval.runner import run_episode
from interpomdp.eval.trace import TraceRecorder
from interpomdp.viz.episode import BELIEF_ALPHA, EpisodeFigure, belief_scale, count, render_episode
from interpomdp.viz.house import (
    BELIEF_CMAP,
    BELIEF_COLOURS,
    DOOR_COLOUR,
    FURNITURE_COLOUR,
    OBSTACLE_COLOUR,
    ROOM_COLOURS,
    WALL_COLOUR,
    ZORDER,
    draw_house,
    house_figure,
    room_names,
)
from interpomdp.world.generator import generated_house
from interpomdp.world.houses import load_grid


@pytest.fixture(scope="module")
def outcome():
    return run_episode(load_grid(), "inter-pomdp", 0, trace=TraceRecorder())


def test_the_picture_draws_every_obstacle_of_the_episode_and_marks_each_collision(outcome):
    sim = outcome.simulator
    episode = sim.episode
    assert len(episode.obstacles) > len(episode.grid.house.obstacles)  # the clutter comes on top
    assert len(sim.collisions) == sim.metrics.collisions >= 1
    picture = EpisodeFigure(outcome)
    picture.show(len(sim.trajectory) - 1)
    drawn = [c for c in picture.ax.collections if c.get_zorder() == ZORDER["obstacles"]]
    assert len(drawn) == 1 and len(drawn[0].get_paths()) == len(episode.obstacles)
    centres = np.sort(np.array([p.vertices[:4].mean(0) for p in drawn[0].get_paths()]), axis=0)
    assert np.allclose(centres, np.sort(np.array([o.center for o in episode.obstacles]), axis=0))
    bumps = picture.bumps.get_offsets()
    assert len(bumps) == sim.metrics.collisions
    assert np.allclose(bumps, [episode.grid.geometry.to_world(*cell) for _, cell in sim.collisions])
    # one count of steps: navigation steps and Senses, in the title and the result alike
    total = outcome.result["total"]
    steps = total["nav_steps"] + total["detections"]
    title = picture.title.get_text()
    assert f"step {steps} of {steps}" in title and f"{count(sim.metrics.collisions, 'collision')};" in title
    assert count(1, "collision") == "1 collision" and count(3, "collision") == "3 collisions"
    assert "moves" not in title
    picture.close()


def test_rooms_are_named_by_type_and_number_never_by_id():
    house = generated_house(2)
    names = room_names(house)
    types = [r.type for r in house.rooms]
    assert types.count("LivingRoom") > 1 and types.count("Kitchen") == 1
    assert "Kitchen" in names and "Living room 1" in names and "Living room 2" in names
    assert len(set(names)) == len(names) and not any("room|" in n for n in names)


def _distance(a, b) -> float:
    return float(np.abs(np.subtract(to_rgb(a), to_rgb(b))).max())


def test_belief_colours_read_apart_from_floors_furniture_and_walls():
    floors = (*ROOM_COLOURS.values(), FURNITURE_COLOUR)
    others = (*floors, WALL_COLOUR, OBSTACLE_COLOUR, DOOR_COLOUR)
    for v in np.linspace(0.0, 1.0, 21):  # as drawn: over a floor or furniture, at its alpha
        colour = np.array(BELIEF_CMAP(v)[:3])
        for under in floors:
            shown = BELIEF_ALPHA * colour + (1 - BELIEF_ALPHA) * np.array(to_rgb(under))
            for other in others:
                assert _distance(shown, other) > 0.2, (v, under, other)
    # the replay page draws the same colours
    page = resources.files("interpomdp.viz").joinpath("replay.html").read_text(encoding="utf-8")
    stops = re.search(r"const BELIEF_STOPS = \[([^\]]*)\]", page).group(1)
    assert re.findall(r'"(#[0-9a-f]{6})"', stops) == list(BELIEF_COLOURS)


def test_the_png_is_the_videos_last_frame_on_one_colour_scale(outcome, tmp_path):
    last = len(outcome.simulator.trajectory) - 1
    still = EpisodeFigure(outcome)
    still.show(last)
    still.fig.canvas.draw()
    whole = np.asarray(still.fig.canvas.buffer_rgba())[..., :3].astype(int)
    assert still.image.norm.vmax == belief_scale(still.beliefs) > 0
    still.close()
    video = EpisodeFigure(outcome, animated=True)
    video.frame(0)
    redrawn = video.frame(last).astype(int)  # the saved house with only the changing layers on it
    assert video.image.norm.vmax == belief_scale(video.beliefs)
    video.close()
    assert redrawn.shape == whole.shape
    differ = np.abs(redrawn - whole).max(axis=2) > 40
    assert differ.mean() < 0.002, differ.mean()


def test_labels_keep_off_each_other_and_the_edge_and_a_metre_scale_is_drawn(outcome):
    picture = EpisodeFigure(outcome)
    picture.show(len(outcome.simulator.trajectory) - 1)
    renderer = picture.fig.canvas.get_renderer()
    inside = picture.ax.get_window_extent(renderer)
    names = set(outcome.simulator.episode.targets)
    labels = [t for t in picture.ax.texts if any(n in t.get_text() for n in names)]
    instances = sum(len(o) for o in outcome.simulator.episode.target_objects)
    assert len(labels) >= instances  # every ring says which target it is
    boxes = [t.get_window_extent(renderer) for t in labels]
    for i, a in enumerate(boxes):
        assert inside.x0 <= a.x0 and a.x1 <= inside.x1 and inside.y0 <= a.y0 and a.y1 <= inside.y1
        assert not any(a.overlaps(b) for b in boxes[i + 1:])
    bars = [a for a in picture.ax.artists if "1 m" in str([t.get_text() for t in a.findobj(plt.Text)])]
    assert bars
    picture.close()


def test_a_video_redraws_only_what_changes_and_keeps_its_frames(outcome, tmp_path):
    gif = render_episode(outcome, tmp_path / "episode.gif", frames=6, fps=4)
    with Image.open(gif) as im:
        assert im.n_frames == 6
        im.seek(5)
        last = np.asarray(im.convert("RGB"))
    assert last.std() > 20


def test_draw_house_draws_the_obstacles_it_is_given():
    house = generated_house(2)
    fig, ax = house_figure(house)
    draw_house(ax, house, obstacles=())
    assert ZORDER["obstacles"] not in {c.get_zorder() for c in ax.collections}
    plt.close(fig)


def test_the_gymnasium_render_has_a_legend_and_counts_collisions_in_words(monkeypatch):
    import gymnasium as gym
    from matplotlib.axes import Axes

    import interpomdp.envs  # noqa: F401

    titles, legends = [], []
    set_title, legend = Axes.set_title, Axes.legend
    monkeypatch.setattr(Axes, "set_title", lambda self, text, *a, **k: titles.append(text)
                        or set_title(self, text, *a, **k))
    monkeypatch.setattr(Axes, "legend", lambda self, *a, **k: legends.append(k.get("handles"))
                        or legend(self, *a, **k))
    env = gym.make("interpomdp/HouseSearch-v0", render_mode="rgb_array")
    env.reset(seed=0)
    sim = env.unwrapped._sim
    for _ in range(100):  # straight ahead until something stops it
        env.step(0)
        if sim.metrics.collisions:
            break
    assert sim.metrics.collisions == 1
    frame = env.render()
    assert frame.ndim == 3
    assert "1 collision" in titles[-1] and "collisions" not in titles[-1]
    labels = [h.get_label() for h in legends[-1]]
    assert any(label.startswith("collision") for label in labels)
    assert any(label == "floor obstacle" for label in labels)
    env.close()
