"""Pass 4, small objects: the children of receptacles, each seen from some reachable cell."""

from __future__ import annotations

import logging

import numpy as np

from interpomdp.world.generator.config import CAMERA_DEPTH, UNIT
from interpomdp.world.generator.furnish import Furnisher
from interpomdp.world.generator.writer import xyz
from interpomdp.world.grid import FloorPlan
from interpomdp.world.visibility import sees

log = logging.getLogger(__name__)

HOUSE_BIAS = (-0.3, 0.1)  # ProcTHOR's per-house bias: this range scaled by a Beta(3.5, 1.9) draw
HOUSE_BIAS_BETA = (3.5, 1.9)
MAX_OF_TYPE = 3  # instances of one type on one receptacle
TV_ON_STAND = 0.8  # the real houses: 8 of their 9 TV stands carry a television
# ProcTHOR's "sink-with-faucet" asset group: a bathroom sink comes with its faucet; a kitchen
# counter has its own sink and faucet, so the sampler puts no faucet in a kitchen
BUILT_IN = {"Kitchen": ("Faucet",)}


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
        wanted = self._sample(hosts)
        n_moved = round(self.config.misplaced_share * len(wanted))
        moved = set(self.rng.choice(len(wanted), n_moved, replace=False).tolist())
        present = [set() for _ in self.plan.types]  # object types each room holds
        for part in self.parts:
            present[part.room].add(part.asset.type)
        self.used = np.zeros(len(self.parts))  # top area each receptacle's objects cover
        for k in hosts:  # ProcTHOR's "television" asset group: a TV stand with its TV
            if self.parts[k].asset.type == "TVStand" and self.rng.random() < TV_ON_STAND:
                width = self.parts[k].asset.size[0]
                tvs = [a for a in self.cat.by_type.get("Television", []) if a.size[0] <= width]
                if tvs and self._put_object(k, "Television", tvs, fill=False):
                    present[self.parts[k].room].add("Television")
        for k in hosts:
            if self.parts[k].asset.type == "Sink" and "Faucet" not in present[self.parts[k].room] \
                    and self._put_object(k, "Faucet", fill=False):
                present[self.parts[k].room].add("Faucet")
        misplaced = []
        for j, (k, otype) in enumerate(wanted):
            if j in moved:  # to a receptacle that holds the type, in a room that never has it
                odd = [h for h in hosts
                       if otype in self.cat.receptacles[self.parts[h].asset.type]
                       and not self.cat.allowed_in(otype, self.plan.types[self.parts[h].room])]
                if odd:
                    k = odd[int(self.rng.integers(len(odd)))]
            room = self.parts[k].room
            if otype in present[room] and otype not in self.cat.multiple:
                continue
            if self._put_object(k, otype):
                present[room].add(otype)
                if j in moved and k != wanted[j][0]:
                    misplaced.append(self.parts[k].children[-1]["id"])
        return misplaced

    def _sample(self, hosts: list[int]) -> list[tuple[int, str]]:
        """(receptacle, object type) draws as ProcTHOR makes them: per room, every pair the room
        type allows is kept with its biased probability, in random order, 1-3 instances each."""
        bias = HOUSE_BIAS[0] + (HOUSE_BIAS[1] - HOUSE_BIAS[0]) * self.rng.beta(*HOUSE_BIAS_BETA)
        wanted: list[tuple[int, str]] = []
        for room, rtype in enumerate(self.plan.types):
            groups = []
            for k in hosts:
                if self.parts[k].room != room:
                    continue
                names, p, keep = self.cat.spawn[(rtype, self.parts[k].asset.type)]
                for j in np.flatnonzero(self.rng.random(len(names)) <= keep + bias):
                    if names[j] not in BUILT_IN.get(rtype, ()):
                        groups.append((k, names[j], p[j]))
            for g in self.rng.permutation(len(groups)):
                k, otype, p = groups[g]
                n = 1
                while n < MAX_OF_TYPE and self.rng.random() <= p:
                    n += 1
                wanted.extend([(k, otype)] * n)
        return wanted

    def _put_object(self, k: int, otype: str, options: list | None = None,
                    fill: bool = True) -> bool:
        """Put one ``otype`` on receptacle ``k`` where a reachable cell sees it, if there is room
        (``fill``: it takes its share of the top)."""
        host = self.parts[k]
        options = options or self.cat.small[otype]
        asset = options[int(self.rng.integers(len(options)))]
        w, h, d = host.asset.size
        area = asset.size[0] * asset.size[2] if fill else 0.0
        if (self.used[k] + area > self.config.surface_fill * w * d
                or len(host.children) >= self.config.max_objects_per_receptacle):
            return False  # the top is full (ProcTHOR's physics spawn fails the same way)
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
                self.used[k] += area
                host.children.append({
                    "assetId": asset.asset_id,
                    "id": f"{otype}|surface|{host.room + 2}|{number}",
                    "kinematic": bool(self.cat.assets.flag("isKinematic", otype)),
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
