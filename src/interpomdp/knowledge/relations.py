"""The relation-model interface the high-level planner queries: C_of, C_oo and room affinities.

Every backend answers the same question: for the mission's target types, the landmark types it may
discover, the furniture types of the known map and the house's room types, how strongly does each
target belong with each of them? The answer is a :class:`Relations` of plain arrays, indexed in the
order the types were asked in, so the planner can gather rows by integer code.

Scores are affinities in ``[0, 1]``, not distributions: the set of furniture differs from house to
house, so a belief normalises them over the locations it actually has.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.knowledge.household import ROOM_TYPES, ObjectAttributes
from interpomdp.world.house import House


@dataclass(frozen=True)
class Relations:
    """Relation arrays for one query; row ``i`` belongs to ``targets[i]``.

    ``c_of[i, j]``: target ``i`` rests on / in furniture type ``furniture[j]``.
    ``c_oo[i, j]``: target ``i`` is found near (same furniture, within about a metre) landmark type
    ``landmarks[j]``.
    ``c_room[i, j]``: target ``i`` belongs in room type ``rooms[j]``.
    ``attributes[i]``: the target's location / category / usage attributes.
    Arrays are read-only: backends cache and share them.
    """

    targets: tuple[str, ...]
    furniture: tuple[str, ...]
    landmarks: tuple[str, ...]
    rooms: tuple[str, ...]
    c_of: np.ndarray
    c_oo: np.ndarray
    c_room: np.ndarray
    attributes: tuple[ObjectAttributes, ...]

    def __post_init__(self) -> None:
        t = len(self.targets)
        columns = (("c_of", self.furniture), ("c_oo", self.landmarks), ("c_room", self.rooms))
        for name, cols in columns:
            array = getattr(self, name)
            if array.shape != (t, len(cols)):
                raise ValueError(f"{name} has shape {array.shape}, expected {(t, len(cols))}")
            array.setflags(write=False)


class RelationModel(ABC):
    """Where objects belong: the relation knowledge behind the refined belief b'."""

    name: str = "relation-model"

    def relations(
        self,
        targets: Sequence[str],
        furniture: Sequence[str],
        landmarks: Sequence[str] = (),
        rooms: Sequence[str] = ROOM_TYPES,
    ) -> Relations:
        """C_of (targets x furniture), C_oo (targets x landmarks) and C_room (targets x rooms).

        The names are checked here (non-empty strings, none twice: a duplicate would misalign the
        columns); backends implement :meth:`_relations` on the checked tuples.
        """
        return self._relations(dedupe(targets, "targets"), dedupe(furniture, "furniture"),
                               dedupe(landmarks, "landmarks"), dedupe(rooms, "rooms"))

    @abstractmethod
    def _relations(self, targets: tuple[str, ...], furniture: tuple[str, ...],
                   landmarks: tuple[str, ...], rooms: tuple[str, ...]) -> Relations:
        """:meth:`relations` of checked, duplicate-free names."""

    @abstractmethod
    def attributes(self, object_type: str) -> ObjectAttributes:
        """The location / category / usage attributes of an object type."""

    def prior(self, targets: Sequence[str], item_types: Sequence[str], item_rooms: Sequence[int],
              room_types: Sequence[str], use_rooms: bool = True) -> np.ndarray:
        """(T, n) affinity of each target for each of ``n`` items of a known map (furniture, floor
        regions): the C_of of the item's type times (``use_rooms``) the target's C_room for the
        type of the item's room; ``item_rooms[j]`` indexes ``room_types``, -1 for an item in no room.

        The one location prior of the package: the semantic map's search locations and
        :meth:`furniture_scores` both come from here.
        """
        types = sorted(set(item_types))
        if not types:
            return np.zeros((len(targets), 0))
        rooms = sorted(set(room_types)) if use_rooms else []
        rel = self.relations(targets, types, rooms=rooms)
        column = {t: j for j, t in enumerate(types)}
        scores = rel.c_of[:, [column[t] for t in item_types]]
        if use_rooms:
            room_col = {t: j for j, t in enumerate(rooms)}
            # the extra last column: an item in no room
            padded = np.hstack([rel.c_room, np.ones((len(rel.targets), 1))])
            idx = [room_col[room_types[r]] if r >= 0 else len(rooms) for r in item_rooms]
            scores = scores * padded[:, idx]
        return scores

    def furniture_scores(
        self, house: House, targets: Sequence[str], use_rooms: bool = True
    ) -> np.ndarray:
        """Affinity of each target for each furniture item of ``house`` (``(T,
        len(house.furniture))``): :meth:`prior` over its furniture.

        Reads only the house's known map (rooms and furniture), never its small objects. A backend
        that reasons over the scene graph (``learned``) overrides this.
        """
        room_index = {r.id: i for i, r in enumerate(house.rooms)}
        return self.prior(targets, [f.type for f in house.furniture],
                          [room_index.get(f.room, -1) for f in house.furniture],
                          [r.type for r in house.rooms], use_rooms)


def profile_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise overlap ``sum_k min(p_a[k], p_b[k])`` of the row-normalised rows of ``a`` and ``b``.

    Two object types whose usual places overlap are usually found near each other: this turns
    place profiles (C_of rows) into a near-relation C_oo.
    """
    pa = a / np.maximum(a.sum(axis=1, keepdims=True), 1e-12)
    pb = b / np.maximum(b.sum(axis=1, keepdims=True), 1e-12)
    return np.minimum(pa[:, None, :], pb[None, :, :]).sum(axis=2)


def dedupe(names: Sequence[str], what: str) -> tuple[str, ...]:
    """The names as a tuple; duplicates and non-strings are rejected (they misalign columns)."""
    out = tuple(names)
    for name in out:
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{what}: expected non-empty type names, got {name!r}")
    if len(set(out)) != len(out):
        dup = next(n for n in out if out.count(n) > 1)
        raise ConfigError(f"{what}: type {dup!r} listed twice")
    return out
