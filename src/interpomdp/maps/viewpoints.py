"""Viewpoints: the cells from which the camera sees a set of target cells, and which way to face."""

from __future__ import annotations

import numba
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
    return int(_facing(float(cell[0]), float(cell[1]), targets, _ANGLES))


@numba.njit(cache=True)
def _facing(row, col, targets, angles):
    """:func:`facing` in compiled code: the mean offset of the targets within 2 cells of the
    nearest, and the heading of least wrapped angle to it (the first of a tie)."""
    n = len(targets)
    dist = np.empty(n)
    for i in range(n):
        dist[i] = np.hypot(targets[i, 0] - row, targets[i, 1] - col)
    near = dist.min() + 2.0
    sr = sc = 0.0
    k = 0
    for i in range(n):
        if dist[i] <= near:
            sr += targets[i, 0] - row
            sc += targets[i, 1] - col
            k += 1
    angle = np.arctan2(sr / k, sc / k)
    off = np.abs(np.angle(np.exp(1j * (angles - angle))))
    return np.argmin(off)
