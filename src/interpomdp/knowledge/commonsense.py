"""The default relation model: the hand-written household table as arrays, queried by indexing.

C_of and C_room are the table's weights (an unlisted pair gets ``UNLIKELY``). C_oo is derived from
it: two types are near each other as often as their usual places and rooms overlap, and types used
together (:data:`~interpomdp.knowledge.household.COMPANIONS`) are near each other at least with
``COMPANION``. Arrays over the whole vocabulary are built once; a query gathers rows and columns,
and repeated queries come from a small cache (microseconds either way).
"""

from __future__ import annotations

import logging

import numpy as np

from interpomdp.errors import ConfigError, did_you_mean, shown
from interpomdp.knowledge.household import (
    COMPANIONS,
    FLOOR,
    HOUSEHOLD,
    ROOM_TYPES,
    ObjectAttributes,
    TypeKnowledge,
)
from interpomdp.knowledge.relations import RelationModel, Relations, profile_overlap

log = logging.getLogger(__name__)

UNLIKELY = 0.02  # affinity of a pair the table does not list
COMPANION = 0.9  # near-affinity floor for types used together
UNINFORMED = 0.5  # every affinity of a type the table does not know (non-strict mode)
UNKNOWN_ATTRIBUTES = ObjectAttributes("object", "unknown", "unknown")
_CACHE_SIZE = 512


class CommonsenseModel(RelationModel):
    """Household commonsense (:mod:`interpomdp.knowledge.household`) as a :class:`RelationModel`.

    Args:
        strict: an unknown type raises :class:`ConfigError` (the default, catching typos); otherwise
            an unknown target gets ``UNINFORMED`` affinities everywhere and an unknown furniture,
            landmark or room type ``UNLIKELY`` from every known target. table: the knowledge table
            (default: the built-in one); a mapping type -> :class:`TypeKnowledge`.
    """

    name = "commonsense"

    def __init__(self, strict: bool = True, table: dict[str, TypeKnowledge] | None = None):
        self.strict = strict
        table = dict(HOUSEHOLD if table is None else table)
        self.types: tuple[str, ...] = tuple(sorted(table))
        self._attributes = {t: k.attributes for t, k in table.items()}
        self.places: tuple[str, ...] = (*self.types, FLOOR)
        self._row = {t: i for i, t in enumerate(self.types)}
        self._place_col = {t: j for j, t in enumerate(self.places)}
        self._room_col = {r: j for j, r in enumerate(ROOM_TYPES)}
        n = len(self.types)
        of = np.full((n, len(self.places)), UNLIKELY)
        room = np.full((n, len(ROOM_TYPES)), UNLIKELY)
        for i, t in enumerate(self.types):
            k = table[t]
            for place, w in k.places.items():
                if place not in self._place_col:
                    raise ConfigError(f"commonsense table: {t!r} rests on unknown type {place!r}")
                of[i, self._place_col[place]] = w
            for r, w in k.rooms.items():
                if r not in self._room_col:
                    raise ConfigError(f"commonsense table: {t!r} names unknown room type {r!r}")
                room[i, self._room_col[r]] = w
        listed_places = np.where(of > UNLIKELY, of, 0.0)
        listed_rooms = np.where(room > UNLIKELY, room, 0.0)
        near = profile_overlap(listed_places, listed_places) * np.sqrt(
            profile_overlap(listed_rooms, listed_rooms))
        for group in COMPANIONS:
            idx = [self._row[t] for t in group if t in self._row]
            near[np.ix_(idx, idx)] = np.maximum(near[np.ix_(idx, idx)], COMPANION)
        np.fill_diagonal(near, 1.0)
        self.c_of_table = of
        self.c_room_table = room
        self.c_oo_table = np.clip(near, UNLIKELY, 1.0)
        for array in (self.c_of_table, self.c_room_table, self.c_oo_table):
            array.setflags(write=False)
        self._cache: dict[tuple, Relations] = {}

    def attributes(self, object_type: str) -> ObjectAttributes:
        attributes = self._attributes.get(object_type)
        if attributes is None:
            self._unknown(object_type, "object")
            return UNKNOWN_ATTRIBUTES
        return attributes

    def _relations(self, t: tuple[str, ...], f: tuple[str, ...], lm: tuple[str, ...],
                   r: tuple[str, ...]) -> Relations:
        key = (t, f, lm, r)
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        rows = self._index(t, self._row, "target")
        rel = Relations(
            targets=t, furniture=f, landmarks=lm, rooms=r,
            c_of=self._gather(self.c_of_table, rows, self._index(f, self._place_col, "furniture")),
            c_oo=self._gather(self.c_oo_table, rows, self._index(lm, self._row, "landmark")),
            c_room=self._gather(self.c_room_table, rows, self._index(r, self._room_col, "room")),
            attributes=tuple(self.attributes(x) for x in t),
        )
        if len(self._cache) >= _CACHE_SIZE:
            self._cache.clear()
        self._cache[key] = rel
        return rel

    def _index(self, names: tuple[str, ...], index: dict[str, int], what: str) -> np.ndarray:
        out = [index.get(name, -1) for name in names]
        for name, i in zip(names, out, strict=True):
            if i < 0:
                self._unknown(name, what)
        return np.array(out, dtype=np.intp)

    def _unknown(self, name: str, what: str) -> None:
        if self.strict:
            raise ConfigError(f"unknown {what} type {shown(name)} for the commonsense relation model"
                              f"{did_you_mean(str(name), (*self.types, FLOOR, *ROOM_TYPES))} (known: "
                              f"the {len(self.types)} ProcTHOR object types, {FLOOR!r}, and rooms "
                              f"{', '.join(ROOM_TYPES)})")
        log.debug("commonsense: unknown %s type %r gets uninformed affinities", what, name)

    @staticmethod
    def _gather(table: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        out = table.take(rows, axis=0, mode="clip").take(cols, axis=1, mode="clip")
        if cols.size and cols.min() < 0:
            out[:, cols < 0] = UNLIKELY
        if rows.size and rows.min() < 0:
            out[rows < 0, :] = UNINFORMED
        return out
