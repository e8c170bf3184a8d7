"""Relation models: query time per mission and receptacle-ranking quality on real houses.

    python benchmarks/relations.py [--houses PATH...] [--model relations.pt] [--repeat 2000]

Prints, per backend, the time of one mission's relation query (3 targets x the house's furniture
types x 20 landmark types x its room types; first and repeated, which commonsense caches) and of
``furniture_scores``, then the ``relations eval`` figures (top-1, top-3, MRR) beside the uniform
baseline.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from interpomdp.commands.relations import default_house_paths, load_houses
from interpomdp.knowledge import CommonsenseModel, evaluate_receptacles, make_relation_model


def per_call_us(fn, repeat: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - start) / repeat * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--houses", nargs="+", type=Path)
    parser.add_argument("--model", type=Path, help="learned checkpoint to include")
    parser.add_argument("--repeat", type=int, default=2000)
    args = parser.parse_args()
    houses = load_houses(args.houses or default_house_paths())
    house = max(houses, key=lambda h: len(h.furniture))
    rng = np.random.default_rng(0)
    object_types = sorted({o.type for h in houses for o in h.objects})
    targets = list(rng.choice(object_types, size=3, replace=False))
    landmarks = list(rng.choice(object_types, size=min(20, len(object_types)), replace=False))
    furniture = sorted({f.type for f in house.furniture})
    rooms = sorted({r.type for r in house.rooms})
    print(f"mission query: {len(targets)} targets x {len(furniture)} furniture types x "
          f"{len(landmarks)} landmarks x {len(rooms)} room types; house {house.name} "
          f"({len(house.furniture)} furniture items)")

    models = [make_relation_model("commonsense")]
    if args.model:
        models.append(make_relation_model("learned", path=args.model))
    for model in models:
        def query(model=model):
            return model.relations(targets, furniture, landmarks, rooms)

        def uncached(model=model):
            if isinstance(model, CommonsenseModel):
                model._cache.clear()
            return query(model)

        repeat = args.repeat if isinstance(model, CommonsenseModel) else max(args.repeat // 100, 5)
        print(f"{model.name:12} relations(): {per_call_us(uncached, repeat):9.1f} us first, "
              f"{per_call_us(query, repeat):7.1f} us repeated; furniture_scores(): "
              f"{per_call_us(lambda m=model: m.furniture_scores(house, targets), repeat):9.1f} us")
    print()
    print(f"{'backend':12} {'top1':>6} {'top3':>6} {'mrr':>6}   (uniform {'top1':>6} {'top3':>6} "
          f"{'mrr':>6})   n")
    for model in models:
        s = evaluate_receptacles(model, houses)
        print(f"{model.name:12} {s.top1:6.3f} {s.top3:6.3f} {s.mrr:6.3f}   (        "
              f"{s.uniform_top1:6.3f} {s.uniform_top3:6.3f} {s.uniform_mrr:6.3f})   {s.n}")


if __name__ == "__main__":
    main()
