"""Episode throughput of every method on a fixed set of episodes, in one process.

    python benchmarks/throughput.py [--houses PATH... | --generate N --rooms 20-30] [--trials 2]
        [--methods inter-pomdp,...]

The default set is every shared real house (``../shared/procthor/houses/``) x 2 trials (seeds 0 and
1) x every method of ``interpomdp.agents.AGENTS``, run one after another in this process, so that
what a process shares across episodes (per-house caches, a loaded checkpoint) counts as a bench
worker would see it. Prints one line per method (episodes, wall and CPU time, episodes per second of
each, the median episode's wall and CPU time, median high-level and low-level decision latency
over all its decisions) and a last line for all of them, with the process's peak resident memory;
``--json`` prints the same as one JSON object.
One warm-up episode (Greedy on the first house, seed 99) runs first and is not counted: it pays the
one-off imports and compilations. Wall times (and the latencies, timed on the wall clock) are only
comparable on a quiet machine, or measured interleaved with the build compared against; CPU time is
the steadier figure on a shared one.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path

from interpomdp.agents import AGENTS
from interpomdp.eval.bench import house_grid, house_refs, parse_rooms
from interpomdp.eval.runner import run_episode

SHARED = Path(__file__).resolve().parents[2] / "shared" / "procthor" / "houses"


def median_ms(values: list[float]) -> float | None:
    return round(1000 * statistics.median(values), 3) if values else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--houses", nargs="*", default=None, help="house JSON files or folders")
    ap.add_argument("--generate", type=int, help="N generated houses instead of --houses")
    ap.add_argument("--rooms", type=parse_rooms, help="the generated houses' room range, e.g. 20-30")
    ap.add_argument("--trials", type=int, default=2, help="seeds 0 .. TRIALS-1 (default 2)")
    ap.add_argument("--methods", default=",".join(AGENTS), help="default: every method")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    args = ap.parse_args(argv)
    methods = args.methods.split(",")
    unknown = [m for m in methods if m not in AGENTS]
    if unknown:
        ap.error(f"unknown method(s) {', '.join(unknown)}; choose from {', '.join(AGENTS)}")
    if args.generate:
        refs = house_refs(args.houses or (), generate=args.generate, rooms=args.rooms)
    else:
        refs = house_refs(args.houses if args.houses is not None else [SHARED])
    grids = [house_grid(ref) for ref in refs]
    run_episode(grids[0], "greedy", 99)  # warm-up: imports, compilations

    rows: dict[str, dict] = {}
    every: dict[str, list[float]] = {"high": [], "low": []}
    start, cpu_start = time.perf_counter(), time.process_time()
    for method in methods:
        latencies: dict[str, list[float]] = {"high": [], "low": []}
        missions: list[tuple[float, float]] = []  # (wall, cpu) per episode
        t0, c0 = time.perf_counter(), time.process_time()
        for grid in grids:
            for seed in range(args.trials):
                e0, ec0 = time.perf_counter(), time.process_time()
                outcome = run_episode(grid, method, seed)
                missions.append((time.perf_counter() - e0, time.process_time() - ec0))
                for level, values in outcome.agent.stats.latencies.items():
                    latencies.setdefault(level, []).extend(values)
                print(f"{method} {grid.name} seed {seed}: {time.perf_counter() - t0:.1f} s",
                      file=sys.stderr, flush=True)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        n = len(grids) * args.trials
        rows[method] = {"episodes": n, "wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                        "episodes_per_s": round(n / wall, 3),
                        "episodes_per_cpu_s": round(n / cpu, 3),
                        "median_mission_s": round(statistics.median(w for w, _ in missions), 3),
                        "median_mission_cpu_s": round(statistics.median(c for _, c in missions), 3),
                        "median_high_ms": median_ms(latencies["high"]),
                        "median_low_ms": median_ms(latencies["low"])}
        every["high"] += latencies["high"]
        every["low"] += latencies["low"]
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    n = sum(r["episodes"] for r in rows.values())
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB
    rows["all"] = {"episodes": n, "wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                   "episodes_per_s": round(n / wall, 3), "episodes_per_cpu_s": round(n / cpu, 3),
                   "median_high_ms": median_ms(every["high"]),
                   "median_low_ms": median_ms(every["low"]), "peak_rss_mb": round(peak_mb, 1)}
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"{'method':12s} {'episodes':>8s} {'wall s':>8s} {'cpu s':>8s} {'ep/s':>7s} {'ep/cpu s':>8s} "
          f"{'mission s':>9s} {'cpu s':>6s} {'high ms':>8s} {'low ms':>7s}")
    for method, r in rows.items():
        mission = (f"{r['median_mission_s']:9.3f} {r['median_mission_cpu_s']:6.3f}"
                   if "median_mission_s" in r else f"{'':9s} {'':6s}")
        print(f"{method:12s} {r['episodes']:8d} {r['wall_s']:8.1f} {r['cpu_s']:8.1f} "
              f"{r['episodes_per_s']:7.3f} {r['episodes_per_cpu_s']:8.3f} {mission} "
              f"{_ms(r['median_high_ms']):>8s} {_ms(r['median_low_ms']):>7s}")
    print(f"peak memory {peak_mb:.0f} MB")
    return 0


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


if __name__ == "__main__":
    sys.exit(main())
