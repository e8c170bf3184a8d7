"""Scene graphs of houses for the learned relation model (numpy only; torch is not needed here).

Nodes are rooms, then furniture items, then small objects, each with a type token and a node kind.
Edges carry a relation id and come in both directions: room *contains* furniture / object (and the
reverse *in*), object *on* furniture (reverse *under*), objects *near* each other (closer than
``NEAR_M``), rooms *adjacent* through a door or opening.

A node's features come from text, as CSG-TL's do (:func:`node_features`): ``"sentence"`` (the
default), the sentence embeddings of its type's name and of its description (the name with its
category, location and usage from :mod:`interpomdp.knowledge.household`), and each relation the
embedding of its phrase (:func:`relation_features`), from the encoder of
:mod:`interpomdp.knowledge.text_encoder`; or ``"words"``, the words of the name and the description
hashed into a fixed-size vector (:func:`text_features`), with one-hot relations. Either way a type
never seen in training gets features close to those of the places it belongs (a Faucet is "mounted
on a sink").
"""

from __future__ import annotations

import re
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.knowledge.household import HOUSEHOLD, ROOM_TYPES
from interpomdp.knowledge.text_encoder import embed, phrase
from interpomdp.world.assets import default_assets
from interpomdp.world.house import House, SmallObject

ROOM, FURNITURE, OBJECT = 0, 1, 2  # node kinds
CONTAINS, IN, ON, UNDER, NEAR, ADJACENT = range(6)  # relation ids
NUM_RELATIONS = 6
NEAR_M = 1.0
UNKNOWN = "<unknown>"
TEXT_DIM = 256  # width of the hashed bag-of-words node features
NAME_WEIGHT = 2.0  # a word of the type's own name counts this much more than one of its attributes
_STOP = frozenset("a an and are as at by for from in into is it of on or the to with its their "
                  "such as used".split())


@cache
def default_vocabulary() -> tuple[str, ...]:
    """Type tokens: the unknown token, the room types, then every ProcTHOR object type (sorted)."""
    return (UNKNOWN, *ROOM_TYPES, *sorted(default_assets().types))


def _words(text: str) -> list[str]:
    """Lower-case words of ``text`` (CamelCase split), stop words dropped, a plural ``s`` cut."""
    out = []
    for w in re.findall(r"[a-z0-9]+", phrase(text)):
        if w in _STOP or len(w) < 2:
            continue
        out.append(w[:-1] if len(w) > 3 and w.endswith("s") and not w.endswith("ss") else w)
    return out


def type_text(name: str) -> tuple[list[str], list[str]]:
    """(name words, attribute words) of a type: the words of its name (and the name as one word),
    and those of its category, location and usage where the knowledge layer describes it."""
    name_words = _words(name)
    joined = name.lower()
    if len(name_words) > 1 and joined not in name_words:
        name_words.append(joined)
    known = HOUSEHOLD.get(name)
    if known is None:
        return name_words, []
    a = known.attributes
    return name_words, _words(f"{a.category} {a.location} {a.usage}")


def _bucket(word: str, dim: int) -> tuple[int, float]:
    h = zlib.crc32(word.encode())
    return h % dim, 1.0 if (h >> 31) & 1 else -1.0


def text_features(names: Sequence[str], dim: int = TEXT_DIM) -> np.ndarray:
    """(len(names), dim) float32: each name's hashed bag of words (:func:`type_text`), name words
    weighted ``NAME_WEIGHT``, L2-normalised; the unknown token's row is zero."""
    out = np.zeros((len(names), dim), np.float32)
    for i, name in enumerate(names):
        if name == UNKNOWN:
            continue
        name_words, attribute_words = type_text(name)
        for words, weight in ((name_words, NAME_WEIGHT), (attribute_words, 1.0)):
            for w in words:
                j, sign = _bucket(w, dim)
                out[i, j] += sign * weight
        norm = np.linalg.norm(out[i])
        if norm > 0:
            out[i] /= norm
    return out


FEATURES = ("sentence", "words")  # node feature kinds: sentence-encoder embeddings, hashed words
RELATION_PHRASES = ("contains", "is in", "is on", "is under", "is near", "is adjacent to")


def description(name: str) -> str:
    """A type's name with its attribute text: ``"mug: kitchenware; ...; ..."`` (the name alone
    where the knowledge layer does not describe it)."""
    known = HOUSEHOLD.get(name)
    if known is None:
        return phrase(name)
    a = known.attributes
    return f"{phrase(name)}: {a.category}; {a.location}; {a.usage}"


