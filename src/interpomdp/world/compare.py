"""How alike two sets of houses are: rooms, room and house areas, furniture and small objects per
house and per room type, the object-type vocabulary, and which receptacles hold each object type.

:func:`compare` is what ``interpomdp house compare`` prints. Its distances are total-variation
distances (half the L1 distance, 0 = identical, 1 = disjoint) between pooled frequencies; the
placement distance is the TV distance of P(receptacle type | object type) per object type, averaged
with the reference side's object counts as weights. Small samples of houses differ from each other
by chance alone, so :func:`compare` also reports each figure between two halves of the reference
set (every split into halves, or ``max_splits`` of them drawn with a seeded generator when there
are more), the scale against which a generated-vs-real figure should be read.
"""

from __future__ import annotations

from collections import Counter
from itertools import combinations
from math import comb

import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.world.house import House

ROOM_TYPES = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")
FLOOR = "(floor)"  # the receptacle of an object that lies on the floor
MAX_SPLITS = 200  # split-half figures: at most this many splits, sampled when there are more


def house_statistics(houses: list[House]) -> dict:
    """Means per house (and per room of each type), areas, pooled type and receptacle counts."""
    if not houses:
        raise ConfigError("no houses to describe")
    n = len(houses)
    rooms: Counter = Counter()
    furniture: Counter = Counter()
    objects: Counter = Counter()
    areas: dict[str, list[float]] = {t: [] for t in ROOM_TYPES}
    house_areas: dict[int, list[float]] = {}
    for h in houses:
        room_type = {r.id: r.type for r in h.rooms}
        rooms.update(r.type for r in h.rooms)
        furniture.update(room_type.get(f.room) for f in h.furniture)
        objects.update(room_type.get(o.room) for o in h.objects)
        for r in h.rooms:
            areas.setdefault(r.type, []).append(r.area)
        house_areas.setdefault(len(h.rooms), []).append(sum(r.area for r in h.rooms))
    types = _type_counts(houses)
    per_type = {}
    for t in ROOM_TYPES:
        per_type[t] = {
            "rooms_per_house": rooms[t] / n,
            "furniture_per_house": furniture[t] / n,
            "objects_per_house": objects[t] / n,
            "objects_per_room": objects[t] / rooms[t] if rooms[t] else 0.0,
            "area_m2": _summary(areas[t]),
        }
    return {
        "houses": n,
        "rooms_per_house": sum(rooms.values()) / n,
        "furniture_per_house": sum(furniture.values()) / n,
        "objects_per_house": sum(objects.values()) / n,
        "house_area_m2": _summary([a for v in house_areas.values() for a in v]),
        "house_area_by_rooms": {k: _summary(v) for k, v in sorted(house_areas.items())},
        "per_room_type": per_type,
        "object_types": len(types),
        "type_counts": dict(types.most_common()),
        "receptacles": {t: dict(c.most_common()) for t, c in sorted(_holders(houses).items())},
    }


def _summary(values: list[float]) -> dict | None:
    """Mean and quartiles, in m² rounded to 0.1; None for no values."""
    if not values:
        return None
    q25, q50, q75 = np.percentile(values, [25, 50, 75])
    return {"n": len(values), "mean": round(float(np.mean(values)), 1), "q25": round(float(q25), 1),
            "median": round(float(q50), 1), "q75": round(float(q75), 1)}


def tv_distance(a: Counter | dict, b: Counter | dict) -> float:
    """Total-variation distance between two count tables, as frequency distributions."""
    na, nb = sum(a.values()), sum(b.values())
    if not na or not nb:
        return 1.0 if na or nb else 0.0
    return 0.5 * sum(abs(a.get(k, 0) / na - b.get(k, 0) / nb) for k in set(a) | set(b))


def placement_tv(reference: dict[str, Counter | dict], other: dict[str, Counter | dict]) -> float:
    """TV distance of P(receptacle type | object type), averaged over the object types both sides
    have, weighted by the reference side's count of each type."""
    shared = [t for t in reference if t in other and sum(reference[t].values())]
    weights = np.array([sum(reference[t].values()) for t in shared], float)
    if not weights.sum():
        return 1.0
    distances = np.array([tv_distance(reference[t], other[t]) for t in shared])
    return float(weights @ distances / weights.sum())


def _type_counts(houses: list[House]) -> Counter:
    return Counter(o.type for h in houses for o in h.objects)


def _holders(houses: list[House]) -> dict[str, Counter]:
    """Object type -> counts of the receptacle types that hold it (``FLOOR`` for none)."""
    holders: dict[str, Counter] = {}
    for h in houses:
        by_id = h.furniture_by_id()
        for o in h.objects:
            holder = by_id[o.parent].type if o.parent in by_id else FLOOR
            holders.setdefault(o.type, Counter())[holder] += 1
    return holders


def _area_means(houses: list[House]) -> tuple[dict[str, float], float]:
    """Mean room area per room type (types present) and mean house area."""
    areas: dict[str, list[float]] = {}
    for h in houses:
        for r in h.rooms:
            areas.setdefault(r.type, []).append(r.area)
    return ({t: float(np.mean(v)) for t, v in areas.items()},
            float(np.mean([sum(r.area for r in h.rooms) for h in houses])))


