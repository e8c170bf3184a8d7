"""The GATv2 link-prediction network behind the learned relation model, for training (needs torch
and pyg); :mod:`interpomdp.knowledge.gatv2_numpy` answers the queries of the trained network.

A query (a target type) is scored against graph nodes (furniture items, rooms): the graph is encoded
by GATv2Conv layers over each node's text features
(:func:`~interpomdp.knowledge.scene_graph.node_features`) plus a node-kind embedding, with the
relation of each edge (its phrase's embedding, or one-hot) as its attribute; the query is the target
type's text features through an MLP; an MLP of both gives the link logit. Both feature tables are
buffers of the network, so a checkpoint needs no encoder at inference.
Only :mod:`interpomdp.knowledge.learned` imports this module, for training.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch_geometric.nn import GATv2Conv

from interpomdp.knowledge.gatv2_numpy import NumpyRelationNet
from interpomdp.knowledge.scene_graph import NUM_RELATIONS, SceneGraph


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run torch ops on ``n`` CPU threads, then restore the setting. Scene graphs are small: extra
    threads only add synchronisation, which on a busy machine costs far more than it saves."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class RelationNet(nn.Module):
    """GATv2 encoder of a scene graph and an MLP link scorer for (target type, node) pairs.

    Args:
        features: (num_types, text_dim) text features of every type token (kept in the checkpoint).
        relation_features: (NUM_RELATIONS, edge_dim) edge attribute of each relation (kept in the
            checkpoint); default one-hot.
    """

    def __init__(self, features: np.ndarray | torch.Tensor, dim: int = 64, heads: int = 4,
                 layers: int = 2, relation_features: np.ndarray | torch.Tensor | None = None):
        super().__init__()
        features = torch.as_tensor(np.asarray(features, np.float32))
        if relation_features is None:
            relation_features = np.eye(NUM_RELATIONS, dtype=np.float32)
        relation_features = torch.as_tensor(np.asarray(relation_features, np.float32))
        text_dim = features.shape[1]
        self.register_buffer("features", features)
        self.register_buffer("relation_features", relation_features)
        self.type_projection = nn.Linear(text_dim, dim)
        self.kind_embedding = nn.Embedding(3, dim)
        self.convs = nn.ModuleList(
            GATv2Conv(dim, dim // heads, heads=heads, edge_dim=relation_features.shape[1],
                      add_self_loops=True, fill_value="mean")
            for _ in range(layers))
        self.norms = nn.ModuleList(nn.LayerNorm(dim) for _ in range(layers))
        self.query = nn.Sequential(nn.Linear(dim, dim), nn.ReLU(), nn.Linear(dim, dim))
        self.scorer = nn.Sequential(nn.Linear(3 * dim, dim), nn.ReLU(), nn.Linear(dim, 1))

    def type_vectors(self, types: torch.Tensor) -> torch.Tensor:
        return self.type_projection(self.features[types])

    def encode(self, graph: TorchGraph) -> torch.Tensor:
        h = self.type_vectors(graph.node_type) + self.kind_embedding(graph.node_kind)
        edge_attr = self.relation_features[graph.edge_type]
        for conv, norm in zip(self.convs, self.norms, strict=True):
            h = norm(h + torch.nn.functional.elu(conv(h, graph.edge_index, edge_attr)))
        return h

    def link_logits(self, target_type: torch.Tensor, node_h: torch.Tensor) -> torch.Tensor:
        q = self.query(self.type_vectors(target_type))
        return self.scorer(torch.cat([q, node_h, q * node_h], dim=1)).squeeze(1)


@dataclass(frozen=True)
class TorchGraph:
    node_type: torch.Tensor
    node_kind: torch.Tensor
    edge_index: torch.Tensor
    edge_type: torch.Tensor

    @property
    def num_nodes(self) -> int:
        return int(self.node_type.shape[0])


def to_torch(graph: SceneGraph) -> TorchGraph:
    return TorchGraph(torch.from_numpy(graph.node_type), torch.from_numpy(graph.node_kind),
                      torch.from_numpy(graph.edge_index), torch.from_numpy(graph.edge_type))


def collate(graphs: Sequence[TorchGraph]) -> tuple[TorchGraph, np.ndarray]:
    """One disjoint-union graph of ``graphs`` and each graph's node offset in it."""
    sizes = np.array([g.num_nodes for g in graphs])
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    merged = TorchGraph(
        torch.cat([g.node_type for g in graphs]),
        torch.cat([g.node_kind for g in graphs]),
        torch.cat([g.edge_index + int(o) for g, o in zip(graphs, offsets, strict=True)], dim=1),
        torch.cat([g.edge_type for g in graphs]),
    )
    return merged, offsets


@dataclass(frozen=True)
class LinkSample:
    """One training relation: a graph, the target type token, candidate nodes and their labels."""

    graph: TorchGraph
    target: int
    candidates: np.ndarray  # node indices in ``graph``
    labels: np.ndarray  # 1.0 true relation, 0.0 unrelated


def train(
    net: RelationNet,
    samples: Sequence[LinkSample],
    epochs: int,
    batch_size: int,
    lr: float,
    rng: np.random.Generator,
) -> list[float]:
    """Adam on binary cross-entropy over the samples' links; returns the mean loss of each epoch."""
    try:
        optimiser = torch.optim.Adam(net.parameters(), lr=lr, fused=True)
    except (RuntimeError, TypeError):  # torch builds without a fused CPU Adam
        optimiser = torch.optim.Adam(net.parameters(), lr=lr, foreach=True)
    loss_fn = nn.BCEWithLogitsLoss()
    net.train()
    history = []
    for _ in range(epochs):
        order = rng.permutation(len(samples))
        total, count = 0.0, 0
        for start in range(0, len(order), batch_size):
            chunk = [samples[i] for i in order[start:start + batch_size]]
            graph, offsets = collate([s.graph for s in chunk])
            nodes = torch.from_numpy(np.concatenate(
                [s.candidates + o for s, o in zip(chunk, offsets, strict=True)]))
            targets = torch.from_numpy(np.concatenate(
                [np.full(len(s.candidates), s.target) for s in chunk]))
            labels = torch.from_numpy(np.concatenate([s.labels for s in chunk]).astype(np.float32))
            h = net.encode(graph)
            loss = loss_fn(net.link_logits(targets, h[nodes]), labels)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(chunk)
            count += len(chunk)
        history.append(total / max(count, 1))
    net.eval()
    return history


def to_numpy(net: RelationNet) -> NumpyRelationNet:
    """The trained network for inference: its weights and feature tables as numpy arrays."""
    return NumpyRelationNet({name: t.detach().cpu().numpy() for name, t in net.state_dict().items()})
