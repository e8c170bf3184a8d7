"""COS-POMDP's settings: the original's AI2-THOR runs (Zheng et al., ICRA 2022, section V)."""

from __future__ import annotations

from dataclasses import dataclass

from interpomdp.errors import ConfigError
from interpomdp.planning import PlannerOptions

OBSERVE = ("frame", "sense")


@dataclass(frozen=True)
class COSPOMDPOptions:
    """COS-POMDP's settings; the defaults are the original's AI2-THOR runs."""

    # "frame": the original's detector, run on every camera frame (free, after every primitive),
    # and its Done declares the target found; "sense": looks are Senses at places and for a Done
    # (the adaptation this agent had before; docs/baselines.md)
    observe: str = "frame"
    num_sims: int = 150
    max_depth: int = 20
    discount: float = 0.95
    exploration: float = 100.0
    n_init: float = 10.0  # pseudo-count of a preferred action (with ``tree_prior``)
    v_init: float = 100.0  # initial value of a preferred action (with ``tree_prior``)
    # the original's action prior guides rollouts only (its POUCT has no prior in the tree);
    # True also seeds new tree nodes' preferred actions with (n_init, v_init)
    tree_prior: bool = False
    num_places: int = 20  # place samples per topological graph
    place_sep_m: float = 1.0  # least distance between two places
    degree: tuple[int, int] = (3, 5)  # links per place: at least, at most
    cover_threshold: float = 0.5  # resample the graph when it covers less belief mass
    # what a place covers: "nearest", the original's (the cells whose nearest reachable cell it is,
    # so the graph follows the belief at almost every update), or "view" (the cells within its view)
    cover: str = "nearest"
    # the planners' Done succeeds within this share of the robot's ``declare_m``, the paper's success
    # distance; the original plans with 0.8 of it, a margin against its continuous simulator's pose
    # error that exact grid poses do not need (docs/baselines.md); observe=frame only
    done_share: float = 1.0
    steps_per_target: int | None = None  # None: the steps left shared evenly by the targets left
    # True: the high level replans after every primitive, as the original (whose every primitive
    # brings an observation); False: when a subgoal ends and after a Sense or a frame's new
    # detection (measured better with observe=sense: docs/baselines.md)
    replan_every_primitive: bool = False
    # observe=sense: Sense on the way when the view holds this share of the belief mass the best
    # place's view holds (None: only at places and for a Done; 0: whenever it holds any)
    sense_share: float | None = None
    false_rate: float = 0.1  # uninformative share of each correlated likelihood
    training_houses: str | None = None  # real houses for the correlation model ($INTERPOMDP_HOUSES)

    def __post_init__(self):
        if self.observe not in OBSERVE:
            raise ConfigError(f"cos-pomdp: observe must be one of {', '.join(OBSERVE)}, got "
                              f"{self.observe!r}")
        if self.cover not in ("nearest", "view"):
            raise ConfigError(f"cos-pomdp: cover must be 'nearest' or 'view', got {self.cover!r}")
        if not 0.0 < self.done_share <= 1.0:
            raise ConfigError(f"cos-pomdp: done_share must be in (0, 1], got {self.done_share!r}")
        self.planner  # noqa: B018 - validates the planner settings now

    @property
    def planner(self) -> PlannerOptions:
        return PlannerOptions(num_sims=self.num_sims, max_depth=self.max_depth,
                              discount=self.discount, exploration=self.exploration)
