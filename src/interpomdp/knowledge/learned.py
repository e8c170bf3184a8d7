"""The learned relation model: GATv2 link prediction on house scene graphs (the CSG-TL baseline's).

Training (the paper's settings): object-furniture relations drawn from generated houses; each
relation is a query "where is this object type?" on its house's scene graph with the object, every
other object of its type and a random share of the remaining objects removed. Its furniture and its
room are positive links, 8-12 other furniture / room nodes negative ones; binary cross-entropy,
Adam.

Inference: :meth:`LearnedRelationModel.furniture_scores` scores the items of a house's known map
(rooms and furniture) for each target type. Type-level C_of / C_room (:meth:`relations`) are those
scores averaged over the training houses per furniture / room type, stored in the checkpoint; C_oo
is the overlap of the targets' C_of profiles. The trained network answers in numpy
(:mod:`interpomdp.knowledge.gatv2_numpy`), so loading and querying a checkpoint (a numpy ``.npz``)
needs no torch.

Training needs torch and torch-geometric, an optional extra (``pip install 'interpomdp[learned]'``);
without them this module imports, and training raises a :class:`ConfigError` saying so.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import time
import zipfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.knowledge.commonsense import UNLIKELY, CommonsenseModel
from interpomdp.knowledge.gatv2_numpy import NumpyRelationNet
from interpomdp.knowledge.household import FLOOR, ROOM_TYPES, ObjectAttributes
from interpomdp.knowledge.relations import RelationModel, Relations, dedupe, profile_overlap
from interpomdp.knowledge.scene_graph import (
    FEATURES,
    FURNITURE,
    NUM_RELATIONS,
    default_vocabulary,
    node_features,
    relation_features,
    scene_graph,
    token_ids,
)
from interpomdp.world.assets import DATA_DIR
from interpomdp.world.house import House

log = logging.getLogger(__name__)

CHECKPOINT_FORMAT = "interpomdp-relations-gatv2/4"  # /4: numpy arrays in an .npz, no torch needed
# the former torch.save checkpoints (/3: the feature kind is recorded; /2: hashed-word features)
TORCH_FORMATS = ("interpomdp-relations-gatv2/2", "interpomdp-relations-gatv2/3")
MODEL_ENV = "INTERPOMDP_RELATION_MODEL"  # default checkpoint of the learned model
SHIPPED_MODEL = DATA_DIR.parent / "models" / "csg-gatv2.npz"  # trained at the paper's settings
# the CPU build of torch first: without the pin pip pulls the CUDA build (gigabytes)
LEARNED_INSTALL = "pip install torch==2.13.0 && pip install 'interpomdp[learned]'"


def default_checkpoint() -> Path | None:
    """``$INTERPOMDP_RELATION_MODEL``, else the checkpoint shipped in ``interpomdp/data/models``."""
    if os.environ.get(MODEL_ENV):
        return Path(os.environ[MODEL_ENV])
    return SHIPPED_MODEL if SHIPPED_MODEL.exists() else None


def torch_backend():
    """The torch module of the learned model (:mod:`interpomdp.knowledge.gatv2`), for training; a
    :class:`ConfigError` naming the install when torch or torch-geometric is missing."""
    try:
        gatv2 = importlib.import_module("interpomdp.knowledge.gatv2")
    except ImportError as exc:
        raise ConfigError(f"training the learned relation model needs torch and torch-geometric "
                          f"({exc}); install them (the CPU build) with: {LEARNED_INSTALL}") from None
    return gatv2


def training_available() -> bool:
    """Whether the learned model can be trained here (torch and torch-geometric import); using a
    trained one needs neither."""
    try:
        torch_backend()
    except ConfigError:
        return False
    return True


def _read_checkpoint(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The network's arrays (torch's ``state_dict`` names) and the rest of a checkpoint: format,
    vocabulary, c_of_table, c_room_table, summary. A file that is not one raises what its reader
    raises; a former torch checkpoint without torch installed, a :class:`ConfigError`."""
    with zipfile.ZipFile(path) as archive:  # torch.save and np.savez both write zip files
        if any(name.endswith("/data.pkl") for name in archive.namelist()):
            return _read_torch_checkpoint(path)
    with np.load(path, allow_pickle=False) as arrays:
        if "meta" not in arrays.files:
            raise ValueError("no 'meta' array")
        extra = json.loads(str(arrays["meta"][()]))
        if not isinstance(extra, dict) or extra.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"format {extra.get('format') if isinstance(extra, dict) else None!r}, "
                             f"expected {CHECKPOINT_FORMAT}")
        state = {name.removeprefix("net/"): arrays[name] for name in arrays.files
                 if name.startswith("net/")}
        extra |= {"c_of_table": arrays["c_of_table"], "c_room_table": arrays["c_room_table"]}
    return state, extra


