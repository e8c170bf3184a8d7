"""Whether two builds run the same episodes step for step: a fixed set of episodes (houses x seeds x
methods), each recorded as its per-target metrics and the robot's action sequence.

    python benchmarks/same_episodes.py --out mine.jsonl [--houses PATH...] [--generate N --rooms 20-30]
        [--seeds 2] [--methods inter-pomdp,one-step,greedy,csg-tl,oracle]
    python benchmarks/same_episodes.py --compare base.jsonl mine.jsonl

Run it with each build's interpreter (e.g. a ``git worktree`` of the other commit in its own virtual
environment) on the same arguments, then ``--compare``: it prints every episode whose metrics or
actions differ, and the first step where they part, and exits 1 if any does.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

from interpomdp.eval import runner
from interpomdp.eval.bench import house_grid, house_refs, parse_rooms
from interpomdp.eval.runner import run_episode

SHARED = Path(__file__).resolve().parents[2] / "shared" / "procthor" / "houses"
METHODS = "inter-pomdp,one-step,greedy,random,csg-tl,oracle"


class _Recording:
    """A robot that writes down every action (and each Sense's detections) before passing it on."""

    def __init__(self, robot, log: list[str]):
        self._robot = robot
        self._log = log

    def __getattr__(self, name):
        return getattr(self._robot, name)

    def move_ahead(self):
        result = self._robot.move_ahead()
        self._log.append("M!" if result.collided else "M")
        return result

    def turn_left(self):
        self._log.append("L")
        return self._robot.turn_left()

    def turn_right(self):
        self._log.append("R")
        return self._robot.turn_right()

    def sense(self):
        obs = self._robot.sense()
        self._log.append("S" + ",".join(sorted(obs.newly_found)))
        return obs

    def declare(self):
        self._log.append("D")
        return self._robot.declare()


def record(refs: list[str], seeds: list[int], methods: list[str], out) -> None:
    actions: list[str] = []
    original = runner.robot_for
    runner.robot_for = lambda sim: _Recording(original(sim), actions)
    try:
        for ref in refs:
            grid = house_grid(ref)
            for seed in seeds:
                for method in methods:
                    actions.clear()
                    t0 = time.perf_counter()
                    result = run_episode(grid, method, seed).result
                    out.write(json.dumps({
                        "house": grid.name, "seed": seed, "method": method,
                        "targets": result["targets"], "total": result["total"],
                        "success": result["success"], "actions": " ".join(actions),
                        "sha": hashlib.sha1(" ".join(actions).encode()).hexdigest()[:12],
                        "wall_s": round(time.perf_counter() - t0, 3)}) + "\n")
                    out.flush()
                    print(f"{grid.name} seed {seed} {method}: {result['total']} "
                          f"{time.perf_counter() - t0:.2f} s", file=sys.stderr)
    finally:
        runner.robot_for = original


def compare(a_path: str, b_path: str) -> int:
    def load(path):
        rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
        return {(r["house"], r["seed"], r["method"]): r for r in rows}

    a, b = load(a_path), load(b_path)
    differ = 0
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            print(f"{key}: only in {a_path if key in a else b_path}")
            differ += 1
            continue
        ra, rb = a[key], b[key]
        if (ra["targets"], ra["total"], ra["actions"]) == (rb["targets"], rb["total"], rb["actions"]):
            continue
        differ += 1
        sa, sb = ra["actions"].split(), rb["actions"].split()
        first = next((i for i, (x, y) in enumerate(zip(sa, sb, strict=False)) if x != y),
                     min(len(sa), len(sb)))
        print(f"{key}: totals {ra['total']} vs {rb['total']}; actions part at step {first} "
              f"of {len(sa)} / {len(sb)}")
    same = len(set(a) | set(b)) - differ
    wall_a = sum(r["wall_s"] for r in a.values())
    wall_b = sum(r["wall_s"] for r in b.values())
    print(f"{same} of {len(set(a) | set(b))} episodes the same step for step; "
          f"wall {wall_a:.1f} s vs {wall_b:.1f} s")
    return 1 if differ else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"))
    ap.add_argument("--houses", nargs="*", default=None)
    ap.add_argument("--generate", type=int)
    ap.add_argument("--rooms", type=parse_rooms)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--methods", default=METHODS)
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    if not args.out:
        ap.error("give --out FILE or --compare A B")
    if args.generate:
        refs = house_refs(generate=args.generate, rooms=args.rooms)
    else:
        refs = house_refs(args.houses if args.houses is not None else [SHARED])
    with open(args.out, "w") as out:
        record(refs, list(range(args.seeds)), args.methods.split(","), out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
