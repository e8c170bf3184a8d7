"""COS-POMDP's correlation model (Zheng et al., ICRA 2022): for each target, a few correlated classes
of its scene type, each "close" or "far" by the mean distance between the two classes in training
houses.

The original hand-picks, per scene type (kitchen, living room, bedroom, bathroom), five or six
classes a detector finds reliably, and uses them for every target of that scene type; a pair is
close when its mean training distance is below 2 m, far otherwise. Here a target's scene type is the
room type it is found in most often in the training houses, and that type's correlated classes are the
``CLASSES_PER_SCENE`` classes present in the largest share of its rooms (furniture and small objects
alike: large, common objects are the ones a detector finds). Distances are measured to an object's
footprint (a furniture item's rectangle, a small object's point), from each target instance to the
nearest instance of the other class in the same room (the original's scenes are single rooms),
averaged per house and then over houses.

It is knowledge learned offline from training houses (the generator's training split plus, leave one
out, real houses), so it lives here, not in the agent.
"""

from __future__ import annotations

import functools
import json
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from interpomdp.knowledge.household import HOUSEHOLD, ROOM_TYPES
from interpomdp.world.house import House, Item

log = logging.getLogger(__name__)

CLOSE_M = 2.0  # a correlated pair is "close" below this mean distance
CLASSES_PER_SCENE = 5  # correlated classes per scene type (the original's lists hold 5-6)
MIN_SUPPORT = 2  # training houses that must hold both classes of a pair
TRAINING_HOUSES = 60  # generated houses (seeds 0..59, the relation models' training split)
HOUSES_ENV = "INTERPOMDP_HOUSES"  # a folder of real training houses for the correlation model
CACHE_DIR = Path(os.environ.get("INTERPOMDP_CACHE", Path.home() / ".cache" / "interpomdp"))
FORMAT = 2  # of the cached JSON


def footprint_distance(points: np.ndarray, item: Item) -> np.ndarray:
    """Distance (m) from each (x, z) point to ``item``'s footprint rectangle (0 on or inside it)."""
    t = np.deg2rad(item.yaw)
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    local = (np.asarray(points, float) - np.asarray(item.center)) @ rot.T  # inverse of corners()
    half = np.array(item.size, float) / 2
    return np.hypot(*np.maximum(np.abs(local) - half, 0.0).T)


def _add(table: dict, key, value) -> None:
    table[key] = table.get(key, 0) + value