def _read_torch_checkpoint(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    try:
        import torch
    except ImportError:
        raise ConfigError(f"{path}: a learned relation-model checkpoint in the former torch format; "
                          f"reading it needs torch ({LEARNED_INSTALL}); then `interpomdp relations "
                          f"convert {path} --out FILE.npz` writes it as a numpy checkpoint, which "
                          f"does not") from None
    payload = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(payload, dict) or payload.get("format") not in TORCH_FORMATS:
        found = payload.get("format") if isinstance(payload, dict) else None
        raise ValueError(f"format {found!r}, expected one of {', '.join(TORCH_FORMATS)}")
    state = {name: t.numpy() for name, t in payload.pop("state_dict").items()}
    # checkpoints with one-hot relations did not store them
    state.setdefault("relation_features", np.eye(NUM_RELATIONS, dtype=np.float32))
    extra = {name: payload[name] for name in ("format", "vocabulary", "summary") if name in payload}
    return state, extra | {"c_of_table": payload["c_of_table"].numpy(),
                           "c_room_table": payload["c_room_table"].numpy()}


@dataclass(frozen=True)
class TrainConfig:
    """Training settings; the defaults are the paper's (1500 relations, 300 epochs, batch 16,
    lr 1e-4, Adam, BCE, text-embedding features: ``features="sentence"``; ``"words"`` is the
    hashed bag of words, which needs no encoder)."""

    relations: int = 1500
    epochs: int = 300
    batch_size: int = 16
    lr: float = 1e-4
    negatives: tuple[int, int] = (8, 12)  # per relation, drawn uniformly in this range
    dim: int = 32
    heads: int = 4
    layers: int = 2
    threads: int = 1  # torch CPU threads while training (more only pays on big, idle machines)
    seed: int = 0
    features: str = "sentence"  # node / relation features (scene_graph.FEATURES)

    def validate(self) -> None:
        for name in ("relations", "epochs", "batch_size", "dim", "heads", "layers", "threads"):
            if getattr(self, name) < 1:
                raise ConfigError(f"training {name} must be >= 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ConfigError(f"training lr must be > 0, got {self.lr}")
        lo, hi = self.negatives
        if not 0 <= lo <= hi:
            raise ConfigError(f"training negatives must be a range 0 <= lo <= hi, got {lo}, {hi}")
        if self.features not in FEATURES:
            raise ConfigError(f"unknown training features {self.features!r}; choose from "
                              f"{', '.join(FEATURES)}")
        if self.dim % self.heads:
            raise ConfigError(f"dim ({self.dim}) must be a multiple of heads ({self.heads})")


def generated_houses(count: int, seed: int = 0) -> list[House]:
    """``count`` houses from the procedural generator, seeds ``seed * 100003 + i`` (the training
    set; the ProcTHOR houses stay unseen for evaluation)."""
    from interpomdp.world.generator import generated_house

    if count < 1:
        raise ConfigError(f"need at least one training house, got {count}")
    return [generated_house(seed * 100003 + i) for i in range(count)]


class LearnedRelationModel(RelationModel):
    """A trained GATv2 relation network (in numpy) with its vocabulary and type-level tables."""

    name = "learned"

    def __init__(self, net: NumpyRelationNet, vocabulary: Sequence[str], c_of_table: np.ndarray,
                 c_room_table: np.ndarray, summary: dict | None = None, strict: bool = True):
        self.net = net
        self.vocabulary = tuple(vocabulary)
        self.strict = strict
        self.summary = dict(summary or {})
        self.object_types = tuple(t for t in self.vocabulary[1 + len(ROOM_TYPES):])
        self._row = {t: i for i, t in enumerate(self.object_types)}
        self._place_col = {t: j for j, t in enumerate(self.object_types)}
        self._room_col = {r: j for j, r in enumerate(ROOM_TYPES)}
        self.c_of_table = np.asarray(c_of_table, dtype=float)
        self.c_room_table = np.asarray(c_room_table, dtype=float)
        self._attributes = CommonsenseModel(strict=False)

    # -- persistence ----------------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path | None = None, strict: bool = True) -> LearnedRelationModel:
        """Read a checkpoint written by :meth:`save` (``interpomdp relations train --out``);
        without ``path``, the :func:`default_checkpoint`."""
        path = path or default_checkpoint()
        if path is None:
            raise ConfigError(f"no learned relation-model checkpoint: give one (--model FILE) or "
                              f"set ${MODEL_ENV}")
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"{path}: no such relation-model checkpoint")
        try:
            state, extra = _read_checkpoint(path)
            net = NumpyRelationNet(state)
            model = cls(net, extra["vocabulary"], extra["c_of_table"], extra["c_room_table"],
                        extra.get("summary"), strict)
            model._check_sizes()
        except ConfigError:
            raise
        except Exception as exc:  # zipfile, numpy, json and torch raise many kinds for a foreign file
            raise ConfigError(f"{path}: not a learned relation-model checkpoint "
                              f"({type(exc).__name__}: {exc})") from None
        return model

    def save(self, path: str | Path) -> Path:
        """Write the model as a numpy checkpoint (an ``.npz``, whatever ``path``'s suffix)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"format": CHECKPOINT_FORMAT, "vocabulary": list(self.vocabulary),
                "summary": self.summary}
        arrays = {f"net/{name}": a for name, a in self.net.state.items()}
        with path.open("wb") as file:
            np.savez(file, meta=np.array(json.dumps(meta)), c_of_table=self.c_of_table,
                     c_room_table=self.c_room_table, **arrays)
        return path

    def _check_sizes(self) -> None:
        types, objects = len(self.vocabulary), len(self.object_types)
        for name, shape, expected in (
                ("vocabulary", (types,), self.net.state["features"].shape[:1]),
                ("c_of_table", self.c_of_table.shape, (objects, objects)),
                ("c_room_table", self.c_room_table.shape, (objects, len(ROOM_TYPES)))):
            if tuple(shape) != tuple(expected):
                raise ValueError(f"{name} has size {tuple(shape)}, expected {tuple(expected)}")

    # -- queries --------------------------------------------------------------------------------

    def attributes(self, object_type: str) -> ObjectAttributes:
        return self._attributes.attributes(object_type)

    def furniture_scores(
        self, house: House, targets: Sequence[str], use_rooms: bool = True
    ) -> np.ndarray:
        """Link probability of each target with each furniture item of ``house``'s known map,
        times (``use_rooms``) its link probability with the item's room."""
        tokens = self._target_tokens(dedupe(targets, "targets"))
        graph = scene_graph(house, self.vocabulary)
        nodes = np.concatenate([graph.furniture, graph.rooms])
        p = self.net.link_probabilities(graph, tokens, nodes)
        scores = p[:, :len(graph.furniture)]
        if use_rooms and len(house.furniture):
            room_p = np.hstack([p[:, len(graph.furniture):], np.ones((len(tokens), 1))])
            index = {r.id: i for i, r in enumerate(house.rooms)}
            scores = scores * room_p[:, [index.get(f.room, len(index)) for f in house.furniture]]
        return scores

    def _relations(self, t: tuple[str, ...], f: tuple[str, ...], lm: tuple[str, ...],
                   r: tuple[str, ...]) -> Relations:
        rows = self._index(t, self._row, "target")
        lm_rows = self._index(lm, self._row, "landmark")
        profiles = self.c_of_table
        near = profile_overlap(profiles[np.maximum(rows, 0)], profiles[np.maximum(lm_rows, 0)])
        near *= np.sqrt(profile_overlap(self.c_room_table[np.maximum(rows, 0)],
                                        self.c_room_table[np.maximum(lm_rows, 0)]))
        near[:, lm_rows < 0] = UNLIKELY
        return Relations(
            t, f, lm, r,
            c_of=self._gather(self.c_of_table, rows, self._index(f, self._place_col, "furniture")),
            c_oo=np.clip(near, UNLIKELY, 1.0),
            c_room=self._gather(self.c_room_table, rows, self._index(r, self._room_col, "room")),
            attributes=tuple(self.attributes(x) for x in t),
        )

    def _target_tokens(self, targets: tuple[str, ...]) -> np.ndarray:
        self._index(targets, self._row, "target")
        return token_ids(targets, self.vocabulary)

    def _index(self, names: tuple[str, ...], index: dict[str, int], what: str) -> np.ndarray:
        out = np.array([index.get(n, -1) for n in names], dtype=np.intp)
        unknown = [n for n, i in zip(names, out, strict=True) if i < 0 and n != FLOOR]
        if unknown and self.strict:
            raise ConfigError(f"unknown {what} type {unknown[0]!r} for the learned relation model")
        return out

    @staticmethod
    def _gather(table: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        out = table[np.ix_(np.maximum(rows, 0), np.maximum(cols, 0))].copy()
        out[:, cols < 0] = UNLIKELY
        out[rows < 0, :] = 0.5
        return out


def _samples(houses: Sequence[House], vocabulary: Sequence[str], config: TrainConfig,
             rng: np.random.Generator) -> list:
    gatv2 = torch_backend()
    pool = [(h, o) for h in houses for o in h.objects
            if o.parent in {f.id for f in h.furniture}]
    if not pool:
        raise ConfigError("the training houses hold no objects on furniture")
    if len(pool) < config.relations:
        log.warning("only %d object-furniture relations in the training houses (asked for %d)",
                    len(pool), config.relations)
    chosen = rng.choice(len(pool), size=min(config.relations, len(pool)), replace=False)
    samples = []
    for k in chosen:
        house, obj = pool[int(k)]
        keep_share = rng.random()
        others = [o for o in house.objects if o.type != obj.type and rng.random() < keep_share]
        graph = scene_graph(house, vocabulary, others)
        furniture_node = {f.id: int(n)
                          for f, n in zip(house.furniture, graph.furniture, strict=True)}
        room_node = {r.id: int(n) for r, n in zip(house.rooms, graph.rooms, strict=True)}
        positives = [furniture_node[obj.parent]]
        if obj.room in room_node:
            positives.append(room_node[obj.room])
        pool_nodes = [n for n in (*graph.furniture, *graph.rooms) if int(n) not in positives]
        lo, hi = config.negatives
        n_neg = min(int(rng.integers(lo, hi + 1)), len(pool_nodes))
        negatives = rng.choice(pool_nodes, size=n_neg, replace=False) if n_neg else []
        candidates = np.array([*positives, *negatives], dtype=np.int64)
        labels = np.array([1.0] * len(positives) + [0.0] * n_neg)
        samples.append(gatv2.LinkSample(gatv2.to_torch(graph),
                                        int(token_ids([obj.type], vocabulary)[0]),
                                        candidates, labels))
    return samples


def _type_tables(net: NumpyRelationNet, houses: Sequence[House], vocabulary: Sequence[str]):
    """Mean link probability of every object type with each furniture type and room type over the
    houses' known maps; furniture types the houses lack are scored as lone nodes."""
    object_types = vocabulary[1 + len(ROOM_TYPES):]
    tokens = token_ids(object_types, vocabulary)
    place_col = {t: j for j, t in enumerate(object_types)}
    room_col = {r: j for j, r in enumerate(ROOM_TYPES)}
    of_sum = np.zeros((len(object_types), len(object_types)))
    of_n = np.zeros(len(object_types))
    room_sum = np.zeros((len(object_types), len(ROOM_TYPES)))
    room_n = np.zeros(len(ROOM_TYPES))
    for house in houses:
        graph = scene_graph(house, vocabulary)
        p = net.link_probabilities(graph, tokens, np.concatenate([graph.furniture, graph.rooms]))
        p_f, p_r = p[:, :len(graph.furniture)], p[:, len(graph.furniture):]
        for j, f in enumerate(house.furniture):
            of_sum[:, place_col[f.type]] += p_f[:, j]
            of_n[place_col[f.type]] += 1
        for j, r in enumerate(house.rooms):
            room_sum[:, room_col[r.type]] += p_r[:, j]
            room_n[room_col[r.type]] += 1
    unseen = np.flatnonzero(of_n == 0)
    if len(unseen):
        from interpomdp.knowledge.scene_graph import SceneGraph

        lone = SceneGraph(node_type=tokens[unseen], node_kind=np.full(len(unseen), FURNITURE),
                          edge_index=np.zeros((2, 0), dtype=np.int64),
                          edge_type=np.zeros(0, dtype=np.int64), rooms=np.zeros(0, dtype=np.int64),
                          furniture=np.arange(len(unseen)), objects=np.zeros(0, dtype=np.int64))
        of_sum[:, unseen] = net.link_probabilities(lone, tokens, lone.furniture)
        of_n[unseen] = 1
    room_sum[:, room_n == 0] = 0.5
    return of_sum / of_n, room_sum / np.maximum(room_n, 1)


def train_relation_model(
    houses: Sequence[House], config: TrainConfig | None = None
) -> tuple[LearnedRelationModel, dict]:
    """Train on ``houses``' object-furniture relations; returns the model and a summary
    (relations, houses, epochs, seconds, final_loss, loss history)."""
    config = config or TrainConfig()
    config.validate()
    gatv2 = torch_backend()
    import torch

    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    vocabulary = default_vocabulary()
    with gatv2.torch_threads(config.threads):
        start, cpu_start = time.perf_counter(), time.process_time()
        samples = _samples(houses, vocabulary, config, rng)
        net = gatv2.RelationNet(node_features(vocabulary, config.features), config.dim,
                                config.heads, config.layers, relation_features(config.features))
        history = gatv2.train(net, samples, config.epochs, config.batch_size, config.lr, rng)
        trained = gatv2.to_numpy(net)
        c_of, c_room = _type_tables(trained, houses, vocabulary)
        seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu_start
    summary = {"relations": len(samples), "houses": len(houses), "epochs": config.epochs,
               "seconds": round(seconds, 2), "cpu_seconds": round(cpu_seconds, 2),
               "final_loss": history[-1],
               "loss_history": [round(x, 5) for x in history], "config": asdict(config)}
    log.info("trained the learned relation model: %d relations, %d epochs, %.1f s, loss %.4f",
             len(samples), config.epochs, seconds, history[-1])
    return LearnedRelationModel(trained, vocabulary, c_of, c_room, summary), summary
