"""``interpomdp house``: look at a house (``info``), check it (``validate``), draw it (``render``),
compare generated houses with real ones (``compare``).

A house is a ProcTHOR JSON file or a generator seed (``--generate SEED``). Every problem with a
house is reported on one line naming the file (or seed) and the problem.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from interpomdp.errors import ConfigError, HouseError, did_you_mean
from interpomdp.world.compare import MAX_SPLITS
from interpomdp.world.episode import observable_objects
from interpomdp.world.grid import CELL_M, HouseGrid
from interpomdp.world.house import House
from interpomdp.world.procthor import load_house
from interpomdp.world.visibility import DEPTH_M

ROOM_MODES = ("real", "default")  # house compare --rooms


def register(subparsers: argparse._SubParsersAction) -> None:
    house = subparsers.add_parser("house", help="inspect, validate and render houses",
                                  description=__doc__)
    sub = house.add_subparsers(dest="house_command", metavar="ACTION", required=True)

    info = sub.add_parser("info", help="rooms, connectivity, furniture, objects, grid size")
    _add_source(info)
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.add_argument("--cell", type=float, default=CELL_M, help="grid cell size, metres")
    info.set_defaults(func=info_command)

    validate = sub.add_parser(
        "validate", help="load, rasterise and check houses; exit 1 if any is unusable",
        description="Load and rasterise each house, check that every room is reachable and list "
                    "the objects no reachable cell can see. Prints one line per house.")
    validate.add_argument("paths", nargs="*", type=Path, metavar="PATH", help="house JSON files")
    validate.add_argument("--generate", type=int, nargs="+", default=[], metavar="SEED",
                          help="generated houses to check as well")
    validate.add_argument("--cell", type=float, default=CELL_M, help="grid cell size, metres")
    validate.add_argument("--depth", type=float, default=DEPTH_M,
                          help="camera depth in metres for the observability check")
    validate.add_argument("--strict", action="store_true",
                          help="an object no reachable cell can see makes the house invalid")
    validate.set_defaults(func=validate_command)

    render = sub.add_parser("render", help="draw a top-down picture of a house as PNG")
    _add_source(render)
    render.add_argument("--out", type=Path, required=True, metavar="FILE.png")
    render.add_argument("--cell", type=float, default=CELL_M, help="grid cell size, metres")
    render.set_defaults(func=render_command)

    compare = sub.add_parser(
        "compare", help="compare generated houses with a folder of real ones",
        description="Generate houses and compare them with the real house JSON files of a folder: "
                    "rooms, furniture and small objects per house and per room type, object-type "
                    "coverage, the total-variation distance of the type distributions, room areas "
                    "per room type, house areas per room count, the distance of P(receptacle | "
                    "object type) and the receptacles that hold each object type; each figure "
                    "beside the same figure between halves of the real houses, for scale.")
    compare.add_argument("--generate", type=int, required=True, metavar="N",
                         help="how many houses to generate (seeds FIRST_SEED .. FIRST_SEED+N-1)")
    compare.add_argument("--houses", type=Path, required=True, metavar="DIR",
                         help="folder of real ProcTHOR house JSON files")
    compare.add_argument("--first-seed", type=int, default=0, metavar="SEED")
    compare.add_argument("--rooms", default="real", metavar="{real,default}",
                         help="real: generated house i has as many rooms as real house i mod M, "
                              "so like is compared with like; default: the generator's own room "
                              "counts (8-12)")
    compare.add_argument("--splits", type=int, default=MAX_SPLITS, metavar="N",
                         help="split-half figures over every split of the real houses into halves, "
                              "or N of them drawn at random (seeded) when there are more "
                              f"(default {MAX_SPLITS})")
    compare.add_argument("--json", action="store_true", help="print one JSON object")
    compare.set_defaults(func=compare_command)


def _add_source(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("path", nargs="?", type=Path, metavar="PATH", help="a house JSON file")
    source.add_argument("--generate", type=int, metavar="SEED", help="a generated house instead")


# -- loading -------------------------------------------------------------------------------------


def _load(path: Path | None, seed: int | None) -> tuple[House, str]:
    """The house and how to name it in messages (its path, or ``generated house SEED``)."""
    if path is not None:
        return load_house(path), str(path)
    from interpomdp.world.generator import generated_house

    label = f"generated house {seed}"
    try:
        return generated_house(seed), label
    except HouseError as exc:
        raise HouseError(f"{label}: {str(exc).removeprefix(f'generated-{seed}: ')}") from None


def checked_grid(house: House, label: str, cell: float) -> tuple[HouseGrid, np.ndarray]:
    """Rasterise and check connectivity; the grid and the cells reachable with the house's own
    floor obstacles in place. Raises :class:`HouseError` naming ``label``."""

    def problem(exc: HouseError) -> str:
        return str(exc).removeprefix(f"{house.name}: ")

    try:
        grid = HouseGrid.from_house(house, cell)
        grid.check_connected()
    except HouseError as exc:
        raise HouseError(f"{label}: {problem(exc)}") from None
    try:
        reachable = grid.check_connected(grid.free & (grid.obstacle < 0))
    except HouseError as exc:
        raise HouseError(f"{label}: with its floor objects in place: {problem(exc)}") from None
    return grid, reachable


# -- info ----------------------------------------------------------------------------------------


def house_summary(house: House, grid: HouseGrid, label: str) -> dict:
    """Everything ``house info --json`` prints, with stable keys."""
    cell = grid.geometry.cell
    connections = [{"id": c.id, "rooms": list(c.rooms), "kind": c.kind,
                    "width_m": round(c.width, 3)} for c in house.connections]
    graph = house.room_graph()
    rooms = [{"id": r.id, "type": r.type, "area_m2": round(r.area, 2),
              "neighbours": sorted(graph.get(r.id, ()))} for r in house.rooms]
    objects_on: dict[str, list[str]] = {f.id: [] for f in house.furniture}
    on_floor: list[str] = []
    for o in house.objects:
        (objects_on[o.parent] if o.parent in objects_on else on_floor).append(o.type)
    return {
        "house": label,
        "name": house.name,
        "num_rooms": len(house.rooms),
        "rooms": rooms,
        "room_types": {t: sum(r.type == t for r in house.rooms)
                       for t in sorted({r.type for r in house.rooms})},
        "num_connections": len(connections),
        "connections": connections,
        "num_furniture": len(house.furniture),
        "furniture": [{"id": f.id, "type": f.type, "asset_id": f.asset_id, "room": f.room}
                      for f in house.furniture],
        "num_objects": len(house.objects),
        "objects_on": objects_on,
        "objects_on_floor": on_floor,
        "num_obstacles": len(house.obstacles),
        "obstacles": [{"id": o.id, "type": o.type, "room": o.room} for o in house.obstacles],
        "grid": {
            "cell_m": cell,
            "rows": grid.shape[0],
            "cols": grid.shape[1],
            "origin": [round(v, 4) for v in grid.geometry.origin],
            "free_cells": int(grid.free.sum()),
            "wall_cells": int(grid.wall.sum()),
            "opening_cells": int(grid.opening.sum()),
            "furniture_cells": int((grid.furniture >= 0).sum()),
            "obstacle_cells": int((grid.obstacle >= 0).sum()),
        },
    }


def info_command(args: argparse.Namespace) -> int:
    house, label = _load(args.path, args.generate)
    grid, _ = checked_grid(house, label, args.cell)
    summary = house_summary(house, grid, label)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print("\n".join(_info_lines(summary)))
    return 0


def _info_lines(s: dict) -> Iterator[str]:
    g = s["grid"]
    types = ", ".join(f"{n} {t}" for t, n in s["room_types"].items())
    yield f"{s['house']}: {s['num_rooms']} rooms ({types})"
    yield (f"grid: {g['rows']} x {g['cols']} cells of {g['cell_m']} m; {g['free_cells']} free, "
           f"{g['furniture_cells']} furniture, {g['obstacle_cells']} obstacle")
    yield "rooms:"
    for r in s["rooms"]:
        neighbours = ", ".join(r["neighbours"])
        yield f"  {r['id']:<10} {r['type']:<11} {r['area_m2']:6.1f} m²  -> {neighbours}"
    yield f"connections ({s['num_connections']}):"
    for c in s["connections"]:
        yield f"  {c['rooms'][0]} <-> {c['rooms'][1]}  {c['kind']:<4} {c['width_m']:.2f} m"
    yield f"furniture ({s['num_furniture']}):"
    for f in s["furniture"]:
        on = s["objects_on"][f["id"]]
        yield f"  {f['id']:<28} {f['type']:<16} {f['room'] or '-':<8} {', '.join(on)}".rstrip()
    if s["objects_on_floor"]:
        yield f"on the floor: {', '.join(s['objects_on_floor'])}"
    yield f"obstacles ({s['num_obstacles']}):"
    for o in s["obstacles"]:
        yield f"  {o['id']:<28} {o['type']:<16} {o['room'] or '-'}"


# -- validate ------------------------------------------------------------------------------------


def validate_command(args: argparse.Namespace) -> int:
    if not args.paths and not args.generate:
        raise ConfigError("give at least one house file or --generate SEED")
    if not args.depth > 0:
        raise ConfigError(f"--depth must be positive, got {args.depth}")
    sources = [(p, None) for p in args.paths] + [(None, s) for s in args.generate]
    invalid = 0
    for path, seed in sources:
        try:
            print(_validate_one(path, seed, args.cell, args.depth, args.strict))
        except HouseError as exc:
            invalid += 1
            print(str(exc).replace("\n", " "), file=sys.stderr)
    return 1 if invalid else 0


def _validate_one(path: Path | None, seed: int | None, cell: float, depth_m: float,
                  strict: bool) -> str:
    house, label = _load(path, seed)
    grid, reachable = checked_grid(house, label, cell)
    if not house.objects:
        raise HouseError(f"{label}: no small objects: nothing to search for")
    seen = observable_objects(grid, grid.obstacle, reachable, depth_m / cell)
    hidden = [house.objects[i].id for i in np.flatnonzero(~seen)]
    if not seen.any():
        raise HouseError(f"{label}: no object can be seen from any reachable cell")
    if hidden and strict:
        raise HouseError(f"{label}: {len(hidden)} object(s) cannot be seen from any reachable "
                         f"cell: {', '.join(hidden)}")
    note = f"; not observable: {', '.join(hidden)}" if hidden else ""
    return (f"{label}: ok ({len(house.rooms)} rooms, {len(house.furniture)} furniture, "
            f"{len(house.objects)} objects, grid {grid.shape[0]} x {grid.shape[1]}{note})")


# -- render --------------------------------------------------------------------------------------


def render_command(args: argparse.Namespace) -> int:
    from interpomdp.viz.house import render_house

    house, label = _load(args.path, args.generate)
    grid, _ = checked_grid(house, label, args.cell)
    out = render_house(house, args.out, grid)
    print(out)
    return 0


# -- compare -------------------------------------------------------------------------------------


def compare_command(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from interpomdp.world.compare import compare
    from interpomdp.world.generator import GeneratorConfig, generated_house

    if args.generate < 1:
        raise ConfigError(f"--generate must be at least 1, got {args.generate}")
    if args.rooms not in ROOM_MODES:
        raise ConfigError(f"--rooms must be one of {', '.join(ROOM_MODES)}, got "
                          f"{args.rooms!r}{did_you_mean(args.rooms, ROOM_MODES)}")
    if args.first_seed < 0:
        raise ConfigError(f"--first-seed must be non-negative, got {args.first_seed}")
    if args.splits < 1:
        raise ConfigError(f"--splits must be at least 1, got {args.splits}")
    if not args.houses.is_dir():
        raise ConfigError(f"--houses {args.houses}: not a folder")
    paths = sorted(args.houses.glob("*.json"))
    if len(paths) < 2:
        raise ConfigError(f"--houses {args.houses}: need at least 2 house JSON files, "
                          f"found {len(paths)}")
    real = [load_house(p) for p in paths]
    generated = []
    for i in tqdm(range(args.generate), desc="generate", unit="house", dynamic_ncols=True,
                  disable=not sys.stderr.isatty()):
        config = GeneratorConfig()
        if args.rooms == "real":
            n = len(real[i % len(real)].rooms)
            config = GeneratorConfig(min_rooms=n, max_rooms=n)
        generated.append(generated_house(args.first_seed + i, config))
    result = compare(real, generated, max_splits=args.splits)
    result["settings"] = {"houses": str(args.houses), "generate": args.generate,
                          "first_seed": args.first_seed, "rooms": args.rooms,
                          "splits": args.splits}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print("\n".join(_compare_lines(result)))
    return 0


def _compare_lines(c: dict) -> Iterator[str]:
    r, g = c["real"], c["generated"]
    yield (f"{r['houses']} real houses ({c['settings']['houses']}) vs {g['houses']} generated "
           f"(seeds {c['settings']['first_seed']}.., rooms: {c['settings']['rooms']})")
    yield ""
    yield f"{'per house':<28}{'real':>9}{'generated':>11}{'ratio':>8}"
    for key, name in (("rooms_per_house", "rooms"), ("furniture_per_house", "furniture"),
                      ("objects_per_house", "small objects")):
        yield f"  {name:<26}{r[key]:>9.1f}{g[key]:>11.1f}{g[key] / r[key]:>8.2f}"
    for t, rt in r["per_room_type"].items():
        gt = g["per_room_type"][t]
        for key, name in (("rooms_per_house", "rooms"), ("objects_per_house", "objects"),
                          ("objects_per_room", "objects per room")):
            ratio = f"{gt[key] / rt[key]:>8.2f}" if rt[key] else f"{'-':>8}"
            yield f"  {t + ' ' + name:<26}{rt[key]:>9.1f}{gt[key]:>11.1f}{ratio}"
    yield ""
    yield (f"object types: real {r['object_types']}, generated {g['object_types']}; coverage "
           f"{c['coverage']:.3f} of real instances")
    if c["missing_types"]:
        yield f"  never generated: {', '.join(c['missing_types'])}"
    h = c["real_split_half_tv"]
    yield (f"type distribution TV distance: {c['type_tv_distance']:.3f} (generated vs real); "
           f"{c['generated_to_real_half_tv']:.3f} generated vs half the real houses; "
           f"real half vs half {h['mean']:.3f} (range {h['min']:.3f}-{h['max']:.3f} over "
           f"{_splits(h)})")
    p = c["real_split_half_placement_tv"]
    yield (f"placement TV distance, P(receptacle | object type) weighted by real counts: "
           f"{c['placement_tv_distance']:.3f} (generated vs real); real half vs half "
           f"{p['mean']:.3f} (range {p['min']:.3f}-{p['max']:.3f})")
    yield ""
    yield (f"{'room area, m²':<16}{'real mean':>10}{'quartiles':>18}{'generated':>11}"
           f"{'quartiles':>18}{'ratio':>7}{'real halves':>13}")
    for t, entry in c["room_area"].items():
        ra, ga = entry["real"], entry["generated"]
        if ra is None or ga is None:
            continue
        half = entry["real_split_half_rel_diff"]
        yield (f"  {t:<14}{ra['mean']:>10.1f}{_quartiles(ra):>18}{ga['mean']:>11.1f}"
               f"{_quartiles(ga):>18}{entry['ratio']:>7.2f}"
               f"{'±' + format(half * 100, '.0f') + ' %' if half is not None else '-':>13}")
    a = c["house_area"]
    yield (f"  {'whole house':<14}{a['real']['mean']:>10.1f}{_quartiles(a['real']):>18}"
           f"{a['generated']['mean']:>11.1f}{_quartiles(a['generated']):>18}{a['ratio']:>7.2f}"
           f"{'±' + format(a['real_split_half_rel_diff'] * 100, '.0f') + ' %':>13}")
    for k, entry in a["by_rooms"].items():
        ga = entry["generated"]
        gen = f"{ga['mean']:>11.1f}{_quartiles(ga):>18}{entry['ratio']:>7.2f}" if ga else ""
        yield (f"  {f'{k}-room house':<14}{entry['real']['mean']:>10.1f}"
               f"{_quartiles(entry['real']):>18}{gen}  ({entry['real']['n']} real)")
    yield ""
    yield "receptacles holding each object type (share of instances, real | generated):"
    total = r["type_counts"]
    for t in sorted(c["receptacles"], key=lambda t: -total.get(t, 0)):
        entry = c["receptacles"][t]

        def shares(counts: dict) -> str:
            n = sum(counts.values())
            return ", ".join(f"{k} {v / n:.2f}" for k, v in list(counts.items())[:3]) or "-"

        yield f"  {t:<16}{shares(entry['real'])}  |  {shares(entry['generated'])}"


def _splits(h: dict) -> str:
    return (f"{h['splits']} of {h['of']} splits, drawn at random" if h["sampled"]
            else f"{h['splits']} splits")


def _quartiles(s: dict) -> str:
    return f"{s['q25']:.1f}-{s['median']:.1f}-{s['q75']:.1f}"
