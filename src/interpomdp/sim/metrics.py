"""Episode metrics as the paper reports them: per target in the order found, and in total."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class TargetMetrics:
    """Counters attributed to one target: everything since the previous target was found."""

    type: str
    found: bool = False
    nav_steps: int = 0  # primitive motion actions
    collisions: int = 0
    detections: int = 0  # Sense actions and ``declare_found`` (COS-POMDP's Done)


@dataclass
class Metrics:
    targets: list[str]
    found_order: list[TargetMetrics] = field(default_factory=list)
    nav_steps: int = 0
    collisions: int = 0
    detections: int = 0
    false_declarations: int = 0  # ``declare_found`` with the target not in view within reach
    success: bool = False
    declared: bool = False
    end_reason: str = ""
    _since: list[int] = field(default_factory=lambda: [0, 0, 0])  # steps, collisions, detections

    def count(self, step: bool = False, collision: bool = False, detection: bool = False) -> None:
        self.nav_steps += step
        self.collisions += collision
        self.detections += detection
        self._since[0] += step
        self._since[1] += collision
        self._since[2] += detection

    def target_found(self, target_type: str) -> None:
        s, c, d = self._since
        self.found_order.append(TargetMetrics(target_type, True, s, c, d))
        self._since = [0, 0, 0]

    def per_target(self) -> list[TargetMetrics]:
        """Found targets in the order found, then the missed ones (the first carries the remainder)."""
        found = {t.type for t in self.found_order}
        missed = [TargetMetrics(t) for t in self.targets if t not in found]
        if missed:
            missed[0].nav_steps, missed[0].collisions, missed[0].detections = self._since
        return [*self.found_order, *missed]

    def as_dict(self) -> dict:
        return {
            "success": self.success,
            "end_reason": self.end_reason,
            "targets": [asdict(t) for t in self.per_target()],
            "total": {"nav_steps": self.nav_steps, "collisions": self.collisions,
                      "detections": self.detections, "false_declarations": self.false_declarations},
        }
