"""Top-down pictures of a house, drawn as layers on one matplotlib axes.

World coordinates throughout: x to the right, ProcTHOR's z upwards, metres. :func:`draw_house`
draws the house; later layers (a robot trajectory, detections, a belief heat map) go on the same
axes above :data:`ZORDER` ``"overlay"``, e.g.
``ax.plot(xs, zs, color="red", zorder=ZORDER["overlay"])``.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import LinearSegmentedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from scipy import ndimage

from interpomdp.errors import InterPOMDPError
from interpomdp.world.house import House, Item

log = logging.getLogger(__name__)

ROOM_COLOURS = {"Kitchen": "#f6d7a7", "LivingRoom": "#cfe3c3", "Bedroom": "#c9d8ee",
                "Bathroom": "#d9ccea"}
ROOM_LABELS = {"Kitchen": "Kitchen", "LivingRoom": "Living room", "Bedroom": "Bedroom",
               "Bathroom": "Bathroom"}
FURNITURE_COLOUR = "#a08a6e"
OBSTACLE_COLOUR = "#d9534f"
OBJECT_COLOUR = "#1f3a93"
WALL_COLOUR = "#2b2b2b"
DOOR_COLOUR = "#e08a1e"
# a belief heat map in magenta, light to deep: a hue no floor, furniture, wall, door or marker has,
# and never as dark as the furniture or the walls (the replay page's script holds the same stops)
BELIEF_COLOURS = ("#ec6cd0", "#d22fb4", "#9a0a88")
BELIEF_CMAP = LinearSegmentedColormap.from_list("belief", BELIEF_COLOURS)
ZORDER = {"floor": 0, "grid": 1, "furniture": 2, "obstacles": 3, "walls": 4, "doors": 5,
          "objects": 6, "labels": 7, "agent": 8, "overlay": 10}
ABBREVIATIONS = {"CounterTop": "Counter", "DiningTable": "Table", "CoffeeTable": "Coffee",
                 "ShelvingUnit": "Shelf", "SideTable": "Side", "WashingMachine": "Washer",
                 "ClothesDryer": "Dryer", "TVStand": "TV", "ArmChair": "Armchair"}


def draw_house(ax: Axes, house: House, grid=None, *, show_obstacles: bool = True,
               show_objects: bool = True, show_labels: bool = True, show_agent: bool = True,
               show_grid: bool = False, obstacles: Sequence[Item] | None = None) -> Axes:
    """Draw ``house`` on ``ax``: floors by room type, walls, doors and open walls, furniture,
    floor obstacles (hatched, red), small objects (dots), the agent's start pose and a metre scale.

    ``grid`` (a :class:`~interpomdp.world.grid.FloorPlan` / ``HouseGrid``) places the room labels
    in the most open part of each room and, with ``show_grid``, shades its wall and furniture cells.
    ``obstacles`` replaces the house's floor obstacles (an episode's: the house's and its clutter).
    """
    rooms = house.rooms
    ax.add_collection(PolyCollection(
        [r.polygon for r in rooms], facecolors=[ROOM_COLOURS.get(r.type, "#eeeeee") for r in rooms],
        edgecolors="none", zorder=ZORDER["floor"]))
    if show_grid and grid is not None:
        _draw_cells(ax, grid)
    if house.furniture:
        ax.add_collection(PolyCollection(
            [f.corners() for f in house.furniture], facecolors=FURNITURE_COLOUR, alpha=0.85,
            edgecolors="#5b4a36", linewidths=0.6, zorder=ZORDER["furniture"]))
    obstacles = house.obstacles if obstacles is None else obstacles
    if show_obstacles and obstacles:
        ax.add_collection(obstacle_collection(obstacles, ZORDER["obstacles"]))
    ax.add_collection(LineCollection(
        [(w.start, w.end) for w in house.walls], colors=WALL_COLOUR, linewidths=2.2,
        capstyle="projecting", zorder=ZORDER["walls"]))
    doors = [(c.start, c.end) for c in house.connections if c.kind == "door"]
    opens = [(c.start, c.end) for c in house.connections if c.kind != "door"]
    if doors:
        ax.add_collection(LineCollection(doors, colors=DOOR_COLOUR, linewidths=4.0,
                                         capstyle="butt", zorder=ZORDER["doors"]))
    if opens:
        ax.add_collection(LineCollection(opens, colors="#7f7f7f", linewidths=1.0,
                                         linestyles=(0, (3, 3)), zorder=ZORDER["doors"]))
    if show_objects and house.objects:
        pts = np.array([o.position for o in house.objects])
        ax.scatter(pts[:, 0], pts[:, 1], s=9, c=OBJECT_COLOUR, edgecolors="white",
                   linewidths=0.4, zorder=ZORDER["objects"])
    if show_labels:
        _label_rooms(ax, house, grid, avoid=house.agent_start if show_agent else None)
        _label_furniture(ax, house)
    if show_agent and house.agent_start is not None:
        x, z, yaw = house.agent_start
        t = np.deg2rad(yaw)  # Unity yaw: 0 faces +z, 90 faces +x
        ax.annotate("", xy=(x + 0.45 * np.sin(t), z + 0.45 * np.cos(t)), xytext=(x, z),
                    arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5},
                    zorder=ZORDER["agent"])
        ax.plot([x], [z], "o", color="black", ms=4, zorder=ZORDER["agent"])
    x0, z0, x1, z1 = house.bounds()
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(z0 - 0.3, z1 + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.add_artist(AnchoredSizeBar(ax.transData, 1.0, "1 m", "lower right", pad=0.3, borderpad=0.2,
                                  sep=2, size_vertical=0.05, frameon=True, fontproperties={"size": 7}))
    return ax


def obstacle_collection(obstacles: Sequence[Item], zorder: float) -> PolyCollection:
    """Floor obstacles as the pictures draw them: red, hatched."""
    return PolyCollection([o.corners() for o in obstacles], facecolors=OBSTACLE_COLOUR, alpha=0.75,
                          edgecolors="#7a1f1c", linewidths=0.6, hatch="////", zorder=zorder)


def room_names(house: House) -> list[str]:
    """Each room's name for a reader: its type, numbered in house order where the type repeats
    ("Bedroom 2"); never the house file's internal id."""
    counts = Counter(r.type for r in house.rooms)
    seen: Counter = Counter()
    names = []
    for room in house.rooms:
        seen[room.type] += 1
        name = ROOM_LABELS.get(room.type, room.type)
        names.append(f"{name} {seen[room.type]}" if counts[room.type] > 1 else name)
    return names


