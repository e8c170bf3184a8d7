"""Histogram belief (exact Bayes) and weighted particle belief (likelihood, rejection, ESS, ...)."""

from __future__ import annotations

import numpy as np
import pytest

from interpomdp.belief import HistogramBelief, ParticleBelief
from interpomdp.belief.sampling import cumulative
from interpomdp.errors import BeliefError
from interpomdp.planning.problems import HEAR_LEFT, LISTEN, TIGER_LEFT, tiger

# -- histogram ----


def test_histogram_update_is_exact_bayes_and_returns_the_evidence() -> None:
    belief = HistogramBelief([2.0, 1.0, 1.0])  # normalised to [0.5, 0.25, 0.25]
    evidence = belief.update([0.1, 0.6, 0.0])
    assert evidence == pytest.approx(0.5 * 0.1 + 0.25 * 0.6)
    np.testing.assert_allclose(belief.probs, [0.05 / 0.2, 0.15 / 0.2, 0.0])
    assert belief.argmax() == 1


def test_histogram_impossible_observation_raises_and_leaves_belief_unchanged() -> None:
    belief = HistogramBelief([0.0, 1.0])
    with pytest.raises(BeliefError, match="probability 0"):
        belief.update([1.0, 0.0])
    np.testing.assert_allclose(belief.probs, [0.0, 1.0])


def test_histogram_rejects_invalid_input() -> None:
    with pytest.raises(BeliefError, match="sum to 0"):
        HistogramBelief([0.0, 0.0])
    with pytest.raises(BeliefError, match=">= 0"):
        HistogramBelief([0.5, -0.1])
    with pytest.raises(BeliefError, match="entries"):
        HistogramBelief([0.5, 0.5]).update([1.0, 1.0, 1.0])


def test_histogram_predict_applies_the_transition_matrix() -> None:
    belief = HistogramBelief([1.0, 0.0])
    belief.predict([[0.8, 0.2], [0.0, 1.0]])
    np.testing.assert_allclose(belief.probs, [0.8, 0.2])


def test_histogram_samples_follow_the_probabilities_and_repeat_with_the_seed() -> None:
    belief = HistogramBelief([0.1, 0.0, 0.9])
    draws = np.array([belief.sample(np.random.default_rng(5)) for _ in range(3)])
    assert len(set(draws)) == 1
    rng = np.random.default_rng(0)
    many = np.array([belief.sample(rng) for _ in range(20_000)])
    assert not np.any(many == 1)
    assert np.mean(many == 2) == pytest.approx(0.9, abs=0.01)
    assert np.mean(belief.sample_many(rng, 20_000) == 0) == pytest.approx(0.1, abs=0.01)


def test_histogram_entropy_of_uniform_is_log_n() -> None:
    assert HistogramBelief.uniform(8).entropy() == pytest.approx(np.log(8))


def test_tabular_belief_update_matches_hand_computed_tiger_posterior() -> None:
    model = tiger(0.15)
    posterior = model.belief_update(HistogramBelief([0.5, 0.5]), LISTEN, HEAR_LEFT)
    np.testing.assert_allclose(posterior.probs, [0.85, 0.15])
    twice = model.belief_update(posterior, LISTEN, HEAR_LEFT)
    expected = 0.85**2 / (0.85**2 + 0.15**2)
    assert twice.probs[TIGER_LEFT] == pytest.approx(expected)


# -- particles ----


def test_particle_reweight_by_likelihood_matches_bayes() -> None:
    belief = ParticleBelief(np.array([0, 0, 1, 1]))
    evidence = belief.update_by_likelihood(lambda states: np.where(states == 0, 0.85, 0.15))
    assert evidence == pytest.approx(0.5)
    np.testing.assert_allclose(belief.weights, [0.425, 0.425, 0.075, 0.075])
    assert belief.mean() == pytest.approx(0.15)


def test_particle_all_zero_likelihood_raises_and_keeps_the_belief() -> None:
    belief = ParticleBelief(np.array([0, 1]))
    with pytest.raises(BeliefError, match="likelihood 0"):
        belief.update_by_likelihood(np.zeros(2))
    np.testing.assert_allclose(belief.weights, [0.5, 0.5])


def test_effective_sample_size_spans_one_to_n() -> None:
    assert ParticleBelief(np.arange(10)).ess() == pytest.approx(10.0)
    degenerate = ParticleBelief(np.arange(10), weights=[1.0] + [0.0] * 9)
    assert degenerate.ess() == pytest.approx(1.0)
    half = ParticleBelief(np.arange(4), weights=[1, 1, 0, 0])
    assert half.ess() == pytest.approx(2.0)


def test_systematic_resampling_keeps_proportions_and_resets_weights() -> None:
    belief = ParticleBelief(np.array([0, 1]), weights=[0.75, 0.25])
    belief.resample(np.random.default_rng(0), n=1000)
    assert belief.n == 1000
    assert np.all(belief.weights == pytest.approx(1e-3))
    assert np.mean(belief.states == 0) == pytest.approx(0.75, abs=0.002)


