"""The generator's knobs and the lattice every pass works on."""

from __future__ import annotations

from dataclasses import dataclass

from interpomdp.errors import ConfigError
from interpomdp.world.grid import CELL_M
from interpomdp.world.visibility import DEPTH_M

UNIT = CELL_M  # metres: the layout lattice, the default grid cell
CAMERA_DEPTH = DEPTH_M  # metres: every small object is seen from a reachable cell within this range


@dataclass(frozen=True)
class GeneratorConfig:
    """Knobs of :func:`generate_house`; the defaults give ProcTHOR-like 8-12 room houses."""

    min_rooms: int = 8
    max_rooms: int = 12
    corridor_probability: float = 0.5  # a wing of bedrooms and bathrooms along a corridor
    l_shape_probability: float = 0.6  # (twice per house) two neighbours trade a corner: L rooms
    open_wall_probability: float = 0.4  # a join of two public rooms is an open wall, not a door
    extra_door_probability: float = 0.2  # each non-tree adjacency also gets a door (loops)
    misplaced_share: float = 0.1  # share of small objects put on a receptacle that never holds them
    surface_fill: float = 0.5  # share of a receptacle's top its small objects may cover
    clutter_per_room: float = 1.0  # mean number of floor clutter objects per room
    max_objects_per_receptacle: int = 20

    def validate(self) -> None:
        if not 1 <= self.min_rooms <= self.max_rooms <= 30:
            raise ConfigError(f"room counts must satisfy 1 <= min_rooms <= max_rooms <= 30, got "
                              f"min_rooms={self.min_rooms}, max_rooms={self.max_rooms}")
        for name in ("corridor_probability", "l_shape_probability", "open_wall_probability",
                     "extra_door_probability", "misplaced_share"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"{name} must be in [0, 1], got {value}")
        if not 0.0 <= self.surface_fill <= 5.0:
            raise ConfigError(f"surface_fill must be in [0, 5], got {self.surface_fill}")
        if not 0.0 <= self.clutter_per_room <= 10.0:
            raise ConfigError(f"clutter_per_room must be in [0, 10], got {self.clutter_per_room}")
        if self.max_objects_per_receptacle < 0:
            raise ConfigError("max_objects_per_receptacle must be >= 0, "
                              f"got {self.max_objects_per_receptacle}")
