"""Procedural ProcTHOR-like houses, in ProcTHOR's own house JSON schema.

``generate_house(seed)`` returns a house dict that
:func:`interpomdp.world.procthor.house_from_json` reads like any real ProcTHOR house (save it with
``json.dump`` and ``load_house`` reopens it). A house is made in four passes, all drawn from one
``numpy.random.default_rng(seed)``:

1. **Floor plan** on a 0.25 m lattice, house and room sizes drawn as ProcTHOR draws them (a grid
   of 1.6-2.2 m cells about 3 sqrt(n) a side, shared by room-type ratios): a public block
   (kitchen, living rooms) split by a squarified
   treemap beside a private block (bedrooms, bathrooms) that is either a treemap too or a wing of
   rooms on both sides of a corridor (a narrow LivingRoom). The plan is turned by one of the 8
   symmetries of the square. Rooms are joined along a spanning tree of the room adjacency
   (bathrooms as leaves) plus a few loops, by doors (``Doorway_*`` assets) or, between public
   rooms, by open walls.
2. **Furniture** (kinematic) per room type as ProcTHOR's floor-object sampler picks it: a
   required core (a kitchen has a counter and a fridge, ...), ProcTHOR's priority types, then up
   to 7 draws of asset groups (dining tables with chairs, ...) or annotated floor types: against walls
   with a clear strip in front, dining and coffee tables in the middle, never in front of a door,
   never cutting a room's floor in two.
3. **Floor clutter**: non-kinematic movable floor objects (bins, plants, boxes, toys, chairs).
4. **Small objects** on receptacles sampled as ProcTHOR samples them, from ``receptacles.json``
   and the room-type frequencies of ``placement-annotations.json``, until a receptacle's top is
   full, only ever on a receptacle whose table lists the type; a share moved to such a receptacle
   in a room type that never holds the type (``metadata.generator.misplaced``).

The generator rasterises exactly as :class:`interpomdp.world.grid.HouseGrid` does (0.25 m cells,
walls on the +x / +z side of their line, items on the cells whose centres they cover) and repairs
as it goes: a piece that would block a door or split a room's floor is not placed, and a small
object that no reachable cell sees (:func:`interpomdp.world.visibility.sees`, 2 m camera) is moved
or dropped. So every house is connected and every small object observable by construction;
``tests/test_generator.py`` checks both through the loader and the grid. ``docs/houses.md`` has
the parameters and the decisions.

One module per job: ``config`` (the knobs), ``floor_plan`` (pass 1), ``catalogue`` (the asset
tables per room type and receptacle), ``furnish`` (passes 2 and 3), ``objects`` (pass 4) and
``writer`` (the ProcTHOR JSON).
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path

import numpy as np

from interpomdp.errors import ConfigError
from interpomdp.world.assets import AssetDatabase, default_assets
from interpomdp.world.generator.catalogue import catalogue
from interpomdp.world.generator.config import GeneratorConfig
from interpomdp.world.generator.floor_plan import floor_plan
from interpomdp.world.generator.furnish import Furnisher
from interpomdp.world.generator.objects import place_objects
from interpomdp.world.generator.writer import house_json
from interpomdp.world.house import House

DEFAULT_SEED = 12  # the project's embedded default house is generate_house(DEFAULT_SEED)


def generate_house(seed: int, config: GeneratorConfig | None = None,
                   assets: AssetDatabase | None = None) -> dict:
    """A ProcTHOR-schema house dict, the same for the same ``seed`` and ``config`` byte for byte."""
    config = config or GeneratorConfig()
    config.validate()
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    furnisher = Furnisher(floor_plan(rng, config), catalogue(assets or default_assets()), config,
                          rng)
    furnisher.run()
    house = house_json(furnisher, place_objects(furnisher))
    house["metadata"]["generator"].update(name="interpomdp", seed=int(seed), config=asdict(config))
    return house


def generated_house(seed: int, config: GeneratorConfig | None = None,
                    assets: AssetDatabase | None = None) -> House:
    """:func:`generate_house` loaded as a :class:`House` (named ``generated-<seed>``)."""
    from interpomdp.world.procthor import house_from_json

    return house_from_json(generate_house(seed, config, assets), name=f"generated-{seed}",
                           assets=assets)


@lru_cache(maxsize=1)
def source_digest() -> str:
    """A short hash of the generator's source: the key of anything fitted on generated houses."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:12]


__all__ = ["DEFAULT_SEED", "GeneratorConfig", "generate_house", "generated_house", "source_digest"]
