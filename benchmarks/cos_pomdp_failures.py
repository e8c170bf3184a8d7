"""Why COS-POMDP fails a mission: rerun each failed episode and report, per missed target, what its
belief and its planner did.

    python benchmarks/cos_pomdp_failures.py --episodes DIR/episodes.jsonl [--only HOUSE:TRIAL ...]
    python benchmarks/cos_pomdp_failures.py --houses H.json ... --trials 5
    python benchmarks/cos_pomdp_failures.py --generate 20 --trials 5
    python benchmarks/cos_pomdp_failures.py --from-json OUT   (the summary of an earlier --json)

Options as the bench's: ``--agent-option KEY=VALUE`` (COS-POMDP's, e.g.
``training_houses=../shared/procthor/houses``; with ``--episodes`` the bench's ``bench.json`` options are
read first), ``--json OUT`` writes one record per missed target.

For each failed episode (reproduced: the rerun's totals against the bench's record) and each target
it missed: the target's true cells and rooms; its belief mass at the true cells relative to uniform
(``x uniform``: the mass there over the share of the cells it is) under the correlations alone, at the
first and the last decision of its search and at its highest; the belief mass in the true rooms;
where its search's primitives went (share per room, the true rooms' share), its decisions (MoveTopos
with their mean path length, Stays, Dones) and Senses; whether a true cell was ever in a Sense's fan,
and on how many poses the camera held it within the found distance without a Sense there. Then a
cause, the first that applies:

- ``budget: never searched``: the earlier targets' searches left it no steps;
- ``rebuild: outside the belief``: no true cell is in the belief's cells (the target could never be
  found);
- ``rebuild: sensed, not found``: a Sense's fan held it within the found distance;
- ``observation: in view between Senses`` (``observe=sense``): in its own search, the camera held
  it within the found distance on a pose where the agent did not Sense (the original's detector,
  run on every frame, would have found it); poses of the other targets' searches that held it are
  reported apart;
- ``geometry: no view within the Done distance`` (``observe=frame``): no free cell within the
  paper's success distance (1 m) sees it, so no Done can succeed (the other methods find a target
  anywhere in the 2 m fan);
- ``approach: in a frame, no Done in reach`` (``observe=frame``, the default): a frame of its own
  search held it (its belief collapsed onto it) and the planners never brought the robot to a pose
  holding it within the Done's success distance with a Done there;
- otherwise each primitive of its searches is put down to the belief at the decision before it and
  to where it was taken (``split_of``), and the largest share names the cause: ``prior: < 1x
  uniform`` (outside the true rooms, the belief below the uniform mass on its cells and holding more
  in the robot's room than in the true rooms: the correlations pointed where it was), ``cost: kept
  near`` (outside the true rooms though the belief pointed at them: the high level kept to near
  places and Stays), ``local: in the rooms, view not reached`` (in a true room, the target not seen).

The ground truth is read for this report only; the agent never sees it.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from interpomdp.agents.cos_pomdp import CorrelationalBelief, COSPOMDPAgent
from interpomdp.eval.bench import BenchConfig, house_grid, house_refs
from interpomdp.sim.simulator import Simulator, robot_for
from interpomdp.world.episode import AGENT_STREAM, SIM_STREAM, episode_for, seed_stream

CAUSES = ("budget: never searched", "rebuild: outside the belief", "rebuild: sensed, not found",
          "observation: in view between Senses", "geometry: no view within the Done distance",
          "approach: in a frame, no Done in reach",
          "prior: < 1x uniform", "cost: kept near", "local: in the rooms, view not reached")


@dataclass
class TargetLog:
    """What the probe saw of one target's searches."""

    spans: list = field(default_factory=list)  # (first, last) trajectory indices of each search
    # (step, x uniform, true-room mass, action, MoveTopo length, mass in the robot's room)
    decisions: list = field(default_factory=list)
    prior: float = float("nan")  # x uniform under the correlations (and furniture) alone
    inside: int = 0  # true cells in the belief's cells
    limit: list = field(default_factory=list)  # the step share of each search


