"""Where one episode's time goes: cProfile of ``run_episode`` for a method on a house, the functions
of most own time as a Markdown table.

    python benchmarks/profile_episode.py HOUSE METHOD [--seed 0] [--warm-up METHOD] [--top 12]
        [--out run.prof]
    python benchmarks/profile_episode.py --show run.prof [--top 12]

HOUSE is a house JSON file or a bench reference (``generated-10000:20-30``: a 20-30-room generated
house). One warm-up episode (seed 99; of the same method unless ``--warm-up`` names another) runs
first, unprofiled, to pay the one-off imports, compilations and loads, as a bench worker has after
its first episode. ``--out`` keeps the raw profile (for ``--show``, ``python -m pstats`` or
snakeviz).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

from interpomdp.eval.bench import house_grid
from interpomdp.eval.runner import run_episode


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("house", nargs="?")
    ap.add_argument("method", nargs="?")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--warm-up", metavar="METHOD", help="the warm-up episode's method (default: METHOD)")
    ap.add_argument("--out")
    ap.add_argument("--show", metavar="PROF", help="print the tables of a saved profile")
    args = ap.parse_args(argv)
    if args.show:
        tables(pstats.Stats(args.show, stream=io.StringIO()), args.top)
        return
    if not (args.house and args.method):
        ap.error("give HOUSE METHOD, or --show PROF")
    grid = house_grid(args.house)
    run_episode(grid, args.warm_up or args.method, 99)
    profile = cProfile.Profile()
    t0 = time.perf_counter()
    profile.enable()
    result = run_episode(grid, args.method, args.seed).result
    profile.disable()
    wall = time.perf_counter() - t0
    if args.out:
        profile.dump_stats(args.out)
    print(f"{args.method} on {grid.name}, seed {args.seed}: {wall:.2f} s profiled, "
          f"{result['decisions']} decisions, median latency {result['median_latency_s']}")
    tables(pstats.Stats(profile, stream=io.StringIO()), args.top)


def tables(stats: pstats.Stats, top: int) -> None:
    total = sum(row[2] for row in stats.stats.values())  # own time of every function
    print("\nby own time:\n\n| function | calls | own s | own % | with callees s |\n|---|---|---|---|---|")
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:top]
    for key, (_, calls, own, cum, _) in rows:
        print(f"| `{_name(key)}` | {calls} | {own:.3f} | {100 * own / total:.0f} | {cum:.3f} |")
    # the project's own functions by time with callees, below the episode's outer loop
    inner = [(key, row) for key, row in stats.stats.items()
             if "/interpomdp/" in key[0] and row[3] < 0.8 * total]
    print("\nthe project's functions by time with callees (under 80% of the episode):\n\n"
          "| function | calls | with callees s | % of episode |\n|---|---|---|---|")
    for key, (_, calls, _, cum, _) in sorted(inner, key=lambda kv: -kv[1][3])[:top]:
        print(f"| `{_name(key)}` | {calls} | {cum:.3f} | {100 * cum / total:.0f} |")


def _name(key: tuple[str, int, str]) -> str:
    path, line, name = key
    return f"{path.split('/src/')[-1].split('site-packages/')[-1]}:{line}({name})"


if __name__ == "__main__":
    main()
