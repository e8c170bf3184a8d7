"""A Python model written the way docs/engine.md teaches: tuple states, a particle belief over the
unknown part, a decision loop with tree reuse. The planner must find the object and Declare."""

from __future__ import annotations

import numpy as np

from interpomdp.belief import ParticleBelief
from interpomdp.planning import POMCP, POUCT, PlannerOptions

LEFT, RIGHT, SENSE, DECLARE = 0, 1, 2, 3
NOTHING, SEEN = 0, 1


class Corridor:
    """A robot on cells 0..n-1 searches one object. State: (robot, object, found)."""

    def __init__(self, n: int) -> None:
        self.n = n

    def legal_actions(self, state: tuple[int, int, bool]) -> tuple[int, ...]:
        return (LEFT, RIGHT, SENSE, DECLARE)

    def step(self, state, action, rng):
        robot, obj, found = state
        if action == DECLARE:
            return state, NOTHING, (100.0 if found else -100.0), True
        if action == SENSE:
            seen = abs(robot - obj) <= 1
            return (robot, obj, found or seen), (SEEN if seen else NOTHING), -1.0, False
        robot = min(self.n - 1, max(0, robot + (1 if action == RIGHT else -1)))
        return (robot, obj, found), NOTHING, -1.0, False


class CorridorBelief:
    """Known robot cell and found flag, particles over the object cell: a root sampler."""

    def __init__(self, robot: int, found: bool, objects: ParticleBelief) -> None:
        self.robot, self.found, self.objects = robot, found, objects

    def sample(self, rng: np.random.Generator) -> tuple[int, int, bool]:
        return (self.robot, self.objects.sample(rng), self.found)


def run_episode(planner, n: int, true_object: int, rng: np.random.Generator) -> tuple[float, int]:
    model = Corridor(n)
    belief = CorridorBelief(0, False, ParticleBelief(np.arange(n)))
    state = (0, true_object, False)
    total = 0.0
    for steps in range(1, 3 * n):
        action = planner.plan(belief, rng)
        state, obs, reward, done = model.step(state, action, rng)
        total += reward
        if done:
            return total, steps
        if action == SENSE:
            near = np.abs(belief.objects.states - state[0]) <= 1
            belief.objects.update_by_likelihood(near if obs == SEEN else ~near)
        belief = CorridorBelief(state[0], state[2], belief.objects)
        planner.update(action, obs)
    return total, 3 * n


def test_pouct_on_a_python_model_finds_the_object_then_declares() -> None:
    options = PlannerOptions(num_sims=3000, max_depth=15, discount=0.95, exploration=50)
    for true_object in (2, 6):
        planner = POUCT(Corridor(8), options)
        total, steps = run_episode(planner, 8, true_object, np.random.default_rng(true_object))
        assert total > 80.0, (true_object, total, steps)


def test_pomcp_root_particles_are_consistent_with_what_was_sensed() -> None:
    options = PlannerOptions(num_sims=4000, max_depth=10, discount=0.95, exploration=50)
    planner = POMCP(Corridor(8), options)
    likely_next_to_robot = [0.3, 0.4, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    belief = CorridorBelief(0, False, ParticleBelief(np.arange(8), likely_next_to_robot))
    assert planner.plan(belief, np.random.default_rng(0)) == SENSE
    assert planner.update(SENSE, NOTHING)
    particles = planner.root_particles()
    assert len(particles) > 100
    assert all(robot == 0 and obj >= 2 and not found for robot, obj, found in particles)
