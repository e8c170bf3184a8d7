"""A histogram belief over a finite set of outcomes, updated by exact Bayes' rule."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from interpomdp.belief.sampling import cumulative
from interpomdp.errors import BeliefError


def _validated(probs: ArrayLike, what: str) -> np.ndarray:
    values = np.array(probs, dtype=np.float64)
    if values.ndim != 1 or values.size == 0:
        raise BeliefError(f"{what} must be a non-empty 1-D array, got shape {values.shape}")
    if not np.all(np.isfinite(values)) or values.min() < 0.0:
        raise BeliefError(f"{what} must be finite and >= 0")
    return values


class HistogramBelief:
    """Probabilities over outcomes ``0..n-1`` (search locations, grid cells, state ids).

    Args:
        probs: non-negative weights, normalised on construction (they need not sum to 1).
    """

    def __init__(self, probs: ArrayLike) -> None:
        values = _validated(probs, "HistogramBelief probs")
        total = values.sum()
        if total <= 0.0:
            raise BeliefError("HistogramBelief probs sum to 0")
        self._probs = values / total
        self._cum: np.ndarray | None = None

    @classmethod
    def uniform(cls, n: int) -> HistogramBelief:
        """The uniform belief over ``n`` outcomes."""
        if n < 1:
            raise BeliefError(f"HistogramBelief.uniform needs n >= 1, got {n}")
        return cls(np.ones(n))

    @property
    def probs(self) -> np.ndarray:
        """The probabilities (a read-only view; use ``update``/``predict`` to change them)."""
        view = self._probs.view()
        view.flags.writeable = False
        return view

    @property
    def n(self) -> int:
        """Number of outcomes."""
        return self._probs.size

    def copy(self) -> HistogramBelief:
        """An independent copy."""
        return HistogramBelief(self._probs)

    def update(self, likelihood: ArrayLike) -> float:
        """Bayes' rule in place: ``b'(x) = P(z | x) b(x) / P(z)``; returns the evidence ``P(z)``.

        Raises ``BeliefError`` when the observation has probability 0 under the belief (the belief
        is then left unchanged).
        """
        lik = _validated(likelihood, "likelihood")
        if lik.shape != self._probs.shape:
            raise BeliefError(f"likelihood has {lik.size} entries, belief has {self.n}")
        posterior = lik * self._probs
        evidence = float(posterior.sum())
        if evidence <= 0.0:
            raise BeliefError("observation has probability 0 under the belief (evidence 0)")
        self._probs = posterior / evidence
        self._cum = None
        return evidence

    def predict(self, transition: ArrayLike) -> None:
        """Prediction step in place: ``b'(y) = sum_x b(x) T[x, y]`` (rows of T sum to 1)."""
        matrix = np.asarray(transition, dtype=np.float64)
        if matrix.shape != (self.n, self.n):
            raise BeliefError(f"transition has shape {matrix.shape}, expected ({self.n}, {self.n})")
        self._probs = self._probs @ matrix
        self._probs /= self._probs.sum()
        self._cum = None

    def sample(self, rng: np.random.Generator) -> int:
        """Draw one outcome."""
        if self._cum is None:
            self._cum = cumulative(self._probs)
        return int(np.searchsorted(self._cum, rng.random(), side="right"))

    def sample_many(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """Draw ``size`` outcomes (int64 array)."""
        return rng.choice(self.n, size=size, p=self._probs)

    def argmax(self) -> int:
        """The most probable outcome (lowest index on ties)."""
        return int(np.argmax(self._probs))

    def entropy(self) -> float:
        """Shannon entropy in nats."""
        p = self._probs[self._probs > 0]
        return float(-(p * np.log(p)).sum())

    def __repr__(self) -> str:
        return f"HistogramBelief(n={self.n}, argmax={self.argmax()}, entropy={self.entropy():.3f})"