def legend_handles(house: House, *, show_obstacles: bool = True, show_objects: bool = True,
                   show_agent: bool = True, obstacles: Sequence[Item] | None = None,
                   **_other_layers) -> list[Artist]:
    """Legend entries for what :func:`draw_house` draws of ``house`` with these switches."""
    obstacles = house.obstacles if obstacles is None else obstacles
    types = [t for t in ROOM_COLOURS if any(r.type == t for r in house.rooms)]
    types += sorted({r.type for r in house.rooms} - set(ROOM_COLOURS))
    handles: list[Artist] = [Patch(fc=ROOM_COLOURS.get(t, "#eeeeee"), label=f"{ROOM_LABELS.get(t, t)} floor")
                             for t in types]
    handles.append(Line2D([], [], color=WALL_COLOUR, lw=2.2, label="wall"))
    if any(c.kind == "door" for c in house.connections):
        handles.append(Line2D([], [], color=DOOR_COLOUR, lw=4.0, label="door"))
    if any(c.kind != "door" for c in house.connections):
        handles.append(Line2D([], [], color="#7f7f7f", lw=1.0, ls=(0, (3, 3)), label="open passage"))
    if house.furniture:
        handles.append(Patch(fc=FURNITURE_COLOUR, ec="#5b4a36", label="furniture (labelled when large)"))
    if show_obstacles and obstacles:
        handles.append(Patch(fc=OBSTACLE_COLOUR, ec="#7a1f1c", hatch="////", alpha=0.75,
                             label="floor obstacle"))
    if show_objects and house.objects:
        handles.append(Line2D([], [], ls="", marker="o", ms=4, mfc=OBJECT_COLOUR, mec="white",
                              label="small object"))
    if show_agent and house.agent_start is not None:
        handles.append(Line2D([], [], ls="", marker=r"$\rightarrow$", ms=12, color="black",
                              label="agent start in the house file"))
    return handles


def add_legend(fig: Figure, ax: Axes, handles: list[Artist]) -> None:
    """The legend beside the map (right of it), where it covers nothing."""
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
              fontsize=7.5, frameon=False, handlelength=1.8)