def split_halves(n: int, max_splits: int = MAX_SPLITS,
                 rng: np.random.Generator | None = None) -> list[tuple[int, ...]]:
    """One half of each split of ``n`` items into halves (``n // 2`` items): all splits, each once,
    when there are at most ``max_splits``, else ``max_splits`` distinct ones drawn from ``rng``."""
    if n < 2:
        raise ConfigError(f"need at least 2 houses to split into halves, got {n}")
    total = comb(n, n // 2) // (2 if n % 2 == 0 else 1)
    if total <= max_splits:
        return [half for half in combinations(range(n), n // 2) if n % 2 or 0 in half]
    rng = rng or np.random.default_rng(0)
    seen: set[tuple[int, ...]] = set()
    out = []
    while len(out) < max_splits:
        half = tuple(sorted(rng.choice(n, n // 2, replace=False).tolist()))
        if n % 2 == 0 and 0 not in half:
            half = tuple(i for i in range(n) if i not in half)
        if half not in seen:
            seen.add(half)
            out.append(half)
    return out


def split_half_distances(houses: list[House], max_splits: int = MAX_SPLITS,
                         seed: int = 0) -> list[float]:
    """The type-distribution distance between the two halves of each split of ``houses``."""
    return [tv_distance(_type_counts(a), _type_counts(b))
            for a, b in _pairs(houses, split_halves(len(houses), max_splits,
                                                    np.random.default_rng(seed)))]


def _pairs(houses: list[House], halves: list[tuple[int, ...]]):
    for half in halves:
        yield ([houses[i] for i in half], [h for i, h in enumerate(houses) if i not in half])


def _spread(values: list[float], splits: int, total: int) -> dict:
    return {"splits": splits, "of": total, "sampled": splits < total,
            "mean": float(np.mean(values)), "min": float(min(values)), "max": float(max(values))}


def compare(real: list[House], generated: list[House], max_splits: int = MAX_SPLITS,
            seed: int = 0) -> dict:
    """Everything ``house compare --json`` prints: both sides' statistics and what differs, each
    difference beside the same figure between halves of ``real`` (``max_splits`` splits at most,
    drawn with ``seed`` when there are more)."""
    if len(real) < 2:
        raise ConfigError(f"need at least 2 real houses to compare against, got {len(real)}")
    if max_splits < 1:
        raise ConfigError(f"max_splits must be at least 1, got {max_splits}")
    r, g = house_statistics(real), house_statistics(generated)
    real_types, gen_types = _type_counts(real), _type_counts(generated)
    covered = sum(c for t, c in real_types.items() if t in gen_types)
    n = len(real)
    total = comb(n, n // 2) // (2 if n % 2 == 0 else 1)
    halves = list(_pairs(real, split_halves(n, max_splits, np.random.default_rng(seed))))
    real_holders, gen_holders = _holders(real), _holders(generated)
    half_type, half_placement, half_area, half_house = [], [], {t: [] for t in ROOM_TYPES}, []
    to_halves = []
    for a, b in halves:
        half_type.append(tv_distance(_type_counts(a), _type_counts(b)))
        half_placement.append(placement_tv(_holders(a), _holders(b)))
        (area_a, house_a), (area_b, house_b) = _area_means(a), _area_means(b)
        for t in ROOM_TYPES:
            if t in area_a and t in area_b:
                half_area[t].append(abs(area_a[t] / area_b[t] - 1))
        half_house.append(abs(house_a / house_b - 1))
        to_halves.extend(tv_distance(gen_types, _type_counts(side)) for side in (a, b))
    ratios = {t: (g["per_room_type"][t]["objects_per_house"]
                  / r["per_room_type"][t]["objects_per_house"])
              for t in ROOM_TYPES if r["per_room_type"][t]["objects_per_house"]}
    areas = {}
    for t in ROOM_TYPES:
        ra, ga = r["per_room_type"][t]["area_m2"], g["per_room_type"][t]["area_m2"]
        areas[t] = {"real": ra, "generated": ga,
                    "ratio": round(ga["mean"] / ra["mean"], 3) if ra and ga else None,
                    "real_split_half_rel_diff": (round(float(np.mean(half_area[t])), 3)
                                                 if half_area[t] else None)}
    by_rooms = {k: {"real": v, "generated": g["house_area_by_rooms"].get(k),
                    "ratio": (round(g["house_area_by_rooms"][k]["mean"] / v["mean"], 3)
                              if k in g["house_area_by_rooms"] else None)}
                for k, v in r["house_area_by_rooms"].items()}
    receptacles = {}
    for t in sorted(set(r["receptacles"]) | set(g["receptacles"])):
        a, b = r["receptacles"].get(t, {}), g["receptacles"].get(t, {})
        receptacles[t] = {"real": a, "generated": b,
                          "tv_distance": round(tv_distance(a, b), 4) if a and b else None}
    return {
        "real": r,
        "generated": g,
        "coverage": covered / sum(real_types.values()) if real_types else 1.0,
        "missing_types": sorted(t for t in real_types if t not in gen_types),
        "extra_types": sorted(t for t in gen_types if t not in real_types),
        "objects_per_house_ratio": g["objects_per_house"] / r["objects_per_house"],
        "objects_per_house_ratio_by_room_type": ratios,
        "room_area": areas,
        "house_area": {"real": r["house_area_m2"], "generated": g["house_area_m2"],
                       "ratio": round(_area_means(generated)[1] / _area_means(real)[1], 3),
                       "real_split_half_rel_diff": round(float(np.mean(half_house)), 3),
                       "by_rooms": by_rooms},
        "type_tv_distance": tv_distance(real_types, gen_types),
        "real_split_half_tv": _spread(half_type, len(halves), total),
        "generated_to_real_half_tv": float(np.mean(to_halves)),
        "placement_tv_distance": placement_tv(real_holders, gen_holders),
        "real_split_half_placement_tv": _spread(half_placement, len(halves), total),
        "receptacles": receptacles,
    }
