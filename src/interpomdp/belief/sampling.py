"""Inverse-CDF tables shared by the beliefs and the planners."""

from __future__ import annotations

import numba
import numpy as np


def cumulative(probs: np.ndarray) -> np.ndarray:
    """Normalised cumulative sums along the last axis, for ``searchsorted(cum, u, side="right")``.

    From the last positive entry on the table is exactly 1.0, so rounding in the sums can never
    select an outcome of probability 0. Rows must have positive mass. The sums run left to right,
    as ``numpy.cumsum``'s, in compiled code.
    """
    weights = np.asarray(probs, dtype=np.float64)
    if weights.shape[-1] == 1:  # one outcome: always it
        return np.ones(weights.shape)
    rows = np.ascontiguousarray(weights).reshape(-1, weights.shape[-1])
    return _cumulative_rows(rows).reshape(weights.shape)


@numba.njit(cache=True)
def _cumulative_rows(weights):
    out = np.empty_like(weights)
    for i in range(weights.shape[0]):
        total, last = 0.0, -1
        for j in range(weights.shape[1]):
            total += weights[i, j]
            out[i, j] = total
            if weights[i, j] > 0:
                last = j
        top = out[i, -1]
        for j in range(weights.shape[1]):
            out[i, j] = 1.0 if j >= last else out[i, j] / top
    return out
