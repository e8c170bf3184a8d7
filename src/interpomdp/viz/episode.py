"""The picture of an episode (the paper's Figure 4a): the house with every obstacle of the episode, the
robot's trajectory in red, its Senses, finds and collisions, where the targets really are, and the
agent's belief over where the missing targets are as a heat map; or a GIF / MP4 of it, frame by frame.

The beliefs come from the episode's trace (``outcome.trace``, a recorder of
:mod:`interpomdp.eval.trace`): the one before each high-level decision. Without a trace the picture
shows the agent's belief at the end (:meth:`~interpomdp.agents.base.Agent.belief_heatmap`). Every
picture of an episode draws its beliefs on one colour scale, so the PNG is the video's last frame.

A video draws the house once and then, frame by frame, only what changes (belief, trajectory, robot,
marks, title) over a copy of it.
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PolyCollection
from matplotlib.colors import Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.transforms import Bbox

from interpomdp.errors import ConfigError
from interpomdp.viz.house import (
    BELIEF_CMAP,
    ZORDER,
    add_legend,
    draw_house,
    house_figure,
    legend_handles,
    room_names,
)

log = logging.getLogger(__name__)

PATH_COLOUR = "red"
SENSE_COLOUR = "navy"
FOUND_COLOUR = "gold"
TARGET_COLOUR = "#18a018"
COLLISION_STYLE = {"marker": "X", "s": 70, "color": "black", "edgecolor": "white", "linewidths": 0.8}
BELIEF_ALPHA = 0.75
VIDEO_EXTRA = "pip install 'interpomdp[video]'"


class Belief(NamedTuple):
    """One belief to draw: per cell (any non-negative scale), over ``missing``, held at ``step``."""

    heat: np.ndarray
    missing: tuple[str, ...]
    step: int  # the steps (navigation steps and Senses) taken before it
    moves: int  # the navigation steps taken before it (an index into the trajectory)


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


def _clip(heat: np.ndarray) -> float:
    """A few cells hold most of the mass: the colour scale stops at the 95th percentile of the rest."""
    positive = heat[heat > 0]
    return float(np.quantile(positive, 0.95)) if positive.size else 0.0


def belief_scale(beliefs: list[Belief]) -> float:
    """The top of the episode's one colour scale: the highest of its beliefs' 95th percentiles."""
    return max((_clip(b.heat) for b in beliefs), default=0.0)


def count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


class _Labels:
    """Text labels that neither overprint each other nor leave the axes: each tries a few places
    around its point and takes the first free one."""

    PLACES = ((6, 4, "left", "bottom"), (6, -4, "left", "top"), (-6, 4, "right", "bottom"),
              (-6, -4, "right", "top"), (0, 9, "center", "bottom"), (0, -9, "center", "top"))

    def __init__(self, ax, animated: bool):
        self.ax, self.animated = ax, animated
        self.taken: list = []

    def add(self, x: float, z: float, text: str, colour: str):
        renderer = self.ax.figure.canvas.get_renderer()
        inside = self.ax.get_window_extent(renderer)
        best = None
        for dx, dy, ha, va in self.PLACES:
            label = self.ax.annotate(
                text, (x, z), xytext=(dx, dy), textcoords="offset points", ha=ha, va=va, fontsize=7.5,
                weight="bold", color=colour, zorder=ZORDER["overlay"] + 7, animated=self.animated,
                bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.7})
            box = label.get_window_extent(renderer)
            free = (box.x0 >= inside.x0 and box.x1 <= inside.x1 and box.y0 >= inside.y0
                    and box.y1 <= inside.y1 and not any(box.overlaps(b) for b in self.taken))
            if best is None or free:
                if best is not None:
                    best[0].remove()
                best = (label, box)
                if free:
                    break
            else:
                label.remove()
        self.taken.append(best[1])
        return best[0]


class EpisodeFigure:
    """The figure of an episode: the house and everything static drawn once; :meth:`show` sets the
    layers that change (belief, trajectory, robot, Senses, finds, collisions, title) to a moment.

    With ``animated`` those layers are drawn only by :meth:`frame`, over a saved copy of the rest."""

    def __init__(self, outcome, animated: bool = False):
        self.outcome, self.animated = outcome, animated
        sim = self.sim = outcome.simulator
        episode, grid = sim.episode, sim.episode.grid
        self.geo = grid.geometry
        house = grid.house
        self.method = outcome.result["method"]
        self.beliefs = _beliefs(outcome)
        self.vmax = belief_scale(self.beliefs)
        fig, ax = house_figure(house, legend=True, layout="constrained")
        self.fig, self.ax = fig, ax
        # the obstacles are drawn with the house: the belief leaves their cells clear
        draw_house(ax, house, grid, obstacles=episode.obstacles, show_objects=False, show_agent=False)
        self.clear = episode.obstacle >= 0
        over = ZORDER["overlay"]
        self.dynamic: list[Artist] = []  # changes from frame to frame
        self.fixed: list[Artist] = []  # above the belief, the same in every frame
        names = set(room_names(house))
        for text in ax.texts:  # the room names above the belief too
            if text.get_text() in names:
                self._add(text, fixed=True).set_zorder(over + 0.6)
        self.image = None
        if self.vmax > 0:
            x0, z0 = self.geo.origin
            extent = (x0, x0 + self.geo.shape[1] * self.geo.cell, z0, z0 + self.geo.shape[0] * self.geo.cell)
            self.image = self._add(ax.imshow(np.ma.masked_all(self.geo.shape), origin="lower", extent=extent,
                                             cmap=BELIEF_CMAP, alpha=BELIEF_ALPHA, zorder=over,
                                             interpolation="nearest", vmin=0.0, vmax=self.vmax))
        if house.furniture:  # their outlines above the belief, so that the furniture still reads
            self._add(ax.add_collection(PolyCollection(
                [f.corners() for f in house.furniture], facecolors="none", edgecolors="#5b4a36",
                linewidths=0.6, zorder=over + 0.5)), fixed=True)
        self.instances = [np.array([self.geo.to_world(*grid.object_cells[i]) for i in objects])
                          for objects in episode.target_objects]
        rings = np.concatenate(self.instances) if self.instances else np.empty((0, 2))
        self._add(ax.scatter(rings[:, 0], rings[:, 1], s=110, facecolors="none", edgecolors=TARGET_COLOUR,
                             linewidths=1.8, zorder=over + 1), fixed=True)
        self.found_rings = self._add(ax.scatter([], [], s=110, color=TARGET_COLOUR, alpha=0.6,
                                                zorder=over + 1))
        self.path = self._add(ax.plot([], [], color=PATH_COLOUR, lw=1.6, zorder=over + 2)[0])
        self.sensed = self._add(ax.scatter([], [], marker=".", s=18, color=SENSE_COLOUR, zorder=over + 3))
        self.bumps = self._add(ax.scatter([], [], zorder=over + 3, **COLLISION_STYLE))
        start = self.geo.to_world(sim.trajectory[0].row, sim.trajectory[0].col)
        self._add(ax.scatter(*start, marker="o", s=50, color=PATH_COLOUR, edgecolor="k", zorder=over + 3),
                  fixed=True)
        self.stars = self._add(ax.scatter([], [], marker="*", s=220, color=FOUND_COLOUR, edgecolor="k",
                                          zorder=over + 4))
        self.robot = self._add(ax.plot(*start, ls="", marker=(3, 0, 0), ms=11, mfc=PATH_COLOUR, mec="k",
                                       zorder=over + 6)[0])
        add_legend(fig, ax, self._legend(house, episode.obstacles))
        if self.image is not None:
            fig.colorbar(ScalarMappable(Normalize(0.0, self.vmax), BELIEF_CMAP), ax=ax, fraction=0.035,
                         pad=0.02, location="bottom", alpha=BELIEF_ALPHA,
                         label=f"{self.method}'s belief per cell of the targets still missing\n(one scale "
                               "for the whole episode, clipped at its 95th percentile)")
        self.title = self._add(ax.set_title(self._title(len(sim.trajectory) - 1), fontsize=9, loc="left"))
        fig.canvas.draw()  # lays the figure out once: the labels and the frames measure against it
        fig.set_layout_engine("none")
        self.labels = _Labels(ax, animated)
        renderer = fig.canvas.get_renderer()
        self.labels.taken += [text.get_window_extent(renderer) for text in ax.texts
                              if text.get_text() in names]
        for _, pose, found in sim.senses:  # and off the stars of the finds, drawn above them
            if found:
                x, y = ax.transData.transform(self.geo.to_world(pose.row, pose.col))
                self.labels.taken.append(Bbox.from_extents(x - 9, y - 9, x + 9, y + 9))
        for k, points in enumerate(self.instances):
            for x, z in points:
                self.fixed.append(self.labels.add(x, z, episode.targets[k], TARGET_COLOUR))
        self.labelled_finds = 0
        if animated:
            self._cache_layers()

    def _add(self, artist, fixed: bool = False):
        artist.set_animated(self.animated)
        (self.fixed if fixed else self.dynamic).append(artist)
        return artist

    def _cache_layers(self) -> None:
        """Keep the picture below the belief (the house) and the one above it that never changes
        (outlines, rings, names) as two images, so that a frame draws only what changes."""
        fig, canvas = self.fig, self.fig.canvas
        self.background = canvas.copy_from_bbox(fig.bbox)
        canvas.get_renderer().clear()  # transparent
        for artist in sorted(self.fixed, key=lambda a: a.get_zorder()):
            fig.draw_artist(artist)
        layer = np.asarray(canvas.buffer_rgba())
        self.fixed_at = np.nonzero(layer[..., 3])
        self.fixed_rgb = layer[self.fixed_at][:, :3].astype(np.float32)
        self.fixed_alpha = layer[self.fixed_at][:, 3:].astype(np.float32) / 255.0
        canvas.restore_region(self.background)

    def _legend(self, house, obstacles) -> list[Artist]:
        handles = [
            Line2D([], [], ls="", marker="o", ms=7, mfc=PATH_COLOUR, mec="k", label="start"),
            Line2D([], [], ls="", marker=(3, 0, -90), ms=9, mfc=PATH_COLOUR, mec="k",
                   label="robot (points where it faces)"),
            Line2D([], [], color=PATH_COLOUR, lw=1.6, label="trajectory"),
            Line2D([], [], ls="", marker=".", ms=7, color=SENSE_COLOUR, label="Sense that found nothing"),
            Line2D([], [], ls="", marker="*", ms=12, mfc=FOUND_COLOUR, mec="k",
                   label="Sense that found a target"),
            Line2D([], [], ls="", marker="X", ms=8, mfc="black", mec="white",
                   label="collision (the cell that stopped it)"),
            Line2D([], [], ls="", marker="o", ms=9, mfc="none", mec=TARGET_COLOUR, mew=1.8,
                   label="where a target really is (named;\nfilled once found)"),
        ]
        if self.image is not None:
            handles.append(Patch(fc=BELIEF_CMAP(0.6), alpha=BELIEF_ALPHA,
                                 label=f"{self.method}'s belief (colour bar)"))
        return handles + legend_handles(house, show_objects=False, show_agent=False, obstacles=obstacles)

    def _title(self, upto: int) -> str:
        r, sim = self.outcome.result, self.sim
        senses = [s for s in sim.senses if s[0] <= upto]
        found = sum(len(s[2]) for s in senses)
        collisions = sum(index <= upto for index, _ in sim.collisions)
        total = r["total"]["nav_steps"] + r["total"]["detections"]
        head = f"{r['method']} on {r['house']} (seed {r['seed']})"
        if upto == len(sim.trajectory) - 1:
            head += f": {'success' if r['success'] else 'failure'}"
        belief = _belief_at(self.beliefs, upto)
        if self.image is None:
            about = f"{self.method} keeps no belief over cells"
        elif belief is None:
            about = "no belief yet: the first high-level decision is still ahead"
        else:
            about = (f"heat map: the belief of {', '.join(belief.missing)} before the decision at "
                     f"step {belief.step}")
        return (f"{head}\nstep {upto + len(senses)} of {total}: {upto} navigation steps, "
                f"{len(senses)} Senses, {count(collisions, 'collision')}; {found} of "
                f"{len(sim.episode.targets)} targets found\n{about}")

    def show(self, upto: int) -> None:
        """Set the changing layers to the moment the robot stands at trajectory index ``upto``
        (called in increasing order: the finds' labels stay once placed)."""
        sim, geo = self.sim, self.geo
        if self.image is not None:
            belief = _belief_at(self.beliefs, upto)
            heat = belief.heat if belief is not None else np.zeros(geo.shape)
            # cells far below the scale stay clear, so that the map still reads under the heat map
            self.image.set_data(np.ma.masked_where(self.clear | (heat <= 0.03 * self.vmax), heat))
        poses = sim.trajectory[: upto + 1]
        self.path.set_data(*np.array([geo.to_world(p.row, p.col) for p in poses]).T)
        last = poses[-1]
        self.robot.set_data(*([v] for v in geo.to_world(last.row, last.col)))
        self.robot.set_marker((3, 0, -90 + 45 * last.heading))
        senses = [s for s in sim.senses if s[0] <= upto]
        self.sensed.set_offsets(_points(geo, [p for _, p, f in senses if not f]))
        finds = [(p, f) for _, p, f in senses if f]
        self.stars.set_offsets(_points(geo, [p for p, _ in finds]))
        self.bumps.set_offsets(_cells(geo, [cell for index, cell in sim.collisions if index <= upto]))
        found = {t for _, f in finds for t in f}
        filled = [pts for k, pts in enumerate(self.instances) if sim.episode.targets[k] in found]
        self.found_rings.set_offsets(np.concatenate(filled) if filled else np.empty((0, 2)))
        for pose, names in finds[self.labelled_finds:]:
            self.dynamic.append(self.labels.add(*geo.to_world(pose.row, pose.col), ", ".join(names), "black"))
        self.labelled_finds = max(self.labelled_finds, len(finds))
        self.title.set_text(self._title(upto))

    def frame(self, upto: int) -> np.ndarray:
        """The picture at ``upto`` as an (H, W, 3) array: the saved house, the changing layers over it."""
        self.show(upto)
        canvas = self.fig.canvas
        canvas.restore_region(self.background)
        if self.image is not None:
            self.fig.draw_artist(self.image)
        pixels = np.asarray(canvas.buffer_rgba())  # the canvas itself: the fixed layer goes on in place
        below = pixels[self.fixed_at][:, :3].astype(np.float32)
        pixels[(*self.fixed_at, slice(0, 3))] = np.rint(
            self.fixed_rgb * self.fixed_alpha + below * (1 - self.fixed_alpha)).astype(np.uint8)
        for artist in sorted(self.dynamic, key=lambda a: a.get_zorder()):
            if artist is not self.image:
                self.fig.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        plt.close(self.fig)


def _points(geo, poses) -> np.ndarray:
    return np.array([geo.to_world(p.row, p.col) for p in poses]).reshape(-1, 2)


def _cells(geo, cells) -> np.ndarray:
    return np.array([geo.to_world(r, c) for r, c in cells]).reshape(-1, 2)


def render_episode(outcome, out_path: str | Path, frames: int = 60, fps: int = 8,
                   progress: bool = False) -> Path:
    """Write ``.png`` (the final state), or ``.gif`` / ``.mp4`` (the episode in up to ``frames``
    frames at ``fps`` frames a second; ``progress`` shows a bar on stderr while drawing them)."""
    out = Path(out_path)
    suffix = out.suffix.lower()
    check_picture_name(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write the picture ({exc.strerror or exc})") from None
    n = len(outcome.simulator.trajectory)
    if suffix == ".png":
        picture = EpisodeFigure(outcome)
        picture.show(n - 1)
        _save(picture.fig, out)
        return out
    picture = EpisodeFigure(outcome, animated=True)
    stops = np.unique(np.linspace(0, n - 1, min(frames, n)).astype(int))
    from tqdm import tqdm

    try:
        images = [picture.frame(int(t)) for t in tqdm(stops, desc=f"rendering {out.name}", unit="frame",
                                                          disable=not progress, leave=False)]
    finally:
        picture.close()
    h, w = images[0].shape[0] // 2 * 2, images[0].shape[1] // 2 * 2
    _write_video(out, [im[:h, :w] for im in images], fps)
    log.info("rendered %d frames to %s", len(images), out)
    return out


def check_picture_name(out: Path) -> None:
    """A one-line error for a picture name the renderer cannot write, before any episode runs."""
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise ConfigError(f"--render {out}: give a .png, .gif or .mp4 file name")
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ConfigError(f"--render {out.name}: an MP4 needs the video extra: {VIDEO_EXTRA} "
                          "(a .gif or .png needs nothing more)")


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
            from PIL import Image

            # one palette for every frame (the last holds every colour the others do), no dithering:
            # fast, and Pillow then stores each frame as the box that changed
            palette = Image.fromarray(images[-1]).quantize(255, method=Image.Quantize.MEDIANCUT)
            frames = [Image.fromarray(im).quantize(palette=palette, dither=Image.Dither.NONE)
                      for im in images]
            durations = [round(1000 / fps)] * (len(images) - 1) + [2000]  # the last frame stays 2 s
            frames[0].save(out, save_all=True, append_images=frames[1:], duration=durations, loop=0,
                           optimize=False)
        else:
            import imageio.v2 as imageio

            imageio.mimsave(out, images, fps=fps, macro_block_size=1)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write the video ({exc.strerror or exc})") from None
