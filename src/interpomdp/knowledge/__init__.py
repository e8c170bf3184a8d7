"""Relation knowledge: where objects belong (C_of, C_oo, room affinities) and household habits.

Backends share one interface, :class:`RelationModel`: ``commonsense`` (built-in, offline, the
default), ``llm`` (any OpenAI-compatible chat endpoint) and ``learned`` (a GATv2 scene-graph model,
run in numpy; training one needs the ``learned`` extra: torch and torch-geometric). :class:`MemoryMap`
is the per-house memory M_m.
"""

from interpomdp.knowledge.commonsense import CommonsenseModel
from interpomdp.knowledge.evaluation import ReceptacleScore, evaluate_receptacles, rank_credit
from interpomdp.knowledge.household import FLOOR, ROOM_TYPES, ObjectAttributes
from interpomdp.knowledge.memory import MemoryMap
from interpomdp.knowledge.registry import RELATION_MODELS, make_relation_model
from interpomdp.knowledge.relations import RelationModel, Relations

__all__ = [
    "FLOOR",
    "RELATION_MODELS",
    "ROOM_TYPES",
    "CommonsenseModel",
    "MemoryMap",
    "ObjectAttributes",
    "ReceptacleScore",
    "RelationModel",
    "Relations",
    "evaluate_receptacles",
    "make_relation_model",
    "rank_credit",
]