class Probe(COSPOMDPAgent):
    """COS-POMDP, with its searches and decisions recorded against the ground truth (``sim``)."""

    def __init__(self, sim: Simulator, **options):
        super().__init__(**options)
        self.sim = sim
        self.logs: dict[str, TargetLog] = {}
        self._current: tuple[str, np.ndarray, np.ndarray] | None = None

    def _truth(self, belief: CorrelationalBelief, target: str):
        ep = self.sim.episode
        cells = ep.grid.object_cells[list(ep.target_objects[ep.targets.index(target)])]
        idx = belief.index[cells[:, 0] * self.space.shape[1] + cells[:, 1]]
        plan = self.sim.known.plan
        rooms = {int(plan.room[r, c]) for r, c in cells}
        in_rooms = np.isin(plan.room[belief.coords[:, 0], belief.coords[:, 1]], list(rooms))
        return idx[idx >= 0], in_rooms

    def _search(self, m, target: str, limit: int) -> None:
        log = self.logs.setdefault(target, TargetLog())
        if not log.spans:
            belief = CorrelationalBelief(self.space, m.correlations.correlated(target), self.cell_m,
                                         self.options.false_rate, m.footprints)
            idx, _ = self._truth(belief, target)
            log.inside = len(idx)
            log.prior = ratio(belief.probs, idx)
        first = len(self.sim.trajectory) - 1
        log.limit.append(limit)
        self._current = target
        try:
            super()._search(m, target, limit)
        finally:
            self._current = None
            log.spans.append((first, len(self.sim.trajectory) - 1))

    def _decide(self, m, belief, top) -> int:
        action = super()._decide(m, belief, top)
        if self._current is not None:
            idx, in_rooms = self._truth(belief, self._current)
            model = top.model
            kind = "D" if action == model.done else "S" if action == model.stay else "M"
            length = float(top.graph.length[top.node, action]) if kind == "M" else 0.0
            plan, pose = self.sim.known.plan, m.robot.pose
            here = plan.room[belief.coords[:, 0], belief.coords[:, 1]] == plan.room[pose.cell]
            self.logs[self._current].decisions.append(
                (len(self.sim.trajectory) - 1, ratio(belief.probs, idx),
                 float(belief.probs[in_rooms].sum()), kind, length,
                 float(belief.probs[here].sum())))
        return action


def ratio(probs: np.ndarray, idx: np.ndarray) -> float:
    """The belief mass at ``idx`` over the uniform mass there."""
    return float(probs[idx].sum() * probs.size / len(idx)) if len(idx) else float("nan")


def room_name(known, r: int, c: int) -> str:
    i = int(known.plan.room[r, c])
    return f"{known.rooms[i].type}{i}" if i >= 0 else "-"


def rerun(ref: str, trial: int, config: BenchConfig) -> tuple[dict, Probe]:
    """One bench episode of COS-POMDP with the probe; its totals and the probe."""
    grid = house_grid(ref, config.cell)
    run = config.run_config("cos-pomdp")
    episode = episode_for(grid, trial, run.episode_config)
    sim = Simulator(episode, run.sim, seed_stream(trial, SIM_STREAM))
    agent = Probe(sim, **run.agent_options)
    robot = robot_for(sim)
    agent.run(robot, seed_stream(trial, AGENT_STREAM))
    if not sim.done:
        robot.declare()
    return sim.metrics.as_dict(), agent


