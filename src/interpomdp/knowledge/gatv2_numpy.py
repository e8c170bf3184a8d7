"""The learned relation model's GATv2 network at inference, in numpy (no torch needed).

:class:`NumpyRelationNet` computes what :class:`~interpomdp.knowledge.gatv2.RelationNet` computes
(``encode``, ``link_logits``, a sigmoid), from the same weights (its ``state_dict`` as arrays), in
float32 as torch does: the type projection plus a node-kind embedding, then per layer a GATv2Conv as
torch-geometric's (heads concatenated, each edge's relation attribute through ``lin_edge``, self-loops
whose attribute is the mean of the node's incoming edges', LeakyReLU 0.2 of ``x_i + x_j + e``,
softmax over each node's incoming edges, bias), an ELU, a residual sum and a LayerNorm; the query
and scorer MLPs give the link logits. Only float rounding differs from torch (about 1e-7).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from interpomdp.knowledge.scene_graph import SceneGraph

NEGATIVE_SLOPE = 0.2  # GATv2Conv's LeakyReLU
LAYER_NORM_EPS = 1e-5  # torch.nn.LayerNorm's default


def _shapes(num_types: int, text_dim: int, num_relations: int, edge_dim: int, dim: int,
            heads: int, layers: int) -> dict[str, tuple[int, ...]]:
    """The ``state_dict`` array shapes of a network with these sizes (torch's names)."""
    shapes = {"features": (num_types, text_dim), "relation_features": (num_relations, edge_dim),
              "type_projection.weight": (dim, text_dim), "type_projection.bias": (dim,),
              "kind_embedding.weight": (3, dim)}
    for i in range(layers):
        shapes |= {f"convs.{i}.att": (1, heads, dim // heads), f"convs.{i}.bias": (dim,),
                   f"convs.{i}.lin_l.weight": (dim, dim), f"convs.{i}.lin_l.bias": (dim,),
                   f"convs.{i}.lin_r.weight": (dim, dim), f"convs.{i}.lin_r.bias": (dim,),
                   f"convs.{i}.lin_edge.weight": (dim, edge_dim),
                   f"norms.{i}.weight": (dim,), f"norms.{i}.bias": (dim,)}
    return shapes | {"query.0.weight": (dim, dim), "query.0.bias": (dim,),
                     "query.2.weight": (dim, dim), "query.2.bias": (dim,),
                     "scorer.0.weight": (dim, 3 * dim), "scorer.0.bias": (dim,),
                     "scorer.2.weight": (1, dim), "scorer.2.bias": (1,)}


def _check_state(state: Mapping[str, np.ndarray]) -> None:
    """Raise ``ValueError`` naming the first array that is missing or has the wrong shape."""
    for name in ("features", "relation_features", "type_projection.weight", "convs.0.att"):
        if name not in state:
            raise ValueError(f"no array {name!r}")
    num_types, text_dim = state["features"].shape
    num_relations, edge_dim = state["relation_features"].shape
    dim, heads = state["type_projection.weight"].shape[0], state["convs.0.att"].shape[1]
    expected = _shapes(num_types, text_dim, num_relations, edge_dim, dim, heads, _layers(state))
    for name, shape in expected.items():
        if name not in state:
            raise ValueError(f"no array {name!r}")
        if tuple(state[name].shape) != shape:
            raise ValueError(f"array {name!r} has shape {tuple(state[name].shape)}, expected {shape}")
    if extra := sorted(set(state) - set(expected)):
        raise ValueError(f"unexpected array {extra[0]!r}")


def _layers(state: Mapping[str, np.ndarray]) -> int:
    return len({name.split(".")[1] for name in state if name.startswith("convs.")})


def _sigmoid(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):  # exp overflows to inf for very negative logits: 1 / inf = 0
        return 1 / (1 + np.exp(-x))


def _layer_norm(x: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    centred = x - x.mean(axis=-1, keepdims=True)
    variance = (centred * centred).mean(axis=-1, keepdims=True)
    return centred / np.sqrt(variance + np.float32(LAYER_NORM_EPS)) * weight + bias


def _elu(x: np.ndarray) -> np.ndarray:
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0)))


