"""COS-POMDP's correlation model (Zheng et al., ICRA 2022): the mean distance between object classes
in training houses, which makes a pair "close" or "far" in its observation model.

It is knowledge learned offline from training houses (the generator's training split, plus optionally
real houses other than the one searched), so it lives here, not in the agent.
"""

from __future__ import annotations

import functools
import json
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from interpomdp.world.house import House

log = logging.getLogger(__name__)

CLOSE_M = 2.0  # a correlated pair is "close" below this mean distance
TRAINING_HOUSES = 60  # generated houses (seeds 0..59, the relation models' training split)
HOUSES_ENV = "INTERPOMDP_HOUSES"  # a folder of real training houses for the correlation model
CACHE_DIR = Path(os.environ.get("INTERPOMDP_CACHE", Path.home() / ".cache" / "interpomdp"))


@dataclass(frozen=True)
class CorrelationModel:
    """How far, on average, an object class lies from the nearest instance of another class
    (small objects and furniture) in the training houses, in metres.

    Held as per-pair sums and house counts, so models of two house sets merge exactly.
    """

    sums: dict[tuple[str, str], float]
    counts: dict[tuple[str, str], int]  # number of training houses holding both classes

    @property
    def distance(self) -> dict[tuple[str, str], float]:
        return {k: v / self.counts[k] for k, v in self.sums.items()}

    @classmethod
    def fit(cls, houses: Sequence[House]) -> CorrelationModel:
        """For each small-object class ``a`` and other class ``b`` of each house, the mean over
        ``a``'s instances of the distance to the nearest ``b``; then the mean over houses.

        The nearest instance, not all pairs: in a many-room house all-pairs means are dominated by
        instances in other rooms and every pair would come out "far".
        """
        sums: dict[tuple[str, str], float] = {}
        counts: dict[tuple[str, str], int] = {}
        for house in houses:
            small: dict[str, list[tuple[float, float]]] = {}
            for o in house.objects:
                small.setdefault(o.type, []).append(o.position)
            anything = {t: list(p) for t, p in small.items()}
            for f in getattr(house, "furniture", ()):
                anything.setdefault(f.type, []).append(f.center)
            for a in sorted(small):
                pa = np.asarray(small[a], float)
                for b in sorted(anything):
                    if a == b:
                        continue
                    pb = np.asarray(anything[b], float)
                    d = np.hypot(pa[:, None, 0] - pb[None, :, 0], pa[:, None, 1] - pb[None, :, 1])
                    sums[(a, b)] = sums.get((a, b), 0.0) + float(d.min(axis=1).mean())
                    counts[(a, b)] = counts.get((a, b), 0) + 1
        return cls(sums, counts)

    def merged(self, other: CorrelationModel) -> CorrelationModel:
        """The model of both house sets."""
        sums, counts = dict(self.sums), dict(self.counts)
        for k, v in other.sums.items():
            sums[k] = sums.get(k, 0.0) + v
            counts[k] = counts.get(k, 0) + other.counts[k]
        return CorrelationModel(sums, counts)

    def correlated(self, target: str, k: int = 5, min_support: int = 2,
                   max_m: float | None = CLOSE_M) -> list[tuple[str, float]]:
        """The ``k`` classes closest to ``target`` on average (seen together in enough houses),
        among the "close" ones (``max_m``; None keeps "far" pairs too)."""
        pairs = [(b, d) for (a, b), d in self.distance.items()
                 if a == target and self.counts[(a, b)] >= min_support
                 and (max_m is None or d < max_m)]
        return sorted(pairs, key=lambda p: (p[1], p[0]))[:k]

    def to_json(self) -> str:
        return json.dumps({"sums": [[a, b, v] for (a, b), v in sorted(self.sums.items())],
                           "counts": [[a, b, n] for (a, b), n in sorted(self.counts.items())]})

    @classmethod
    def from_json(cls, text: str) -> CorrelationModel:
        data = json.loads(text)
        return cls({(a, b): float(v) for a, b, v in data["sums"]},
                   {(a, b): int(n) for a, b, n in data["counts"]})


@functools.lru_cache(maxsize=1)
def generated_correlations(n_houses: int = TRAINING_HOUSES) -> CorrelationModel:
    """Fitted on the generator's training houses (seeds ``0..n-1``, never the benchmark's), once
    per process, and cached on disk under a key of the generator's source (a changed generator
    is refitted, never read stale)."""
    from interpomdp.world import generator

    path = CACHE_DIR / f"cos-correlations-{n_houses}-{generator.source_digest()}.json"
    try:
        return CorrelationModel.from_json(path.read_text())
    except (OSError, ValueError, KeyError):
        pass
    model = CorrelationModel.fit([generator.generated_house(seed) for seed in range(n_houses)])
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(model.to_json())
        tmp.replace(path)  # atomic: parallel workers never read half a file
    except OSError as exc:
        log.debug("cos-pomdp: cannot cache the correlation model (%s)", exc)
    return model


@functools.lru_cache(maxsize=4)
def house_correlations(folder: str, exclude: str) -> CorrelationModel:
    """Fitted on the real house JSON files of ``folder`` except the one named ``exclude``."""
    from interpomdp.world.procthor import load_house

    houses = [h for h in (load_house(f) for f in sorted(Path(folder).glob("*.json")))
              if h.name != exclude]
    return CorrelationModel.fit(houses)


def default_correlations(house_name: str = "", folder: str | None = None) -> CorrelationModel:
    """The generated training houses, plus the real houses of ``folder`` (default
    ``$INTERPOMDP_HOUSES``) other than the one being searched (leave one out)."""
    model = generated_correlations()
    folder = folder or os.environ.get(HOUSES_ENV)
    if folder and Path(folder).is_dir():
        model = model.merged(house_correlations(str(folder), house_name))
    return model
