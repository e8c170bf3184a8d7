"""Paired differences between two bench runs of the same episodes (two builds, or two settings).

    python benchmarks/paired.py BEFORE AFTER [--methods greedy,random]

BEFORE and AFTER are ``interpomdp bench --out`` folders (or their ``episodes.jsonl``). Episodes are
paired on (method, house, trial), so each method's row is its change on the same houses and seeds:
AFTER minus BEFORE, the mean with its 95% interval (1.96 standard errors of the paired
differences), for success (points), navigation steps, detections and collisions, and how many
episodes ran the same actions' totals. A method in only one of the runs, or an episode in only one,
is left out and counted.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from interpomdp.eval.bench import EPISODES, EpisodeLog
from interpomdp.eval.report import mean_ci

METRICS = (("success", "success, pts", 100.0, 1), ("nav_steps", "steps", 1.0, 0),
           ("detections", "detections", 1.0, 1), ("collisions", "collisions", 1.0, 1))


def episodes(path: str) -> dict[tuple[str, str, int], dict]:
    file = Path(path)
    if file.is_dir():
        file = file / EPISODES
    if not file.is_file():
        sys.exit(f"{path}: no {EPISODES} (give an `interpomdp bench --out` folder)")
    return {(e["method"], Path(e["house_ref"]).name, int(e["trial"])): e for e in EpisodeLog(file).read()}


def value(e: dict, key: str) -> float:
    return float(e["success"]) if key == "success" else float(e["total"][key])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--methods", help="comma-separated; default: every method in both runs")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    args = ap.parse_args(argv)
    a, b = episodes(args.before), episodes(args.after)
    methods = sorted({k[0] for k in a} & {k[0] for k in b})
    if args.methods:
        wanted = args.methods.split(",")
        missing = [m for m in wanted if m not in methods]
        if missing:
            sys.exit(f"method(s) {', '.join(missing)} not in both runs; both have {', '.join(methods)}")
        methods = wanted
    rows = {}
    for m in methods:
        keys = sorted(k for k in a.keys() & b.keys() if k[0] == m)
        alone = sum(1 for k in a.keys() ^ b.keys() if k[0] == m)
        row = {"episodes": len(keys), "unpaired": alone,
               "same_totals": sum(a[k]["total"] == b[k]["total"] and a[k]["success"] == b[k]["success"]
                                  for k in keys)}
        for key, _, scale, _ in METRICS:
            d = np.array([value(b[k], key) - value(a[k], key) for k in keys]) * scale
            row[key] = [round(x, 3) for x in mean_ci(d)] if len(d) else None
        rows[m] = row
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"AFTER minus BEFORE, paired on (house, trial), mean ± 95% interval\n"
          f"  BEFORE {args.before}\n  AFTER  {args.after}")
    head = "".join(f"{label:>18}" for _, label, _, _ in METRICS)
    print(f"{'method':<22}{'episodes':>9}{'same':>6}{head}")
    for m, row in rows.items():
        cells = "".join(f"{row[k][0]:>+10.{nd}f} ± {row[k][1]:<5.{nd}f}" if row[k] else f"{'-':>18}"
                        for k, _, _, nd in METRICS)
        extra = f"  ({row['unpaired']} unpaired)" if row["unpaired"] else ""
        print(f"{m:<22}{row['episodes']:>9}{row['same_totals']:>6}{cells}{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
