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
from scipy import fft, ndimage

from interpomdp.belief.histogram import HistogramBelief
from interpomdp.knowledge.correlations import CLOSE_M
from interpomdp.robot import Observation

log = logging.getLogger(__name__)


@numba.njit(cache=True)
def _null_likelihood(seen, spans, close, norm, false_rate, coords, shape, lik):
    """Multiply into ``lik`` (per belief cell at ``coords``) a correlated class's null after the
    ``seen`` cells: ``1 - inside / norm`` clipped to [0, 1], mixed with ``false_rate``, where
    ``inside`` counts the seen cells within the class's disk around the cell (``spans[dy + R]``:
    its half-width at row offset dy, -1 for none), or, for a far class, outside it. The counts are
    sums of row prefix counts, exact as the integers they are."""
    rows, cols = shape
    reach = (spans.size - 1) // 2
    prefix = np.zeros((rows, cols + 1))  # per row, the seen cells left of each column
    r0, r1, c0, c1 = rows, -1, cols, -1
    for i in range(seen.shape[0]):
        r, c = seen[i, 0], seen[i, 1]
        prefix[r, c + 1] += 1.0
        r0, r1, c0, c1 = min(r0, r), max(r1, r), min(c0, c), max(c1, c)
    for r in range(max(r0, 0), r1 + 1):
        for c in range(cols):
            prefix[r, c + 1] += prefix[r, c]
    n = float(seen.shape[0])
    for i in range(coords.shape[0]):
        r, c = coords[i, 0], coords[i, 1]
        inside = 0.0
        if r0 - reach <= r <= r1 + reach and c0 - reach <= c <= c1 + reach:
            for dy in range(max(-reach, r0 - r), min(reach, r1 - r) + 1):
                w = spans[dy + reach]
                lo, hi = max(c - w, 0), min(c + w + 1, cols)
                if w >= 0 and lo < hi:
                    inside += prefix[r + dy, hi] - prefix[r + dy, lo]
        if not close:
            inside = n - inside
        p = min(max(1.0 - inside / norm[i], 0.0), 1.0)
        lik[i] *= (1.0 - false_rate) * p + false_rate


def _spans(kernel: np.ndarray) -> np.ndarray:
    """Per row of a disk kernel (odd side), its half-width (-1 for an empty row)."""
    centre = kernel.shape[1] // 2
    spans = np.full(kernel.shape[0], -1, np.int64)
    for dy, row in enumerate(kernel):
        cols = np.flatnonzero(row) - centre
        if cols.size:
            if not np.array_equal(cols, np.arange(-cols.max(), cols.max() + 1)):
                raise ValueError("a correlation kernel row is not one centred span")
            spans[dy] = cols.max()
    return spans


def _convolve_same(image: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """``image`` convolved with an odd-sized ``kernel`` by FFT, cropped to ``image``'s shape (what
    ``scipy.signal.fftconvolve(..., mode="same")`` gives, without importing scipy.signal's 0.8 s)."""
    full = [n + k - 1 for n, k in zip(image.shape, kernel.shape, strict=True)]
    fast = [fft.next_fast_len(n, real=True) for n in full]
    out = fft.irfft2(fft.rfft2(image, fast) * fft.rfft2(kernel, fast), fast)
    top, left = (kernel.shape[0] - 1) // 2, (kernel.shape[1] - 1) // 2
    return out[top:top + image.shape[0], left:left + image.shape[1]]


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
            count = np.rint(_convolve_same(mask, kernel))
            norm = count if close else mask.sum() - count
            self.classes.append((cls_type, radius, close, _spans(kernel),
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
        seen_cells = self.coords[seen_idx]
        for cls_type, radius, close, spans, norm in self.classes:
            if cls_type in self.known:
                continue
            cells = [d.cell for d in obs.landmarks if d.type == cls_type]
            if cells:
                where = np.zeros(self.space.shape, bool)
                where[tuple(np.asarray(cells).T)] = True
                lik *= self._detected(where, radius, close, norm)
            elif seen_idx.size:
                _null_likelihood(seen_cells, spans, close, norm, self.false_rate, self.coords,
                                 self.space.shape, lik)
        self._apply(lik)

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
