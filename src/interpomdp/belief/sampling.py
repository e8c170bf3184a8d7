"""Inverse-CDF tables shared by the beliefs and the planners."""

from __future__ import annotations

import numpy as np


def cumulative(probs: np.ndarray) -> np.ndarray:
    """Normalised cumulative sums along the last axis, for ``searchsorted(cum, u, side="right")``.

    From the last positive entry on the table is exactly 1.0, so rounding in the sums can never
    select an outcome of probability 0. Rows must have positive mass.
    """
    weights = np.asarray(probs, dtype=np.float64)
    if weights.shape[-1] == 1:  # one outcome: always it
        return np.ones(weights.shape)
    cum = np.cumsum(weights, axis=-1)
    cum /= cum[..., -1:]
    n = weights.shape[-1]
    last_positive = n - 1 - np.argmax(weights[..., ::-1] > 0, axis=-1)
    cum[np.arange(n) >= np.expand_dims(last_positive, -1)] = 1.0
    return cum
