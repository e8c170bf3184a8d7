"""COS-POMDP's belief and observation model (the paper's section IV-A and IV-B).

The state is the robot's pose and the current target's cell; correlated objects stay out of it.
The belief is an exact histogram over the cells an object can be in (floor and furniture tops),
uniform at the start. An observation holds, for the target and each correlated class, a detected
footprint or null, with ``Pr(z_i | s) = sum_{s_i} Pr(z_i | s_i) Pr(s_i | s)``; ``Pr(s_i | s)`` is
uniform over the cells within the training mean distance ``d`` of ``s`` for a close pair
(``d < 2 m``), over the cells at least ``d`` away for a far one
(:mod:`interpomdp.knowledge.correlations`). Our detector is perfect: a seen cell loses the target's
mass, a sighting collapses the belief onto it; each correlated likelihood keeps ``false_rate`` of an
uninformative one, as the original's false positives keep one misleading reading from zeroing cells.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numba
import numpy as np
from scipy import ndimage
from scipy.signal import fftconvolve

from interpomdp.belief.histogram import HistogramBelief
from interpomdp.knowledge.correlations import CLOSE_M
from interpomdp.robot import Observation

log = logging.getLogger(__name__)


@numba.njit(cache=True)
def _count_within(cells, offsets, shape):
    """(rows, cols): per grid cell, how many of ``cells`` lie at one of ``offsets`` from it (a
    convolution of the few seen cells with a symmetric kernel)."""
    out = np.zeros(shape)
    for i in range(cells.shape[0]):
        for j in range(offsets.shape[0]):
            r, c = cells[i, 0] + offsets[j, 0], cells[i, 1] + offsets[j, 1]
            if 0 <= r < shape[0] and 0 <= c < shape[1]:
                out[r, c] += 1.0
    return out


def _disk(radius: float) -> np.ndarray:
    r = math.ceil(radius)
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return np.hypot(y, x)


class CorrelationalBelief:
    """The histogram over object cells of one target, with COS-POMDP's observation model.

    Args:
        space: (rows, cols) bool, the cells an object can be in.
        correlated: ``(class, mean distance m)`` pairs (close below ``CLOSE_M``).
        cell_m: cell size.
        false_rate: uninformative share mixed into each correlated likelihood.
        known: footprints (bool masks) of classes on the known map (furniture): observed at once.
    """

    def __init__(self, space: np.ndarray, correlated: Sequence[tuple[str, float]], cell_m: float,
                 false_rate: float = 0.1, known: dict[str, np.ndarray] | None = None):
        self.space = space
        self.false_rate = false_rate
        self.flat = np.flatnonzero(space)
        self.index = np.full(space.size, -1)
        self.index[self.flat] = np.arange(self.flat.size)
        self.coords = np.stack(np.unravel_index(self.flat, space.shape), axis=1)
        self.belief = HistogramBelief.uniform(self.flat.size)
        self.version = 0  # bumps with every update
        mask = space.astype(float)
        self.classes = []
        for cls_type, d_m in correlated:
            radius = d_m / cell_m
            dist = _disk(radius)
            close = d_m < CLOSE_M
            kernel = ((dist <= radius) if close else (dist < radius)).astype(float)
            count = np.rint(fftconvolve(mask, kernel, mode="same"))
            norm = count if close else mask.sum() - count
            self.classes.append((cls_type, radius, close, np.argwhere(kernel) - kernel.shape[0] // 2,
                                 np.maximum(norm.reshape(-1)[self.flat], 1.0)))
        self.known = {t: m for t, m in (known or {}).items() if m.any()}
        lik = np.ones(self.flat.size)
        for cls_type, radius, close, _, norm in self.classes:
            if cls_type in self.known:
                lik *= self._detected(self.known[cls_type], radius, close, norm)
        self._apply(lik)

    @property
    def probs(self) -> np.ndarray:
        return self.belief.probs

    def update(self, obs: Observation, target: str) -> None:
        """Bayes' rule for one observation: the target's null over the seen cells (or its
        sighting), then each correlated class's detection or null."""
        lik = np.ones(self.flat.size)
        seen_idx = self.index[obs.seen]
        seen_idx = seen_idx[seen_idx >= 0]
        lik[seen_idx] = 0.0
        sighted = [d.cell for d in (*obs.targets, *obs.landmarks) if d.type == target]
        if sighted:
            lik = np.zeros(self.flat.size)
            for r, c in sighted:
                i = self.index[r * self.space.shape[1] + c]
                if i >= 0:
                    lik[i] = 1.0
        for cls_type, radius, close, offsets, norm in self.classes:
            if cls_type in self.known:
                continue
            cells = [d.cell for d in obs.landmarks if d.type == cls_type]
            if cells:
                where = np.zeros(self.space.shape, bool)
                where[tuple(np.asarray(cells).T)] = True
                lik *= self._detected(where, radius, close, norm)
            elif seen_idx.size:
                inside = self._within(seen_idx, offsets)
                if not close:
                    inside = seen_idx.size - inside
                p = np.clip(1.0 - inside / norm, 0.0, 1.0)
                lik *= (1 - self.false_rate) * p + self.false_rate
        self._apply(lik)

    def _within(self, seen_idx: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """Per belief cell, how many of the seen belief cells lie at one of ``offsets`` (a
        symmetric kernel) from it."""
        grid = _count_within(self.coords[seen_idx], offsets, self.space.shape)
        return grid[self.coords[:, 0], self.coords[:, 1]]

    def _detected(self, footprint: np.ndarray, radius: float, close: bool,
                  norm: np.ndarray) -> np.ndarray:
        """``Pr(z_i = footprint | s)``: the distance from ``s`` to the nearest detected footprint
        cell is within (close) or beyond (far) the mean distance."""
        d = ndimage.distance_transform_edt(~footprint).reshape(-1)[self.flat]
        hit = (d <= radius) if close else (d >= radius)
        return (1 - self.false_rate) * hit / norm + self.false_rate / self.flat.size

    def _apply(self, lik: np.ndarray) -> None:
        self.version += 1
        probs = self.belief.probs * lik
        if probs.sum() <= 0:
            log.debug("cos-pomdp: the observations contradict the belief; restarting it")
            probs = np.where(lik > 0, 1.0, 1e-12)
        self.belief = HistogramBelief(probs)
