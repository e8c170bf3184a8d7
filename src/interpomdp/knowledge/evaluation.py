"""How well a relation model predicts where objects really are: rank of the true receptacle.

For every small object resting on furniture, the house's furniture items are ranked by the model's
affinity for the object's type; ties are broken uniformly at random *in expectation* (a tie of k
items shares their ranks), so a model that says nothing scores exactly the uniform baseline.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass

import numpy as np

from interpomdp.knowledge.relations import RelationModel
from interpomdp.world.house import House


@dataclass(frozen=True)
class ReceptacleScore:
    """Top-1 / top-3 accuracy and mean reciprocal rank over ``n`` objects, with the uniform
    baseline.

    ``skipped`` counts small objects that rest on no furniture item (on the floor or on an
    obstacle).
    """

    top1: float
    top3: float
    mrr: float
    n: int
    skipped: int
    houses: int
    uniform_top1: float
    uniform_top3: float
    uniform_mrr: float

    def as_dict(self) -> dict:
        return asdict(self)


def rank_credit(scores: np.ndarray, true_index: int, k: int) -> tuple[float, float]:
    """(P(rank <= k), E[1 / rank]) of item ``true_index`` under uniform tie-breaking."""
    s = scores[true_index]
    greater = int(np.count_nonzero(scores > s))
    ties = int(np.count_nonzero(scores == s))  # includes the item itself
    ranks = np.arange(greater + 1, greater + ties + 1)
    return float(np.clip((k - greater) / ties, 0.0, 1.0)), float(np.mean(1.0 / ranks))


def evaluate_receptacles(
    model: RelationModel, houses: Iterable[House], use_rooms: bool = True
) -> ReceptacleScore:
    """Score ``model`` on every small object resting on a furniture item of ``houses``.

    Items are ranked by :meth:`RelationModel.furniture_scores` (``use_rooms``: times the room
    affinity).
    """
    top1, top3, rr, uni1, uni3, unirr = [], [], [], [], [], []
    skipped = n_houses = 0
    for house in houses:
        n_houses += 1
        column = {f.id: j for j, f in enumerate(house.furniture)}
        placed = [o for o in house.objects if o.parent in column]
        skipped += len(house.objects) - len(placed)
        if not placed:
            continue
        types = sorted({o.type for o in placed})
        row = {t: i for i, t in enumerate(types)}
        scores = model.furniture_scores(house, types, use_rooms=use_rooms)
        n_items = len(house.furniture)
        uniform = np.zeros(n_items)
        for o in placed:
            j = column[o.parent]
            p1, r = rank_credit(scores[row[o.type]], j, 1)
            p3, _ = rank_credit(scores[row[o.type]], j, 3)
            u1, ur = rank_credit(uniform, j, 1)
            u3, _ = rank_credit(uniform, j, 3)
            top1.append(p1)
            top3.append(p3)
            rr.append(r)
            uni1.append(u1)
            uni3.append(u3)
            unirr.append(ur)

    def mean(xs: list[float]) -> float:
        return float(np.mean(xs)) if xs else float("nan")

    return ReceptacleScore(mean(top1), mean(top3), mean(rr), len(top1), skipped, n_houses,
                           mean(uni1), mean(uni3), mean(unirr))
