"""Inter-POMDP's two beliefs: per-target histograms over search locations (primary b and refined b'),
and the particle belief over unknown floor obstacles."""

from __future__ import annotations

import numba
import numpy as np
from scipy import ndimage

from interpomdp.belief.particle import ParticleBelief
from interpomdp.maps.occupancy import OccupancyMap


class TargetBeliefs:
    """Primary beliefs b (Bayes from Sense results) and the relation prior that refines them into b'.

    ``prior[i, l]``: affinity of target ``i`` for location ``l`` (C_of times room affinity, times the
    memory map's preference); ``c_oo[i, j]``: affinity of target ``i`` for landmark type ``j``.
    """

    def __init__(self, prior: np.ndarray, landmark_types: tuple[str, ...], c_oo: np.ndarray,
                 landmark_gain: float = 4.0, p_detect: float = 0.95):
        self.prior = np.maximum(prior, 1e-6)
        self.b = np.ones_like(self.prior) / self.prior.shape[1]
        self.landmark_index = {t: j for j, t in enumerate(landmark_types)}
        self.c_oo = c_oo
        self.gain = landmark_gain
        self.p_detect = p_detect
        self.boost = np.ones_like(self.prior)

    def sense_update(self, seen_share: np.ndarray) -> None:
        """Not detected where seen: each location keeps the mass of the part of it not yet seen."""
        self.b *= 1.0 - self.p_detect * seen_share[None, :]
        self.b /= np.maximum(self.b.sum(1, keepdims=True), 1e-300)

    def penalise(self, location: int, factor: float = 0.2) -> None:
        """A visit that could not look at the location: trust it less until the map says otherwise."""
        self.b[:, location] *= factor
        self.b /= np.maximum(self.b.sum(1, keepdims=True), 1e-300)

    def add_landmark(self, landmark_type: str, location: int) -> None:
        j = self.landmark_index.get(landmark_type)
        if j is not None:
            self.boost[:, location] += self.gain * self.c_oo[:, j]

    def refined(self) -> np.ndarray:
        """b' (targets x locations): b conditioned on the relations and the landmarks found."""
        r = self.b * self.prior * self.boost
        return r / np.maximum(r.sum(1, keepdims=True), 1e-300)

    def reset_seen(self, unseen_share: np.ndarray) -> None:
        """After a location has been fully seen in vain, a later look may still find what was missed."""
        self.b = np.maximum(self.b, 0.02 / self.b.shape[1] * (1 + unseen_share[None, :]))
        self.b /= self.b.sum(1, keepdims=True)


PRIOR_PARTICLES = 16.0


def grown_2x2(seeds: np.ndarray) -> np.ndarray:
    """Each seed of ``seeds`` (..., rows, cols) grown to the 2 x 2 cells up and left of it (within
    the grid): ``ndimage.binary_dilation(seeds, np.ones((1, 2, 2)))``, by shifts."""
    out = seeds.copy()
    out[..., :-1, :] |= seeds[..., 1:, :]
    out[..., :, :-1] |= out[..., :, 1:].copy()
    return out


