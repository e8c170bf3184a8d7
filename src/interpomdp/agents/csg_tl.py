"""CSG-TL (Ge et al. 2024) adapted to several targets: link prediction on the commonsense scene
graph, then the candidates in score order with off-the-shelf navigation.

The target's link score to every furniture node and room node of the known map comes from the
relation model (the learned GATv2 model, as the Inter-POMDP paper trains it; the ``commonsense``
table when no trained model is available, with a logged note). A candidate's score is its furniture
link times its room link (CSG-TL's room-level hierarchy); a room's floor is a candidate too.
Targets are searched one after another in mission order, sharing everything seen: for the current
target the robot visits the candidates in descending score, one Sense at each, with shortest paths
on the known map and replanning after collisions. Navigation cost never enters the choice: that is
the method.
"""

from __future__ import annotations

import logging
import os

import numpy as np

from interpomdp.agents.visiting import LocationVisitor, location_prior
from interpomdp.errors import ConfigError
from interpomdp.knowledge.relations import RelationModel, make_relation_model

log = logging.getLogger(__name__)
_warned: set[str] = set()


MODEL_ENV = "INTERPOMDP_RELATION_MODEL"  # default checkpoint of the learned model


def scene_graph_model(backend: str = "learned", path: str | None = None) -> RelationModel:
    """The relation model CSG-TL scores links with; falls back to ``commonsense`` (logged once).

    The learned model's checkpoint is ``path``, else ``$INTERPOMDP_RELATION_MODEL``.
    """
    if backend == "commonsense":
        return make_relation_model("commonsense", strict=False)
    path = path or os.environ.get(MODEL_ENV)
    if backend == "learned" and not path:
        return _fallback(backend, f"no checkpoint given (set ${MODEL_ENV} or model_path)")
    try:
        options = {"path": path, "strict": False} if backend == "learned" else {}
        return make_relation_model(backend, **options)
    except (ImportError, OSError, ConfigError) as exc:
        return _fallback(backend, str(exc))


def _fallback(backend: str, why: str) -> RelationModel:
    if backend not in _warned:
        _warned.add(backend)
        log.warning("csg-tl: the %s relation model is unavailable (%s); scoring links with the "
                    "commonsense table instead", backend, why)
    return make_relation_model("commonsense", strict=False)


class CSGTLAgent(LocationVisitor):
    """Score-ordered candidate visits, target by target.

    Args:
        relations: relation backend for the link scores (``learned`` by default).
        model_path: checkpoint of the learned model (default ``$INTERPOMDP_RELATION_MODEL``).
    """

    name = "csg-tl"

    def __init__(self, relations: str = "learned", model_path: str | None = None):
        super().__init__()
        self.relations = relations
        self.model_path = model_path

    def setup(self, known) -> None:
        model = scene_graph_model(self.relations, self.model_path)
        self.targets = list(known.target_types)
        self.scores = location_prior(self.semantic, known, model, self.targets)
        self.visited: set[int] = set()  # candidates sensed in this pass for the current target
        self.current: str | None = None

    def choose(self, open_locations: np.ndarray) -> int | None:
        target = self.remaining[0]
        if target != self.current:
            self.current, self.visited = target, set()
        fresh = [i for i in open_locations if i not in self.visited]
        if not fresh:  # every candidate sensed once: another pass over what is still unseen
            self.visited.clear()
            fresh = list(open_locations)
        scores = self.scores[self.targets.index(target), fresh]
        choice = int(fresh[int(np.argmax(scores))])
        self.visited.add(choice)
        return choice
