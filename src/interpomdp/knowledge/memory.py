"""The memory map M_m: where each object type was found in earlier missions, per house.

It captures a household's habits (the paper's example: a user who always leaves the coffee cup on
the study table). Counts are kept per house and object type over search-location ids (furniture ids,
or whatever ids the caller uses for floor regions); the next mission's prior in that house is
multiplied by ``1 + strength * count`` at each location. A disabled memory records nothing and
biases nothing.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from interpomdp.errors import ConfigError

log = logging.getLogger(__name__)

FORMAT_VERSION = 1


class MemoryMap:
    """Per-house counts of where each object type was found, persisted as JSON.

    Args:
        path: the JSON file it loads from (if it exists) and :meth:`save` writes to; ``None`` keeps
            the memory in this process only. enabled: the switch: when False, :meth:`record` does
            nothing and :meth:`prior_weights` is all ones. strength: how much one earlier finding
            multiplies a location's prior weight (``1 + strength``).
    """

    def __init__(self, path: str | Path | None = None, enabled: bool = True, strength: float = 1.0):
        if not strength >= 0:
            raise ConfigError(f"memory map strength must be >= 0, got {strength!r}")
        self.path = Path(path) if path is not None else None
        self.enabled = enabled
        self.strength = float(strength)
        self._counts: dict[str, dict[str, dict[str, int]]] = {}
        if self.path is not None and self.path.exists():
            self._counts = _read(self.path)

    def record(self, house: str, object_type: str, location: str) -> None:
        """Remember that an object of ``object_type`` was found at ``location`` in ``house``."""
        if not self.enabled:
            return
        per_type = self._counts.setdefault(house, {}).setdefault(object_type, {})
        per_type[location] = per_type.get(location, 0) + 1

    def counts(self, house: str, object_type: str) -> dict[str, int]:
        """Location id -> how many times ``object_type`` was found there in ``house``."""
        return dict(self._counts.get(house, {}).get(object_type, {}))

    def prior_weights(self, house: str, object_type: str, locations: Sequence[str]) -> np.ndarray:
        """Multiplicative prior factors ``1 + strength * count``, one per location (all >= 1)."""
        weights = np.ones(len(locations))
        if not self.enabled:
            return weights
        seen = self._counts.get(house, {}).get(object_type, {})
        if seen:
            counts = np.array([seen.get(loc, 0) for loc in locations], dtype=float)
            weights += self.strength * counts
        return weights

    def forget(self, house: str | None = None) -> None:
        """Drop the memory of one house, or of every house."""
        if house is None:
            self._counts.clear()
        else:
            self._counts.pop(house, None)

    def save(self, path: str | Path | None = None) -> Path:
        """Write the memory atomically to ``path`` (default: the path it was opened with)."""
        target = Path(path) if path is not None else self.path
        if target is None:
            raise ConfigError("memory map has no file: pass a path to save()")
        target.parent.mkdir(parents=True, exist_ok=True)
        payload = {"version": FORMAT_VERSION, "houses": self._counts}
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=target.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(payload, f, indent=1, sort_keys=True)
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        log.debug("memory map saved to %s", target)
        return target


def _read(path: Path) -> dict[str, dict[str, dict[str, int]]]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: unreadable memory map ({exc})") from None
    if not isinstance(data, dict) or data.get("version") != FORMAT_VERSION:
        raise ConfigError(f"{path}: not a memory map (expected version {FORMAT_VERSION})")
    houses = data.get("houses")
    if not isinstance(houses, dict):
        raise ConfigError(f"{path}: field 'houses' must be an object")
    for house, types in houses.items():
        if not isinstance(types, dict):
            raise ConfigError(f"{path}: houses.{house} must be an object")
        for obj_type, locations in types.items():
            valid = isinstance(locations, dict) and all(
                isinstance(c, int) and not isinstance(c, bool) and c >= 0
                for c in locations.values())
            if not valid:
                raise ConfigError(
                    f"{path}: houses.{house}.{obj_type} must map locations to counts >= 0")
    return houses
