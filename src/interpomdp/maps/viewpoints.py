"""Viewpoints: the cells from which the camera sees a set of target cells, and which way to face."""

from __future__ import annotations

import numpy as np

from interpomdp.world.grid import HEADINGS
from interpomdp.world.visibility import sees_each

_ANGLES = np.arctan2(HEADINGS[:, 0], HEADINGS[:, 1])


def viewpoints(codes: np.ndarray, targets: np.ndarray, stand: np.ndarray, depth: float,
               max_targets: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Cells of ``stand`` that see at least one of ``targets`` (an (n, 2) array) within ``depth`` cells.

    Returns ``(mask, coverage)``: the viewpoint mask and, per cell, how many of the (at most
    ``max_targets``, evenly subsampled) target cells it sees.
    """
    targets = view_targets(targets, max_targets)
    coverage = np.zeros(stand.shape, np.int32)
    if len(targets) == 0:
        return coverage > 0, coverage
    lo = np.maximum(targets.min(0) - int(np.ceil(depth)), 0)
    hi = np.minimum(targets.max(0) + int(np.ceil(depth)) + 1, stand.shape)
    window = np.zeros(stand.shape, bool)
    window[lo[0]:hi[0], lo[1]:hi[1]] = True
    viewers = np.argwhere(stand & window)
    if len(viewers) == 0:
        return coverage > 0, coverage
    coverage[viewers[:, 0], viewers[:, 1]] = sees_each(codes, viewers, targets, depth).sum(0)
    return coverage > 0, coverage


def view_targets(targets: np.ndarray, max_targets: int) -> np.ndarray:
    """The (at most ``max_targets``, evenly subsampled) target cells :func:`viewpoints` counts."""
    targets = np.asarray(targets).reshape(-1, 2)
    if len(targets) > max_targets:
        targets = targets[np.linspace(0, len(targets) - 1, max_targets).astype(int)]
    return targets


def seers(codes: np.ndarray, targets: np.ndarray, stand: np.ndarray, depth: float) -> list[np.ndarray]:
    """Per target cell (an (n, 2) array), the flat cells of ``stand`` that see it within ``depth``
    cells: what :func:`viewpoints` counts, target by target."""
    targets = np.asarray(targets).reshape(-1, 2)
    if len(targets) == 0:
        return []
    margin = int(np.ceil(depth))
    lo = np.maximum(targets.min(0) - margin, 0)
    hi = np.minimum(targets.max(0) + margin + 1, stand.shape)
    viewers = np.argwhere(stand[lo[0]:hi[0], lo[1]:hi[1]]) + lo
    flat = viewers[:, 0] * stand.shape[1] + viewers[:, 1]
    if len(viewers) == 0:
        return [flat] * len(targets)
    return [flat[row] for row in sees_each(codes, viewers, targets, depth)]


def facing(cell: tuple[int, int], targets: np.ndarray) -> int:
    """The heading from ``cell`` towards the middle of ``targets`` (the nearest ones weigh most)."""
    targets = np.asarray(targets).reshape(-1, 2).astype(float)
    d = targets - np.asarray(cell, float)
    dist = np.hypot(d[:, 0], d[:, 1])
    near = d[dist <= dist.min() + 2.0]
    angle = np.arctan2(near[:, 0].mean(), near[:, 1].mean())
    return int(np.argmin(np.abs(np.angle(np.exp(1j * (_ANGLES - angle))))))
