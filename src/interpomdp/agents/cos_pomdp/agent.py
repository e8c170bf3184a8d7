"""COS-POMDP's agent: the paper's hierarchical planning loop, run target by target as the
Inter-POMDP paper adapts it to several targets.

Observation (``observe="frame"``, the original's): the camera's detector runs on every frame, after
every primitive, at no step cost, and updates the belief; the Done action declares the target found
(``Robot.declare_found``: found when it is in view within the paper's success distance, else a false
declaration, counted; one detection either way, so a search's detections are its Dones). The
high level is replanned, with a fresh tree, whenever a subgoal ends and whenever a frame detects the
target or a correlated class that the frame before had not; the subgoal it picks is kept when it is
the same place. A subgoal (a place) is
followed primitive by primitive on the agent's map, its path replanned after a collision; Stay hands
each primitive to the local POUCT, until it picks Done or has run its horizon; a detection of the
target or of a correlated class ends the subgoal. A false Done ends the target's search, as the
original's ends its task; a target given up is searched again, with what is left, once the others
are done.

``observe="sense"``: the adaptation this agent had before (``docs/baselines.md``): a look is a Sense,
on arriving at a place and for a Done (the Sense confirms or refutes it), optionally on the way
(``sense_share``); the high level is replanned after every Sense and whenever a subgoal ends.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from interpomdp.agents.base import Agent, step, with_overrides
from interpomdp.agents.cos_pomdp.models import CorrelationalBelief
from interpomdp.agents.cos_pomdp.options import COSPOMDPOptions
from interpomdp.agents.cos_pomdp.planner import (
    LocalModel,
    NearestViews,
    PoseViews,
    TopoGraph,
    TopoPOMDP,
    hidden_keys_of,
    link_places,
    sample_places,
)
from interpomdp.agents.visiting import Driver
from interpomdp.knowledge.correlations import CorrelationModel, default_correlations
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.planning.compiled import TabularPOUCT
from interpomdp.robot import Observation, Pose, Robot
from interpomdp.world.visibility import FanSensor

log = logging.getLogger(__name__)

MAX_STUCK = 3  # unreachable places picked in a row before a target is given up


def _less(cells: np.ndarray, removed: np.ndarray, size: int) -> np.ndarray:
    """The flat ``cells`` (sorted, unique) not among ``removed``: ``np.setdiff1d`` by a mask."""
    keep = np.ones(size, bool)
    keep[removed] = False
    return cells[keep[cells]]


@dataclass
class _Topo:
    """The high level's current graph, its model and planner, and the robot's place on it."""

    graph: TopoGraph | None = None
    model: TopoPOMDP | None = None
    planner: TabularPOUCT | None = None
    node: int = 0
    sampled_at: int = -1  # the belief's version the graph was sampled from


@dataclass
class _Subgoal:
    key: tuple  # (place cell, is a Stay)
    action: int  # its action on the graph it was chosen on
    goal: np.ndarray | None = None  # (rows, cols, 8) arrival poses of a MoveTopo
    path: list[int] | None = None  # primitives still to run
    planned_on: int = -1  # the map version the path was planned on
    steps: int = 0  # primitives a Stay's local search has run


@dataclass
class _Mission:
    robot: Robot
    rng: np.random.Generator
    driver: Driver
    correlations: CorrelationModel
    footprints: dict[str, np.ndarray]  # furniture classes on the known map
    pose_views: PoseViews  # what each pose sees on the agent's map (the local search's camera)
    nearest_views: NearestViews  # per cell the nearest reachable cell that sees it
    history: list[Observation] = field(default_factory=list)
    hidden: dict = field(default_factory=dict)  # pose -> cells its last look did not see
    views: dict = field(default_factory=dict)  # pose -> the belief cells in view (local search)
    views_key: int = -1  # the map version the views were computed for
    seen: dict = field(default_factory=dict)  # pose -> the cells the camera sees (agent's map)
    nearest: np.ndarray | None = None  # per cell its place cell (``_nearest_stand``)
    seen_key: int = -1  # the map version ``seen`` and ``nearest`` hold for
    hidden_keys: np.ndarray | None = None  # ``hidden`` for the local planner (None: to rebuild)
    watched: set = field(default_factory=set)  # (type, cell) of the watched classes last in view
    graph_seed: int = 0
    graphs: int = 0  # topological graphs sampled (all targets)
    replans: int = 0  # high-level decisions (all targets)


class COSPOMDPAgent(Agent):
    """COS-POMDP in sequence over the mission's targets (options: :class:`COSPOMDPOptions`; a
    ``correlations`` model may be given instead of the fitted one)."""

    name = "cos-pomdp"
    OPTIONS = COSPOMDPOptions

    def __init__(self, options: COSPOMDPOptions | None = None,
                 correlations: CorrelationModel | None = None, **overrides):
        super().__init__()
        if "degree" in overrides:
            overrides["degree"] = tuple(overrides["degree"])
        self.options = with_overrides(options or COSPOMDPOptions(), overrides, self.name)
        self.correlations = correlations
        self._mission: _Mission | None = None

    def run(self, robot: Robot, rng: np.random.Generator) -> None:
        m = self._mission = self._start(robot, rng)
        targets = list(robot.known.target_types)
        for i, target in enumerate(targets):
            if robot.done or not m.driver.affordable(0):
                break
            if target in robot.found:
                continue
            left = sum(t not in robot.found for t in targets[i:])
            limit = self.options.steps_per_target or robot.steps_left // max(left, 1)
            self._search(m, target, limit)
        for target in targets:  # the targets given up, with what is left
            if robot.done or not m.driver.affordable(0):
                break
            if target not in robot.found:
                self._search(m, target, robot.steps_left)
        if not robot.done:
            robot.declare()

    def _start(self, robot: Robot, rng: np.random.Generator) -> _Mission:
        known = robot.known
        plan = known.plan
        self.cell_m = plan.geometry.cell
        # the planners' Done distance, in cells (None: anywhere in view, as a Sense's find)
        self.done_cells = (None if self.options.observe == "sense" else
                           self.options.done_share * known.sensor.declare_m / self.cell_m)
        self.fan = FanSensor.make(known.sensor.fov_deg, known.depth_cells)
        driver = Driver(robot, OccupancyMap(known))
        codes = driver.occupancy.visibility_codes()
        nearest = NearestViews.of(self.fan, codes, driver.stand)  # four fans see all round
        # the cells an object can be in (floor and furniture tops) that the camera sees from
        # somewhere the robot can reach (a target elsewhere could never be found)
        self.space = (plan.room >= 0) & ~plan.wall & (nearest.table(codes, driver.stand) >= 0)
        correlations = self.correlations or default_correlations(plan.name,
                                                                 self.options.training_houses)
        footprints: dict[str, np.ndarray] = {}
        for f in known.furniture:
            if len(f.cells):
                mask = footprints.setdefault(f.type, np.zeros(known.shape, bool))
                mask[f.cells[:, 0], f.cells[:, 1]] = True
        return _Mission(robot, rng, driver, correlations, footprints, PoseViews(self.fan, codes),
                        nearest, graph_seed=int(rng.integers(2**31)))

    # -- one target ---------------------------------------------------------------------------------

    def _search(self, m: _Mission, target: str, limit: int) -> None:
        robot, driver, opts = m.robot, m.driver, self.options
        belief = CorrelationalBelief(self.space, m.correlations.correlated(target), self.cell_m,
                                     opts.false_rate, m.footprints)
        for obs in m.history:  # what the earlier targets' Senses showed holds for this one too
            belief.update(obs, target)
        frames = opts.observe == "frame"
        if frames:
            self._frame(m, target, belief)  # the view where the search starts
        start = robot.steps_left
        top = _Topo()
        subgoal: _Subgoal | None = None
        planned_at = -1  # the belief's version at the last decision
        stuck = 0  # places found unreachable since the last primitive
        while target not in robot.found and not robot.done and driver.affordable(0) \
                and start - robot.steps_left < limit:
            if subgoal is None or opts.replan_every_primitive or belief.version != planned_at:
                planned_at = belief.version
                with self.stats.timed("high"):
                    action = self._decide(m, belief, top)
                if action == top.model.done:
                    subgoal = None
                    if not self._done(m, target, belief):
                        return  # a false declaration ends the search, as the original's task
                    continue
                # a subgoal is a place (its cell): it survives a resampled graph that keeps it
                stay = action == top.model.stay
                key = tuple(top.graph.cells[top.node if stay else action]), stay
                if subgoal is None or subgoal.key != key:
                    subgoal = _Subgoal(key, action)
                    if not stay:
                        subgoal.goal = self._arrival(top.graph, action, belief)
            if subgoal.goal is None:  # Stay: the local POUCT's primitive
                primitive = self._local_step(m, belief)
                subgoal.steps += 1
                if primitive is None:  # its Done
                    subgoal = None
                    if not self._done(m, target, belief):
                        return
                    continue
                if not opts.replan_every_primitive and subgoal.steps >= opts.max_depth:
                    subgoal = None  # without replanning, a local search lasts its horizon
            else:
                # replanned whenever the map changed, as every method drives: a frame's obstacles too
                if not subgoal.path or subgoal.planned_on != driver.occupancy.version:
                    subgoal.path = driver.nav.plan(robot.pose, subgoal.goal)
                    subgoal.planned_on = driver.occupancy.version
                    if subgoal.path is not None and not driver.affordable(len(subgoal.path)):
                        return  # the steps left cannot take it there
                    if subgoal.path is None:
                        stuck += 1
                        if stuck > MAX_STUCK:
                            return  # every place it picks is cut off
                        top.graph = subgoal = None  # unreachable now: resample
                        continue
                    if not subgoal.path:  # already there
                        top.node, subgoal = subgoal.action, None
                        if not frames:
                            self._sense(m, target, belief)
                        continue
                primitive = subgoal.path.pop(0)
            result = step(robot, primitive, driver.occupancy)
            stuck = 0
            detected = False
            if frames and not robot.done:
                detected = self._frame(m, target, belief)
                if not detected:  # the subgoal holds until it ends or a frame detects
                    planned_at = belief.version
            if subgoal is None:
                continue
            if result.collided:
                subgoal.path = None  # replan around what it bumped into
            if subgoal.goal is not None and \
                    subgoal.goal[robot.pose.row, robot.pose.col, robot.pose.heading]:
                top.node, subgoal = subgoal.action, None  # arrived: the place's view
                if not frames:
                    self._sense(m, target, belief)
            elif frames:
                if detected:
                    subgoal = None  # a detection ends the subgoal
            elif self._informative(top.graph, belief):
                if self._sense(m, target, belief):
                    subgoal = None  # a detection ends the subgoal

    def _decide(self, m: _Mission, belief: CorrelationalBelief, top: _Topo) -> int:
        """One high-level decision: resample the graph if it covers too little of the belief,
        then a fresh POUCT tree from the robot's place."""
        opts = self.options
        # the reseeded sampler gives the same places for the same belief: resample only when the
        # belief has changed since
        if top.graph is None or (belief.version != top.sampled_at and belief.probs[
                top.graph.covered].sum() < opts.cover_threshold):
            top.graph, top.sampled_at = self._graph(m, belief), belief.version
            prior = (opts.n_init, opts.v_init) if opts.tree_prior else (0.0, 0.0)
            top.model = TopoPOMDP(top.graph, belief.coords, *prior)
            top.planner = TabularPOUCT(top.model.model, opts.planner, top.model.hooks)
            top.node = 0  # the robot's cell
        planner = top.planner
        planner.reset()  # the original deletes its tree after every update
        view = self._view_now(belief)
        action = planner.plan(top.model.root(top.node, belief.probs, view), m.rng)
        self.stats.simulations.append(planner.last_stats.simulations)
        m.replans += 1
        if action == top.model.done and not belief.probs[view == 2].any():
            # nothing the view holds could be the target: a Done would only give up
            values = planner.root_action_values()
            values.pop(top.model.done)
            action = max(values, key=values.__getitem__)
        return action

    def _sense(self, m: _Mission, target: str, belief: CorrelationalBelief) -> bool:
        """One Sense (``observe="sense"``); True when it detected the target or a correlated
        class."""
        if m.robot.done or m.robot.steps_left < 2:
            return False
        return self._observe(m, target, belief, m.driver.sense)

    def _frame(self, m: _Mission, target: str, belief: CorrelationalBelief) -> bool:
        """The camera's frame after a primitive (``observe="frame"``); True when it detected the
        target or a correlated class that the frame before had not (an object in view for many
        frames is one detection)."""
        def frame() -> Observation:
            obs = m.robot.frame()
            m.driver.occupancy.update_sense(obs)  # the obstacles in view go on its map, as a Sense's
            return obs

        before = m.watched
        self._observe(m, target, belief, frame)
        return bool(m.watched - before)

    def _observe(self, m: _Mission, target: str, belief: CorrelationalBelief, look) -> bool:
        pose = m.robot.pose
        predicted = self._seen_from(pose.row, pose.col, pose.heading)
        obs = look()
        m.history.append(obs)
        # what its map said it would see but did not (unknown clutter in the way) stays hidden
        hidden = _less(predicted, obs.seen, self.space.size)
        if not np.array_equal(hidden, m.hidden.get(pose, ())):
            m.hidden[pose] = hidden
            m.hidden_keys = None
            m.views.pop((pose.row, pose.col, pose.heading), None)
        belief.update(obs, target)
        watched = {target, *(c for c, *_ in belief.classes)}
        m.watched = {(d.type, d.cell) for d in (*obs.targets, *obs.landmarks) if d.type in watched}
        return bool(m.watched)

    def _done(self, m: _Mission, target: str, belief: CorrelationalBelief) -> bool:
        """The Done action: with frames, a declaration (False when it was false); with Senses, a
        Sense that confirms the target or refutes it."""
        if self.options.observe == "sense":
            self._sense(m, target, belief)
            return True
        if m.robot.done or m.robot.steps_left < 2:
            return False
        return m.robot.declare_found(target)

    def _view_now(self, belief: CorrelationalBelief) -> np.ndarray:
        """(n_space,) int: 0 for the belief's cells out of the camera's view from the robot's pose
        now, 1 in view, 2 in view within the Done distance."""
        pose = self.robot_pose
        out = self._in_view(belief).astype(np.int64)
        out[out > 0] += self._close(belief, pose.row, pose.col)[out > 0]
        return out

    def _close(self, belief: CorrelationalBelief, r: int, c: int) -> np.ndarray:
        """(n_space,) bool: the belief's cells within the planners' Done distance of a cell (all
        of them with ``observe="sense"``, whose Done succeeds anywhere in view)."""
        if self.done_cells is None:
            return np.ones(belief.flat.size, bool)
        return np.hypot(belief.coords[:, 0] - r, belief.coords[:, 1] - c) <= self.done_cells

    def _in_view(self, belief: CorrelationalBelief) -> np.ndarray:
        """(n_space,) bool: the belief's cells the camera sees from the robot's pose now."""
        pose = self.robot_pose
        out = np.zeros(belief.flat.size, bool)
        out[list(self._view_of(belief, pose.row, pose.col, pose.heading))] = True
        return out

    def _view_of(self, belief: CorrelationalBelief, r: int, c: int, h: int) -> frozenset[int]:
        """The belief's cells the camera sees from a pose on the agent's map, less what a Sense
        from that pose missed (cached while the map and the Senses stay the same)."""
        m = self._mission
        if m.views_key != m.driver.occupancy.version:
            m.views, m.views_key = {}, m.driver.occupancy.version
        out = m.views.get((r, c, h))
        if out is None:
            seen = self._seen_from(r, c, h)
            hidden = m.hidden.get(Pose(r, c, h))
            if hidden is not None:
                seen = _less(seen, hidden, self.space.size)
            idx = belief.index[seen]
            out = m.views[(r, c, h)] = frozenset(idx[idx >= 0].tolist())
        return out

    def _informative(self, graph: TopoGraph, belief: CorrelationalBelief) -> bool:
        """Whether the view now would be worth a Sense: it holds at least ``sense_share`` of the
        belief mass that the best view from a place holds."""
        share = self.options.sense_share
        if share is None:
            return False
        best = float((graph.fans.reshape(-1, belief.flat.size) @ belief.probs).max())
        here = float(belief.probs[self._in_view(belief)].sum())
        return here > 0 and here >= share * best

    @property
    def robot_pose(self):
        return self._mission.robot.pose

    def _codes(self) -> np.ndarray:
        return self._mission.driver.occupancy.visibility_codes()

    def _seen_from(self, r: int, c: int, h: int) -> np.ndarray:
        """The cells (flat) the camera sees from a pose on the agent's map (cached per map)."""
        m = self._mission
        if m.seen_key != m.driver.occupancy.version:
            m.seen, m.nearest, m.seen_key = {}, None, m.driver.occupancy.version
        out = m.seen.get((r, c, h))
        if out is None:
            out = m.seen[(r, c, h)] = self.fan.visible_cells(self._codes(), r, c, h)
        return out

    def _nearest_stand(self) -> np.ndarray:
        """(rows, cols): per cell the flat index of its nearest reachable cell that sees it, its
        nearest reachable cell where none does (cached per map; the table of views is updated only
        where the map changed, ``NearestViews``). The original maps a cell to its nearest reachable
        cell, which its unoccluded sensor sees; through walls, that cell is often in the next room."""
        m = self._mission
        self._seen_from(*self.robot_pose.cell, 0)  # brings the caches up to the map's version
        if m.nearest is None:
            stand = m.driver.stand
            _, (nr, nc) = ndimage.distance_transform_edt(~stand, return_indices=True)
            views = m.nearest_views.table(self._codes(), stand)
            m.nearest = np.where(views >= 0, views, nr * stand.shape[1] + nc)
        return m.nearest

    def _arrival(self, graph: TopoGraph, place: int, belief: CorrelationalBelief) -> np.ndarray:
        """Arrival poses of a MoveTopo: the place, facing the heading whose view holds most belief
        (the original's MoveTopo arrives facing the target)."""
        r, c = graph.cells[place]
        heading = int(np.argmax(graph.fans[place].astype(float) @ belief.probs))
        goal = np.zeros((*self.space.shape, 8), bool)
        goal[r, c, heading] = True
        return goal

    def _local_step(self, m: _Mission, belief: CorrelationalBelief) -> int | None:
        """One primitive of the local POUCT under Stay (None: it chose Done)."""
        occupancy = m.driver.occupancy
        with self.stats.timed("low"):
            if m.hidden_keys is None:
                m.hidden_keys = hidden_keys_of(m.hidden, occupancy.blocked.shape)
            model = LocalModel(occupancy.blocked, self._codes(), self.fan, belief.coords,
                               m.hidden_keys, self.done_cells, m.pose_views)
            action, values = model.plan(m.robot.pose, belief.belief, self.options.planner, m.rng)
            self.stats.simulations.append(self.options.num_sims)
            if action == model.done and not belief.probs[self._view_now(belief) == 2].any():
                # as at the high level: a Done with nothing of the belief in view would only give up
                values.pop(model.done)
                action = max(values, key=values.__getitem__)
        return None if action == model.done else action

    def _graph(self, m: _Mission, belief: CorrelationalBelief) -> TopoGraph:
        """Places sampled from the belief (the reseeded sampler), linked, with their views."""
        m.graphs += 1
        driver = m.driver
        nearest = self._nearest_stand()
        mass = np.zeros(self.space.size)
        mass[belief.flat] = belief.probs
        cells = sample_places(mass.reshape(self.space.shape), nearest, m.robot.pose.cell,
                              self.options.num_places, self.options.place_sep_m / self.cell_m,
                              m.graph_seed)
        flat = cells[:, 0] * self.space.shape[1] + cells[:, 1]
        length = driver.nav.cell_distances(flat, flat)
        length = np.minimum(length, length.T)
        neighbours = link_places(cells, length, self.options.degree)
        fans = np.zeros((len(cells), 8, belief.flat.size), bool)
        for i, (r, c) in enumerate(cells):
            for h in range(8):
                idx = belief.index[self._seen_from(int(r), int(c), h)]
                fans[i, h, idx[idx >= 0]] = True
        around = fans.any(axis=1)
        close = None
        if self.done_cells is not None:
            close = around & np.stack([self._close(belief, int(r), int(c)) for r, c in cells])
        if self.options.cover == "view":
            covered = around.any(axis=0)
        else:  # the original's: the cells mapped to a place (their nearest reachable cell)
            covered = np.isin(nearest.reshape(-1)[belief.flat], flat)
        return TopoGraph(cells, neighbours, length, fans, around, covered, close)
