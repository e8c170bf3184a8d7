"""The clutter model of the episodes, from the static floor plan alone (no ground truth).

Floor clutter in a home is not spread evenly: chairs stand at tables and desks, boxes, bins, plants and
toys stand beside furniture and along walls, and doorways are kept clear. The episodes
(:func:`interpomdp.world.episode.make_episode`) place their clutter so, and a robot that knows the model
and the floor plan (walls, doors, furniture: what it is told before it moves) may expect it so:
:func:`clutter_prior` is the expected clutter per cell.

Models (``EpisodeConfig.clutter_model``):

- ``"placed"`` (the default): a piece goes, with probability ``PLACEMENT``, beside a piece of furniture
  (a cell within one cell of its footprint), along a wall, or anywhere on the open floor; never within
  ``DOOR_CLEAR`` cells of a door or open-wall passage.
- ``"uniform"``: every free cell alike, doors kept clear by one cell (the older model, whose episodes
  it reproduces exactly).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from interpomdp.errors import ConfigError, did_you_mean
from interpomdp.world.grid import FloorPlan

CLUTTER_MODELS = ("placed", "uniform")
PLACEMENT = {"furniture": 0.45, "wall": 0.35, "open": 0.20}  # where a "placed" piece goes
DOOR_CLEAR = 2  # cells kept free of clutter round a door or passage ("placed")


def placement_masks(plan: FloorPlan, model: str) -> dict[str, np.ndarray]:
    """Where each kind of placement may put a piece: cells clear of doors, by what they stand beside."""
    if model not in CLUTTER_MODELS:
        raise ConfigError(f"clutter_model {model!r} is not one of {', '.join(CLUTTER_MODELS)}"
                          f"{did_you_mean(str(model), CLUTTER_MODELS)}")
    free = plan.free
    if model == "uniform":
        return {"open": free & ~ndimage.binary_dilation(plan.opening)}
    clear = free & ~ndimage.binary_dilation(plan.opening, iterations=DOOR_CLEAR)
    ring = np.ones((3, 3), bool)
    return {"furniture": clear & ndimage.binary_dilation(plan.furniture >= 0, ring),
            "wall": clear & ndimage.binary_dilation(plan.wall | (plan.room < 0), ring),
            "open": clear}


def clutter_prior(plan: FloorPlan, density: float, model: str = "placed") -> np.ndarray:
    """Expected clutter per cell under the clutter model, from the static floor plan alone.

    ``density`` is the share of free cells the episode fills (``EpisodeConfig.clutter``); the result
    spreads that mass over the cells as the episodes place it, capped at 0.5.
    """
    masks = placement_masks(plan, model)
    total = density * float(plan.free.sum())
    expected = np.zeros(plan.shape)
    shares = {"open": 1.0} if model == "uniform" else PLACEMENT
    for kind, share in shares.items():
        n = int(masks[kind].sum())
        if n:
            expected += share * total * masks[kind] / n
    return np.minimum(expected, 0.5)
