"""Simulations per second of this project's POUCT against pomdp-py's, on the same problems.

Prints one JSON object per line:
  {"problem": ..., "ours_sims_per_s": ..., "pomdp_py_sims_per_s": ..., "ratio": ...,
   "ours_python_sims_per_s": ..., "depth": ..., "discount": ..., "exploration": ...}
``ours_sims_per_s`` is the numba-compiled ``TabularPOUCT``; ``ours_python_sims_per_s`` is the
generic ``POUCT`` (any Python model) on the same ``TabularPOMDP``. Each figure is total simulations
over total CPU time of the search (``time.process_time``, robust to other jobs on the machine) across
``--repeats`` decisions from a fresh tree (JIT compile warmed up first).

  python benchmarks/engine.py [--sims 10000] [--repeats 2] [--problems tiger-d10 tiger-d90 ...]
"""

from __future__ import annotations

import argparse
import json
import random
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pomdp_py
from pomdp_py.problems.rocksample import rocksample_problem as ps_rocksample
from pomdp_py.problems.tiger import tiger_problem as ps_tiger

from interpomdp.belief import HistogramBelief
from interpomdp.planning import POUCT, PlannerOptions, TabularPOUCT
from interpomdp.planning.problems import rocksample, tiger


@dataclass(frozen=True)
class Problem:
    name: str
    depth: int
    discount: float
    exploration: float


PROBLEMS = {
    "tiger-d10": Problem("tiger-d10", depth=10, discount=0.95, exploration=100.0),
    "tiger-d90": Problem("tiger-d90", depth=90, discount=0.95, exploration=100.0),
    "rocksample-7-8": Problem("rocksample-7-8", depth=20, discount=0.95, exploration=20.0),
}


def _rate(run_once: Callable[[], tuple[int, float]], repeats: int) -> float:
    sims = seconds = 0.0
    for _ in range(repeats):
        n, t = run_once()
        sims += n
        seconds += t
    return sims / seconds


def ours(problem: Problem, sims: int, repeats: int, compiled: bool) -> float:
    if problem.name.startswith("tiger"):
        model, belief = tiger(), HistogramBelief([0.5, 0.5])
    else:
        instance = rocksample()
        model, belief = instance.model, HistogramBelief(instance.initial_belief())
    options = PlannerOptions(
        num_sims=sims,
        max_depth=problem.depth,
        discount=problem.discount,
        exploration=problem.exploration,
    )
    rng = np.random.default_rng(0)
    planner_type = TabularPOUCT if compiled else POUCT
    if compiled:
        warm = TabularPOUCT(model, PlannerOptions(num_sims=10, max_depth=problem.depth))
        warm.plan(belief, rng)

    def run_once() -> tuple[int, float]:
        planner = planner_type(model, options)
        start = time.process_time()
        planner.plan(belief, rng)
        return planner.last_stats.simulations, time.process_time() - start

    return _rate(run_once, repeats)


def _pomdp_py_agent(problem: Problem) -> pomdp_py.Agent:
    if problem.name.startswith("tiger"):
        return ps_tiger.make_tiger(noise=0.15, init_state="tiger-left").agent
    instance = rocksample()
    rock_locs = {cell: i for i, cell in enumerate(instance.rocks)}
    particles = [
        ps_rocksample.State(
            instance.start,
            tuple("good" if bits >> i & 1 else "bad" for i in range(instance.k)),
            False,
        )
        for bits in range(1 << instance.k)
    ]
    init_state = particles[0]
    rs = ps_rocksample.RockSampleProblem(
        instance.n, instance.k, init_state, rock_locs, pomdp_py.Particles(particles)
    )
    return rs.agent


def theirs(problem: Problem, sims: int, repeats: int) -> float:
    random.seed(0)
    agent = _pomdp_py_agent(problem)

    def run_once() -> tuple[int, float]:
        agent.tree = None
        planner = pomdp_py.POUCT(
            max_depth=problem.depth,
            num_sims=sims,
            discount_factor=problem.discount,
            exploration_const=problem.exploration,
            num_visits_init=0,
            value_init=0,
            rollout_policy=agent.policy_model,
        )
        start = time.process_time()
        planner.plan(agent)
        return planner.last_num_sims, time.process_time() - start

    return _rate(run_once, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--sims", type=int, default=10000, help="simulations per decision (every planner)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--problems", nargs="+", choices=sorted(PROBLEMS), default=list(PROBLEMS))
    args = parser.parse_args()
    for name in args.problems:
        problem = PROBLEMS[name]
        compiled = ours(problem, args.sims, args.repeats, compiled=True)
        python = ours(problem, args.sims, args.repeats, compiled=False)
        reference = theirs(problem, args.sims, args.repeats)
        print(
            json.dumps(
                {
                    "problem": name,
                    "ours_sims_per_s": round(compiled, 1),
                    "pomdp_py_sims_per_s": round(reference, 1),
                    "ratio": round(compiled / reference, 2),
                    "ours_python_sims_per_s": round(python, 1),
                    "depth": problem.depth,
                    "discount": problem.discount,
                    "exploration": problem.exploration,
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
