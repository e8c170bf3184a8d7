"""The relation backends by name, as :data:`interpomdp.agents.AGENTS` holds the methods."""

from __future__ import annotations

import importlib

from interpomdp.errors import ConfigError, did_you_mean
from interpomdp.knowledge.relations import RelationModel

# name -> "module:factory"; imported lazily: a backend's modules load only when it is asked for
RELATION_MODELS: dict[str, str] = {
    "commonsense": "interpomdp.knowledge.commonsense:CommonsenseModel",
    "llm": "interpomdp.knowledge.llm:LLMRelationModel",
    "learned": "interpomdp.knowledge.learned:LearnedRelationModel.load",
    # privileged: ProcTHOR's own placement tables, for analysis only (never a default)
    "procthor-tables": "interpomdp.knowledge.procthor_tables:ProcTHORTablesModel",
}


def make_relation_model(backend: str = "commonsense", **options) -> RelationModel:
    """Build a relation model by backend name: ``commonsense``, ``llm`` or ``learned``.

    ``options`` go to the backend's constructor: ``llm`` takes ``config`` (an :class:`LLMConfig`,
    else read from the environment) and ``fallback``; ``learned`` takes ``path`` (a trained
    checkpoint).
    """
    if backend not in RELATION_MODELS:
        raise ConfigError(f"unknown relation backend {backend!r}"
                          f"{did_you_mean(backend, RELATION_MODELS)}; "
                          f"choose from {', '.join(RELATION_MODELS)}")
    module, name = RELATION_MODELS[backend].split(":")
    factory = importlib.import_module(module)
    for part in name.split("."):
        factory = getattr(factory, part)
    return factory(**options)
