"""``interpomdp bench``: the paper's Table I protocol over houses x trials x methods."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from interpomdp.errors import ConfigError
from interpomdp.eval.bench import (
    DEFAULT_METHODS,
    GENERATED_SEED_BASE,
    MAX_EPISODES,
    BenchConfig,
    house_refs,
    parse_rooms,
    run_bench,
)
from interpomdp.eval.executors import DASHBOARD, require_cluster


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bench", help="benchmark methods on houses (the paper's results table and bar chart)",
        description="Run every (house, trial, method) episode of the paper's protocol and write "
                    "DIR/episodes.jsonl, table.md (the paper's Table I: the metrics per target in "
                    "the order found, mean ± std), summary.json and aggregate.png (its Figure 3: "
                    "the same as bar charts, with each method's success rate and its 95% Wilson "
                    "interval). docs/glossary.md explains the terms.")
    houses = parser.add_mutually_exclusive_group()
    houses.add_argument("--houses", nargs="+", metavar="PATH",
                        help="ProcTHOR house JSON files or folders of them")
    houses.add_argument("--generate", type=int, metavar="N", help="N generated houses")
    parser.add_argument("--house-seed", type=int, metavar="SEED",
                        help=f"seed of the first generated house (default {GENERATED_SEED_BASE}: "
                             f"generated-{GENERATED_SEED_BASE} on)")
    parser.add_argument("--rooms", metavar="MIN-MAX",
                        help="room count range of generated houses (default 8-12)")
    parser.add_argument("--trials", type=int, default=5, help="episodes per house (default 5)")
    parser.add_argument("--num-targets", type=int, default=3,
                        help="targets per episode (default 3)")
    parser.add_argument("--methods", default=",".join(DEFAULT_METHODS), metavar="A,B,...",
                        help=f"comma-separated methods (default {','.join(DEFAULT_METHODS)}); "
                             "NAME@LABEL is a variant of NAME with its own --agent-option")
    parser.add_argument("--step-limit", type=int, default=2000,
                        help="motion primitives plus Senses per episode (default 2000)")
    parser.add_argument("--workers", type=int, default=1,
                        help="local worker processes (a Dask LocalCluster when > 1; default 1)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask cluster of this scheduler (e.g. tcp://host:8786)")
    parser.add_argument("--out", type=Path, default=Path("bench-out"), metavar="DIR",
                        help="output folder (default ./bench-out)")
    parser.add_argument("--dashboard", default=DASHBOARD, metavar="HOST:PORT",
                        help="where the local Dask cluster serves its dashboard (needs bokeh; "
                             f"default {DASHBOARD}: this machine only, a free port; 'off' for "
                             "none; 0.0.0.0:8787 opens it to the network)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the episodes already in DIR/episodes.jsonl, run the rest")
    parser.add_argument("--agent-option", action="append", default=[], metavar="METHOD.KEY=VALUE",
                        help="constructor option of one method (VALUE as JSON, else a string), "
                             "e.g. csg-tl.model_path=relations.npz; repeatable")
    parser.add_argument("--trace-dir", type=Path, metavar="DIR",
                        help="also write each episode's trace to DIR/HOUSE_trialT_METHOD.jsonl, "
                             "HOUSE as table.md names it (a_h and b_h for a/h.json and b/h.json; "
                             "play one with: interpomdp replay FILE.jsonl); on a Dask cluster, "
                             "a folder the workers can write to")
    parser.add_argument("--max-episodes", type=int, default=MAX_EPISODES, metavar="N",
                        help=f"refuse a bench of more episodes (houses x trials x methods) than N "
                             f"(default {MAX_EPISODES}: a typo in --trials stops at once)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def parse_agent_options(items: list[str], methods: tuple[str, ...]) -> dict:
    """``["csg-tl.model_path=x.npz", "cos-pomdp.num_sims=300"]`` -> ``{method: {key: value}}``."""
    options: dict[str, dict] = {}
    for item in items:
        target, sep, text = item.partition("=")
        method, dot, key = target.rpartition(".")
        if not (sep and dot and method and key):
            raise ConfigError(f"--agent-option must look like METHOD.KEY=VALUE, got {item!r}")
        if method not in methods:
            raise ConfigError(f"--agent-option {item!r}: method {method!r} is not in --methods")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        options.setdefault(method, {})[key] = value
    return options


def run(args: argparse.Namespace) -> int:
    if args.rooms and not args.generate:
        raise ConfigError("--rooms applies to generated houses: give it with --generate N")
    if args.house_seed is not None and not args.generate:
        raise ConfigError("--house-seed applies to generated houses: give it with --generate N")
    if args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    if args.step_limit < 1:
        raise ConfigError(f"--step-limit must be at least 1, got {args.step_limit}")
    if args.workers > 1 or args.scheduler:
        require_cluster()
    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    config = BenchConfig(trials=args.trials, num_targets=args.num_targets,
                         step_limit=args.step_limit, methods=methods,
                         agent_options=parse_agent_options(args.agent_option, methods),
                         trace_dir=None if args.trace_dir is None else str(args.trace_dir),
                         max_episodes=args.max_episodes)
    rooms = parse_rooms(args.rooms) if args.rooms else None
    refs = house_refs(args.houses or (), args.generate, rooms,
                      GENERATED_SEED_BASE if args.house_seed is None else args.house_seed)
    t0 = time.perf_counter()
    result = run_bench(refs, config, args.out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, progress=not args.no_progress,
                       dashboard=None if args.dashboard == "off" else args.dashboard,
                       on_dashboard=lambda link: print(f"Dask dashboard: {link}", flush=True))
    elapsed = time.perf_counter() - t0
    print(f"{result.ran} episodes run, {result.skipped} already done, {len(result.failed)} failed "
          f"in {elapsed:.1f} s; outputs in {args.out}/ (table.md, summary.json, aggregate.png)")
    if args.trace_dir is not None:
        print(f"episode traces in {args.trace_dir}/ (interpomdp replay FILE.jsonl --html FILE.html)")
    for task, error in result.failed:
        print(f"failed: {task.house} trial {task.trial} {task.method}: {error}", file=sys.stderr)
    return 1 if result.failed else 0
