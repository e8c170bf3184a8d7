"""The compiled high level is the Python one: the belief tree's exact route search value for value, the
obstacle belief's per-cell chances as the particles' weighted mean."""

from __future__ import annotations

import numpy as np
import pytest

from interpomdp.agents.inter_pomdp.high_level import BeliefModel, HighLevelCosts
from interpomdp.agents.inter_pomdp.high_level_compiled import route_values


def _model(rng: np.random.Generator, objective: str, fortran: bool) -> BeliefModel:
    k = int(rng.integers(1, 11))
    targets = int(rng.integers(1, 4))
    cost = rng.random((k + 1, k + 1)) * 40 + 1
    cost[rng.random(cost.shape) < 0.05] = 1e3  # no way there
    near = rng.random((k + 1, k)) < 0.3
    p_search = np.minimum(rng.random((k + 1, k)), 0.95) * near
    if fortran:  # as high_level_costs builds it: a transposed view's product
        p_search = np.asfortranarray(p_search)
    mass = rng.random((targets, k)) ** 3
    mass /= mass.sum(1, keepdims=True) * rng.uniform(1, 3)
    costs = HighLevelCosts(np.arange(k), cost, near, mass, p_sense=rng.uniform(0.05, 0.95, k),
                           p_search=p_search, leaf_cost=rng.uniform(20, 2000, targets))
    remaining = sorted(rng.choice(targets, int(rng.integers(1, targets + 1)), replace=False).tolist())
    return BeliefModel(costs, remaining, objective=objective)


@pytest.mark.parametrize("objective", ["time", "finds"])
def test_compiled_route_search_gives_the_python_values_bit_for_bit(objective):
    rng = np.random.default_rng(7)
    for case in range(60):
        model = _model(rng, objective, fortran=case % 2 == 0)
        depth, horizon = int(rng.integers(0, 4)), int(rng.integers(1, 9))
        discount = 1.0 if objective == "time" else 0.95
        want = model.route_values(depth, horizon, discount, compiled=False)
        got = route_values(model, depth, horizon, discount)
        assert list(got) == list(want)  # the same actions in the same order
        assert got == want  # the same floats
        assert model.route_values(depth, horizon, discount) == want  # the default runs compiled


def test_obstacle_chances_are_the_particles_weighted_mean_shrunk_to_the_prior():
    from types import SimpleNamespace

    from interpomdp.agents.inter_pomdp.beliefs import PRIOR_PARTICLES, ObstacleBelief
    from interpomdp.belief.particle import ParticleBelief

    rng = np.random.default_rng(5)
    for _ in range(20):
        shape = tuple(rng.integers(1, 12, size=2))
        obstacle = rng.random(shape) < 0.1
        seen = rng.random(shape) < 0.4
        unknown = ~obstacle & ~seen & (rng.random(shape) < 0.9)
        occ = SimpleNamespace(obstacle=obstacle, unknown=unknown)
        density = rng.random(shape) * 0.1 if rng.random() < 0.5 else 0.03
        belief = ObstacleBelief.__new__(ObstacleBelief)
        belief.occupancy, belief.density, belief.use_particles = occ, density, True
        n = int(rng.integers(1, 70))
        belief.belief = ParticleBelief(rng.random((n, *shape)) < 0.2, rng.random(n) + 0.01)
        prior = np.where(unknown, density, 0.0)
        mean = (n * belief.belief.mean() + PRIOR_PARTICLES * prior) / (n + PRIOR_PARTICLES)
        want = np.where(obstacle, 1.0, np.where(unknown, mean, 0.0))
        got = belief.probability()
        assert np.allclose(got, want, rtol=1e-14, atol=1e-15)
        assert np.array_equal(got == 1.0, want == 1.0) and np.array_equal(got == 0, want == 0)


def test_a_shortlist_past_the_compiled_search_s_bit_masks_runs_the_python_search():
    from interpomdp.agents.inter_pomdp.high_level_compiled import MAX_CANDIDATES

    rng = np.random.default_rng(11)
    k = MAX_CANDIDATES + 3
    big = HighLevelCosts(np.arange(k), rng.random((k + 1, k + 1)) * 40 + 1, rng.random((k + 1, k)) < 0.2,
                         rng.random((1, k)) / k, p_sense=np.full(k, 0.5), p_search=np.zeros((k + 1, k)),
                         leaf_cost=np.array([200.0]))
    model = BeliefModel(big, [0], objective="time")
    with pytest.raises(ValueError, match="at most 62 candidates"):
        route_values(model, 1, 3, 1.0)
    assert model.route_values(1, 3, 1.0) == model.route_values(1, 3, 1.0, compiled=False)
