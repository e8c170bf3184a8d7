"""Where Inter-POMDP's detections and steps go, one JSON object a line (analysis only: it reads the
simulator's ground truth, which the agent never sees).

- per Sense, by why it was taken (start, arrival, low, search): how many a mission, how many
  found a target, and the belief its view was expected to detect (``Mission.view_mass``: the
  expected number of missing targets it detects), with the Senses of tiny view mass;
- calibration: per bin of that expected number, the targets the Senses of the bin found;
- per target, the rank of its true location under the refined belief b' at the first Sense (among
  the locations with something unseen, as the shortlist sees them) and the steps spent until it was
  found (since the previous find), so that the share of steps of the targets the prior ranks low
  shows; and the looks whose predicted view held the target but did not find it;
- per high-level decision (``--decisions`` prints each): what was chosen, the place the Greedy rule
  (:class:`~interpomdp.agents.greedy.GreedyAgent`'s: b' x the share its vantage look takes in, per
  step of the way and the look) would have chosen from the same belief, the steps and Senses the
  decision took and what its looks found; and summed over the decisions where the two agree and
  where they differ.

    python benchmarks/inter_pomdp_senses.py --generate 20 --seeds 2 [--house-seed S] [--decisions]
        [--option KEY=VALUE]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from collections import Counter
from types import SimpleNamespace

import numpy as np

from inter_pomdp import emit, parse_options  # the benchmark beside this one
from interpomdp.agents.greedy import GreedyAgent
from interpomdp.agents.inter_pomdp.agent import InterPOMDPAgent
from interpomdp.eval.bench import GENERATED_PREFIX, GENERATED_SEED_BASE, house_grid
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.sim import simulator
from interpomdp.world.houses import load_grid

TINY = 0.02  # a Sense expected to detect fewer missing targets than this is a look of tiny view mass
BINS = (0.0, 0.02, 0.05, 0.1, 0.2, 0.4, np.inf)
RANKS = (0, 1, 3, 10, 20, 10**9)


def record_senses(episode_log: list[dict]) -> None:
    """Wrap the agent's Sense so that each one is recorded with what the ground truth of the
    episode's simulator says of it (the agent itself is left as it is)."""
    original = InterPOMDPAgent._sense
    start = simulator.Simulator.__init__
    current = {}

    def remember(self, *a, **kw):
        start(self, *a, **kw)
        current["sim"] = self

    def sense(self, m, why):
        sim = current["sim"]
        missing = m.missing()
        refined = m.beliefs.refined()
        open_ = m.sem.unseen >= 1
        cols = m.robot.known.shape[1]
        predicted = set(m.seen_from(m.robot.pose).tolist())
        grid = sim.episode.grid
        rec = {"why": why, "step": len(sim.trajectory) - 1,
               "expected": m.view_mass(m.robot.pose, missing) if missing else 0.0, "targets": []}
        for k in missing:
            cells = [tuple(int(v) for v in grid.object_cells[i]) for i in sim.episode.target_objects[k]]
            locs = {int(m.sem.cell_location[c]) for c in cells} - {-1}
            mass = refined[k] * open_
            order = np.argsort(-mass, kind="stable")
            rank = min((int(np.flatnonzero(order == loc)[0]) for loc in locs), default=-1)
            rec["targets"].append({"k": k, "rank": rank, "in_view": any(
                r * cols + c in predicted for r, c in cells)})
        obs = original(self, m, why)
        rec["found"] = [m.targets.index(t) for t in obs.newly_found]
        episode_log.append(rec)
        return obs

    simulator.Simulator.__init__ = remember
    InterPOMDPAgent._sense = sense


def record_decisions(decisions: list[dict], senses: list[dict]) -> None:
    """Wrap the agent's high-level decision so that each one is recorded with the Greedy rule's
    choice from the same belief; the Senses recorded since (``senses``) are its looks."""
    original = InterPOMDPAgent._plan_high

    def plan_high(self, m, remaining):
        if decisions:  # the previous decision ends here
            close(decisions[-1], m, senses)
        refined = m.beliefs.refined()
        open_ = np.flatnonzero((m.sem.unseen >= 1) & (refined[remaining].sum(0) > 0))
        here = m.nav_graph().cell_distances(np.array([m.here]))[0]
        rule = SimpleNamespace(belief=lambda: refined[remaining], from_robot=lambda: here,
                               vantage=m.vantage, _pick=None)
        greedy = GreedyAgent.choose(rule, open_)
        (kind, arg), costs = original(self, m, remaining)
        chosen = int(arg[0]) if kind == "navigate" else None
        decisions.append({"kind": kind, "chosen": chosen, "greedy": greedy,
                          "agree": kind == "navigate" and chosen == greedy,
                          "chosen_mass": None if chosen is None else round(float(
                              refined[remaining, chosen].sum()), 4),
                          "greedy_mass": None if greedy is None else round(float(
                              refined[remaining, greedy].sum()), 4),
                          "start_left": m.robot.steps_left, "first_sense": len(senses)})
        return (kind, arg), costs

    InterPOMDPAgent._plan_high = plan_high


