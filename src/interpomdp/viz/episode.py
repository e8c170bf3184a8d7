"""The picture of an episode (the paper's Figure 4a): the house, the robot's trajectory in red, its
Senses and detections, and the agent's belief over where the missing targets are as a heat map; or
a GIF / MP4 of it, frame by frame, with a step counter and the belief of that moment in each frame.

The beliefs come from the episode's trace (``outcome.trace``, a recorder of
:mod:`interpomdp.eval.trace`): the one before each high-level decision. Without a trace the picture
shows the agent's belief at the end (:meth:`~interpomdp.agents.base.Agent.belief_heatmap`).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from interpomdp.errors import ConfigError
from interpomdp.viz.house import ZORDER, add_legend, draw_house, house_figure, legend_handles

log = logging.getLogger(__name__)

HEAT_CMAP = "hot_r"
PATH_COLOUR = "red"
SENSE_COLOUR = "navy"
FOUND_COLOUR = "gold"


class Belief(NamedTuple):
    """One belief to draw: per cell (any non-negative scale), over ``missing``, held at ``step``."""

    heat: np.ndarray
    missing: tuple[str, ...]
    step: int  # the actions (motion primitives and Senses) taken before it
    moves: int  # the motion primitives taken before it (an index into the trajectory)


def _beliefs(outcome) -> list[Belief]:
    """The beliefs of the episode, in order: the trace's, or the agent's final one, or none."""
    trace = getattr(outcome, "trace", None)
    if trace is not None and trace.beliefs:
        return [Belief(b.heat.astype(float) * b.top / 255.0, b.missing, b.at, b.moves)
                for b in trace.beliefs]
    heat = outcome.agent.belief_heatmap()
    if heat is None:
        return []
    sim = outcome.simulator
    missing = tuple(t for t in sim.episode.targets if t not in sim.found) or sim.episode.targets
    return [Belief(np.asarray(heat, float), missing, sim.metrics.nav_steps + sim.metrics.detections,
                   len(sim.trajectory) - 1)]


def _belief_at(beliefs: list[Belief], moves: int) -> Belief | None:
    held = [b for b in beliefs if b.moves <= moves]
    return held[-1] if held else None


def _steps_at(sim, upto: int) -> tuple[int, int, list[str]]:
    """(actions taken, Senses taken, targets found) once the robot stands at trajectory index upto."""
    senses = [s for s in sim.senses if s[0] <= upto]
    found = [t for s in senses for t in s[2]]
    return upto + len(senses), len(senses), found


def _draw_frame(ax, outcome, upto: int, belief: Belief | None, vmax: float | None):
    """Draw the episode up to trajectory index ``upto``; returns the heat-map image or None."""
    sim = outcome.simulator
    grid = sim.episode.grid
    draw_house(ax, grid.house, grid, show_obstacles=True, show_objects=False, show_agent=False)
    geo = grid.geometry
    image = None
    if belief is not None and belief.heat.max() > 0:
        heat = belief.heat
        x0, z0 = geo.origin
        extent = (x0, x0 + geo.shape[1] * geo.cell, z0, z0 + geo.shape[0] * geo.cell)
        top = vmax if vmax is not None else _clip(heat)
        # cells far below the scale stay clear, so that the map still reads under the heat map
        image = ax.imshow(np.ma.masked_less_equal(heat, 0.03 * top), origin="lower", extent=extent,
                          cmap=HEAT_CMAP, alpha=0.55, zorder=ZORDER["overlay"], interpolation="nearest",
                          vmin=0.0, vmax=top)
    poses = sim.trajectory[: upto + 1]
    pts = np.array([geo.to_world(p.row, p.col) for p in poses])
    ax.plot(pts[:, 0], pts[:, 1], color=PATH_COLOUR, lw=1.6, zorder=ZORDER["overlay"] + 1)
    ax.scatter(*pts[0], marker="o", s=50, color=PATH_COLOUR, edgecolor="k", zorder=ZORDER["overlay"] + 2)
    last = poses[-1]
    ax.scatter(*pts[-1], marker=(3, 0, -90 + 45 * last.heading), s=110, color=PATH_COLOUR,
               edgecolor="k", zorder=ZORDER["overlay"] + 5)
    labels: dict[tuple[int, int], tuple[float, float, list[str]]] = {}
    for index, pose, found in sim.senses:
        if index > upto:
            break
        x, z = geo.to_world(pose.row, pose.col)
        if found:
            ax.scatter(x, z, marker="*", s=220, color=FOUND_COLOUR, edgecolor="k",
                       zorder=ZORDER["overlay"] + 3)
            # finds within half a metre share one label, so that their names do not overprint
            labels.setdefault((round(2 * x), round(2 * z)), (x, z, []))[2].extend(found)
        else:
            ax.scatter(x, z, marker=".", s=18, color=SENSE_COLOUR, zorder=ZORDER["overlay"] + 2)
    for x, z, names in labels.values():
        ax.annotate(", ".join(names), (x, z), xytext=(6, 6), textcoords="offset points",
                    fontsize=8, weight="bold", zorder=ZORDER["overlay"] + 4)
    return image


def _clip(heat: np.ndarray) -> float:
    """A few cells hold most of the mass: the colour scale stops at the 95th percentile of the rest."""
    positive = heat[heat > 0]
    return float(np.quantile(positive, 0.95)) if positive.size else 1.0


def _legend(house, method: str, belief: Belief | None) -> list[Artist]:
    handles = [
        Line2D([], [], ls="", marker="o", ms=7, mfc=PATH_COLOUR, mec="k", label="start"),
        Line2D([], [], ls="", marker=(3, 0, -90), ms=9, mfc=PATH_COLOUR, mec="k",
               label="robot (points where it faces)"),
        Line2D([], [], color=PATH_COLOUR, lw=1.6, label="trajectory"),
        Line2D([], [], ls="", marker=".", ms=7, color=SENSE_COLOUR, label="Sense that found nothing"),
        Line2D([], [], ls="", marker="*", ms=12, mfc=FOUND_COLOUR, mec="k",
               label="Sense that found a target"),
    ]
    if belief is not None:
        handles.append(Patch(fc=plt.get_cmap(HEAT_CMAP)(0.6), alpha=0.55,
                             label=f"{method}'s belief (colour bar)"))
    return handles + legend_handles(house, show_objects=False, show_agent=False)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _title(outcome, upto: int | None) -> str:
    r, sim = outcome.result, outcome.simulator
    head = f"{r['method']} on {r['house']} (seed {r['seed']})"
    if upto is None:
        return (f"{head}: {'success' if r['success'] else 'failure'}\n{r['total']['nav_steps']} "
                f"navigation steps, {_count(r['total']['collisions'], 'collision')}, "
                f"{r['total']['detections']} detections (Senses)")
    steps, senses, found = _steps_at(sim, upto)
    total = r["total"]["nav_steps"] + r["total"]["detections"]
    return (f"{head}\nstep {steps} / {total}: {upto} moves, {senses} Senses, "
            f"{len(found)} of {len(sim.episode.targets)} targets found")


def _belief_label(method: str, belief: Belief) -> str:
    return (f"{method}'s belief of {', '.join(belief.missing)}\nbefore the decision at step "
            f"{belief.step} (per cell, colour scale clipped at its 95th percentile)")


def render_episode(outcome, out_path: str | Path, frames: int = 60, fps: int = 8,
                   progress: bool = False) -> Path:
    """Write ``.png`` (the final state), or ``.gif`` / ``.mp4`` (the episode in up to ``frames``
    frames at ``fps`` frames a second; ``progress`` shows a bar on stderr while drawing them)."""
    out = Path(out_path)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise ConfigError(f"--render wants a .png, .gif or .mp4 file, got {out.name!r}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write the picture ({exc.strerror or exc})") from None
    beliefs = _beliefs(outcome)
    house = outcome.simulator.episode.grid.house
    method = outcome.result["method"]
    n = len(outcome.simulator.trajectory)
    if suffix == ".png":
        belief = beliefs[-1] if beliefs else None
        fig, ax = house_figure(house, legend=True)
        image = _draw_frame(ax, outcome, n - 1, belief, None)
        add_legend(fig, ax, _legend(house, method, belief))
        ax.set_title(_title(outcome, None), fontsize=9)
        if image is not None:
            fig.colorbar(image, ax=ax, fraction=0.035, pad=0.07, location="bottom",
                         label=_belief_label(method, belief))
        _save(fig, out)
        return out
    stops = np.unique(np.linspace(0, n - 1, min(frames, n)).astype(int))
    # one colour scale for the whole video, so that frames compare
    vmax = max((_clip(b.heat) for b in beliefs), default=None)
    images = []
    from tqdm import tqdm

    for t in tqdm(stops, desc=f"rendering {out.name}", unit="frame", disable=not progress, leave=False):
        belief = _belief_at(beliefs, int(t))
        fig, ax = house_figure(house, legend=True, layout="constrained")
        image = _draw_frame(ax, outcome, int(t), belief, vmax)
        add_legend(fig, ax, _legend(house, method, belief))
        ax.set_title(_title(outcome, int(t)), fontsize=9, loc="left")
        if image is not None:
            fig.colorbar(image, ax=ax, fraction=0.035, pad=0.02, location="bottom",
                         label=_belief_label(method, belief))
        else:
            ax.set_xlabel("x (m)    (no belief yet: the first high-level decision is still ahead)")
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    h = min(im.shape[0] for im in images) // 2 * 2
    w = min(im.shape[1] for im in images) // 2 * 2
    images = [im[:h, :w] for im in images]
    _write_video(out, images, fps)
    log.info("rendered %d frames to %s", len(images), out)
    return out


def _save(fig, out: Path) -> None:
    try:
        fig.savefig(out, dpi=130, bbox_inches="tight")
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write the picture ({exc.strerror or exc})") from None
    finally:
        plt.close(fig)


def _write_video(out: Path, images: list[np.ndarray], fps: int) -> None:
    try:
        if out.suffix.lower() == ".gif":
            import imageio.v3 as iio

            # the Pillow plugin takes each frame's duration in milliseconds; the last one stays 2 s
            durations = [round(1000 / fps)] * (len(images) - 1) + [2000]
            iio.imwrite(out, np.stack(images), plugin="pillow", duration=durations, loop=0)
        else:
            import imageio.v2 as imageio

            imageio.mimsave(out, images, fps=fps, macro_block_size=1)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write the video ({exc.strerror or exc})") from None
