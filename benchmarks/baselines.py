"""Speed of the baselines: one episode per method on a house, wall and planning time per decision.

    python benchmarks/baselines.py [HOUSE_JSON] [--seeds 0 1] [--methods oracle,greedy,...]

Prints one line per (method, seed) and the mean per method. Run on a quiet machine: the figures are
wall-clock.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from interpomdp.eval.runner import run_episode
from interpomdp.world.houses import load_grid

HOUSE = Path(__file__).resolve().parents[1].parent / "shared/procthor/houses/procthor10k_train_1.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("house", nargs="?", default=str(HOUSE))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--methods", default="oracle,greedy,random,csg-tl,cos-pomdp")
    args = parser.parse_args()
    grid = load_grid(args.house)
    print(f"house {grid.name} {grid.shape}, {len(grid.house.rooms)} rooms")
    for method in args.methods.split(","):
        rows = []
        for seed in args.seeds:
            t0 = time.perf_counter()
            r = run_episode(grid, method, seed).result
            wall = time.perf_counter() - t0
            per = 1000 * r["planning_time_s"] / max(r["decisions"], 1)
            rows.append((wall, per, r["total"]["nav_steps"]))
            print(f"{method:10s} seed {seed}: wall {wall:6.2f} s, {r['decisions']:4d} decisions, "
                  f"{per:7.1f} ms/decision, {r['total']['nav_steps']:5d} steps, "
                  f"success {r['success']}")
        wall, per, steps = np.mean(rows, axis=0)
        print(f"{method:10s} mean  : wall {wall:6.2f} s, {per:7.1f} ms/decision, {steps:.0f} steps")


if __name__ == "__main__":
    main()
