"""A weighted particle belief whose particles are rows of one numpy array (vectorised updates)."""

from __future__ import annotations

import logging
from bisect import bisect_right
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from interpomdp.belief.sampling import cumulative
from interpomdp.errors import BeliefError

logger = logging.getLogger(__name__)

Likelihood = Callable[[np.ndarray], np.ndarray]
"""``likelihood(states) -> (N,)`` array of P(z | state) for a batch of particle states."""

Simulate = Callable[[np.ndarray, np.random.Generator], tuple[np.ndarray, np.ndarray]]
"""``simulate(states, rng) -> (next_states, observations)`` for a batch (first axis = particles)."""

Proposal = Callable[[np.random.Generator, int], np.ndarray]
"""``proposal(rng, m) -> m`` fresh particle states (trailing shape and dtype as the belief's)."""


class ParticleBelief:
    """``N`` weighted particles; particle ``i`` is ``states[i]`` (a scalar id or an array row).

    Args:
        states: array with one particle per entry of its first axis (e.g. (N,) state ids, or
            (N, cells) bool obstacle maps).
        weights: non-negative weights, normalised on construction; default uniform.
    """

    def __init__(self, states: ArrayLike, weights: ArrayLike | None = None) -> None:
        values = np.array(states)
        if values.ndim == 0 or len(values) == 0:
            raise BeliefError(f"ParticleBelief needs at least one particle, got shape {values.shape}")
        self._states = values
        self._set_weights(np.ones(len(values)) if weights is None else weights)

    def _set_weights(self, weights: ArrayLike) -> None:
        w = np.array(weights, dtype=np.float64)
        if w.shape != (len(self._states),):
            raise BeliefError(f"weights have shape {w.shape}, expected ({len(self._states)},)")
        if not np.all(np.isfinite(w)) or w.min() < 0.0:
            raise BeliefError("particle weights must be finite and >= 0")
        total = w.sum()
        if total <= 0.0:
            raise BeliefError("particle weights sum to 0")
        self._weights = w / total
        self._uniform = bool(np.all(w == w[0]))
        self._cum: np.ndarray | None = None
        self._cum_py: list[float] | None = None

    @property
    def states(self) -> np.ndarray:
        """The particle states (read-only view)."""
        view = self._states.view()
        view.flags.writeable = False
        return view

    @property
    def weights(self) -> np.ndarray:
        """The normalised weights (read-only view)."""
        view = self._weights.view()
        view.flags.writeable = False
        return view

    @property
    def n(self) -> int:
        """Number of particles."""
        return len(self._states)

    def copy(self) -> ParticleBelief:
        """An independent copy."""
        return ParticleBelief(self._states.copy(), self._weights)

    # -- sampling ----

    def sample_indices(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """Indices of ``size`` particles drawn in proportion to their weights."""
        if self._uniform:
            return rng.integers(0, self.n, size=size)
        if self._cum is None:
            self._cum = cumulative(self._weights)
        return np.searchsorted(self._cum, rng.random(size), side="right")

    def sample_index(self, rng: np.random.Generator) -> int:
        """Index of one particle drawn in proportion to the weights (fast single draw)."""
        if self._uniform:
            return int(rng.random() * self.n)
        if self._cum is None:
            self._cum = cumulative(self._weights)
        return bisect_right(self._cum_list(), rng.random())

    def cumulative_weights(self) -> np.ndarray | None:
        """The table :meth:`sample_index` draws from (``searchsorted(table, u, side="right")`` for
        one uniform draw ``u``); None when the weights are uniform (the draw is ``int(u * n)``)."""
        if self._uniform:
            return None
        if self._cum is None:
            self._cum = cumulative(self._weights)
        return self._cum

    def _cum_list(self) -> list[float]:
        # A list: bisect on it is several times faster than np.searchsorted for one value.
        if self._cum_py is None:
            self._cum_py = self._cum.tolist()
        return self._cum_py

    def sample(self, rng: np.random.Generator) -> Any:
        """Draw one particle state (a Python scalar for 1-D states, else an array row)."""
        state = self._states[self.sample_index(rng)]
        return state.item() if self._states.ndim == 1 else state

    def mean(self) -> np.ndarray:
        """Weighted mean of the states (e.g. per-cell obstacle probability for bool maps)."""
        return np.tensordot(self._weights, self._states.astype(np.float64), axes=1)

    # -- updates ----

    def ess(self) -> float:
        """Effective sample size ``1 / sum(w_i^2)``, in [1, N]."""
        return float(1.0 / np.dot(self._weights, self._weights))

    def propagate(
        self,
        transition: Callable[[np.ndarray, np.random.Generator], np.ndarray],
        rng: np.random.Generator,
    ) -> None:
        """Move every particle through ``transition(states, rng) -> next_states`` (vectorised)."""
        next_states = np.asarray(transition(self._states, rng))
        if len(next_states) != self.n:
            raise BeliefError(f"transition returned {len(next_states)} states for {self.n}")
        self._states = next_states

    def update_by_likelihood(self, likelihood: ArrayLike | Likelihood) -> float:
        """Reweight by the observation model: ``w_i <- w_i P(z | s_i)``; returns the evidence P(z).

        ``likelihood`` is an (N,) array or a function of the states array. Raises ``BeliefError``
        (belief unchanged) when every particle has likelihood 0; reinvigorate and retry then.
        """
        lik = np.asarray(likelihood(self._states) if callable(likelihood) else likelihood, dtype=np.float64)
        if lik.shape != (self.n,):
            raise BeliefError(f"likelihood has shape {lik.shape}, expected ({self.n},)")
        if not np.all(np.isfinite(lik)) or lik.min() < 0.0:
            raise BeliefError("likelihoods must be finite and >= 0")
        posterior = self._weights * lik
        evidence = float(posterior.sum())
        if evidence <= 0.0:
            raise BeliefError("every particle has likelihood 0 for this observation")
        self._set_weights(posterior)
        return evidence

    def update_by_rejection(
        self,
        simulate: Simulate,
        observation: ArrayLike,
        rng: np.random.Generator,
        n: int | None = None,
        max_rounds: int = 20,
    ) -> float:
        """Rejection update: simulate particles drawn by weight, keep those whose simulated
        observation equals ``observation``; the result has ``n`` (default N) uniform particles.

        Each round simulates a batch of ``n`` particles; after ``max_rounds`` rounds any shortfall
        is filled by resampling the accepted ones. Returns the acceptance rate. Raises
        ``BeliefError`` (belief unchanged) when no simulated observation matched.
        """
        target = self.n if n is None else n
        if target < 1:
            raise BeliefError(f"update_by_rejection needs n >= 1, got {target}")
        wanted = np.asarray(observation)
        kept: list[np.ndarray] = []
        n_kept = n_tried = 0
        for _ in range(max_rounds):
            idx = self.sample_indices(rng, target)
            next_states, observations = simulate(self._states[idx], rng)
            obs = np.asarray(observations)
            match = obs == wanted
            if match.ndim > 1:
                match = match.reshape(len(match), -1).all(axis=1)
            kept.append(np.asarray(next_states)[match])
            n_kept += int(match.sum())
            n_tried += target
            if n_kept >= target:
                break
        if n_kept == 0:
            raise BeliefError(f"rejection update: none of {n_tried} simulated observations matched")
        states = np.concatenate(kept)
        if n_kept < target:
            logger.debug("rejection update: %d of %d particles, filling by resampling", n_kept, target)
            states = np.concatenate([states, states[rng.integers(0, n_kept, target - n_kept)]])
        self._states = states[:target]
        self._set_weights(np.ones(target))
        return n_kept / n_tried

    def resample(self, rng: np.random.Generator, n: int | None = None) -> None:
        """Systematic resampling to ``n`` (default N) equally weighted particles."""
        size = self.n if n is None else n
        if size < 1:
            raise BeliefError(f"resample needs n >= 1, got {size}")
        positions = (rng.random() + np.arange(size)) / size
        cum = cumulative(self._weights)
        self._states = self._states[np.searchsorted(cum, positions, side="right")]
        self._set_weights(np.ones(size))

    def resample_if_degenerate(self, rng: np.random.Generator, threshold: float = 0.5) -> bool:
        """Resample when ESS < ``threshold * N``; returns whether it did."""
        if self.ess() >= threshold * self.n:
            return False
        self.resample(rng)
        return True

    def reinvigorate(self, proposal: Proposal, rng: np.random.Generator, fraction: float = 0.1) -> int:
        """Replace the lowest-weight ``ceil(fraction * N)`` particles by fresh ``proposal`` draws.

        New particles get the average weight 1/N before renormalising, so they start as plausible
        as a typical particle. Ties in weight are broken at random. Returns how many were replaced.
        """
        if not 0.0 < fraction <= 1.0:
            raise BeliefError(f"reinvigorate fraction must be in (0, 1], got {fraction}")
        m = int(np.ceil(fraction * self.n))
        fresh = np.asarray(proposal(rng, m))
        if fresh.shape[1:] != self._states.shape[1:] or len(fresh) != m:
            raise BeliefError(
                f"proposal returned shape {fresh.shape}, expected ({m}, *{self._states.shape[1:]})"
            )
        shuffled = rng.permutation(self.n)
        replace = shuffled[np.argsort(self._weights[shuffled], kind="stable")[:m]]
        states = self._states.copy()
        states[replace] = fresh
        weights = self._weights.copy()
        weights[replace] = 1.0 / self.n
        self._states = states
        self._set_weights(weights)
        return m

    def __repr__(self) -> str:
        shape = self._states.shape[1:]
        return f"ParticleBelief(n={self.n}, ess={self.ess():.1f}, state_shape={shape})"
