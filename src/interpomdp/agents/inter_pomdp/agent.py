"""Inter-POMDP (the paper's Algorithm 1): plan high, plan low, propagate costs up, execute, update both
beliefs and all maps, repeat until every target is found, then Declare."""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field, replace

import numpy as np

from interpomdp.agents.base import Agent, step, with_overrides
from interpomdp.agents.inter_pomdp.beliefs import ObstacleBelief, TargetBeliefs
from interpomdp.agents.inter_pomdp.high_level import (
    OBJECTIVES,
    TREES,
    BeliefModel,
    BeliefRoot,
    HighLevelModel,
    RootBelief,
    high_level_costs,
)
from interpomdp.agents.inter_pomdp.low_level import (
    COLLISION,
    SENSE,
    GoalField,
    LowLevelModel,
    LowState,
    turned,
)
from interpomdp.agents.inter_pomdp.low_level_compiled import plan_low
from interpomdp.agents.inter_pomdp.mission import Mission
from interpomdp.errors import ConfigError, did_you_mean
from interpomdp.knowledge.registry import make_relation_model
from interpomdp.maps.occupancy import OccupancyMap
from interpomdp.maps.semantic import FLOOR_TILE, SemanticMap
from interpomdp.maps.vantage import FAN_VIEWS
from interpomdp.planning.model import SearchHooks
from interpomdp.planning.options import PlannerOptions
from interpomdp.planning.pouct import POMCP, POUCT
from interpomdp.robot import MOVE_AHEAD, TURN_LEFT, Observation, Pose, Robot
from interpomdp.world.clutter import CLUTTER_MODELS, clutter_prior

log = logging.getLogger(__name__)

# how a Navigate ends: at its goal, given up, or cut short by a find
REACHED, FAILED, INTERRUPTED = "reached", "failed", "interrupted"


@dataclass(frozen=True)
class InterPOMDPOptions:
    """Inter-POMDP's settings; the three ``use_*`` switches are the paper's ablations."""

    relations: str = "commonsense"  # commonsense | llm | learned | procthor-tables (privileged)
    high: PlannerOptions = field(default_factory=lambda: PlannerOptions(
        num_sims=200, max_depth=8, discount=0.95, exploration=30.0))
    low: PlannerOptions = field(default_factory=lambda: PlannerOptions(
        num_sims=24, max_depth=12, discount=0.95, exploration=5.0))
    candidates: int = 8  # Navigate branching: the most promising locations under b'
    # the room level: the shortlist comes from the rooms of most b' per step of the way (None: all)
    rooms: int | None = None
    n_init: float = 5.0  # pseudo-count of Q_init
    use_q_init: bool = True  # low-level costs initialise Q of new high-level action nodes
    use_informed_rollout: bool = True  # high-level rollouts follow b' and the costs
    use_particles: bool = True  # particle obstacle belief (False: the per-cell histogram)
    low_level_pomcp: bool = True  # POMCP over primitives (False: follow the A* field)
    low_q_init: bool = True  # the low-level POMCP's action nodes start from the A* field's values
    use_search: bool = True  # offer the high level's Search (three more quarter-turn Senses)
    low_sense_cost: float = 2.0  # the low-level POMCP's price of a Sense (detections are a metric)
    low_sense_risk: float = 0.15  # expected obstacles ahead at which the low level may Sense
    # the low level may Sense only where the look is expected to spare at least this many
    # collisions: the obstacle belief of the unknown cells its fan takes in on the route of the next
    # moves it protects (None: wherever the obstacles straight ahead reach low_sense_risk)
    low_sense_worth: float | None = 0.15
    # a Search's quarter-turn Sense only where its view is expected to detect at least this many
    # missing targets (0: every quarter turn)
    min_view_mass: float = 0.02
    # the paper's initial observation z_0, a Sense before the first decision (False: none; the
    # first Navigate's look is the first)
    start_sense: bool = True
    # a location's vantage pose is checked with the camera's fan on its this many best viewpoints
    # (maps.vantage, the rule every method shares; 0: the best viewpoint by its all-round share)
    vantage_views: int = FAN_VIEWS
    # of those fan-checked poses, the one whose look takes in the most of the missing targets'
    # belief anywhere in view per step of the way (False: the most of the location's own share)
    vantage_by_belief: bool = True
    # the price of one expected collision in the routes' costs, in steps (a collision itself
    # costs the low level 10: twice that keeps routes off the clutter its fewer looks leave unseen)
    collision_cost: float = 2 * COLLISION
    n_particles: int = 64
    clutter_density: float = 0.03  # prior share of unseen floor cells holding an obstacle
    # where the obstacle prior puts that clutter: "placed" (the episodes' clutter model: beside
    # furniture and walls, none at doors) or "uniform" (every unseen cell alike)
    obstacle_prior: str = "placed"
    floor_weight: float = 1.0  # scales the relation model's C_of(target | Floor) for a room's floor
    floor_tile: int | None = FLOOR_TILE  # a room's floor is searched as squares of this many cells a side
    # the high level's objective: "time" (expected steps until each target is found, summed over
    # the targets; undiscounted) or "finds" (find_reward per target detected in simulation)
    objective: str = "time"
    # the high-level tree: "beliefs" (each node the belief after the looks on its path, a failed look
    # removing the mass it covered; rewards are expectations, routes searched exactly) or "states"
    # (the paper's POUCT: target locations drawn from b' at the root, each Sense's outcome simulated)
    tree: str = "beliefs"
    route_depth: int = 2  # "beliefs": the looks of every route tried, then the greedy rule
    find_reward: float = 100.0  # "finds": planning reward per target detected in simulation
    # "time": steps the rest of a target's search is expected to take, charged per missing target
    # where a simulation stops; None: per target, travel / chance of finding it at the shortlist's
    # best place for it, within [20, 2000]
    leaf_cost: float | None = None
    memory: str | None = None  # path of a memory map M_m biasing the prior in houses seen before