def report(sim: Simulator, agent: Probe, target: str) -> dict:
    """The figures of one missed target (ground truth read here)."""
    ep, known = sim.episode, sim.known
    log = agent.logs.get(target, TargetLog())
    cells = ep.grid.object_cells[list(ep.target_objects[ep.targets.index(target)])]
    true_rooms = sorted({room_name(known, int(r), int(c)) for r, c in cells})
    cols = ep.grid.shape[1]
    flat = cells[:, 0] * cols + cells[:, 1]
    frames = agent.options.observe == "frame"
    reach = sim.config.sensor.declare_m if frames else sim.config.sensor.found_m
    found_cells = reach / ep.grid.geometry.cell
    sense_at = {i for i, *_ in sim.senses}  # its Senses, or with frames its Dones

    def holds(pose, within: bool) -> bool:
        seen = sim.fan.visible_cells(sim.codes, pose.row, pose.col, pose.heading)
        hit = np.isin(flat, seen)
        if within:
            hit &= np.hypot(cells[:, 0] - pose.row, cells[:, 1] - pose.col) <= found_cells
        return bool(hit.any())

    own = set()
    for a, b in log.spans:
        own.update(range(a + 1, b + 1))
    rooms = Counter(room_name(known, p.row, p.col) for i, p in enumerate(sim.trajectory) if i in own)
    steps = sum(rooms.values())
    in_true = sum(n for room, n in rooms.items() if room in true_rooms) / max(steps, 1)
    in_fan = any(holds(p, False) for _, p, _ in sim.senses)
    sensed = any(holds(p, True) for _, p, _ in sim.senses)
    if frames:  # every pose brought a frame: those that held it (up to the camera's depth)
        passed = [i for i, p in enumerate(sim.trajectory) if holds(p, False)]
    else:
        passed = [i for i, p in enumerate(sim.trajectory) if i not in sense_at and holds(p, True)]
    dec = log.decisions
    # per decision, the primitives of its searches until the next one: outside / inside the true rooms
    steps_at = np.array([d[0] for d in dec])
    after = np.zeros((len(dec), 2), int)
    for i in own:
        if dec:
            p = sim.trajectory[i]
            k = max(int(np.searchsorted(steps_at, i, side="left")) - 1, 0)
            after[k, int(room_name(known, p.row, p.col) in true_rooms)] += 1
    kinds = Counter(d[3] for d in dec)
    moves = [d[4] for d in dec if d[3] == "M"]
    ratios = [d[1] for d in dec]
    return {
        "target": target, "cells": [tuple(map(int, c)) for c in cells], "rooms": true_rooms,
        "inside": log.inside, "correlated": [(c, round(d, 2)) for c, d in
                                             agent._mission.correlations.correlated(target)],
        "prior_x": log.prior, "first_x": ratios[0] if ratios else float("nan"),
        "last_x": ratios[-1] if ratios else float("nan"),
        "max_x": max(ratios) if ratios else float("nan"),
        "room_mass_first": dec[0][2] if dec else float("nan"),
        "room_mass_last": dec[-1][2] if dec else float("nan"),
        "room_mass_max": max(d[2] for d in dec) if dec else float("nan"),
        "limits": log.limit, "steps": steps, "true_room_share": in_true,
        "rooms_visited": dict(rooms.most_common(5)),
        "moves": kinds["M"], "stays": kinds["S"], "dones": kinds["D"],
        "move_len": float(np.mean(moves)) if moves else 0.0,
        "far_moves": sum(x >= 40 for x in moves),
        "senses": sum(1 for i, *_ in sim.senses if i in own), "in_fan": in_fan, "sensed": sensed,
        "passed_in_view": len(passed), "passed_own": sum(i in own for i in passed),
        "frames": frames, "declare_m": sim.config.sensor.declare_m,
        "view_m": nearest_view_m(sim, cells),
        "decisions": [(d[0], round(d[1], 3), round(d[2], 3), d[3], d[4], round(d[5], 3),
                       int(a[0]), int(a[1])) for d, a in zip(dec, after, strict=True)],
        "here_mass": float(np.mean([d[5] for d in dec])) if dec else float("nan"),
    }


def nearest_view_m(sim: Simulator, cells: np.ndarray) -> float:
    """The least distance (m) from a free cell whose camera, in some heading, sees a true cell."""
    ep = sim.episode
    cols, cell_m = ep.grid.shape[1], ep.grid.geometry.cell
    best = float("inf")
    for tr, tc in cells:
        for r, c in np.argwhere(sim.passable):
            d = float(np.hypot(r - tr, c - tc)) * cell_m
            if d < best and d <= sim.config.sensor.depth_m and any(
                    tr * cols + tc in sim.fan.visible_cells(sim.codes, int(r), int(c), h)
                    for h in range(8)):
                best = d
    return best