def node_features(names: Sequence[str], kind: str = "sentence") -> np.ndarray:
    """Each type token's features: ``"sentence"``, the embeddings of its name and its
    :func:`description`, side by side (2 x 384 wide); ``"words"``, :func:`text_features`. The
    unknown token's row is zero."""
    if kind == "words":
        return text_features(names)
    if kind != "sentence":
        raise ConfigError(f"unknown node features {kind!r}; choose from {', '.join(FEATURES)}")
    known = [n != UNKNOWN for n in names]
    texts = [phrase(n) if k else "" for n, k in zip(names, known, strict=True)]
    descriptions = [description(n) if k else "" for n, k in zip(names, known, strict=True)]
    return np.hstack([embed(texts), embed(descriptions)])


def relation_features(kind: str = "sentence") -> np.ndarray:
    """(NUM_RELATIONS, width) edge attributes: the embeddings of :data:`RELATION_PHRASES`
    (``"sentence"``) or one-hot rows (``"words"``)."""
    if kind == "words":
        return np.eye(NUM_RELATIONS, dtype=np.float32)
    return embed(RELATION_PHRASES)


@dataclass(frozen=True)
class SceneGraph:
    """A house as arrays: ``node_type`` (token ids), ``node_kind``, ``edge_index`` (2, E) and
    ``edge_type`` (E,). ``rooms`` / ``furniture`` / ``objects`` give the node index of each item, in
    the order of the house's tuples (objects: the ones passed in)."""

    node_type: np.ndarray
    node_kind: np.ndarray
    edge_index: np.ndarray
    edge_type: np.ndarray
    rooms: np.ndarray
    furniture: np.ndarray
    objects: np.ndarray

    @property
    def num_nodes(self) -> int:
        return len(self.node_type)


def token_ids(names: Iterable[str], vocabulary: Sequence[str]) -> np.ndarray:
    """Token id of each name; names outside the vocabulary get the unknown token (0)."""
    index = {t: i for i, t in enumerate(vocabulary)}
    return np.array([index.get(n, 0) for n in names], dtype=np.int64)


def scene_graph(
    house: House, vocabulary: Sequence[str], objects: Sequence[SmallObject] = ()
) -> SceneGraph:
    """The graph of ``house``'s rooms and furniture (its known map), plus the given ``objects``.

    Pass no objects for the map a robot knows at the start; pass the discovered ones (or, in
    training, a subset of the house's objects) to add them with their on / in / near edges.
    """
    rooms, furniture = house.rooms, house.furniture
    n_r, n_f = len(rooms), len(furniture)
    room_node = {r.id: i for i, r in enumerate(rooms)}
    furniture_node = {f.id: n_r + j for j, f in enumerate(furniture)}
    names = [r.type for r in rooms] + [f.type for f in furniture] + [o.type for o in objects]
    kinds = [ROOM] * n_r + [FURNITURE] * n_f + [OBJECT] * len(objects)
    edges: list[tuple[int, int, int]] = []

    def link(a: int, b: int, forward: int, backward: int) -> None:
        edges.append((a, b, forward))
        edges.append((b, a, backward))

    for f in furniture:
        if f.room in room_node:
            link(room_node[f.room], furniture_node[f.id], CONTAINS, IN)
    for k, o in enumerate(objects):
        node = n_r + n_f + k
        if o.room in room_node:
            link(room_node[o.room], node, CONTAINS, IN)
        if o.parent in furniture_node:
            link(node, furniture_node[o.parent], ON, UNDER)
    if len(objects) > 1:
        pos = np.array([o.position for o in objects], dtype=float)
        dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
        for a, b in zip(*np.nonzero(np.triu(dist < NEAR_M, k=1)), strict=True):
            link(n_r + n_f + int(a), n_r + n_f + int(b), NEAR, NEAR)
    for c in house.connections:
        a, b = c.rooms
        if a in room_node and b in room_node and a != b:
            link(room_node[a], room_node[b], ADJACENT, ADJACENT)
    edge = np.array(edges, dtype=np.int64).reshape(-1, 3)
    return SceneGraph(
        node_type=token_ids(names, vocabulary),
        node_kind=np.array(kinds, dtype=np.int64),
        edge_index=np.ascontiguousarray(edge[:, :2].T),
        edge_type=edge[:, 2].copy(),
        rooms=np.arange(n_r, dtype=np.int64),
        furniture=np.arange(n_r, n_r + n_f, dtype=np.int64),
        objects=np.arange(n_r + n_f, n_r + n_f + len(objects), dtype=np.int64),
    )
