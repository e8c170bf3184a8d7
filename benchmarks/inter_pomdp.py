"""Inter-POMDP's quality and speed targets, printed as one JSON object a line.

- every house in ../shared/procthor/houses/ and the default house, 3 targets, seeds 0-4: success rate
  and mean navigation steps against the Oracle's (target: >= 95% success, <= 2x the Oracle's steps);
- a whole mission on train_1: wall time (target < 60 s) and median decision latency of each level;
- the ablations on train_1: steps, collisions and detections with each coupling switched off;
- how the two levels agree: the primitives the Navigates took against the cost the high level
  planned them with, and how many distinct locations the robot drove to per target.

``--option KEY=VALUE`` (repeatable) sets an Inter-POMDP option for every run, the value read as JSON
(``floor_tile=null``, ``find_reward=200``); ``high.KEY`` / ``low.KEY`` set a planner option of a level
(``high.num_sims=1000``, ``high.max_depth=4``).

    python benchmarks/inter_pomdp.py [--seeds 5] [--houses PATH...] [--no-ablations] [--option K=V]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from dataclasses import replace
from pathlib import Path

from interpomdp.agents.inter_pomdp.agent import InterPOMDPOptions
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.world.houses import load_grid

SHARED = Path(__file__).resolve().parents[2] / "shared" / "procthor" / "houses"
ABLATIONS = {
    "full": {},
    "no-q-init": {"use_q_init": False},
    "no-informed-rollout": {"use_informed_rollout": False},
    "histogram-obstacles": {"use_particles": False},
    "no-low-level-pomcp": {"low_level_pomcp": False},
    "no-low-level-q-init": {"low_q_init": False},
}


def emit(record: dict) -> None:
    print(json.dumps(record), flush=True)


def parse_options(items: list[str]) -> dict:
    """``KEY=JSON`` pairs as Inter-POMDP options; ``high.KEY`` / ``low.KEY`` go to that level's planner."""
    options: dict = {}
    levels: dict[str, dict] = {"high": {}, "low": {}}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--option {item!r}: expected KEY=VALUE")
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        level, dot, name = key.partition(".")
        if dot:
            if level not in levels:
                raise SystemExit(f"--option {item!r}: a planner option is high.KEY or low.KEY")
            levels[level][name] = parsed
        else:
            options[key] = parsed
    defaults = InterPOMDPOptions()
    for level, values in levels.items():
        if values:
            options[level] = replace(getattr(defaults, level), **values)
    return options


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--houses", nargs="*", default=None)
    ap.add_argument("--no-ablations", action="store_true")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    options = parse_options(args.option)
    config = RunConfig(agent_options=options)
    houses = args.houses if args.houses is not None else [None, *sorted(SHARED.glob("*.json"))]

    results = []
    navigations = []  # (planned cost, primitives, first visit of its location in the episode)
    targets = 0
    for house in houses:
        grid = load_grid(house)
        for seed in range(args.seeds):
            ours = run_episode(grid, "inter-pomdp", seed, config)
            oracle = run_episode(grid, "oracle", seed, episode=ours.simulator.episode)
            r, o = ours.result, oracle.result
            rec = {"house": grid.name, "seed": seed, "success": r["success"],
                   "end_reason": r["end_reason"], "nav_steps": r["total"]["nav_steps"],
                   "oracle_nav_steps": o["total"]["nav_steps"],
                   "collisions": r["total"]["collisions"], "detections": r["total"]["detections"],
                   "wall_time_s": r["wall_time_s"], "median_latency_s": r["median_latency_s"]}
            results.append(rec)
            emit(rec)
            targets += len(r["targets"])
            visited: set[int] = set()
            for loc, planned, moves in ours.agent.navigations:
                navigations.append((planned, moves, loc not in visited))
                visited.add(loc)
    steps = [r["nav_steps"] for r in results]
    oracle_steps = [r["oracle_nav_steps"] for r in results]
    train1 = [r for r in results if r["house"] == "procthor10k_train_1"]
    first = [moves for _, moves, is_first in navigations if is_first]
    emit({"summary": "inter-pomdp vs oracle", "options": args.option, "episodes": len(results),
          "success_rate": sum(r["success"] for r in results) / len(results),
          "mean_nav_steps": statistics.fmean(steps),
          "mean_collisions": statistics.fmean(r["collisions"] for r in results),
          "mean_detections": statistics.fmean(r["detections"] for r in results),
          "oracle_mean_nav_steps": statistics.fmean(oracle_steps),
          "ratio_to_oracle": statistics.fmean(steps) / max(statistics.fmean(oracle_steps), 1e-9),
          "train_1_max_wall_s": max((r["wall_time_s"] for r in train1), default=None),
          "train_1_median_high_latency_s": statistics.median(
              r["median_latency_s"].get("high", 0) for r in train1) if train1 else None,
          "train_1_median_low_latency_s": statistics.median(
              r["median_latency_s"].get("low", 0) for r in train1) if train1 else None,
          "navigation_steps_per_planned_cost": sum(m for _, m, _ in navigations) / max(
              sum(p for p, _, _ in navigations), 1e-9),
          "locations_driven_to_per_target": len(first) / max(targets, 1),
          "mean_steps_to_a_new_location": statistics.fmean(first) if first else None})

    if not args.no_ablations and (SHARED / "procthor10k_train_1.json").exists():
        grid = load_grid(SHARED / "procthor10k_train_1.json")
        for name, ablation in ABLATIONS.items():
            runs = [run_episode(grid, "inter-pomdp", s,
                                RunConfig(agent_options={**options, **ablation})).result
                    for s in range(args.seeds)]
            emit({"ablation": name, "house": grid.name, "seeds": args.seeds,
                  "success_rate": sum(r["success"] for r in runs) / len(runs),
                  **{f"mean_{k}": statistics.fmean(r["total"][k] for r in runs)
                     for k in ("nav_steps", "collisions", "detections")}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