class NumpyRelationNet:
    """The trained network from its ``state_dict`` arrays (torch's names; checked on construction).

    The type projection and query MLP of every vocabulary token, and each layer's projection of each
    relation's attribute, depend on no graph: they are computed once here.
    """

    def __init__(self, state: Mapping[str, np.ndarray]):
        _check_state(state)
        self.state = {name: np.ascontiguousarray(a, dtype=np.float32) for name, a in state.items()}
        s = self.state
        self.dim, self.heads = s["type_projection.weight"].shape[0], s["convs.0.att"].shape[1]
        self.layers = _layers(s)
        linears = ["type_projection", "query.0", "query.2", "scorer.0", "scorer.2",
                   *(f"convs.{i}.{lin}" for i in range(self.layers)
                     for lin in ("lin_l", "lin_r", "lin_edge"))]
        # x @ W.T + b as torch's Linear; a contiguous W.T keeps BLAS fast on small matrices
        self._linears = {name: (np.ascontiguousarray(s[f"{name}.weight"].T), s.get(f"{name}.bias"))
                         for name in linears}
        self.type_vectors = self._linear(s["features"], "type_projection")
        hidden = np.maximum(self._linear(self.type_vectors, "query.0"), 0)
        self.query_vectors = self._linear(hidden, "query.2")
        self.relation_vectors = [self._linear(s["relation_features"], f"convs.{i}.lin_edge")
                                 for i in range(self.layers)]

    def _linear(self, x: np.ndarray, name: str) -> np.ndarray:
        weight_t, bias = self._linears[name]
        return x @ weight_t if bias is None else x @ weight_t + bias

    def hyperparameters(self) -> dict:
        return {"dim": self.dim, "heads": self.heads, "layers": self.layers}

    def encode(self, graph: SceneGraph) -> np.ndarray:
        """(num_nodes, dim) node embeddings of ``graph``."""
        n, (src, dst) = graph.num_nodes, graph.edge_index
        keep = src != dst  # GATv2Conv drops self-loops, then adds one per node
        nodes = np.arange(n)
        # edges grouped by target node, each group's self-loop last (a stable sort)
        order = np.argsort(np.concatenate([dst[keep], nodes]), kind="stable")
        edge_src = np.concatenate([src[keep], nodes])[order]
        edge_dst = np.concatenate([dst[keep], nodes])[order]
        incoming = np.bincount(dst[keep], minlength=n)
        starts = np.cumsum(incoming + 1) - incoming - 1
        loops = starts + incoming
        is_edge = np.ones(len(order), bool)
        is_edge[loops] = False
        relation = graph.edge_type[keep][order[is_edge]]
        count = np.maximum(incoming, 1).astype(np.float32)[:, None]
        s = self.state
        h = self.type_vectors[graph.node_type] + s["kind_embedding.weight"][graph.node_kind]
        for i in range(self.layers):
            e = np.zeros((len(order), self.dim), np.float32)
            e[is_edge] = self.relation_vectors[i][relation]
            e[loops] = np.add.reduceat(e, starts, axis=0) / count  # the mean of the incoming
            conv = self._conv(h, i, edge_src, edge_dst, e, starts)
            h = _layer_norm(h + _elu(conv), s[f"norms.{i}.weight"], s[f"norms.{i}.bias"])
        return h

    def _conv(self, h: np.ndarray, i: int, src: np.ndarray, dst: np.ndarray, e: np.ndarray,
              starts: np.ndarray) -> np.ndarray:
        s, heads = self.state, self.heads
        x_l = self._linear(h, f"convs.{i}.lin_l").reshape(len(h), heads, -1)
        x_r = self._linear(h, f"convs.{i}.lin_r").reshape(len(h), heads, -1)
        x_j = x_l[src]
        z = x_j + x_r[dst] + e.reshape(len(e), heads, -1)
        z = np.where(z > 0, z, z * np.float32(NEGATIVE_SLOPE))
        score = (z * s[f"convs.{i}.att"]).sum(axis=-1)  # (edges, heads)
        weight = np.exp(score - np.maximum.reduceat(score, starts, axis=0)[dst])
        alpha = weight / np.add.reduceat(weight, starts, axis=0)[dst]
        out = np.add.reduceat(x_j * alpha[..., None], starts, axis=0)
        return out.reshape(len(h), -1) + s[f"convs.{i}.bias"]

    def link_logits(self, targets: np.ndarray, node_h: np.ndarray) -> np.ndarray:
        """(len(targets), len(node_h)) logit of each target type token with each node."""
        q = self.query_vectors[targets][:, None, :]
        h = np.broadcast_to(node_h[None], (len(q), *node_h.shape))
        q = np.broadcast_to(q, h.shape)
        pairs = np.concatenate([q, h, q * h], axis=-1).reshape(-1, 3 * self.dim)
        hidden = np.maximum(self._linear(pairs, "scorer.0"), 0)
        return self._linear(hidden, "scorer.2").reshape(len(targets), len(node_h))

    def link_probabilities(self, graph: SceneGraph, targets: np.ndarray,
                           nodes: np.ndarray) -> np.ndarray:
        """``(len(targets), len(nodes))`` link probabilities of each target type with each node."""
        t, n = len(targets), len(nodes)
        if t == 0 or n == 0:
            return np.zeros((t, n))
        h = self.encode(graph)[np.asarray(nodes, dtype=np.intp)]
        logits = self.link_logits(np.asarray(targets, dtype=np.intp), h)
        return _sigmoid(logits).astype(np.float64)
