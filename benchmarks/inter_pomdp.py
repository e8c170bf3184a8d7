"""Inter-POMDP's quality and speed figures, printed as one JSON object a line.

- per episode of every house x seed: success, navigation steps against the Oracle's on the same episode,
  collisions, detections, wall time; for each method of ``--methods`` (default Inter-POMDP and the
  `one-step` method: its beliefs, maps, costs and low level, the high level's lookahead replaced by
  the best one-step Q_init action);
- a summary per method: success rate, mean ± 95% CI of steps, collisions and detections, the ratio of
  mean steps to the Oracle's, the median / 90th percentile / maximum of the per-episode ratio, the
  median wall time per mission, and against the first method the paired difference of steps (mean ±
  95% CI over the same episodes) and of detections and collisions;
- how the two levels agree (first method): the primitives the Navigates took against the cost the high
  level planned them with, and how many distinct locations the robot drove to per target;
- the ablations (``--ablations``, default all; ``--no-ablations`` skips them) on the same episodes, each
  with the paired difference of steps against the full method.

Houses: ``--houses PATH...`` (default: the default house and every house in
``../shared/procthor/houses/``) or ``--generate N [--rooms MIN-MAX]`` (the bench's generated houses,
seeds 10000 on). ``--relations BACKEND`` picks the relation model (``procthor-tables`` is privileged:
for analysis only). ``--clutter-model placed|uniform`` picks the episodes' clutter model.
``--house-seed S`` starts the generated houses at seed S (default 10000).
``--option KEY=VALUE`` (repeatable) sets an Inter-POMDP option for every Inter-POMDP and one-step
run (other methods, such as ``greedy``, run their defaults), the value read as JSON
(``floor_tile=null``, ``find_reward=200``); ``high.KEY`` / ``low.KEY`` set a planner option of a level
(``high.num_sims=1000``, ``high.max_depth=4``). Wall times are only comparable on a quiet machine.

    python benchmarks/inter_pomdp.py [--seeds 5 [--first-seed 0]]
        [--houses PATH... | --generate N --rooms 20-30] [--methods inter-pomdp,one-step]
        [--relations BACKEND] [--no-ablations] [--option K=V]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from interpomdp.agents.inter_pomdp.agent import InterPOMDPOptions
from interpomdp.eval.bench import GENERATED_PREFIX, GENERATED_SEED_BASE, house_grid, parse_rooms
from interpomdp.eval.report import mean_ci
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.world.clutter import CLUTTER_MODELS
from interpomdp.world.episode import EpisodeConfig
from interpomdp.world.houses import load_grid

SHARED = Path(__file__).resolve().parents[2] / "shared" / "procthor" / "houses"
ABLATIONS = {
    # the high level (default: the belief tree, the time objective)
    "states-tree": {"tree": "states", "objective": "finds"},  # the paper's POUCT and rewards
    "states-tree-time": {"tree": "states"},
    "states-tree-no-q-init": {"tree": "states", "objective": "finds", "use_q_init": False},
    "finds-objective": {"objective": "finds"},
    "no-informed-rollout": {"use_informed_rollout": False},
    "route-depth-1": {"route_depth": 1},
    "no-search": {"use_search": False},
    "room-level": {"rooms": 2},
    # the low level
    "histogram-obstacles": {"use_particles": False},
    "no-low-level-pomcp": {"low_level_pomcp": False},
    "no-low-level-q-init": {"low_q_init": False},
    "uniform-obstacle-prior": {"obstacle_prior": "uniform"},
    # the Senses and vantage points
    "line-of-sight-vantage": {"vantage_views": 0},
    "own-share-vantage": {"vantage_by_belief": False},  # the baselines' pick among fan-checked poses
    "every-search-sense": {"min_view_mass": 0.0},
    "dearer-low-senses": {"low_sense_cost": 5.0},
    # the defaults before the fewer looks: every look for obstacles the risk ahead allows, routes
    # priced at 10 steps an expected collision; and each alone
    "previous-defaults": {"low_sense_worth": None, "collision_cost": 10.0},
    "every-low-sense": {"low_sense_worth": None},
    "no-start-sense": {"start_sense": False},
    "ten-step-collisions": {"collision_cost": 10.0},
    "dearest-collisions": {"collision_cost": 30.0},
    "worth-low-senses-0.05": {"low_sense_worth": 0.05},
    "worth-low-senses-0.1": {"low_sense_worth": 0.1},
}
# the methods the Inter-POMDP options apply to (the others run their own defaults)
FAMILY = ("inter-pomdp", "one-step")
METRICS = ("nav_steps", "collisions", "detections")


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


def rounded_ci(values) -> list[float]:
    """[mean, half-width of its 95% interval], to three decimals."""
    return [round(x, 3) for x in mean_ci(values)]


def summary(records: list[dict], baseline: list[dict] | None = None) -> dict:
    """The figures of one method over its episodes (and its paired difference to ``baseline``'s)."""
    steps = [r["nav_steps"] for r in records]
    oracle = [r["oracle_nav_steps"] for r in records]
    ratio = [s / max(o, 1) for s, o in zip(steps, oracle, strict=True)]
    out = {"episodes": len(records),
           "success_rate": sum(r["success"] for r in records) / len(records),
           **{f"mean_{k}": rounded_ci(r[k] for r in records) for k in METRICS},
           "oracle_mean_nav_steps": round(statistics.fmean(oracle), 3),
           "ratio_to_oracle": round(statistics.fmean(steps) / max(statistics.fmean(oracle), 1e-9), 3),
           "episode_ratio_median": round(float(np.median(ratio)), 3),
           "episode_ratio_p90": round(float(np.percentile(ratio, 90)), 3),
           "episode_ratio_max": round(max(ratio), 3),
           "median_wall_s": round(statistics.median(r["wall_time_s"] for r in records), 3),
           "mean_senses_by_why": {why: round(statistics.fmean(r["senses"].get(why, 0)
                                                          for r in records), 2)
                                  for why in sorted({w for r in records for w in r["senses"]})},
           **{f"median_{level}_latency_s": round(statistics.median(
               r["median_latency_s"].get(level, 0.0) for r in records), 5)
              for level in ("high", "low")}}
    if baseline is not None:
        for k in METRICS:
            out[f"{k}_minus_first"] = rounded_ci(r[k] - b[k] for r, b in zip(records, baseline, strict=True))
        out["nav_steps_vs_first"] = round(statistics.fmean(steps) / max(
            statistics.fmean(b["nav_steps"] for b in baseline), 1e-9) - 1.0, 4)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=0, help="trials are seeds FIRST.. FIRST+SEEDS-1")
    ap.add_argument("--houses", nargs="*", default=None)
    ap.add_argument("--generate", type=int, default=None, metavar="N")
    ap.add_argument("--rooms", type=parse_rooms, default=None, metavar="MIN-MAX")
    ap.add_argument("--house-seed", type=int, default=GENERATED_SEED_BASE, metavar="SEED",
                    help="the first generated house's seed (keep tuning and reporting houses apart)")
    ap.add_argument("--methods", default="inter-pomdp,one-step",
                    help="comma-separated; the --option values go to inter-pomdp and one-step only")
    ap.add_argument("--relations", default=None, metavar="BACKEND")
    ap.add_argument("--clutter-model", choices=CLUTTER_MODELS, default=EpisodeConfig.clutter_model)
    ap.add_argument("--ablations", default=",".join(ABLATIONS), metavar="NAME,...")
    ap.add_argument("--no-ablations", action="store_true")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    options = parse_options(args.option)
    if args.relations:
        options["relations"] = args.relations
    methods = args.methods.split(",")
    ablations = [] if args.no_ablations else [a for a in args.ablations.split(",") if a]
    unknown = sorted(set(ablations) - set(ABLATIONS))
    if unknown:
        raise SystemExit(f"--ablations: unknown {unknown}; known: {', '.join(ABLATIONS)}")
    episode = EpisodeConfig(clutter_model=args.clutter_model)
    if args.generate:
        suffix = "" if args.rooms is None else f":{args.rooms[0]}-{args.rooms[1]}"
        grids = [house_grid(f"{GENERATED_PREFIX}{args.house_seed + i}{suffix}")
                 for i in range(args.generate)]
    else:
        houses = args.houses if args.houses is not None else [None, *sorted(SHARED.glob("*.json"))]
        grids = [load_grid(h) for h in houses]
    runs = [*[(m, m, {}) for m in methods],
            *[(f"{methods[0]}@{a}", methods[0], ABLATIONS[a]) for a in ablations]]

    records: dict[str, list[dict]] = {label: [] for label, _, _ in runs}
    navigations = []  # (planned cost, primitives, first visit of its location in the episode)
    targets = 0
    for grid in grids:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            oracle = None
            for label, method, ablation in runs:
                own = ({**options, **ablation} if method in FAMILY
                       else {"relations": args.relations} if args.relations else {})
                config = RunConfig(episode=episode, agent_options=own)
                ours = run_episode(grid, method, seed, config)
                if oracle is None:
                    oracle = run_episode(grid, "oracle", seed, episode=ours.simulator.episode).result
                r = ours.result
                rec = {"method": label, "house": grid.name, "seed": seed, "success": r["success"],
                       "end_reason": r["end_reason"], **{k: r["total"][k] for k in METRICS},
                       "oracle_nav_steps": oracle["total"]["nav_steps"],
                       "wall_time_s": r["wall_time_s"], "median_latency_s": r["median_latency_s"],
                       "senses": dict(getattr(ours.agent, "senses", {}))}
                records[label].append(rec)
                emit(rec)
                if label == methods[0]:
                    targets += len(r["targets"])
                    visited: set[int] = set()
                    for loc, planned, moves in ours.agent.navigations:
                        navigations.append((planned, moves, loc not in visited))
                        visited.add(loc)

    first = records[methods[0]]
    for label, _, _ in runs:
        emit({"summary": label, "options": args.option, "relations": args.relations,
              "clutter_model": args.clutter_model,
              **summary(records[label], None if label == methods[0] else first)})
    new_places = [moves for _, moves, is_first in navigations if is_first]
    emit({"levels": methods[0],
          "navigation_steps_per_planned_cost": round(sum(m for _, m, _ in navigations) / max(
              sum(p for p, _, _ in navigations), 1e-9), 3),
          "locations_driven_to_per_target": round(len(new_places) / max(targets, 1), 3),
          "mean_steps_to_a_new_location": round(statistics.fmean(new_places), 3)
          if new_places else None})
    return 0


if __name__ == "__main__":
    sys.exit(main())
