"""A :class:`~interpomdp.robot.Robot` over ROS 2: what an agent drives on a real base or on
``interpomdp ros sim``.

The known map is the house JSON's (rooms, doors, furniture), checked against the ``nav_msgs/OccupancyGrid``
on the map topic; the pose is the odometry's, snapped to the grid; a Sense is the LiDAR's obstacles plus
the detector's objects, the cells seen computed by the same camera model as the simulator's, with the
obstacles the scan reports in place (an obstacle that could hide a cell is always itself seen, so this
is the set the camera saw). Every wait has a deadline: past it the robot is stopped (zero velocity on
``cmd_vel``) and :class:`RobotTimeout` ends the mission.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from interpomdp.errors import InterPOMDPError
from interpomdp.robot import Detection, KnownMap, MoveResult, Observation, Pose
from interpomdp.ros import contract
from interpomdp.sim.metrics import Metrics
from interpomdp.world.assets import default_assets
from interpomdp.world.visibility import FanSensor

log = logging.getLogger(__name__)


class RobotTimeout(InterPOMDPError):
    """An answer the robot owed did not come within the deadline; the robot has been stopped."""


class RobotRefused(InterPOMDPError):
    """The ROS graph is not one this agent may drive (another agent, a map that does not fit)."""


class RosRobot:
    """The robot on the other side of the ROS 2 contract (:mod:`interpomdp.ros.contract`)."""

    def __init__(self, node, known: KnownMap, params: dict):
        from action_msgs.msg import GoalStatus
        from geometry_msgs.msg import PointStamped, PoseStamped, Twist
        from nav_msgs.msg import OccupancyGrid, Odometry
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import Header, String

        self.node, self._known, self.p = node, known, params
        self._msgs = {"PoseStamped": PoseStamped, "Twist": Twist, "Header": Header}
        self.geo = known.plan.geometry
        self.fan = FanSensor.make(known.sensor.fov_deg, known.depth_cells)
        self.metrics = Metrics(list(known.target_types))
        self._found: set[str] = set()
        self._done = False
        self._known_types = set(default_assets().types) | set(known.target_types)
        self._warned: set[str] = set()
        self._last_stamp = 0
        self._odom: list = []  # (stamp ns, x, y, yaw), newest last
        self._status: dict[int, int] = {}
        self._bumper: dict[int, tuple[float, float]] = {}
        self._scans: list = []
        self._detections: list = []  # (stamp ns, entries)
        self.map_msg = None
        qos, latched = contract.reliable(), contract.reliable(1, latched=True)
        sub = node.create_subscription
        sub(OccupancyGrid, params["map_topic"], lambda m: setattr(self, "map_msg", m), latched)
        sub(Odometry, params["odom_topic"], self._on_odom, qos)  # volatile: takes any base's
        sub(GoalStatus, params["status_topic"],
            lambda m: self._status.__setitem__(contract.stamp_ns(m.goal_info.stamp), m.status), qos)
        sub(PointStamped, params["bumper_topic"], self._on_bumper, qos)
        sub(LaserScan, params["scan_topic"], self._on_scan, qos)
        sub(String, params["detections_topic"], self._on_detections, qos)
        self._goal = node.create_publisher(PoseStamped, params["goal_topic"], qos)
        self._sense = node.create_publisher(Header, params["sense_topic"], qos)
        self._declare = node.create_publisher(Header, params["declare_topic"], qos)
        self._cmd_vel = node.create_publisher(Twist, params["cmd_vel_topic"], qos)
        self._pose: Pose | None = None
        self.on_pose = None  # called with each new pose (the RViz trajectory)
        # after every subscription: the events executor takes in the entities it is given
        self._executor = contract.executor_for(node, params["executor"])

    # -- subscriptions ------------------------------------------------------------------------------

    def _on_odom(self, m) -> None:
        if m.header.frame_id not in (self.p["odom_frame"], self.p["map_frame"]):
            self._warn_once("odom-frame", f"odometry in frame {m.header.frame_id!r} ignored: expected "
                                          f"{self.p['odom_frame']!r} (aligned with {self.p['map_frame']!r})")
            return
        q = m.pose.pose.orientation
        self._odom.append((contract.stamp_ns(m.header.stamp), m.pose.pose.position.x,
                           m.pose.pose.position.y, contract.quaternion_yaw(q)))
        del self._odom[:-4]

    def _on_bumper(self, m) -> None:
        self._bumper[contract.stamp_ns(m.header.stamp)] = (m.point.x, m.point.y)

    def _on_scan(self, m) -> None:
        if m.header.frame_id != self.p["base_frame"]:
            self._warn_once("scan-frame", f"scan in frame {m.header.frame_id!r} ignored: expected "
                                          f"{self.p['base_frame']!r}")
            return
        self._scans.append(m)
        del self._scans[:-4]

    def _on_detections(self, m) -> None:
        try:
            stamp, entries, problems = contract.parse_detections(m.data, self.p["map_frame"],
                                                                 self._known_types)
        except contract.BadDetections as exc:
            self._warn_once("detections", f"detector output ignored: {exc}")
            return
        if problems:
            self._warn_once("detections", f"detector output ignored: {problems[0]}"
                                          + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
            if not entries:  # nothing usable: not an answer
                return
        self._detections.append((stamp, entries))
        del self._detections[:-4]

    def _topic(self, key: str) -> str:
        return self.node.resolve_topic_name(self.p[key])

    def _warn_once(self, key: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            log.warning("%s (further ones are ignored silently)", message)

    # -- waiting ------------------------------------------------------------------------------------

    def spin_until(self, ready, what: str, deadline_s: float | None = None):
        """Spin until ``ready()`` returns something other than None; past the deadline, stop and raise."""
        import rclpy

        limit = time.monotonic() + (self.p["deadline_s"] if deadline_s is None else deadline_s)
        while True:
            got = ready()
            if got is not None:
                return got
            if time.monotonic() > limit or not rclpy.ok():
                self.stop()
                raise RobotTimeout(f"no {what} within {deadline_s or self.p['deadline_s']:.1f} s; "
                                   "robot stopped")
            self._executor.spin_once(timeout_sec=0.02)

    def stop(self) -> None:
        """Zero velocity to the base, waiting briefly for it to be acknowledged (a dead base never does)."""
        from rclpy.duration import Duration

        try:
            self._cmd_vel.publish(self._msgs["Twist"]())
            self._cmd_vel.wait_for_all_acked(Duration(seconds=0.5))
        except Exception:  # the context may be gone at shutdown
            log.debug("could not publish the stop command", exc_info=True)

    def _next_stamp(self) -> int:
        self._last_stamp = max(time.time_ns(), self._last_stamp + 1)
        return self._last_stamp

    def _odom_since(self, stamp: int):
        fresh = [o for o in self._odom if o[0] >= stamp]
        return fresh[-1] if fresh else None

    def wait_ready(self) -> None:
        """Wait for the map, the first odometry and the base's goal subscription; check the map fits
        the house and no other agent drives the base."""
        self.spin_until(lambda: self.map_msg, f"map on {self._topic('map_topic')}", self.p["startup_s"])
        self.check_map(self.map_msg)
        odom = self.spin_until(lambda: self._odom[-1] if self._odom else None,
                               f"odometry on {self._topic('odom_topic')}", self.p["startup_s"])
        self._set_pose(contract.grid_pose(self.geo, *odom[1:]))
        # discovery is asynchronous and per topic: the base may be heard before it hears the goals
        # (a goal sent before then is lost), and before another agent's goal publisher is heard
        self.spin_until(lambda: True if self._goal.get_subscription_count() else None,
                        f"base subscribed to {self._topic('goal_topic')}", self.p["startup_s"])
        self.refuse_other_drivers(self.p["discovery_s"])
        if not self._sense.get_subscription_count():
            log.info("nothing subscribes to %s: a Sense is answered by the streamed scan and detections",
                     self._topic("sense_topic"))

    def refuse_other_drivers(self, listen_s: float) -> None:
        """Raise :class:`RobotRefused` if another node publishes goals to this robot's base within
        ``listen_s`` seconds."""
        limit = time.monotonic() + listen_s
        while True:
            self._refuse_if_driven()
            if time.monotonic() >= limit:
                return
            self._executor.spin_once(timeout_sec=0.05)

    def _refuse_if_driven(self) -> None:
        topic = self._topic("goal_topic")
        infos = self.node.get_publishers_info_by_topic(topic)  # this agent's own publisher among them
        if len(infos) > 1:
            own = (self.node.get_namespace(), self.node.get_name())
            others = [i for i in infos if (i.node_namespace, i.node_name) != own] or infos
            other = f"{others[0].node_namespace.rstrip('/')}/{others[0].node_name}"
            raise RobotRefused(f"another agent ({other}) already drives {topic}; run this one in its own "
                               "namespace (--ros-args -r __ns:=/NAME) or ROS_DOMAIN_ID")

    def check_map(self, m) -> None:
        rows, cols = self.geo.shape
        info = m.info
        ox, oy = info.origin.position.x, info.origin.position.y
        if (info.height, info.width) != (rows, cols) or abs(info.resolution - self.geo.cell) > 1e-6 or \
                abs(ox - self.geo.origin[0]) > 1e-3 or abs(oy - self.geo.origin[1]) > 1e-3:
            raise RobotRefused(f"map on {self._topic('map_topic')} ({info.width}x{info.height} cells of "
                               f"{info.resolution:g} m at ({ox:g}, {oy:g})) does not fit the house "
                               f"{self.geo.shape[1]}x{self.geo.shape[0]} cells of {self.geo.cell:g} m at "
                               f"({self.geo.origin[0]:g}, {self.geo.origin[1]:g})")

    def _set_pose(self, pose: Pose) -> None:
        self._pose = pose
        if self.on_pose is not None:
            self.on_pose(pose)

    # -- the Robot protocol -------------------------------------------------------------------------

    @property
    def known(self) -> KnownMap:
        return self._known

    @property
    def pose(self) -> Pose:
        return self._pose

    @property
    def found(self) -> frozenset[str]:
        return frozenset(self._found)

    @property
    def done(self) -> bool:
        return self._done

    @property
    def steps_left(self) -> int:
        return max(0, self._known.step_limit - self.metrics.nav_steps - self.metrics.detections)

    def _act(self) -> None:
        if self._done:
            raise InterPOMDPError("the mission has ended; no more actions")

    def _tick(self) -> None:
        if self.steps_left == 0 and not self._done:
            self._end(False, f"step limit of {self._known.step_limit} reached")

    def _end(self, success: bool, reason: str) -> None:
        self._done = True
        self.metrics.success, self.metrics.end_reason = success, reason

    def _primitive(self, name: str, target: Pose) -> MoveResult:
        from action_msgs.msg import GoalStatus

        self._act()
        goal = self._msgs["PoseStamped"]()
        stamp = self._next_stamp()
        contract.set_stamp(goal.header.stamp, stamp)
        goal.header.frame_id = self.p["map_frame"]
        contract.set_pose(goal.pose, *contract.pose_xy_yaw(self.geo, target))
        self._goal.publish(goal)
        try:
            status = self.spin_until(lambda: self._status.pop(stamp, None),
                                     f"answer to {name} on {self._topic('status_topic')}")
        except RobotTimeout:
            self._refuse_if_driven()  # a base that another agent drives, heard only by now
            raise
        if status not in (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_ABORTED):
            self.stop()
            self.refuse_other_drivers(self.p["deadline_s"])  # was it refused because another agent moved it?
            raise InterPOMDPError(f"the base refused {name} (goal status {status}); robot stopped")
        odom = self.spin_until(lambda: self._odom_since(stamp),
                               f"odometry on {self._topic('odom_topic')} after {name}")
        blocked = None
        if status == GoalStatus.STATUS_ABORTED:
            point = self.spin_until(lambda: self._bumper.pop(stamp, None),
                                    f"blocking point on {self._topic('bumper_topic')} after {name}")
            blocked = self.geo.to_cell(*point)
        self.metrics.count(step=True, collision=blocked is not None)
        self._set_pose(contract.grid_pose(self.geo, *odom[1:]))
        self._tick()
        return MoveResult(self._pose, blocked is not None, blocked)

    def move_ahead(self) -> MoveResult:
        p = self.pose
        return self._primitive("move_ahead", Pose(*p.ahead(), p.heading))

    def turn_left(self) -> MoveResult:
        return self._primitive("turn_left", self.pose.turned(+1))

    def turn_right(self) -> MoveResult:
        return self._primitive("turn_right", self.pose.turned(-1))

    def sense(self) -> Observation:
        self._act()
        scan, entries = self._look(self.p["base_frame"], "sense")
        self.metrics.count(detection=True)
        obs = self._observation(scan, entries)
        self._tick()
        return obs

    def frame(self) -> Observation:
        """The camera's frame (no step, no detection; it finds nothing)."""
        self._act()
        return self._observation(*self._look(contract.FRAME_REQUEST, "frame"), find=False)

    def declare_found(self, target: str) -> bool:
        """COS-POMDP's Done: ``target`` is found when the frame holds it within ``declare_m``; else
        a false declaration. One detection, one step."""
        self._act()
        if target not in self._known.target_types:
            raise InterPOMDPError(f"declare_found: {target!r} is not a target of this mission "
                                  f"({', '.join(self._known.target_types)})")
        obs = self._observation(*self._look(contract.DECLARE_FOUND + target, "declare_found"),
                                find=False)
        self.metrics.count(detection=True)
        reach = self._known.sensor.declare_m
        success = any(d.type == target and d.distance_m <= reach for d in obs.targets)
        if not success:
            self.metrics.false_declarations += 1
        elif target not in self._found:
            self._found.add(target)
            self.metrics.target_found(target)
        self._tick()
        return success

    def _look(self, frame_id: str, what: str):
        """One request on the sense topic; its scan and detections."""
        request = self._msgs["Header"]()
        stamp = self._next_stamp()
        contract.set_stamp(request.stamp, stamp)
        request.frame_id = frame_id
        self._sense.publish(request)
        scan = self.spin_until(lambda: next((s for s in self._scans
                                             if contract.stamp_ns(s.header.stamp) >= stamp), None),
                               f"scan on {self._topic('scan_topic')} after {what}")
        entries = self.spin_until(lambda: next((e for t, e in self._detections if t >= stamp), None),
                                  f"detections on {self._topic('detections_topic')} after {what}")
        self._scans.clear()
        self._detections.clear()
        return scan, entries

    def _observation(self, scan, entries, find: bool = True) -> Observation:
        p, plan = self.pose, self._known.plan
        hits = contract.scan_cells(self.geo, p, scan.angle_min, scan.angle_increment, scan.ranges,
                                   scan.intensities, scan.range_min, scan.range_max)
        layer = np.full(plan.shape, -1, np.int64)
        flat = np.fromiter(hits, np.int64, len(hits))
        ids = np.fromiter(hits.values(), np.int64, len(hits))
        _, dense = np.unique(ids, return_inverse=True)  # small distinct ids, as the codes want
        layer.reshape(-1)[flat] = dense.reshape(-1)
        codes = plan.visibility_codes(layer, len(self._known.furniture))
        seen = self.fan.visible_cells(codes, p.row, p.col, p.heading)
        obstacle_cells = seen[np.isin(seen, flat)]
        targets, landmarks, newly = [], [], []
        found_m = self._known.sensor.found_m
        for cls, x, y in entries:
            r, c = self.geo.to_cell(x, y)
            if not self.geo.inside(r, c):
                self._warn_once("detections", f"detection of {cls} outside the map ignored")
                continue
            dist = float(np.hypot(r - p.row, c - p.col)) * self.geo.cell
            det = Detection(cls, (r, c), int(plan.furniture[r, c]), dist)
            if cls in self._known.target_types and dist <= found_m:
                targets.append(det)
                if find and cls not in self._found:
                    self._found.add(cls)
                    newly.append(cls)
                    self.metrics.target_found(cls)
            else:
                landmarks.append(det)
        return Observation(tuple(targets), tuple(landmarks), seen, obstacle_cells, tuple(newly))

    def declare(self) -> bool:
        self._act()
        success = self._found == set(self._known.target_types)
        missing = [t for t in self._known.target_types if t not in self._found]
        self._end(success, "declared" if success else f"declared with {', '.join(missing)} not found")
        self.metrics.declared = True
        request = self._msgs["Header"]()
        stamp = self._next_stamp()
        contract.set_stamp(request.stamp, stamp)
        request.frame_id = self.p["map_frame"]
        self._declare.publish(request)
        self.stop()
        try:  # a base that acknowledges the end of the mission; one that does not is fine
            self.spin_until(lambda: self._status.pop(stamp, None), "acknowledgement of declare", 1.0)
        except RobotTimeout:
            log.info("no acknowledgement of declare on %s", self._topic("status_topic"))
        return success