def test_resample_if_degenerate_only_acts_below_the_threshold() -> None:
    rng = np.random.default_rng(0)
    healthy = ParticleBelief(np.arange(10))
    assert healthy.resample_if_degenerate(rng) is False
    weights = np.full(10, 1e-3)
    weights[3] = 1.0
    poor = ParticleBelief(np.arange(10), weights=weights)
    assert poor.resample_if_degenerate(rng) is True
    assert poor.ess() == pytest.approx(10.0)


def test_reinvigoration_replaces_the_lowest_weight_particles() -> None:
    states = np.zeros((5, 3), dtype=bool)  # e.g. five obstacle maps over three cells
    belief = ParticleBelief(states, weights=[0.4, 0.3, 0.2, 0.05, 0.05])
    replaced = belief.reinvigorate(
        lambda rng, m: np.ones((m, 3), dtype=bool), np.random.default_rng(0), fraction=0.4
    )
    assert replaced == 2
    np.testing.assert_array_equal(belief.states[:, 0], [False, False, False, True, True])
    assert belief.weights[3] == pytest.approx(belief.weights[4])
    assert belief.weights.sum() == pytest.approx(1.0)


def test_reinvigoration_rejects_a_proposal_of_the_wrong_shape() -> None:
    belief = ParticleBelief(np.zeros((4, 3)))
    with pytest.raises(BeliefError, match="proposal returned shape"):
        belief.reinvigorate(lambda rng, m: np.zeros((m, 2)), np.random.default_rng(0))


def _tiger_listen(states: np.ndarray, rng: np.random.Generator):
    """Vectorised Tiger listen: the state stays, the observation is right with prob 0.85."""
    correct = rng.random(len(states)) < 0.85
    return states, np.where(correct, states, 1 - states)


def test_rejection_update_reaches_the_bayes_posterior() -> None:
    belief = ParticleBelief(np.array([0, 1] * 2000))
    rate = belief.update_by_rejection(_tiger_listen, HEAR_LEFT, np.random.default_rng(0))
    assert rate == pytest.approx(0.5, abs=0.05)
    assert belief.n == 4000
    assert np.mean(belief.states == TIGER_LEFT) == pytest.approx(0.85, abs=0.02)


def test_rejection_update_with_vector_observations_and_no_match_raises() -> None:
    maps = np.zeros((50, 4), dtype=bool)

    def scan(states, rng):
        return states, states[:, :2]  # observe the first two cells exactly

    belief = ParticleBelief(maps)
    with pytest.raises(BeliefError, match="none of"):
        belief.update_by_rejection(scan, np.array([True, False]), np.random.default_rng(0))
    assert belief.n == 50
    belief.update_by_rejection(scan, np.array([False, False]), np.random.default_rng(0))
    assert belief.n == 50


def test_particle_updates_repeat_with_the_seed() -> None:
    results = []
    for _ in range(2):
        belief = ParticleBelief(np.array([0, 1] * 100))
        belief.update_by_rejection(_tiger_listen, HEAR_LEFT, np.random.default_rng(9))
        belief.reinvigorate(lambda rng, m: rng.integers(0, 2, m), np.random.default_rng(9))
        results.append(belief.states.copy())
    np.testing.assert_array_equal(results[0], results[1])


def test_particle_belief_serves_as_a_root_sampler() -> None:
    belief = ParticleBelief(np.array([4, 4, 7]), weights=[0.0, 0.0, 1.0])
    assert belief.sample(np.random.default_rng(0)) == 7
    assert isinstance(belief.sample(np.random.default_rng(0)), int)


def test_single_particle_draws_follow_the_weights() -> None:
    belief = ParticleBelief(np.array([10, 20]), weights=[0.2, 0.8])
    rng = np.random.default_rng(0)
    draws = np.array([belief.sample_index(rng) for _ in range(20_000)])
    assert np.mean(draws == 1) == pytest.approx(0.8, abs=0.01)
    belief.update_by_likelihood([1.0, 0.0])  # new weights invalidate the cached cumulative sums
    assert {belief.sample(rng) for _ in range(100)} == {10}


def test_sampling_tables_are_numpys_cumulative_sums_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    for shape in ((1,), (7,), (3, 9), (2, 4, 5), (8000,)):
        w = rng.random(shape) * (rng.random(shape) < 0.6) + np.eye(1, shape[-1])[0] * 1e-3
        want = np.cumsum(w, axis=-1)
        want /= want[..., -1:]
        last = shape[-1] - 1 - np.argmax(w[..., ::-1] > 0, axis=-1)
        want[np.arange(shape[-1]) >= last[..., None]] = 1.0
        assert np.array_equal(cumulative(w), want), shape
        assert np.array_equal(cumulative(w[..., ::-1]), cumulative(w[..., ::-1].copy()))


def test_sampling_tables_never_select_a_zero_probability_outcome() -> None:
    # Ten 0.1s sum to 0.9999999999999999; the trailing 0 must stay unreachable all the same.
    cum = cumulative(np.array([0.1] * 10 + [0.0]))
    assert cum[-2] == cum[-1] == 1.0
    u = np.nextafter(1.0, 0.0)  # the largest draw rng.random() can return
    assert np.searchsorted(cum, u, side="right") == 9
    rows = cumulative(np.array([[0.0, 2.0, 0.0, 2.0], [1.0, 0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(rows, [[0.0, 0.5, 0.5, 1.0], [1.0, 1.0, 1.0, 1.0]])