@dataclass(frozen=True)
class CorrelationModel:
    """Mean nearest distances between classes, and which classes each scene type holds, in the
    training houses. Held as sums and counts, so models of two house sets merge exactly.

    Attributes:
        sums / counts: per (small-object class, other class), the sum over houses of the house's
            mean nearest distance, and the number of houses holding both.
        presence: per (room type, class), the rooms of that type holding the class.
        rooms: per room type, the number of rooms.
        homes: per (small-object class, room type), its instances in rooms of that type.
    """

    sums: dict[tuple[str, str], float]
    counts: dict[tuple[str, str], int]
    presence: dict[tuple[str, str], int] = field(default_factory=dict)
    rooms: dict[str, int] = field(default_factory=dict)
    homes: dict[tuple[str, str], int] = field(default_factory=dict)

    @property
    def distance(self) -> dict[tuple[str, str], float]:
        return {k: v / self.counts[k] for k, v in self.sums.items()}

    @classmethod
    def fit(cls, houses: Sequence[House]) -> CorrelationModel:
        """Count the classes of every room, and for each small-object class ``a`` and other class
        ``b`` of each house the mean over ``a``'s instances of the distance to the nearest ``b`` in
        the same room.

        The original measures distances within one scene, a single room; in a many-room house
        distances across rooms would make nearly every pair "far". The nearest instance, as a
        target is correlated with the one beside it.
        """
        sums: dict[tuple[str, str], float] = {}
        counts: dict[tuple[str, str], int] = {}
        presence: dict[tuple[str, str], int] = {}
        rooms: dict[str, int] = {}
        homes: dict[tuple[str, str], int] = {}
        for house in houses:
            room_type = {r.id: r.type for r in house.rooms}
            small: dict[tuple[str, str], list[tuple[float, float]]] = {}  # (room, type) -> points
            furniture: dict[tuple[str, str], list[Item]] = {}
            for o in house.objects:
                if o.room in room_type:
                    small.setdefault((o.room, o.type), []).append(o.position)
                    _add(homes, (o.type, room_type[o.room]), 1)
            for f in house.furniture:
                if f.room in room_type:
                    furniture.setdefault((f.room, f.type), []).append(f)
            for r in house.rooms:
                _add(rooms, r.type, 1)
            for room, t in {*small, *furniture}:
                _add(presence, (room_type[room], t), 1)
            per_house: dict[tuple[str, str], list[float]] = {}
            for (room, a), points in small.items():
                pa = np.asarray(points, float)
                for rb, b in {*small, *furniture}:
                    if rb != room or b == a:
                        continue
                    if (room, b) in furniture:
                        d = np.min([footprint_distance(pa, f) for f in furniture[(room, b)]], 0)
                    else:
                        pb = np.asarray(small[(room, b)], float)
                        d = np.hypot(pa[:, None, 0] - pb[None, :, 0],
                                     pa[:, None, 1] - pb[None, :, 1]).min(axis=1)
                    per_house.setdefault((a, b), []).extend(d.tolist())
            for key, ds in per_house.items():
                _add(sums, key, float(np.mean(ds)))
                _add(counts, key, 1)
        return cls(sums, counts, presence, rooms, homes)

    def merged(self, other: CorrelationModel) -> CorrelationModel:
        """The model of both house sets."""
        tables = []
        for mine, theirs in zip(self._tables(), other._tables(), strict=True):
            both = dict(mine)
            for k, v in theirs.items():
                _add(both, k, v)
            tables.append(both)
        return CorrelationModel(*tables)

    def _tables(self) -> tuple[dict, ...]:
        return self.sums, self.counts, self.presence, self.rooms, self.homes

    def scene_type(self, target: str) -> str | None:
        """The room type ``target`` is found in most often in the training houses (the
        knowledge layer's most likely room for a type they never hold; None if neither knows)."""
        seen = {r: self.homes.get((target, r), 0) for r in ROOM_TYPES}
        if max(seen.values()) > 0:
            return max(ROOM_TYPES, key=lambda r: seen[r])
        known = HOUSEHOLD.get(target)
        if known is None or not known.rooms:
            return None
        return max(known.rooms, key=known.rooms.__getitem__)

    def scene_classes(self, room_type: str, k: int = CLASSES_PER_SCENE) -> list[str]:
        """The ``k`` classes present in the largest share of the training rooms of ``room_type``."""
        n = self.rooms.get(room_type, 0)
        if not n:
            return []
        share = {c: v / n for (r, c), v in self.presence.items() if r == room_type}
        return sorted(share, key=lambda c: (-share[c], c))[:k]

    def correlated(self, target: str, k: int = CLASSES_PER_SCENE,
                   min_support: int = MIN_SUPPORT) -> list[tuple[str, float]]:
        """``(class, mean distance m)`` of the target's correlated classes: the most common classes
        of its scene type (itself excluded) seen with it in at least ``min_support`` houses. A
        distance below ``CLOSE_M`` makes the pair close, else far."""
        scene = self.scene_type(target)
        if scene is None:
            return []
        distance = self.distance
        out = []
        for c in self.scene_classes(scene, k + 1):
            if c != target and self.counts.get((target, c), 0) >= min_support:
                out.append((c, distance[(target, c)]))
        return out[:k]

    def to_json(self) -> str:
        def rows(table):
            return [[*k, v] if isinstance(k, tuple) else [k, v] for k, v in sorted(table.items())]

        return json.dumps({"format": FORMAT, "sums": rows(self.sums), "counts": rows(self.counts),
                           "presence": rows(self.presence), "rooms": rows(self.rooms),
                           "homes": rows(self.homes)})

    @classmethod
    def from_json(cls, text: str) -> CorrelationModel:
        data = json.loads(text)
        if data.get("format") != FORMAT:
            raise ValueError(f"correlation model format {data.get('format')!r}, expected {FORMAT}")

        def pairs(name, kind):
            return {(a, b): kind(v) for a, b, v in data[name]}

        return cls(pairs("sums", float), pairs("counts", int), pairs("presence", int),
                   {r: int(v) for r, v in data["rooms"]}, pairs("homes", int))


@functools.lru_cache(maxsize=1)
def generated_correlations(n_houses: int = TRAINING_HOUSES) -> CorrelationModel:
    """Fitted on the generator's training houses (seeds ``0..n-1``, never the benchmark's), once
    per process, and cached on disk under a key of the generator's source (a changed generator
    is refitted, never read stale)."""
    from interpomdp.world import generator

    path = CACHE_DIR / f"cos-correlations-{n_houses}-{generator.source_digest()}.json"
    try:
        return CorrelationModel.from_json(path.read_text())
    except (OSError, ValueError, KeyError):
        pass
    model = CorrelationModel.fit([generator.generated_house(seed) for seed in range(n_houses)])
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(model.to_json())
        tmp.replace(path)  # atomic: parallel workers never read half a file
    except OSError as exc:
        log.debug("cos-pomdp: cannot cache the correlation model (%s)", exc)
    return model


@functools.lru_cache(maxsize=4)
def house_correlations(folder: str, exclude: str) -> CorrelationModel:
    """Fitted on the real house JSON files of ``folder`` except the one named ``exclude``."""
    from interpomdp.world.procthor import load_house

    houses = [h for h in (load_house(f) for f in sorted(Path(folder).glob("*.json")))
              if h.name != exclude]
    return CorrelationModel.fit(houses)


def default_correlations(house_name: str = "", folder: str | None = None) -> CorrelationModel:
    """The generated training houses, plus the real houses of ``folder`` (default
    ``$INTERPOMDP_HOUSES``) other than the one being searched (leave one out)."""
    model = generated_correlations()
    folder = folder or os.environ.get(HOUSES_ENV)
    if folder and Path(folder).is_dir():
        model = model.merged(house_correlations(str(folder), house_name))
    return model
