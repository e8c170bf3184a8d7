"""The picture of an episode (the paper's Figure 4a): the house, the robot's trajectory in red, where
targets were detected, and the agent's current target belief as a heat map; or a GIF / MP4 of it."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.viz.house import ZORDER, draw_house, house_figure


def _draw_frame(ax, outcome, upto: int | None, heat: np.ndarray | None):
    """Draw one frame; returns the heat-map image (for a colour bar) or None."""
    sim = outcome.simulator
    grid = sim.episode.grid
    draw_house(ax, grid.house, grid, show_obstacles=True, show_objects=False)
    geo = grid.geometry
    image = None
    if heat is not None and heat.max() > 0:
        x0, z0 = geo.origin
        extent = (x0, x0 + geo.shape[1] * geo.cell, z0, z0 + geo.shape[0] * geo.cell)
        # a few cells hold most of the mass: clip the scale so the rest of the belief shows too
        vmax = float(np.quantile(heat[heat > 0], 0.95))
        image = ax.imshow(np.ma.masked_less_equal(heat, 0), origin="lower", extent=extent, cmap="hot_r",
                  alpha=0.55, zorder=ZORDER["overlay"], interpolation="nearest", vmin=0.0, vmax=vmax)
    poses = sim.trajectory[: None if upto is None else upto + 1]
    pts = np.array([geo.to_world(p.row, p.col) for p in poses])
    ax.plot(pts[:, 0], pts[:, 1], color="red", lw=1.6, zorder=ZORDER["overlay"] + 1)
    ax.scatter(*pts[0], marker="o", s=50, color="red", edgecolor="k", zorder=ZORDER["overlay"] + 2,
               label="start")
    last = poses[-1]
    ax.scatter(*pts[-1], marker=(3, 0, -90 + 45 * last.heading), s=110, color="red",
               edgecolor="k", zorder=ZORDER["overlay"] + 2, label="robot")
    for index, pose, found in sim.senses:
        if upto is not None and index > upto:
            break
        x, z = geo.to_world(pose.row, pose.col)
        if found:
            ax.scatter(x, z, marker="*", s=220, color="gold", edgecolor="k",
                       zorder=ZORDER["overlay"] + 3)
            ax.annotate(", ".join(found), (x, z), xytext=(6, 6), textcoords="offset points",
                        fontsize=8, weight="bold", zorder=ZORDER["overlay"] + 4)
        else:
            ax.scatter(x, z, marker=".", s=18, color="navy", zorder=ZORDER["overlay"] + 2)
    r = outcome.result
    ax.set_title(f"{r['method']} on {r['house']} (seed {r['seed']}): "
                 f"{'success' if r['success'] else 'failure'}, {r['total']['nav_steps']} steps, "
                 f"{r['total']['collisions']} collisions, {r['total']['detections']} detections",
                 fontsize=9)
    return image


def render_episode(outcome, out_path: str | Path, frames: int = 60, fps: int = 8) -> Path:
    """Write ``.png`` (the final state), or ``.gif`` / ``.mp4`` (the episode frame by frame)."""
    out = Path(out_path)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise ConfigError(f"--render wants a .png, .gif or .mp4 file, got {out.name!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    heat_fn = getattr(outcome.agent, "belief_heatmap", None)
    heat = heat_fn() if callable(heat_fn) else None
    house = outcome.simulator.episode.grid.house
    if suffix == ".png":
        fig, ax = house_figure(house)
        image = _draw_frame(ax, outcome, None, heat)
        if image is not None:
            fig.colorbar(image, ax=ax, fraction=0.035, pad=0.02,
                         label="target belief b' per cell (clipped at the 95th percentile)")
        fig.savefig(out, dpi=130, bbox_inches="tight")
        plt.close(fig)
        return out
    import imageio.v2 as imageio

    n = len(outcome.simulator.trajectory)
    stops = np.unique(np.linspace(0, n - 1, min(frames, n)).astype(int))
    images = []
    for i, t in enumerate(stops):
        fig, ax = house_figure(house)
        _draw_frame(ax, outcome, int(t), heat if i == len(stops) - 1 else None)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    h = min(im.shape[0] for im in images) // 2 * 2
    w = min(im.shape[1] for im in images) // 2 * 2
    images = [im[:h, :w] for im in images]
    if suffix == ".gif":
        imageio.mimsave(out, images, duration=1.0 / fps, loop=0)
    else:
        imageio.mimsave(out, images, fps=fps, macro_block_size=1)
    return out
