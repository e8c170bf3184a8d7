"""Where a rasterised house comes from: a ProcTHOR JSON file, a generator seed, or the default house."""

from __future__ import annotations

from pathlib import Path

from interpomdp.errors import ConfigError
from interpomdp.world.grid import CELL_M, HouseGrid
from interpomdp.world.procthor import load_house


def load_grid(house: str | Path | None = None, generate: int | None = None,
              cell: float = CELL_M) -> HouseGrid:
    """The rasterised house: a ProcTHOR JSON path, a generator seed, or (neither) the default house."""
    if house is not None and generate is not None:
        raise ConfigError("give a house file or a generator seed, not both")
    if house is not None:
        h = load_house(house)
    else:
        from interpomdp.world.generator import DEFAULT_SEED, generated_house

        h = generated_house(DEFAULT_SEED if generate is None else generate)
    grid = HouseGrid.from_house(h, cell)
    grid.check_connected()
    return grid
