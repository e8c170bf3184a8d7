"""Top-down house pictures: a PNG of a real and a generated house, layers to draw on later."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from house_fixtures import TRAIN_1
from interpomdp.errors import InterPOMDPError
from interpomdp.viz.house import ZORDER, draw_house, house_figure, render_house, room_names
from interpomdp.world.generator import generated_house
from interpomdp.world.grid import HouseGrid
from interpomdp.world.procthor import load_house


@pytest.fixture(scope="module")
def house():
    return generated_house(2)


@pytest.mark.slow
def test_render_writes_a_png_of_a_generated_house(house, tmp_path):
    out = render_house(house, tmp_path / "deep" / "house.png", HouseGrid.from_house(house))
    assert out.exists()
    with Image.open(out) as im:
        assert im.format == "PNG"
        w, h = im.size
        pixels = np.asarray(im.convert("RGB"))
    assert w > 400 and h > 300
    # the floors are coloured by room type, not left blank
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50


@pytest.mark.skipif(not TRAIN_1.exists(), reason="the shared ProcTHOR houses are not here")
def test_render_draws_a_real_procthor_house(tmp_path):
    real = load_house(TRAIN_1)
    out = render_house(real, tmp_path / "train_1.png", show_grid=True,
                       grid=HouseGrid.from_house(real))
    assert out.stat().st_size > 10_000


def test_draw_house_puts_every_layer_on_one_axes_for_later_overlays(house):
    fig, ax = house_figure(house)
    draw_house(ax, house, HouseGrid.from_house(house))
    orders = sorted({c.get_zorder() for c in ax.collections})
    assert {ZORDER["floor"], ZORDER["furniture"], ZORDER["walls"], ZORDER["doors"],
            ZORDER["objects"]} <= set(orders)
    labels = [t.get_text() for t in ax.texts]
    assert not any("room|" in t for t in labels)  # rooms by name, never by internal id
    assert set(room_names(house)) <= set(labels)
    # a trajectory drawn afterwards lands above the house
    line, = ax.plot([0, 1], [0, 1], color="red", zorder=ZORDER["overlay"])
    assert line.get_zorder() > max(orders)
    x0, z0, x1, z1 = house.bounds()
    assert ax.get_xlim()[0] < x0 and ax.get_xlim()[1] > x1
    assert ax.get_ylim()[0] < z0 and ax.get_ylim()[1] > z1
    plt.close(fig)


def test_layers_can_be_switched_off(house):
    fig, ax = house_figure(house)
    draw_house(ax, house, show_obstacles=False, show_objects=False, show_labels=False,
               show_agent=False)
    assert len(ax.texts) == 0
    assert ZORDER["obstacles"] not in {c.get_zorder() for c in ax.collections}
    assert ZORDER["objects"] not in {c.get_zorder() for c in ax.collections}
    plt.close(fig)


def test_unwritable_output_is_a_clear_error(house, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(InterPOMDPError, match="cannot write"):
        render_house(house, blocker / "house.png")


@pytest.mark.slow
def test_episode_pictures_explain_every_mark_and_videos_play_at_their_frame_rate(tmp_path):
    from interpomdp.eval.runner import run_episode
    from interpomdp.eval.trace import TraceRecorder
    from interpomdp.viz.episode import EpisodeFigure, _belief_at, _beliefs, render_episode
    from interpomdp.world.houses import load_grid

    outcome = run_episode(load_grid(), "inter-pomdp", 0, trace=TraceRecorder())
    picture = EpisodeFigure(outcome)
    labels = [h.get_label() for h in picture.ax.get_legend().legend_handles]
    picture.close()
    for mark in ("start", "robot", "trajectory", "Sense that found nothing", "Sense that found a target",
                 "collision", "where a target really is", "inter-pomdp's belief", "wall", "door",
                 "furniture", "floor obstacle"):
        assert any(label.startswith(mark) for label in labels), mark
    assert "agent start in the house file" not in labels  # the episode starts elsewhere

    gif = render_episode(outcome, tmp_path / "episode.gif", frames=4, fps=5)
    with Image.open(gif) as im:
        assert im.n_frames == 4
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
    assert durations[:-1] == [200, 200, 200] and durations[-1] == 2000  # milliseconds
    # every frame draws the belief of its moment, not the last one
    beliefs = _beliefs(outcome)
    moments = np.linspace(0, len(outcome.simulator.trajectory) - 1, 4)
    shown = [_belief_at(beliefs, t) for t in moments]
    assert all(b is not None for b in shown)
    for t, b in zip(moments, shown, strict=True):  # the latest belief held at that moment
        assert b.moves <= t and not any(b.moves < c.moves <= t for c in beliefs)
    assert len({b.step for b in shown}) >= 3