def render_house(house: House, out_path: str | Path, grid=None, *, title: str | None = None,
                 dpi: int = 150, **layers) -> Path:
    """Draw ``house`` (see :func:`draw_house` for the ``layers`` switches) with its legend and save
    a PNG."""
    fig, ax = house_figure(house, legend=True)
    draw_house(ax, house, grid, **layers)
    add_legend(fig, ax, legend_handles(house, **layers))
    ax.set_title(title if title is not None else _summary(house), fontsize=10, wrap=True)
    out = Path(out_path)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=dpi, bbox_inches="tight")
    except OSError as exc:
        raise InterPOMDPError(f"{out}: cannot write the picture ({exc.strerror or exc})") from None
    finally:
        plt.close(fig)
    log.info("rendered %s to %s", house.name, out)
    return out


def house_figure(house: House, scale: float = 0.55, legend: bool = False,
                 **figure) -> tuple[Figure, Axes]:
    """A figure sized to the house (``scale`` inches per metre, within sensible bounds), with room
    on the right for a legend when ``legend``; ``figure`` goes to :func:`matplotlib.pyplot.subplots`."""
    x0, z0, x1, z1 = house.bounds()
    w, h = max(x1 - x0, 1.0), max(z1 - z0, 1.0)
    k = min(scale, 14.0 / max(w, h))
    width = max(4.0, w * k + 1.2) + (2.6 if legend else 0.0)
    fig, ax = plt.subplots(figsize=(width, max(4.5 if legend else 3.5, h * k + 1.0)), **figure)
    return fig, ax


def _summary(house: House) -> str:
    counts = {t: sum(r.type == t for r in house.rooms) for t in ROOM_COLOURS}
    rooms = ", ".join(f"{n} {ROOM_LABELS[t].lower()}" for t, n in counts.items() if n)
    return (f"{house.name}: {len(house.rooms)} rooms ({rooms}); {len(house.furniture)} furniture, "
            f"{len(house.objects)} objects, {len(house.obstacles)} obstacles")


def _label_rooms(ax: Axes, house: House, grid, avoid=None) -> None:
    for i, (room, name) in enumerate(zip(house.rooms, room_names(house), strict=True)):
        x, z = _open_point(i, room, grid, avoid)
        ax.text(x, z, name, ha="center", va="center", fontsize=6.5,
                color="#333333", alpha=0.9, zorder=ZORDER["labels"],
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.6})


def _open_point(index: int, room, grid, avoid=None) -> tuple[float, float]:
    """The room's free cell farthest from walls and furniture (the centroid without a grid), at
    least a metre from the point ``avoid`` (x, z, ...) where the room allows."""
    if grid is None:
        return room.centroid
    mask = (grid.room == index) & grid.free
    if avoid is not None:
        r, c = grid.geometry.to_cell(avoid[0], avoid[1])
        rows, cols = np.indices(grid.shape)
        far = np.hypot(rows - r, cols - c) * grid.geometry.cell >= 1.0
        if (mask & far).any():
            mask &= far
    if not mask.any():
        return room.centroid
    dist = ndimage.distance_transform_edt(mask)
    best = np.argwhere(dist >= min(dist.max(), 4.0) - 0.5)  # open enough; then the most central
    middle = np.argwhere(grid.room == index).mean(0)
    r, c = best[int(np.argmin(np.hypot(*(best - middle).T)))]
    return grid.geometry.to_world(r, c)


def _label_furniture(ax: Axes, house: House) -> None:
    for f in house.furniture:
        w, d = f.size
        if max(w, d) < 0.6 or min(w, d) < 0.3:
            continue
        text = ABBREVIATIONS.get(f.type, f.type)
        vertical = abs(np.sin(np.deg2rad(f.yaw))) > 0.7
        along = d if vertical else w
        if len(text) * 0.085 > max(along, w if vertical else d) + 0.2:
            continue
        rotate = 90 if (d if not vertical else w) > (w if not vertical else d) else 0
        ax.text(f.center[0], f.center[1], text, ha="center", va="center", fontsize=4.5,
                rotation=rotate, color="white", zorder=ZORDER["labels"],
                path_effects=[patheffects.withStroke(linewidth=1.6, foreground="#4a3b28")])


def _draw_cells(ax: Axes, grid) -> None:
    layer = np.zeros((*grid.shape, 4))
    layer[grid.wall] = (0.1, 0.1, 0.1, 0.35)
    layer[grid.furniture >= 0] = (0.4, 0.3, 0.2, 0.25)
    layer[grid.opening] = (0.9, 0.55, 0.1, 0.5)
    geo = grid.geometry
    x0, z0 = geo.origin
    ax.imshow(layer, origin="lower", interpolation="nearest", zorder=ZORDER["grid"],
              extent=(x0, x0 + geo.shape[1] * geo.cell, z0, z0 + geo.shape[0] * geo.cell))
