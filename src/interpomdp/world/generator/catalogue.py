"""The asset tables as the furnishing passes use them: furniture and clutter per room type from
``placement-annotations.json``, small objects per receptacle from ``receptacles.json``."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from interpomdp.world.assets import Asset, AssetDatabase

ANNOTATION_KEY = {"Kitchen": "inKitchens", "LivingRoom": "inLivingRooms", "Bedroom": "inBedrooms",
                  "Bathroom": "inBathrooms"}

# Furniture the annotations leave out or rate too low for a room to make sense (ProcTHOR has the
# same kind of required core), and the types that stand in the middle of a room, not at a wall.
REQUIRED = {"Kitchen": ("Fridge", "CounterTop"), "LivingRoom": ("Sofa",), "Bedroom": ("Bed",),
            "Bathroom": ("Toilet", "Sink")}
COMPANION_ONLY = ("Chair",)  # chairs come with dining tables and desks (and as clutter)
NOT_FURNITURE = ("Television", "Cart")
EXTRA_CLUTTER = {"HousePlant": 1, "Chair": 1}  # on ProcTHOR floors though not flagged onFloor

# ProcTHOR's small-object sampler (allenai/procthor, generation/small_objects.py), as values: each
# (receptacle, object type) pair that the room type allows is kept with probability
# p + parent bias + child bias + a per-house bias, then gets 1 + Geometric(p) instances, at most 3.
PARENT_BIAS = {"Chair": 0.0, "ArmChair": 0.0, "ShelvingUnit": 0.4}  # receptacle type; else 0.2
DEFAULT_PARENT_BIAS = 0.2
CHILD_BIAS = {"HousePlant": 0.25, "Basketball": 0.2, "SprayBottle": 0.2, "Pot": 0.1, "Pan": 0.1,
              "Bowl": 0.05, "BaseballBat": 0.1}
HOUSE_PLANT_MAX_HEIGHT = 0.75  # metres: taller plants stand on the floor, never on furniture


@dataclass(frozen=True, eq=False)
class Catalogue:
    assets: AssetDatabase
    by_type: dict[str, list[Asset]]
    doorways: list[Asset]
    furniture: dict[str, list[tuple[str, int]]]  # room type -> [(furniture type, frequency 1-2)]
    clutter: dict[str, tuple[list[str], np.ndarray]]  # room type -> (types, probabilities)
    receptacles: dict[str, dict[str, float]]  # receptacle type -> {object type: p}
    # (room type, receptacle type) -> (object types the room allows, their p, their keep threshold)
    spawn: dict[tuple[str, str], tuple[list[str], np.ndarray, np.ndarray]]
    small: dict[str, list[Asset]]  # object type -> the assets that may stand on a receptacle
    multiple: frozenset[str]  # object types a room may hold more than one of

    def allowed_in(self, obj_type: str, room_type: str) -> bool:
        """Whether the annotations put ``obj_type`` in rooms of ``room_type`` at all."""
        return (self.assets.placement[ANNOTATION_KEY[room_type]].get(obj_type) or 0) > 0

    @lru_cache(maxsize=256)  # noqa: B019 (a catalogue lives as long as its asset database)
    def fitting(self, obj_type: str, small: bool = False) -> list[Asset]:
        """Assets of a type usable as furniture; ``small``: the smaller half (for a retry)."""
        options = [a for a in self.by_type.get(obj_type, []) if _fits(a)]
        if small and options:
            areas = np.array([a.size[0] * a.size[2] for a in options])
            options = [a for a, s in zip(options, areas, strict=True) if s <= np.median(areas)]
        return options


@lru_cache(maxsize=4)
def catalogue(assets: AssetDatabase) -> Catalogue:
    placement = assets.placement
    types = sorted(assets.types)
    by_type = {t: assets.assets_of_type(t) for t in types}
    furniture, clutter = {}, {}
    for room, key in ANNOTATION_KEY.items():
        freq = placement[key]
        on_floor = [t for t in types if placement["onFloor"].get(t) and (freq.get(t) or 0) > 0]
        kinematic = [t for t in on_floor if placement["isKinematic"].get(t)
                     and t not in COMPANION_ONLY + NOT_FURNITURE + REQUIRED[room]]
        # big pieces first, so they find a wall before the small ones take it
        kinematic.sort(key=lambda t: -np.median([a.size[0] * a.size[2] for a in by_type[t]]))
        furniture[room] = [(t, int(freq[t])) for t in kinematic]
        loose = {t: float(freq[t]) for t in on_floor if not placement["isKinematic"].get(t)}
        if room != "Bathroom":
            loose.update({t: w for t, w in EXTRA_CLUTTER.items() if t not in loose})
        names = sorted(loose)
        weights = np.array([loose[t] for t in names])
        clutter[room] = (names, weights / weights.sum())
    small = {t: [a for a in by_type[t]
                 if t != "HousePlant" or a.size[1] < HOUSE_PLANT_MAX_HEIGHT]
             for rtable in assets.receptacles().values() for t in rtable if by_type.get(t)}
    receptacles = {rtype: {t: float(v["p"]) for t, v in sorted(table.items()) if small.get(t)}
                   for rtype, table in assets.receptacles().items()}
    spawn = {}
    for room, key in ANNOTATION_KEY.items():
        for rtype, table in receptacles.items():
            names = [t for t in table if (placement[key].get(t) or 0) > 0]
            p = np.array([table[t] for t in names])
            bias = np.array([CHILD_BIAS.get(t, 0.0) for t in names])
            spawn[(room, rtype)] = (names, p, p + bias + PARENT_BIAS.get(rtype, DEFAULT_PARENT_BIAS))
    multiple = frozenset(t for t in types if placement["multiplePerRoom"].get(t))
    doorways = [a for a in by_type.get("Doorway", []) if a.size[0] < 1.2]
    return Catalogue(assets, by_type, doorways, furniture, clutter, receptacles, spawn, small,
                     multiple)


def _fits(asset: Asset) -> bool:
    """Asset-level filters: straight counters, free-standing sinks, no giant pieces."""
    w, h, d = asset.size
    if asset.type == "CounterTop":
        return d < 0.95 and w >= 1.2
    if asset.type == "Sink":
        return 0.6 <= h <= 1.2
    return 0.05 < w <= 3.0 and 0.05 < d <= 2.6
