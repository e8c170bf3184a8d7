"""Inter-POMDP's quality and speed targets (issue 5), printed as one JSON object a line.

- every house in ../shared/procthor/houses/ and the default house, 3 targets, seeds 0-4: success rate
  and mean navigation steps against the Oracle's (target: >= 95% success, <= 2x the Oracle's steps);
- a whole mission on train_1: wall time (target < 60 s) and median decision latency of each level;
- the ablations on train_1: steps, collisions and detections with each coupling switched off.

    python benchmarks/inter_pomdp.py [--seeds 5] [--houses PATH...] [--no-ablations]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from interpomdp.eval.runner import RunConfig, load_grid, run_episode

SHARED = Path(__file__).resolve().parents[2] / "shared" / "procthor" / "houses"
ABLATIONS = {
    "full": {},
    "no-q-init": {"use_q_init": False},
    "no-informed-rollout": {"use_informed_rollout": False},
    "histogram-obstacles": {"use_particles": False},
    "no-low-level-pomcp": {"low_level_pomcp": False},
}


def emit(record: dict) -> None:
    print(json.dumps(record), flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--houses", nargs="*", default=None)
    ap.add_argument("--no-ablations", action="store_true")
    args = ap.parse_args()
    houses = args.houses if args.houses is not None else [None, *sorted(SHARED.glob("*.json"))]

    results = []
    for house in houses:
        grid = load_grid(house)
        for seed in range(args.seeds):
            ours = run_episode(grid, "inter-pomdp", seed)
            oracle = run_episode(grid, "oracle", seed, episode=ours.simulator.episode)
            r, o = ours.result, oracle.result
            rec = {"house": grid.name, "seed": seed, "success": r["success"],
                   "end_reason": r["end_reason"], "nav_steps": r["total"]["nav_steps"],
                   "oracle_nav_steps": o["total"]["nav_steps"],
                   "collisions": r["total"]["collisions"], "detections": r["total"]["detections"],
                   "wall_time_s": r["wall_time_s"], "median_latency_s": r["median_latency_s"]}
            results.append(rec)
            emit(rec)
    steps = [r["nav_steps"] for r in results]
    oracle_steps = [r["oracle_nav_steps"] for r in results]
    train1 = [r for r in results if r["house"] == "procthor10k_train_1"]
    emit({"summary": "inter-pomdp vs oracle", "episodes": len(results),
          "success_rate": sum(r["success"] for r in results) / len(results),
          "mean_nav_steps": statistics.fmean(steps),
          "oracle_mean_nav_steps": statistics.fmean(oracle_steps),
          "ratio_to_oracle": statistics.fmean(steps) / max(statistics.fmean(oracle_steps), 1e-9),
          "train_1_max_wall_s": max((r["wall_time_s"] for r in train1), default=None),
          "train_1_median_high_latency_s": statistics.median(
              r["median_latency_s"].get("high", 0) for r in train1) if train1 else None,
          "train_1_median_low_latency_s": statistics.median(
              r["median_latency_s"].get("low", 0) for r in train1) if train1 else None})

    if not args.no_ablations and (SHARED / "procthor10k_train_1.json").exists():
        grid = load_grid(SHARED / "procthor10k_train_1.json")
        for name, options in ABLATIONS.items():
            runs = [run_episode(grid, "inter-pomdp", s, RunConfig(agent_options=options)).result
                    for s in range(args.seeds)]
            emit({"ablation": name, "house": grid.name, "seeds": args.seeds,
                  "success_rate": sum(r["success"] for r in runs) / len(runs),
                  **{f"mean_{k}": statistics.fmean(r["total"][k] for r in runs)
                     for k in ("nav_steps", "collisions", "detections")}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
