"""``interpomdp run``: one search mission, its per-target table, JSON and picture."""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

from interpomdp.agents import AGENTS
from interpomdp.errors import ConfigError
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.eval.trace import TraceRecorder
from interpomdp.world.episode import EpisodeConfig
from interpomdp.world.grid import HouseGrid
from interpomdp.world.houses import load_grid


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run one multi-object search mission",
                       description="Run one search mission and print its per-target metrics. "
                                   "Without arguments: the embedded default house, 3 targets, "
                                   "inter-pomdp with commonsense relations.")
    add_mission_options(p)
    p.add_argument("--render", metavar="FILE", help="write FILE.png, FILE.gif or FILE.mp4")
    p.add_argument("--trace", metavar="FILE.jsonl",
                   help="write every step and the belief at each high-level decision to FILE.jsonl "
                        "(play it with: interpomdp replay FILE.jsonl --html out.html)")
    p.set_defaults(func=run)


def add_mission_options(p: argparse.ArgumentParser) -> None:
    """The options that name one mission (house, targets, method, relations, seed) and --json; shared
    by ``run`` and the ``ros`` commands."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--house", metavar="PATH", help="a ProcTHOR house JSON file")
    where.add_argument("--generate", metavar="SEED", type=int, help="a generated house")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--targets", metavar="T1,T2,...", help="target object types")
    what.add_argument("--num-targets", metavar="N", type=int, default=3,
                      help="number of targets drawn from the house (default 3)")
    p.add_argument("--method", default="inter-pomdp", metavar="NAME",
                   help=f"search method: {', '.join(AGENTS)}")
    p.add_argument("--relations", default="commonsense", metavar="BACKEND",
                   help="relation backend for inter-pomdp / one-step: commonsense | llm | learned | "
                        "procthor-tables (privileged: ProcTHOR's own placement tables, for analysis)")
    p.add_argument("--model", metavar="FILE",
                   help="checkpoint of the learned relation model (default: "
                        "$INTERPOMDP_RELATION_MODEL, else the one shipped with interpomdp)")
    p.add_argument("--seed", type=int, default=0, help="episode seed (clutter, targets, start)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def check_args(args: argparse.Namespace) -> None:
    """The mistakes an argument can hold, found before any house is loaded or episode run."""
    if args.seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer, got {args.seed}")
    if args.render:
        out = Path(args.render)
        if out.suffix.lower() not in (".png", ".gif", ".mp4"):
            raise ConfigError(f"--render {out}: give a .png, .gif or .mp4 file name")
        if out.is_dir() or not out.parent.is_dir() or not os.access(out.parent, os.W_OK):
            where = "is a folder" if out.is_dir() else f"folder {out.parent} does not exist or " \
                                                        "cannot be written"
            raise ConfigError(f"--render {out}: {where}")
    if args.model is not None:
        if args.relations != "learned" and args.method != "csg-tl":
            raise ConfigError("--model is the learned relation model's checkpoint: give it with "
                              "--relations learned or --method csg-tl")
        if not Path(args.model).is_file():
            raise ConfigError(f"--model {args.model}: no such checkpoint file")


def mission(args: argparse.Namespace) -> tuple[HouseGrid, RunConfig]:
    """The house and the run configuration the mission options name."""
    targets = tuple(t.strip() for t in args.targets.split(",") if t.strip()) if args.targets \
        else None
    if args.targets is not None and not targets:
        raise ConfigError("--targets is empty")
    episode = EpisodeConfig(num_targets=len(targets) if targets else args.num_targets,
                            target_types=targets)
    options = {"relations": args.relations} if args.method in ("inter-pomdp", "one-step") else {}
    config = replace(RunConfig(), episode=episode, agent_options=options)
    return load_grid(args.house, args.generate), config


def run(args: argparse.Namespace) -> int:
    check_args(args)
    if args.model is not None:  # read by every learned relation model this process builds
        from interpomdp.knowledge.learned import MODEL_ENV

        os.environ[MODEL_ENV] = str(args.model)
    grid, config = mission(args)
    # a picture draws the beliefs the trace records; without --trace it is kept in memory only
    trace = TraceRecorder(args.trace) if args.trace or args.render else None
    outcome = run_episode(grid, args.method, args.seed, config, trace=trace)
    if args.render:
        from interpomdp.viz.episode import render_episode

        render_episode(outcome, args.render, progress=True)
    print_result(outcome.result, args.json)
    if args.render and not args.json:
        print(f"picture: {args.render}")
    if args.trace and not args.json:
        print(f"trace: {args.trace}")
    return 0


def print_result(r: dict, as_json: bool = False) -> None:
    """One mission's record: a JSON line, or its per-target table."""
    if as_json:
        json.dump(r, sys.stdout)
        sys.stdout.write("\n")
        return
    print(f"{r['method']} on {r['house']} (seed {r['seed']}): "
          f"{'SUCCESS' if r['success'] else 'FAILURE'} ({r['end_reason']})")
    print(f"{'target':<16}{'found':>6}{'nav steps':>11}{'collisions':>12}{'detections':>12}")
    for t in r["targets"]:
        print(f"{t['type']:<16}{'yes' if t['found'] else 'no':>6}{t['nav_steps']:>11}"
              f"{t['collisions']:>12}{t['detections']:>12}")
    tot = r["total"]
    print(f"{'total':<16}{'':>6}{tot['nav_steps']:>11}{tot['collisions']:>12}{tot['detections']:>12}")
    print(f"wall {r['wall_time_s']:.1f} s, planning {r['planning_time_s']:.1f} s, "
          f"{r['decisions']} decisions")
