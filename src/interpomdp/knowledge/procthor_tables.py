"""A privileged relation model read off ProcTHOR's own placement tables. For analysis only.

ProcTHOR places small objects with ``receptacles.json`` (receptacle type -> the small-object types it
spawns, with their frequency ``p``) and furniture and floor objects with ``placement-annotations.json``
(per type: how often it goes in each room type, whether it stands on the floor). The generated houses
are drawn from these very tables and the real ProcTHOR-10k houses were made by the same procedure, so
a planner using them knows the process that placed the targets: it is *told* where objects are likely,
which no deployed robot is. This backend exists to split the gap to the Oracle into the prior's share
and the planner's (``--relations procthor-tables``). It is never a default.

- ``C_of(target | furniture)``: the target's ``p`` on that receptacle type, divided by its largest
  ``p`` over all receptacles (the best receptacle scores 1); ``C_of(target | Floor)`` is 1 for a type
  ProcTHOR puts on floors (``onFloor``), else ``UNLIKELY``.
- ``C_room(target | room)``: the room-type frequency (0, 1 or 2 in the table) divided by 2, at least
  ``UNLIKELY``.
- ``C_oo``: how much two types' receptacle profiles and room profiles overlap (as the commonsense
  model derives it from its table).
- A type the tables do not list gets ``UNLIKELY`` everywhere (never an error: ProcTHOR's houses hold
  types its tables do not spawn).
"""

from __future__ import annotations

from functools import cache

import numpy as np

from interpomdp.knowledge.household import FLOOR, ObjectAttributes
from interpomdp.knowledge.relations import RelationModel, Relations, profile_overlap
from interpomdp.world.assets import AssetDatabase, default_assets

UNLIKELY = 0.02
ROOM_FIELDS = {"Kitchen": "inKitchens", "LivingRoom": "inLivingRooms", "Bedroom": "inBedrooms",
               "Bathroom": "inBathrooms"}


class ProcTHORTablesModel(RelationModel):
    """ProcTHOR's placement tables as a :class:`RelationModel` (privileged: see the module)."""

    name = "procthor-tables"

    def __init__(self, assets: AssetDatabase | None = None):
        assets = assets or default_assets()
        receptacles = assets.receptacles()
        placement = assets.placement
        types = set(receptacles)
        for spawns in receptacles.values():
            types.update(spawns)
        for table in placement.values():
            types.update(table)
        self.types = tuple(sorted(types))
        self.places = (*sorted(receptacles), FLOOR)
        row = self._row = {t: i for i, t in enumerate(self.types)}
        self._place_col = {p: j for j, p in enumerate(self.places)}
        of = np.zeros((len(self.types), len(self.places)))
        for j, receptacle in enumerate(self.places[:-1]):
            for t, entry in receptacles[receptacle].items():
                of[row[t], j] = float(entry.get("p", 0.0))
        of /= np.maximum(of.max(axis=1, keepdims=True), 1e-12)
        of[:, -1] = [1.0 if assets.flag("onFloor", t) else 0.0 for t in self.types]
        self.rooms = tuple(ROOM_FIELDS)
        room = np.array([[float(placement[ROOM_FIELDS[r]].get(t) or 0.0) / 2.0 for r in self.rooms]
                         for t in self.types])
        near = profile_overlap(of, of) * np.sqrt(profile_overlap(room, room))
        np.fill_diagonal(near, 1.0)
        self.c_of_table = np.clip(of, UNLIKELY, 1.0)
        self.c_room_table = np.clip(room, UNLIKELY, 1.0)
        self.c_oo_table = np.clip(near, UNLIKELY, 1.0)

    def attributes(self, object_type: str) -> ObjectAttributes:
        """The commonsense table's attributes (the placement tables have none)."""
        return _commonsense().attributes(object_type)

    def _relations(self, t: tuple[str, ...], f: tuple[str, ...], lm: tuple[str, ...],
                   r: tuple[str, ...]) -> Relations:
        room_col = {name: j for j, name in enumerate(self.rooms)}
        return Relations(
            targets=t, furniture=f, landmarks=lm, rooms=r,
            c_of=_gather(self.c_of_table, t, self._row, f, self._place_col),
            c_oo=_gather(self.c_oo_table, t, self._row, lm, self._row),
            c_room=_gather(self.c_room_table, t, self._row, r, room_col),
            attributes=tuple(self.attributes(x) for x in t))


def _gather(table: np.ndarray, rows: tuple[str, ...], row_index: dict[str, int],
            cols: tuple[str, ...], col_index: dict[str, int]) -> np.ndarray:
    """``table[rows, cols]`` by name; a name the tables do not list gets ``UNLIKELY``."""
    out = np.full((len(rows), len(cols)), UNLIKELY)
    ri = [(a, row_index[name]) for a, name in enumerate(rows) if name in row_index]
    ci = [(b, col_index[name]) for b, name in enumerate(cols) if name in col_index]
    if ri and ci:
        a, i = zip(*ri, strict=True)
        b, j = zip(*ci, strict=True)
        out[np.ix_(a, b)] = table[np.ix_(i, j)]
    return out


@cache
def _commonsense():
    from interpomdp.knowledge.commonsense import CommonsenseModel

    return CommonsenseModel(strict=False)