class ObstacleBelief:
    """Particles over the floor obstacles in cells not yet seen, from a clutter prior.

    A particle is one obstacle layout (a bool map). Clutter comes in blobs (a chair, a box) so nearby
    unknown cells are correlated; a particle contradicted by what was seen loses its weight, particles
    are resampled when the effective sample size drops, and a share is reinvigorated from the prior.
    With ``particles=False`` the belief is the per-cell histogram (the independent prior), the
    ablation of the paper's particle representation. ``density`` is the prior share of a cell holding
    clutter: one number for every cell, or a map (the clutter model's
    :func:`~interpomdp.world.episode.clutter_prior`: beside furniture and walls, never at doors).
    """

    def __init__(self, occupancy: OccupancyMap, rng: np.random.Generator, n: int = 48,
                 density: float | np.ndarray = 0.03, particles: bool = True):
        self.occupancy = occupancy
        self.n = n
        self.density = density
        self.use_particles = particles
        self.rng = rng
        self.version = 0  # bumps with every update, so cost fields know when to refresh
        self.belief = ParticleBelief(self._sample(n))

    def _sample(self, m: int) -> np.ndarray:
        occ = self.occupancy
        unknown = occ.unknown
        # blob seeds; half of them grow to 2 x 2 cells, so a seed covers 2.5 cells on average
        seeds = (self.rng.random((m, *unknown.shape)) < self.density / 2.5) & unknown
        grow = seeds & (self.rng.random(seeds.shape) < 0.5)
        blobs = seeds | grown_2x2(grow)
        return (blobs & unknown) | occ.obstacle

    def update(self) -> None:
        """Condition on every cell seen or bumped so far."""
        self.version += 1
        occ = self.occupancy
        known = occ.seen | occ.obstacle
        states = self.belief.states
        if self.use_particles:
            wrong = ((states != occ.obstacle) & known).sum(axis=(1, 2))
            weights = self.belief.weights * np.exp(-2.0 * wrong)
            fixed = (states & ~known) | occ.obstacle
            self.belief = ParticleBelief(fixed, weights)
            if self.belief.ess() < self.n / 2:
                self.belief.resample(self.rng)
                self._diversify()
            self.belief.reinvigorate(lambda rng, m: self._sample(m), self.rng, fraction=0.1)
        else:
            self.belief = ParticleBelief(self._sample(self.n))

    def _diversify(self) -> None:
        """Redraw every particle away from the obstacles found so far.

        Under the blob prior only the unseen cells next to a discovered obstacle learn anything from
        what was seen; elsewhere the posterior is the prior. Resampling copies a few layouts many
        times, so those cells are drawn afresh, which keeps the particles' spread honest there.
        """
        occ = self.occupancy
        informed = ndimage.binary_dilation(occ.obstacle, np.ones((3, 3), bool)) & occ.unknown
        fresh = self._sample(self.belief.n)
        states = np.where(informed[None], self.belief.states, fresh)
        self.belief = ParticleBelief(states, self.belief.weights)

    def probability(self) -> np.ndarray:
        """P(obstacle) per cell.

        From particles, their weighted mean shrunk towards the prior by ``PRIOR_PARTICLES``
        pseudo-particles: a few dozen layouts leave most unseen cells empty in every one of them by
        chance, which would make those cells look certainly free to the cost field.
        """
        occ = self.occupancy
        unknown = occ.unknown
        prior = np.where(unknown, self.density, 0.0)
        if not self.use_particles:
            return np.where(occ.obstacle, 1.0, prior)
        return _shrunk_mean(self.belief.weights, self.belief.states, prior, unknown, occ.obstacle,
                            PRIOR_PARTICLES)

    def sample(self, rng: np.random.Generator) -> int:
        return self.belief.sample_index(rng)

    def layout(self, k: int) -> np.ndarray:
        return self.belief.states[k]


@numba.njit(cache=True)
def _shrunk_mean(weights, layouts, prior, unknown, obstacle, a):
    """Per cell: 1 on an obstacle found; on an unknown cell the weighted share of the ``layouts``
    holding an obstacle there, shrunk towards ``prior`` by ``a`` pseudo-particles; else 0. The weights
    are summed in particle order, one cell at a time (no BLAS product: its threads would only compete
    with the other work on a busy machine)."""
    n = len(weights)
    out = np.zeros(prior.shape)
    for r in range(prior.shape[0]):
        for c in range(prior.shape[1]):
            if obstacle[r, c]:
                out[r, c] = 1.0
            elif unknown[r, c]:
                mean = 0.0
                for i in range(n):
                    if layouts[i, r, c]:
                        mean += weights[i]
                out[r, c] = (n * mean + a * prior[r, c]) / (n + a)
    return out
