"""How alike two sets of houses are: rooms, furniture and small objects per house and per room type,
the object-type vocabulary, and which receptacles hold each object type.

:func:`compare` is what ``interpomdp house compare`` prints. Its distances are total-variation
distances (half the L1 distance, 0 = identical, 1 = disjoint) between pooled type frequencies.
Small samples of houses differ from each other by chance alone, so :func:`compare` also reports the
distance between halves of the reference set (every split into two halves), the scale against which
a generated-vs-real distance should be read.
"""

from __future__ import annotations

from collections import Counter
from itertools import combinations

from interpomdp.errors import ConfigError
from interpomdp.world.house import House

ROOM_TYPES = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")
FLOOR = "(floor)"  # the receptacle of an object that lies on the floor


def house_statistics(houses: list[House]) -> dict:
    """Means per house (and per room of each type) and pooled type and receptacle counts."""
    if not houses:
        raise ConfigError("no houses to describe")
    n = len(houses)
    rooms: Counter = Counter()
    furniture: Counter = Counter()
    objects: Counter = Counter()
    types: Counter = Counter()
    holders: dict[str, Counter] = {}
    for h in houses:
        room_type = {r.id: r.type for r in h.rooms}
        rooms.update(r.type for r in h.rooms)
        furniture.update(room_type.get(f.room) for f in h.furniture)
        objects.update(room_type.get(o.room) for o in h.objects)
        types.update(o.type for o in h.objects)
        by_id = h.furniture_by_id()
        for o in h.objects:
            holder = by_id[o.parent].type if o.parent in by_id else FLOOR
            holders.setdefault(o.type, Counter())[holder] += 1
    per_type = {}
    for t in ROOM_TYPES:
        per_type[t] = {
            "rooms_per_house": rooms[t] / n,
            "furniture_per_house": furniture[t] / n,
            "objects_per_house": objects[t] / n,
            "objects_per_room": objects[t] / rooms[t] if rooms[t] else 0.0,
        }
    return {
        "houses": n,
        "rooms_per_house": sum(rooms.values()) / n,
        "furniture_per_house": sum(furniture.values()) / n,
        "objects_per_house": sum(objects.values()) / n,
        "per_room_type": per_type,
        "object_types": len(types),
        "type_counts": dict(types.most_common()),
        "receptacles": {t: dict(c.most_common()) for t, c in sorted(holders.items())},
    }


def tv_distance(a: Counter | dict, b: Counter | dict) -> float:
    """Total-variation distance between two count tables, as frequency distributions."""
    na, nb = sum(a.values()), sum(b.values())
    if not na or not nb:
        return 1.0 if na or nb else 0.0
    return 0.5 * sum(abs(a.get(k, 0) / na - b.get(k, 0) / nb) for k in set(a) | set(b))


def _type_counts(houses: list[House]) -> Counter:
    return Counter(o.type for h in houses for o in h.objects)


def split_half_distances(houses: list[House]) -> list[float]:
    """The type-distribution distance between the two halves of every split of ``houses``."""
    n = len(houses)
    out = []
    for half in combinations(range(n), n // 2):
        if n % 2 == 0 and 0 not in half:
            continue  # each split once
        rest = [h for i, h in enumerate(houses) if i not in half]
        out.append(tv_distance(_type_counts([houses[i] for i in half]), _type_counts(rest)))
    return out


def compare(real: list[House], generated: list[House]) -> dict:
    """Everything ``house compare --json`` prints: both sides' statistics and what differs."""
    if len(real) < 2:
        raise ConfigError(f"need at least 2 real houses to compare against, got {len(real)}")
    r, g = house_statistics(real), house_statistics(generated)
    real_types, gen_types = _type_counts(real), _type_counts(generated)
    covered = sum(c for t, c in real_types.items() if t in gen_types)
    halves = split_half_distances(real)
    to_halves = [tv_distance(gen_types, _type_counts(list(half)))
                 for half in combinations(real, len(real) // 2)]
    ratios = {t: (g["per_room_type"][t]["objects_per_house"]
                  / r["per_room_type"][t]["objects_per_house"])
              for t in ROOM_TYPES if r["per_room_type"][t]["objects_per_house"]}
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
        "type_tv_distance": tv_distance(real_types, gen_types),
        "real_split_half_tv": {"splits": len(halves), "mean": sum(halves) / len(halves),
                               "min": min(halves), "max": max(halves)},
        "generated_to_real_half_tv": sum(to_halves) / len(to_halves),
        "receptacles": receptacles,
    }