def close(decision: dict, m, senses: list[dict]) -> None:
    """A decision's budget steps (primitives and Senses), and its looks: by why, what they found."""
    mine = senses[decision["first_sense"]:]
    decision["steps"] = decision.pop("start_left") - m.robot.steps_left
    decision["senses"] = dict(Counter(s["why"] for s in mine))
    decision["found"] = sum(len(s["found"]) for s in mine)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--houses", nargs="*", default=None)
    ap.add_argument("--generate", type=int, default=None, metavar="N")
    ap.add_argument("--house-seed", type=int, default=GENERATED_SEED_BASE, metavar="SEED")
    ap.add_argument("--decisions", action="store_true", help="print every high-level decision")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    options = parse_options(args.option)
    if args.generate:
        grids = [house_grid(f"{GENERATED_PREFIX}{args.house_seed + i}") for i in range(args.generate)]
    else:
        grids = [load_grid(h) for h in args.houses or []]
    log: list[dict] = []
    decisions: list[dict] = []
    all_decisions: list[dict] = []
    record_senses(log)
    record_decisions(decisions, log)
    episodes = []
    for grid in grids:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            log.clear()
            decisions.clear()
            ran = run_episode(grid, "inter-pomdp", seed, RunConfig(agent_options=options))
            if decisions:
                close(decisions[-1], ran.agent._mission, log)
            r = ran.result
            episodes.append({"steps": r["total"]["nav_steps"], "senses": list(log)})
            emit({"house": grid.name, "seed": seed, **r["total"], "success": r["success"]})
            for d in decisions:
                if args.decisions:
                    emit({"house": grid.name, "seed": seed, **d})
            all_decisions.extend(decisions)
    n = len(episodes)
    senses = [s for e in episodes for s in e["senses"]]
    for why in sorted({s["why"] for s in senses}):
        mine = [s for s in senses if s["why"] == why]
        emit({"why": why, "per_mission": round(len(mine) / n, 2),
              "finding_per_mission": round(sum(bool(s["found"]) for s in mine) / n, 2),
              "mean_expected": round(float(np.mean([s["expected"] for s in mine])), 3),
              "tiny_per_mission": round(sum(s["expected"] < TINY for s in mine) / n, 2)})
    expected = np.array([s["expected"] for s in senses])
    found = np.array([len(s["found"]) for s in senses])
    for lo, hi in itertools.pairwise(BINS):
        sel = (expected >= lo) & (expected < hi)
        if sel.any():
            emit({"expected_in": [lo, None if hi == np.inf else hi], "senses": int(sel.sum()),
                  "mean_expected": round(float(expected[sel].mean()), 3),
                  "found_per_sense": round(float(found[sel].mean()), 3)})
    per_target = []  # (rank at the first Sense, steps until found since the previous find)
    missed = Counter()
    for e in episodes:
        first, when = {}, {}
        for s in e["senses"]:
            for t in s["targets"]:
                first.setdefault(t["k"], t["rank"])
                missed[t["k"] not in s["found"] and t["in_view"]] += 1
            for k in s["found"]:
                when[k] = s["step"]
        previous = 0
        for k, step in sorted(when.items(), key=lambda kv: kv[1]):
            per_target.append((first[k], step - previous))
            previous = step
    ranks = np.array([r for r, _ in per_target])
    steps = np.array([s for _, s in per_target])
    for lo, hi in itertools.pairwise(RANKS):
        sel = (ranks >= lo) & (ranks < hi)
        emit({"initial_rank_in": [lo, hi if hi < 10**9 else None], "targets": int(sel.sum()),
              "share_of_steps": round(float(steps[sel].sum() / max(steps.sum(), 1)), 3)})
    emit({"looks_whose_predicted_view_held_a_missing_target_not_found": missed[True],
          "episodes": n})
    for agree in (True, False):
        mine = [d for d in all_decisions if d["agree"] == agree]
        whys = Counter()
        for d in mine:
            whys.update(d["senses"])
        emit({"decisions_where_greedy_rule": "agrees" if agree else "differs",
              "per_mission": round(len(mine) / n, 2),
              "kinds": dict(Counter(d["kind"] for d in mine)),
              "steps_per_mission": round(sum(d["steps"] for d in mine) / n, 1),
              "senses_per_mission": {w: round(c / n, 2) for w, c in sorted(whys.items())},
              "finds_per_mission": round(sum(d["found"] for d in mine) / n, 2)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