class InterPOMDPAgent(Agent):
    """The interleaved two-level POMDP planner."""

    name = "inter-pomdp"

    def __init__(self, options: InterPOMDPOptions | None = None, **overrides):
        super().__init__()
        self.options = with_overrides(options or InterPOMDPOptions(), overrides, self.name)
        for name, allowed in (("objective", OBJECTIVES), ("obstacle_prior", CLUTTER_MODELS),
                              ("tree", TREES)):
            if getattr(self.options, name) not in allowed:
                value = getattr(self.options, name)
                raise ConfigError(f"inter-pomdp option {name}={value!r} is not one of "
                                  f"{', '.join(allowed)}{did_you_mean(str(value), allowed)}")
        if self.options.tree == "beliefs" and not self.options.use_q_init:
            raise ConfigError("inter-pomdp option use_q_init=false is a switch of the states tree: "
                              "the belief tree searches its routes exactly and has no Q values to "
                              "initialise; add tree=states (and objective=finds for the paper's)")
        self.relation_model = make_relation_model(self.options.relations)
        self._mission: Mission | None = None
        # per Navigate of the last mission: (location, cost the high level planned with, primitives)
        self.navigations: list[tuple[int, float, int]] = []
        # Senses of the last mission by why they were made: start, arrival (at a Navigate's end),
        # sense and search (high-level actions), low (the low-level POMCP, for obstacles ahead)
        self.senses: Counter[str] = Counter()

    # -- the mission ------------------------------------------------------------------------------

    def belief_heatmap(self) -> np.ndarray | None:
        """Per cell, the refined belief b' of the targets still missing (the last mission's)."""
        m = self._mission
        if m is None:
            return None
        missing = m.missing() or list(range(len(m.targets)))
        mass = m.beliefs.refined()[missing].sum(0) / m.sem.size
        heat = np.zeros(m.robot.known.shape)
        for loc in m.sem.locations:
            heat[loc.cells[:, 0], loc.cells[:, 1]] = mass[loc.index]
        return heat

    def run(self, robot: Robot, rng: np.random.Generator) -> None:
        m = self._mission = self._start(robot, rng)
        self.navigations = []
        self.senses = Counter()
        if self.options.start_sense:
            self._observe(m, self._sense(m, "start"))
        while not robot.done:
            remaining = m.missing()
            if not remaining:
                robot.declare()
                break
            if robot.steps_left <= 2:
                log.info("out of steps; declaring with %d target(s) left", len(remaining))
                robot.declare()
                break
            with self.stats.timed("high"):
                action, plan = self._plan_high(m, remaining)
            self._execute(m, action, plan)

    def _start(self, robot: Robot, rng: np.random.Generator) -> Mission:
        known = robot.known
        occ = OccupancyMap(known)
        sem = SemanticMap(known, self.options.floor_tile)
        targets = known.target_types
        prior = sem.prior(self.relation_model, targets, self.options.floor_weight)
        prior *= self._memory_weights(known, sem, targets)
        beliefs = TargetBeliefs(prior, (), np.zeros((len(targets), 0)))
        density = self.options.clutter_density
        if self.options.obstacle_prior != "uniform":
            density = clutter_prior(known.plan, density, self.options.obstacle_prior)
        obstacles = ObstacleBelief(occ, rng, self.options.n_particles, density,
                                   self.options.use_particles)
        return Mission(robot, occ, sem, beliefs, obstacles, rng, targets,
                       fan_views=self.options.vantage_views,
                       collision_cost=self.options.collision_cost)

    def _memory_weights(self, known, sem: SemanticMap, targets) -> np.ndarray:
        if not self.options.memory:
            return np.ones((len(targets), len(sem)))
        from interpomdp.knowledge.memory import MemoryMap

        memory = MemoryMap(self.options.memory)
        names = [self._location_name(known, loc) for loc in sem.locations]
        return np.stack([memory.prior_weights(known.plan.name, t, names) for t in targets])

    @staticmethod
    def _location_name(known, loc) -> str:
        if loc.furniture >= 0:
            return known.furniture[loc.furniture].id
        return f"floor|{known.rooms[loc.room].id}"

    def _sense(self, m: Mission, why: str) -> Observation:
        self.senses[why] += 1
        m.sensed_at = m.robot.pose
        return m.robot.sense()

    # -- bi-level belief update ---------------------------------------------------------------------

    def _observe(self, m: Mission, obs: Observation) -> None:
        m.occ.update_sense(obs)
        share = m.sem.observe(obs.seen, obs.landmarks)
        m.beliefs.sense_update(share)
        new_types = sorted({d.type for d in obs.landmarks} - set(m.landmark_types)
                           - set(m.targets))
        if new_types:
            self._add_landmark_types(m, new_types)
        for landmark_type, loc in m.sem.landmarks[m.landmarks_used:]:
            m.beliefs.add_landmark(landmark_type, loc)
        m.landmarks_used = len(m.sem.landmarks)
        if np.all(m.sem.unseen < 1):
            m.beliefs.reset_seen(np.zeros(len(m.sem)))
        m.obstacles.update()
        if obs.newly_found and self.options.memory:
            self._remember(m, obs)

    def _add_landmark_types(self, m: Mission, new_types: list[str]) -> None:
        m.landmark_types.extend(new_types)
        try:
            rel = self.relation_model.relations(m.targets, m.sem.furniture_types,
                                                tuple(m.landmark_types))
            c_oo = np.asarray(rel.c_oo)
        except ConfigError as exc:  # a landmark the relation model has never heard of
            log.info("no object-object relations for %s: %s", new_types, exc)
            c_oo = np.zeros((len(m.targets), len(m.landmark_types)))
        m.beliefs.landmark_index = {t: j for j, t in enumerate(m.landmark_types)}
        m.beliefs.c_oo = c_oo

    def _remember(self, m: Mission, obs: Observation) -> None:
        from interpomdp.knowledge.memory import MemoryMap

        memory = MemoryMap(self.options.memory)
        for d in obs.targets:
            if d.type in obs.newly_found:
                loc = int(m.sem.cell_location[d.cell])
                if loc >= 0:
                    name = self._location_name(m.robot.known, m.sem.locations[loc])
                    memory.record(m.robot.known.plan.name, d.type, name)
        memory.save()

    # -- low-level costs, propagated up -------------------------------------------------------------

    def _plan_high(self, m: Mission, remaining: list[int]):
        opts = self.options
        refined = m.beliefs.refined()
        graph = m.nav_graph()
        here = m.here
        from_robot = graph.cell_distances(np.array([here]))[0]
        # a location is open while any of it is unseen: b' already weighs what is left of it
        mass = refined[remaining].sum(0) * (m.sem.unseen >= 1)
        candidates, reps = m.shortlist(mass, from_robot, opts.candidates, opts.rooms,
                                       opts.vantage_by_belief)
        if not candidates:
            # everything reachable has been looked at in vain: look again, the second time closer
            log.info("no unseen location left for %s; searching everything again",
                     [m.targets[i] for i in remaining])
            m.sem.unseen = m.sem.size.copy()
            m.sem.seen[:] = False
            m.beliefs.reset_seen(np.ones(len(m.sem)))
            m.searched.clear()
            return ("search", None), None
        costs = high_level_costs(
            graph, here, from_robot, candidates, reps,
            view_masks=np.stack([m.vantage.standing(c).reshape(-1) for c in candidates]),
            view_share=np.array([m.view_share(c, r) for c, r in zip(candidates, reps, strict=True)]),
            refined=refined, searched_here=here in m.searched,
            view_all_round=np.stack([m.vantage.views(c)[1].reshape(-1) for c in candidates]),
            leaf_cost=opts.leaf_cost, search=opts.use_search)
        found_bits = sum(1 << i for i, t in enumerate(m.targets) if t in m.robot.found)
        if opts.tree == "beliefs":
            model = BeliefModel(costs, remaining, find_reward=opts.find_reward,
                                objective=opts.objective)
            root = BeliefRoot(model)
        else:
            model = HighLevelModel(costs, len(m.targets), found_bits,
                                   find_reward=opts.find_reward, objective=opts.objective)
            root = RootBelief(refined, remaining, np.array(candidates), found_bits)
        hooks = SearchHooks(
            q_init=model.q_init if opts.use_q_init else None,
            rollout_policy=model.rollout if opts.use_informed_rollout else model.uniform_rollout,
            leaf_value=model.leaf_value,
        )
        action = self._decide(m, model, hooks, root)
        if action < model.k:
            return ("navigate", (candidates[action], reps[action])), costs
        return ("sense" if action == model.sense else "search", None), costs

    def _decide(self, m: Mission, model: HighLevelModel, hooks: SearchHooks,
                root: RootBelief) -> int:
        """The high-level action: POUCT's best, never Declare while steps remain (giving up is the
        step limit's job; the planner takes its best other action instead)."""
        options = self.options.high
        if model.time:  # it counts steps: a step later costs the same
            options = replace(options, discount=1.0)
        if isinstance(model, BeliefModel):  # nothing is sampled: an exact search over routes
            informed = self.options.use_informed_rollout
            values = model.route_values(self.options.route_depth, options.max_depth,
                                        options.discount, self.options,
                                        None if informed else m.rng)
            values.pop(model.declare, None)
            self.stats.simulations.append(len(values))
            return max(values, key=values.__getitem__)
        planner = POUCT(model, options, hooks)
        action = planner.plan(root, m.rng, context=self.options)
        self.stats.simulations.append(planner.last_stats.simulations)
        if action == model.declare:
            values = dict(planner.last_stats.action_values)
            values.pop(model.declare, None)
            action = max(values, key=values.__getitem__)
        return action

    # -- execution ----------------------------------------------------------------------------------

    def _execute(self, m: Mission, action, costs) -> None:
        kind, loc = action
        robot = m.robot
        if kind == "sense":
            self._observe(m, self._sense(m, "sense"))
        elif kind == "search":
            m.searched.add(m.here)
            self._search(m)
        else:
            loc, vantage = loc
            start = m.moves
            unseen_before = m.sem.unseen[loc]
            outcome = self._navigate(m, loc, vantage)
            planned = float(costs.cost[-1, list(costs.candidates).index(loc)])
            self.navigations.append((loc, planned, m.moves - start))
            if outcome == REACHED and not robot.done:
                unseen = m.sem.unseen[loc]
                if m.sensed_at != robot.pose:  # a second look from there would show nothing new
                    self._observe(m, self._sense(m, "arrival"))
                elif m.sem.unseen[loc] < unseen_before:  # the looks on the way took it in
                    return
                if m.sem.unseen[loc] == unseen:  # clutter hides what is left of it from there
                    m.beliefs.penalise(loc)
            elif outcome == FAILED:
                # no way to see it from here and now: stop proposing it until the map changes
                m.beliefs.penalise(loc)
                m.vantage.forget(loc)

    def _search(self, m: Mission) -> None:
        """Three more quarter turns, a Sense after each whose view is worth it (``min_view_mass``);
        no turning past the last one that is."""
        robot, p = m.robot, m.robot.pose
        missing = m.missing()
        worth = [m.view_mass(Pose(p.row, p.col, (p.heading + 2 * q) % 8), missing)
                 >= self.options.min_view_mass for q in (1, 2, 3)]
        for q in range(1, 4):
            if not any(worth[q - 1:]) or robot.steps_left <= 4:
                return
            for _ in range(2):
                if robot.done:
                    return
                step(robot, TURN_LEFT, m.occ)
            if robot.done:
                return
            if not worth[q - 1]:
                continue
            obs = self._sense(m, "search")
            self._observe(m, obs)
            if obs.newly_found:  # the high level replans with what is left
                return

    def _navigate(self, m: Mission, loc: int, vantage: int) -> str:
        """Drive to the vantage cell the high level planned with, facing what is left of ``loc``;
        if clutter turns up on it, to any of the location's best viewpoints instead. Returns
        ``REACHED``, ``FAILED`` (no way there, or the budget ran out), or ``INTERRUPTED`` (a Sense on
        the way found a target, so the high level replans)."""
        robot, occ, opts = m.robot, m.occ, self.options
        codes = occ.visibility_codes()
        goal = np.zeros((*robot.known.shape, 8), bool)
        r, c = divmod(vantage, robot.known.shape[1])
        goal[r, c, m.heading_at(loc, vantage)] = True
        field_key, field = None, None
        budget = None
        while not robot.done:
            if robot.steps_left <= 2:  # what is left is for the Declare
                return FAILED
            p = robot.pose
            if goal[p.row, p.col, p.heading]:
                return REACHED
            key = (occ.version, m.graph_key)
            graph = m.nav_graph()
            if field is None or key != field_key:
                goal &= ~occ.blocked[:, :, None]
                if not goal.any():  # clutter on the vantage point: any good viewpoint will do
                    goal = m.sem.goal(loc, codes, ~occ.blocked)
                    if not goal.any():
                        return FAILED
                field, field_key = GoalField(graph, goal), key
            s = field.state(p.row, p.col, p.heading)
            if not field.reachable(s):
                return FAILED
            if budget is None:
                budget = int(3 * field.dist[s]) + 20
            budget -= 1
            if budget < 0:
                return FAILED
            if opts.low_level_pomcp:
                with self.stats.timed("low"):
                    action = self._plan_low(m, field, s)
            else:
                action = int(field.policy[s])
            if action == SENSE:
                obs = self._sense(m, "low")
                self._observe(m, obs)
                if obs.newly_found:
                    return INTERRUPTED
            else:
                result = step(robot, action, occ)
                m.moves += 1
                if result.collided:
                    m.obstacles.update()
        return FAILED

    def _plan_low(self, m: Mission, field: GoalField, s: int) -> int:
        depth = int(m.robot.known.depth_cells)
        risk = m.risk_ahead()
        min_risk = self.options.low_sense_risk
        worth = self.options.low_sense_worth
        if (worth is not None and risk.reshape(-1)[s] >= min_risk
                and _collisions_spared(m, field, s, depth) < worth):
            min_risk = np.inf
        model = LowLevelModel(field, m.obstacles.belief.states, depth, risk,
                              sense_cost=self.options.low_sense_cost, min_risk=min_risk)
        # where the robot has just sensed, the cells ahead are as seen as they will get from here
        credit = depth if m.sensed_at == m.robot.pose else 0
        low = self.options.low
        if low.num_sims is not None and low.time_limit_s is None:  # the same search, compiled
            return plan_low(model, m.obstacles.belief, s, credit, low, self.options.low_q_init, m.rng)
        hooks = SearchHooks(q_init=model.q_init if self.options.low_q_init else None,
                            rollout_policy=model.rollout, leaf_value=model.leaf_value)
        planner = POMCP(model, low, hooks)
        return planner.plan(_LowRoot(s, m.obstacles, credit), m.rng, context=low)


def _collisions_spared(m: Mission, field: GoalField, s: int, moves: int) -> float:
    """The collisions a Sense from pose state ``s`` is expected to spare: the obstacle belief of the
    unknown cells its fan takes in on the field's route of the next ``moves`` moves."""
    route = []
    for _ in range(3 * moves):
        if len(route) == moves or field.goal[s]:
            break
        action = int(field.policy[s])
        if action == MOVE_AHEAD:
            s = int(field.ahead[s])
            route.append(s // 8)
        else:
            s = turned(s, action)
    if not route:
        return 0.0
    p = m.robot.pose
    in_view = np.intersect1d(np.array(route), m.seen_from(p))
    unknown = m.occ.unknown.reshape(-1)[in_view]
    return float(m.p_unknown.reshape(-1)[in_view][unknown].sum())  # the graph's: the same belief


class _LowRoot:
    """Root states of the low-level POMCP: the robot's pose and an obstacle layout from the particles."""

    def __init__(self, s: int, obstacles: ObstacleBelief, credit: int = 0):
        self.s = s
        self.obstacles = obstacles
        self.credit = credit

    def sample(self, rng: np.random.Generator):
        return LowState(self.s, self.obstacles.sample(rng), self.credit, ())
