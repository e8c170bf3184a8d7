"""Pass 3, small objects: the children of receptacles, each seen from some reachable cell."""

from __future__ import annotations

import logging

import numpy as np

from interpomdp.world.generator.config import CAMERA_DEPTH, UNIT
from interpomdp.world.generator.furnish import Furnisher
from interpomdp.world.generator.writer import xyz
from interpomdp.world.grid import FloorPlan
from interpomdp.world.visibility import sees

log = logging.getLogger(__name__)


def place_objects(furnisher: Furnisher) -> list[str]:
    """Put small objects on the furnished house's receptacles; the ids of the misplaced ones."""
    return _Objects(furnisher).run()


class _Objects:
    def __init__(self, f: Furnisher):
        self.plan, self.cat, self.config, self.rng, self.geo = f.plan, f.cat, f.config, f.rng, f.geo
        self.room, self.wall, self.opening = f.room, f.wall, f.opening
        self.furniture, self.obstacle, self.parts = f.furniture, f.obstacle, f.parts

    def run(self) -> list[str]:
        """Children of the receptacles; a share moved to unusual receptacles; unseen ones moved."""
        plan = FloorPlan(self.geo, self.room, self.wall, self.opening, self.furniture,
                         tuple(f"room|{i + 2}" for i in range(len(self.plan.types))), "generated")
        passable = plan.free & (self.obstacle < 0)
        reachable = plan.check_connected(passable)
        self.codes = plan.visibility_codes(self.obstacle, len(self.parts))
        self.viewers = np.argwhere(reachable)
        self._seen: dict[tuple[int, int], bool] = {}

        hosts = [k for k, p in enumerate(self.parts) if p.asset.type in self.cat.receptacles]
        wanted: list[tuple[int, str]] = []  # (part index, object type)
        for k in hosts:
            table = self.cat.receptacles[self.parts[k].asset.type]
            density = self.config.object_density
            picks = [t for t, p in table.items() if self.rng.random() < min(1.0, p * density)]
            w, _, d = self.parts[k].asset.size
            cap = min(self.config.max_objects_per_receptacle, max(1, int(w * d / 0.12)))
            if len(picks) > cap:
                picks = [picks[j] for j in sorted(self.rng.choice(len(picks), cap, replace=False))]
            wanted.extend((k, t) for t in picks)
        n_moved = round(self.config.misplaced_share * len(wanted))
        moved = set(self.rng.choice(len(wanted), n_moved, replace=False).tolist())
        misplaced = []
        for j, (k, otype) in enumerate(wanted):
            if j in moved:
                odd = [h for h in hosts
                       if otype not in self.cat.receptacles[self.parts[h].asset.type]]
                if odd:
                    k = odd[int(self.rng.integers(len(odd)))]
            if self._put_object(k, otype) and j in moved and k != wanted[j][0]:
                misplaced.append(self.parts[k].children[-1]["id"])
        return misplaced

    def _put_object(self, k: int, otype: str) -> bool:
        host = self.parts[k]
        options = self.cat.by_type.get(otype, [])
        if not options:
            return False
        asset = options[int(self.rng.integers(len(options)))]
        w, h, d = host.asset.size
        cells = np.argwhere(self.furniture == k)
        for _ in range(4):
            u = self.rng.uniform(-0.5, 0.5) * max(w - 0.1 - asset.size[0], 0.0)
            v = self.rng.uniform(-0.5, 0.5) * max(d - 0.1 - asset.size[2], 0.0)
            t = np.deg2rad(host.yaw)
            x = host.center[0] + u * np.cos(t) + v * np.sin(t)
            z = host.center[1] - u * np.sin(t) + v * np.cos(t)
            cell = _nearest(cells, self.geo.to_cell(x, z))
            if self._observable(cell):
                y = h * (0.55 if host.asset.type == "Fridge" else 1.0) + asset.size[1] / 2
                number = sum(len(p.children) for p in self.parts)
                host.children.append({
                    "assetId": asset.asset_id,
                    "id": f"{otype}|surface|{host.room + 2}|{number}",
                    "kinematic": False,
                    "position": xyz(x, y, z),
                    "rotation": xyz(0, 90.0 * int(self.rng.integers(4)), 0),
                })
                return True
        log.debug("generator: dropped a %s on %s, seen from nowhere", otype, host.asset.type)
        return False

    def _observable(self, cell: tuple[int, int]) -> bool:
        if cell not in self._seen:
            self._seen[cell] = self._sees(cell)
        return self._seen[cell]

    def _sees(self, cell: tuple[int, int]) -> bool:
        r, c = cell
        depth = CAMERA_DEPTH / UNIT
        v = self.viewers
        near = v[np.abs(v[:, 0] - r) + np.abs(v[:, 1] - c) <= 2 * depth]
        return bool(sees(self.codes, near, (r, c), depth).any())


def _nearest(cells: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
    """The cell of ``cells`` nearest ``cell`` (itself if listed), as HouseGrid snaps an object."""
    d = (cells[:, 0] - cell[0]) ** 2 + (cells[:, 1] - cell[1]) ** 2
    k = int(np.argmin(d))
    return int(cells[k, 0]), int(cells[k, 1])