def cause_of(t: dict) -> str:
    """The first cause that applies (the module's docstring)."""
    if t["steps"] == 0:
        return CAUSES[0]
    if t["inside"] == 0:
        return CAUSES[1]
    if t["sensed"]:
        return CAUSES[2]
    if t.get("frames") and t["view_m"] > t["declare_m"]:
        return CAUSES[4]
    if t["passed_own"]:
        return CAUSES[5 if t.get("frames") else 3]
    split = split_of(t)
    return CAUSES[6 + ("prior", "cost", "local").index(max(split, key=split.get))]


def split_of(t: dict) -> dict:
    """Its search's primitives by what they came from: ``local`` in the true rooms; outside them,
    ``cost`` when the belief at the decision before put at least the uniform mass on its cells or
    more mass in the true rooms than in the robot's room (the belief pointed there, the robot stayed
    away), else ``prior`` (the belief pointed where the robot was, wrongly)."""
    split = {"prior": 0, "cost": 0, "local": 0}
    for _, x, true_mass, _, _, here_mass, outside, inside in t["decisions"]:
        split["local"] += inside
        split["cost" if x >= 1.0 or true_mass > here_mass else "prior"] += outside
    return split


def show(ref: str, trial: int, recorded: dict | None, metrics: dict, rows: list[dict]) -> None:
    total = metrics["total"]
    repro = "" if recorded is None else \
        f" reproduced={'yes' if recorded == total else f'no (bench {recorded})'}"
    print(f"\n{Path(ref).stem} trial {trial}: success={metrics['success']} steps={total['nav_steps']} "
          f"detections={total['detections']} false declarations={total.get('false_declarations', 0)}"
          f"{repro}")
    for t in rows:
        print(f"  {t['target']} at {t['cells'][:3]} in {t['rooms']} (in belief {t['inside']}/"
              f"{len(t['cells'])}); correlated {t['correlated']}")
        print(f"    x uniform: prior {t['prior_x']:.2f}, first {t['first_x']:.2f}, max {t['max_x']:.2f},"
              f" last {t['last_x']:.2f}; true-room mass first {t['room_mass_first']:.2f}"
              f" max {t['room_mass_max']:.2f} last {t['room_mass_last']:.2f}")
        dec = t["decisions"]
        over_time = [(d[0], d[1], d[2]) for d in dec[::max(1, len(dec) // 8)]]
        print(f"    belief over time (step, x uniform, true-room mass): {over_time}")
        print(f"    its searches: limits {t['limits']}, {t['steps']} primitives, "
              f"{t['true_room_share']:.0%} in the true rooms, by room {t['rooms_visited']}")
        print(f"    decisions: {t['moves']} MoveTopo (mean {t['move_len']:.0f} cells, {t['far_moves']}"
              f" >= 40), {t['stays']} Stay, {t['dones']} Done; {t['senses']} Senses; in a Sense's fan:"
              f" {t['in_fan']}; poses holding it unsensed: {t['passed_in_view']}"
              f" ({t['passed_own']} in its own search)")
        print(f"    mean belief mass in the robot's room at its decisions: {t['here_mass']:.2f};"
              f" its primitives misled / kept away / in the true rooms:"
              f" {' / '.join(map(str, split_of(t).values()))}")
        print(f"    nearest free cell that sees it: {t.get('view_m', float('nan')):.2f} m")
        print(f"    cause: {t['cause']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=Path, help="a bench's episodes.jsonl: its failed rows")
    parser.add_argument("--houses", nargs="*", default=())
    parser.add_argument("--generate", type=int)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--only", nargs="*", default=(), help="HOUSE:TRIAL (house name)")
    parser.add_argument("--agent-option", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--json", type=Path, help="write one record per missed target here")
    parser.add_argument("--from-json", type=Path, help="summarise records written by --json")
    args = parser.parse_args()
    if args.from_json:
        records = [json.loads(line) for line in args.from_json.read_text().splitlines()]
        for r in records:
            r["cause"] = cause_of(r)
        summarise(records)
        return
    options, step_limit, num_targets = {}, 2000, 3
    todo: list[tuple[str, int, dict | None]] = []
    if args.episodes:
        settings = args.episodes.with_name("bench.json")
        if settings.exists():
            bench = json.loads(settings.read_text())
            options.update(bench.get("agent_options", {}).get("cos-pomdp", {}))
            step_limit, num_targets = bench["step_limit"], bench["num_targets"]
        for line in args.episodes.read_text().splitlines():
            r = json.loads(line)
            if r["method"] == "cos-pomdp" and not r["success"]:
                todo.append((r["house_ref"], int(r["trial"]), r["total"]))
    else:
        refs = house_refs(args.houses, args.generate)
        todo = [(ref, t, None) for ref in refs for t in range(args.trials)]
    for kv in args.agent_option:
        key, value = kv.split("=", 1)
        try:
            options[key] = json.loads(value)
        except json.JSONDecodeError:
            options[key] = value
    if args.only:
        todo = [x for x in todo if f"{Path(x[0]).stem}:{x[1]}" in args.only]
    config = BenchConfig(methods=("cos-pomdp",), agent_options={"cos-pomdp": options},
                         step_limit=step_limit, num_targets=num_targets)
    records = []
    for ref, trial, recorded in todo:
        metrics, agent = rerun(ref, trial, config)
        if metrics["success"]:
            if recorded is not None:
                print(f"\n{Path(ref).stem} trial {trial}: succeeded on the rerun (bench {recorded})")
            continue
        rows = [report(agent.sim, agent, t["type"]) for t in metrics["targets"] if not t["found"]]
        for row in rows:
            row["cause"] = cause_of(row)
        show(ref, trial, recorded, metrics, rows)
        for row in rows:
            records.append({"house": Path(ref).stem, "trial": trial, "reproduced":
                            recorded is None or recorded == metrics["total"], **row})
        if args.json:
            args.json.write_text("".join(json.dumps(r) + "\n" for r in records))
    summarise(records)


def summarise(records: list[dict]) -> None:
    """The table of causes: per missed target, and per episode by its first missed target."""
    causes = Counter(r["cause"] for r in records)
    episodes = Counter()
    for (_, _), group in _by_episode(records).items():
        episodes[group[0]["cause"]] += 1
    print(f"\n{len(_by_episode(records))} failed episodes, {len(records)} missed targets")
    print("| cause | missed targets | episodes (first missed target) |\n|---|---|---|")
    for cause in CAUSES:
        if causes[cause]:
            print(f"| {cause} | {causes[cause]} | {episodes[cause]} |")
    print("\n| episode | target | cause | x uniform | primitives | misled / away / in (%) | mass here "
          "| MoveTopo / Stay / Sense | unsensed in view |\n|---|---|---|---|---|---|---|---|---|")
    for t in records:
        split = split_of(t)
        shares = " / ".join(f"{100 * v / max(sum(split.values()), 1):.0f}" for v in split.values())
        print(f"| {_short(t['house'])} t{t['trial']} | {t['target']} | {t['cause'].split(':')[0]} "
              f"| {t['prior_x']:.2f} / {t['max_x']:.2f} | {t['steps']} | {shares} "
              f"| {t['here_mass']:.2f} | {t['moves']} ({t['move_len']:.0f}) / {t['stays']} / "
              f"{t['senses']} | {t['passed_own']} ({t['passed_in_view']}) |")


def _short(house: str) -> str:
    """train_1, idx3, g10000: the house names of the docs' tables."""
    if house.startswith("generated-"):
        return "g" + house.removeprefix("generated-")
    for part in ("train_1", "idx3", "idx4"):
        if part in house:
            return part
    return house


def _by_episode(records: list[dict]) -> dict:
    out: dict = {}
    for r in records:
        out.setdefault((r["house"], r["trial"]), []).append(r)
    return out


if __name__ == "__main__":
    main()
