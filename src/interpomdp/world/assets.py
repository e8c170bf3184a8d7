"""ProcTHOR's asset databases (vendored in ``interpomdp/data/procthor`` with their licence).

House JSON carries only ``assetId``; the object type, bounding box and properties come from
``asset-database.json``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

from interpomdp.errors import HouseError

DATA_DIR = Path(str(resources.files("interpomdp") / "data" / "procthor"))


@dataclass(frozen=True)
class Asset:
    asset_id: str
    type: str
    size: tuple[float, float, float]  # bounding box (x, y, z) in metres, y up
    primary: str  # Static | Moveable | CanPickup
    secondary: tuple[str, ...]  # Receptacle, CanOpen, ...

    @property
    def pickupable(self) -> bool:
        return self.primary == "CanPickup"

    @property
    def receptacle(self) -> bool:
        return "Receptacle" in self.secondary


class AssetDatabase:
    """``assetId -> Asset`` plus the placement annotations, loaded once per path."""

    def __init__(self, directory: Path | str = DATA_DIR):
        self.directory = Path(directory)
        raw = _read_json(self.directory / "asset-database.json")
        self._assets: dict[str, Asset] = {}
        for obj_type, entries in raw.items():
            for e in entries:
                bb = e.get("boundingBox", {})
                size = tuple(float(bb.get(k, 0.0)) for k in ("x", "y", "z"))
                self._assets[e["assetId"]] = Asset(
                    e["assetId"], obj_type, size, e.get("primaryProperty", ""),
                    tuple(e.get("secondaryProperties") or ()),
                )
        self.placement: dict[str, dict] = _read_json(self.directory / "placement-annotations.json")
        self.types: frozenset[str] = frozenset(raw)

    def __getitem__(self, asset_id: str) -> Asset:
        try:
            return self._assets[asset_id]
        except KeyError:
            raise HouseError(f"unknown assetId {asset_id!r} (not in asset-database.json)") from None

    def __contains__(self, asset_id: str) -> bool:
        return asset_id in self._assets

    def assets_of_type(self, obj_type: str) -> list[Asset]:
        return sorted((a for a in self._assets.values() if a.type == obj_type),
                      key=lambda a: a.asset_id)

    def flag(self, field: str, obj_type: str) -> bool:
        """A placement-annotation flag (``onWall``, ``onFloor``, ``isPickupable``, ...) of a type."""
        return bool(self.placement.get(field, {}).get(obj_type, False))

    def receptacles(self) -> dict[str, dict]:
        """receptacles.json: receptacle type -> {small-object type: {count, p}}."""
        return _read_json(self.directory / "receptacles.json")


def _read_json(path: Path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


@cache
def default_assets() -> AssetDatabase:
    return AssetDatabase()
