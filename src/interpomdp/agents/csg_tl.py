"""CSG-TL (Ge et al. 2024) adapted to several targets: link prediction on the commonsense scene
graph, then the candidates in score order with off-the-shelf navigation.

The target's link score to every furniture node and room node of the known map comes from the
relation model (the learned GATv2 model, as the Inter-POMDP paper trains it; the ``commonsense``
table when no trained model is available, with a logged note). A candidate's score is its furniture
link times its room link (CSG-TL's room-level hierarchy); a room's floor is a candidate too.
Targets are searched one after another in mission order, sharing everything seen: for the current
target the robot visits the candidates in descending score and stays on a candidate, looking at it
from vantage point after vantage point, until all its cells are seen (or it is dropped: a look showed
nothing new of it and found no obstacle near it, or no vantage point can be reached), as the original
searches a candidate's surroundings before the next; shortest paths on the known map, replanning after
collisions. Navigation cost never enters the choice: that is the method.

Deviations from the original (also in ``docs/baselines.md``): node features embed each type's name
and the knowledge layer's description of it, not LLM-written descriptions
(:mod:`interpomdp.knowledge.scene_graph`); the graph has no wall or corner nodes (our known
map has rooms and furniture only); a room's floor is searched as 1.5 m tiles, scored from the
commonsense table (the scene graph has no floor node); where the robot stands to look at a candidate
is the vantage rule every method shares (:mod:`interpomdp.maps.vantage`).
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

import numpy as np
from scipy import ndimage

from interpomdp.agents.visiting import LocationVisitor
from interpomdp.knowledge.learned import MODEL_ENV, default_checkpoint
from interpomdp.knowledge.registry import make_relation_model
from interpomdp.knowledge.relations import RelationModel
from interpomdp.maps.semantic import SemanticMap
from interpomdp.maps.vantage import FAN_VIEWS
from interpomdp.robot import KnownMap
from interpomdp.world.house import Connection, House, Item, Room

log = logging.getLogger(__name__)
_warned: set[str] = set()


def scene_graph_model(backend: str = "learned", path: str | None = None) -> RelationModel:
    """The relation model CSG-TL scores links with.

    The learned model's checkpoint is ``path``, else ``$INTERPOMDP_RELATION_MODEL``, else the one
    shipped in ``interpomdp/data/models`` (it needs no torch); with none, the ``commonsense`` table
    stands in (logged once). A checkpoint that is named but cannot be loaded is an error, never a
    silent substitute.
    """
    if backend == "commonsense":
        return make_relation_model("commonsense", strict=False)
    if backend != "learned":
        return make_relation_model(backend)
    path = path or default_checkpoint()
    if not path:
        return _fallback(backend, f"no checkpoint given (set ${MODEL_ENV} or model_path)")
    file = Path(path)
    stamp = (file.stat().st_mtime_ns, file.stat().st_size) if file.is_file() else None
    return _learned(str(file.resolve()), stamp)


@functools.lru_cache(maxsize=4)
def _learned(path: str, stamp: tuple[int, int] | None) -> RelationModel:
    """The learned model of a checkpoint, loaded once per process (and again if the file changes:
    ``stamp`` is its modification time and size); its queries leave it unchanged."""
    return make_relation_model("learned", path=path, strict=False)


def _fallback(backend: str, why: str) -> RelationModel:
    if backend not in _warned:
        _warned.add(backend)
        log.warning("csg-tl: the %s relation model is unavailable (%s); scoring links with the "
                    "commonsense table instead", backend, why)
    return make_relation_model("commonsense", strict=False)


def known_house(known: KnownMap) -> House:
    """The robot's known map as a :class:`House` without small objects: the scene graph CSG-TL
    inserts the target into (rooms, furniture in their rooms, rooms joined through passages)."""
    plan, geo = known.plan, known.plan.geometry
    rooms = tuple(Room(r.id, r.type, r.polygon) for r in known.rooms)
    furniture = []
    for f in known.furniture:
        cells = f.cells if len(f.cells) else np.zeros((1, 2))
        centre = geo.to_world(*cells.mean(axis=0))
        extent = (np.ptp(cells, axis=0) + 1) * geo.cell
        room = known.rooms[f.room].id if f.room >= 0 else None
        furniture.append(Item(f.id, f.type, "", room, centre, (float(extent[1]), float(extent[0]))))
    labels, n = ndimage.label(plan.opening, structure=np.ones((3, 3)))
    connections = []
    for k in range(1, n + 1):
        passage = labels == k
        beside = plan.room[ndimage.binary_dilation(passage)]
        counts = np.bincount(beside[beside >= 0], minlength=len(rooms))
        a, b = np.argsort(-counts, kind="stable")[:2] if len(rooms) > 1 else (0, 0)
        if a != b and counts[b] > 0:  # the two rooms a passage joins: those along most of it
            middle = geo.to_world(*np.argwhere(passage).mean(axis=0))
            connections.append(Connection((rooms[a].id, rooms[b].id), middle, middle, "door"))
    return House(plan.name, rooms, (), tuple(connections), tuple(furniture), (), ())


def link_scores(semantic: SemanticMap, known: KnownMap, model: RelationModel,
                targets: list[str]) -> np.ndarray:
    """(T, L) score of each target's link to each search location: the model's scene-graph
    inference for furniture (its room link included), ``C_of(Floor) x C_room`` for room floors."""
    scores = semantic.prior(model, targets)
    furniture = model.furniture_scores(known_house(known), targets)
    for j, loc in enumerate(semantic.locations):
        if loc.furniture >= 0:
            scores[:, j] = furniture[:, loc.furniture]
    return scores


class CSGTLAgent(LocationVisitor):
    """Score-ordered candidate visits, target by target.

    Args:
        relations: relation backend for the link scores (``learned`` by default).
        model_path: checkpoint of the learned model (default ``$INTERPOMDP_RELATION_MODEL``).
        reopen, vantage_views: see :class:`~interpomdp.agents.visiting.LocationVisitor`.
    """

    name = "csg-tl"

    def __init__(self, relations: str = "learned", model_path: str | None = None,
                 reopen: bool = True, vantage_views: int = FAN_VIEWS):
        super().__init__(reopen, vantage_views)
        self.relations = relations
        self.model_path = model_path

    def setup(self, known) -> None:
        model = scene_graph_model(self.relations, self.model_path)
        self.targets = list(known.target_types)
        self.scores = link_scores(self.semantic, known, model, self.targets)
        self.candidate: int | None = None  # the candidate being searched

    def choose(self, open_locations: np.ndarray) -> int | None:
        if self.candidate in open_locations:  # not finished: some of it is unseen still
            return self.candidate
        scores = self.scores[self.targets.index(self.remaining[0]), open_locations]
        self.candidate = int(open_locations[int(np.argmax(scores))])
        return self.candidate
