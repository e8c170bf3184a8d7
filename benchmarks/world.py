"""The world's speed targets, printed as one JSON object a line.

- loading train_1 and rasterising it onto the 0.25 m grid (target < 1 s): the first load in a fresh
  process (``cold_s``, which includes reading the asset database) and the median of later loads;
- one Sense at the default settings (90 degree fan, 2 m depth; target < 1 ms): the median over many
  Senses at many reachable poses, the whole ``Simulator.sense`` and the ray-cast fan alone.

    python benchmarks/world.py [--house PATH] [--poses 500] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from interpomdp.robot import Pose
from interpomdp.sim.simulator import SimConfig, Simulator
from interpomdp.world.episode import episode_for
from interpomdp.world.grid import HouseGrid
from interpomdp.world.procthor import load_house

TRAIN_1 = Path(__file__).resolve().parents[1].parent / "shared/procthor/houses/procthor10k_train_1.json"


def load_and_rasterise(path: Path) -> tuple[float, HouseGrid]:
    t0 = time.perf_counter()
    grid = HouseGrid.from_house(load_house(path))
    return time.perf_counter() - t0, grid


def bench_load(path: Path, repeats: int) -> tuple[dict, HouseGrid]:
    cold, grid = load_and_rasterise(path)
    warm = [load_and_rasterise(path)[0] for _ in range(repeats)]
    return {"benchmark": "load_rasterise", "house": grid.name, "grid": list(grid.shape),
            "cell_m": grid.geometry.cell, "cold_s": round(cold, 4),
            "warm_median_s": round(float(np.median(warm)), 4), "repeats": repeats,
            "target_s": 1.0}, grid


def bench_sense(grid: HouseGrid, poses: int, rng: np.random.Generator) -> dict:
    episode = episode_for(grid, 0)
    config = SimConfig(step_limit=10**9)
    sim = Simulator(episode, config, np.random.default_rng(0))
    cells = np.argwhere(episode.passable)
    picks = cells[rng.integers(len(cells), size=poses)]
    headings = rng.integers(8, size=poses)
    full, fan = [], []
    for (r, c), h in zip(picks, headings, strict=True):
        sim.pose = Pose(int(r), int(c), int(h))
        t0 = time.perf_counter_ns()
        sim.sense()
        t1 = time.perf_counter_ns()
        sim.fan.visible_cells(sim.codes, int(r), int(c), int(h))
        t2 = time.perf_counter_ns()
        full.append(t1 - t0)
        fan.append(t2 - t1)
    full_ms, fan_ms = np.array(full) / 1e6, np.array(fan) / 1e6
    return {"benchmark": "sense", "house": grid.name, "fov_deg": config.sensor.fov_deg,
            "depth_m": config.sensor.depth_m, "senses": poses,
            "median_ms": round(float(np.median(full_ms)), 4),
            "p90_ms": round(float(np.percentile(full_ms, 90)), 4),
            "fan_only_median_ms": round(float(np.median(fan_ms)), 4), "target_ms": 1.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--house", type=Path, default=TRAIN_1, help="a ProcTHOR house JSON")
    parser.add_argument("--poses", type=int, default=500, help="Senses to time, one pose each")
    parser.add_argument("--repeats", type=int, default=5, help="warm loads to time")
    args = parser.parse_args()
    load, grid = bench_load(args.house, args.repeats)
    print(json.dumps(load), flush=True)
    print(json.dumps(bench_sense(grid, args.poses, np.random.default_rng(0))), flush=True)


if __name__ == "__main__":
    main()
