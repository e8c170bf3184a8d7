"""The simulator served as a ROS 2 robot: a base, a LiDAR and a detector on the topics of
:mod:`interpomdp.ros.contract`, answering each request with exactly what the simulator returns.

It publishes the map (``nav_msgs/OccupancyGrid``: walls and outside 100, furniture 100, free floor 0;
floor obstacles are not in it), odometry after each primitive, and per Sense a scan whose beams end in
the obstacle cells seen and the detections seen. It keeps the metrics, as ``interpomdp run`` does.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from interpomdp.errors import InterPOMDPError
from interpomdp.robot import Pose
from interpomdp.ros import contract
from interpomdp.sim.simulator import Simulator, robot_for

log = logging.getLogger(__name__)


class SimIdle(InterPOMDPError):
    """No request came from an agent within the idle deadline."""


def occupancy_data(grid) -> np.ndarray:
    """The map's cells as ``OccupancyGrid`` values, row-major from the grid's origin."""
    occ = np.zeros(grid.shape, np.int8)
    occ[(grid.room < 0) | grid.wall | (grid.furniture >= 0)] = 100
    occ[grid.opening & ~grid.wall] = 0
    return occ


class SimNode:
    """Serves one :class:`~interpomdp.sim.simulator.Simulator` episode over ROS 2."""

    def __init__(self, node, sim: Simulator, params: dict, robot=None, on_message=None,
                 pace_s: float = 0.0):
        from action_msgs.msg import GoalStatus
        from geometry_msgs.msg import PointStamped, PoseStamped
        from nav_msgs.msg import OccupancyGrid, Odometry
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import Header, String

        self.node, self.sim, self.p = node, sim, params
        # what executes the actions: the simulator's robot, or a tracing one
        self.robot = robot if robot is not None else robot_for(sim)
        self.geo = sim.episode.grid.geometry
        self.types = {"GoalStatus": GoalStatus, "PointStamped": PointStamped, "Odometry": Odometry,
                      "LaserScan": LaserScan, "String": String, "OccupancyGrid": OccupancyGrid}
        self.on_message = on_message  # called (topic, message) with every message in or out (the bag)
        self.pace_s = pace_s  # the time a primitive takes (the node answers nothing else meanwhile)
        self.last_request = time.monotonic()
        self.started = False
        qos, latched = contract.reliable(), contract.reliable(1, latched=True)
        pub = node.create_publisher
        self._map = pub(OccupancyGrid, params["map_topic"], latched)
        self._odom = pub(Odometry, params["odom_topic"], latched)
        self._status = pub(GoalStatus, params["status_topic"], qos)
        self._bumper = pub(PointStamped, params["bumper_topic"], qos)
        self._scan = pub(LaserScan, params["scan_topic"], qos)
        self._detections = pub(String, params["detections_topic"], qos)
        node.create_subscription(PoseStamped, params["goal_topic"], self._on_goal, qos)
        node.create_subscription(Header, params["sense_topic"], self._on_sense, qos)
        node.create_subscription(Header, params["declare_topic"], self._on_declare, qos)
        self._publish(self._map, params["map_topic"], self._map_msg())
        self._odom_stamp = time.time_ns()  # when the pose last changed: the stamp odometry carries
        self._publish_odom(self._odom_stamp)
        node.create_timer(0.1, lambda: self._publish_odom(self._odom_stamp, record=False))
        # after every subscription and timer: the events executor takes in the entities it is given
        self._executor = contract.executor_for(node, params["executor"])

    def _publish(self, publisher, topic: str, msg) -> None:
        publisher.publish(msg)
        if self.on_message is not None:
            self.on_message(topic, msg)

    def _heard(self, topic: str, msg) -> None:
        self.last_request = time.monotonic()
        self.started = True
        if self.on_message is not None:
            self.on_message(topic, msg)

    def _map_msg(self):
        grid = self.sim.episode.grid
        m = self.types["OccupancyGrid"]()
        m.header.frame_id = self.p["map_frame"]
        contract.set_stamp(m.header.stamp, time.time_ns())
        m.info.resolution = float(self.geo.cell)
        m.info.height, m.info.width = (int(v) for v in grid.shape)
        contract.set_pose(m.info.origin, self.geo.origin[0], self.geo.origin[1], 0.0)
        m.data = occupancy_data(grid).reshape(-1).tolist()
        return m

    def _publish_odom(self, stamp: int, record: bool = True) -> None:
        m = self.types["Odometry"]()
        contract.set_stamp(m.header.stamp, stamp)
        m.header.frame_id, m.child_frame_id = self.p["odom_frame"], self.p["base_frame"]
        contract.set_pose(m.pose.pose, *contract.pose_xy_yaw(self.geo, self.sim.pose))
        if record:
            self._publish(self._odom, self.p["odom_topic"], m)
        else:
            self._odom.publish(m)

    def _answer(self, stamp_msg, status: int) -> None:
        m = self.types["GoalStatus"]()
        m.goal_info.stamp = stamp_msg
        m.status = status
        self._publish(self._status, self.p["status_topic"], m)

    def _on_goal(self, goal) -> None:
        self._heard(self.p["goal_topic"], goal)
        GoalStatus = self.types["GoalStatus"]
        stamp = contract.stamp_ns(goal.header.stamp)
        q = goal.pose.orientation
        want = contract.grid_pose(self.geo, goal.pose.position.x, goal.pose.position.y,
                                  contract.quaternion_yaw(q))
        p = self.sim.pose
        if self.sim.done:
            self._answer(goal.header.stamp, GoalStatus.STATUS_CANCELED)
            return
        primitives = {Pose(*p.ahead(), p.heading): self.robot.move_ahead, p.turned(+1): self.robot.turn_left,
                      p.turned(-1): self.robot.turn_right}
        if want not in primitives:
            log.warning("goal %s is not one primitive away from %s; rejected", want, p)
            self._answer(goal.header.stamp, GoalStatus.STATUS_CANCELED)
            return
        time.sleep(self.pace_s)  # the base's motion time (0: at once)
        result = primitives[want]()
        self._odom_stamp = stamp
        self._publish_odom(stamp)
        if result.collided:
            point = self.types["PointStamped"]()
            point.header.stamp, point.header.frame_id = goal.header.stamp, self.p["map_frame"]
            point.point.x, point.point.y = self.geo.to_world(*result.blocked_cell)
            self._publish(self._bumper, self.p["bumper_topic"], point)
        self._answer(goal.header.stamp,
                     GoalStatus.STATUS_ABORTED if result.collided else GoalStatus.STATUS_SUCCEEDED)

    def _on_sense(self, request) -> None:
        self._heard(self.p["sense_topic"], request)
        if self.sim.done:
            return
        kind = request.frame_id
        if kind == contract.FRAME_REQUEST:
            obs = self.robot.frame()
        elif kind.startswith(contract.DECLARE_FOUND):
            obs = self.robot.frame()  # the view the declaration is judged on, answered as a frame
            self.robot.declare_found(kind[len(contract.DECLARE_FOUND):])
        else:
            obs = self.robot.sense()
        pose, grid = self.sim.pose, self.sim.episode.grid
        cells = np.asarray(obs.obstacle_cells, np.int64)
        ids = self.sim.episode.obstacle.reshape(-1)[cells]
        ranges, intensities = contract.scan_ranges(self.geo, pose, cells, ids)
        scan = self.types["LaserScan"]()
        scan.header.stamp, scan.header.frame_id = request.stamp, self.p["base_frame"]
        scan.angle_min, scan.angle_increment = -np.pi, 2 * np.pi / contract.SCAN_BINS
        scan.angle_max = float(scan.angle_min + (contract.SCAN_BINS - 1) * scan.angle_increment)
        scan.range_min, scan.range_max = 0.05, float(np.hypot(*grid.shape) * self.geo.cell)
        scan.ranges, scan.intensities = ranges.tolist(), intensities.tolist()
        self._publish(self._scan, self.p["scan_topic"], scan)
        seen = [(d.type, *self.geo.to_world(*d.cell), 1.0) for d in (*obs.targets, *obs.landmarks)]
        text = self.types["String"]()
        text.data = contract.detections_json(contract.stamp_ns(request.stamp), self.p["map_frame"], seen)
        self._publish(self._detections, self.p["detections_topic"], text)

    def _on_declare(self, request) -> None:
        self._heard(self.p["declare_topic"], request)
        GoalStatus = self.types["GoalStatus"]
        if self.sim.done:
            self._answer(request.stamp, GoalStatus.STATUS_CANCELED)
            return
        success = self.robot.declare()
        self._answer(request.stamp, GoalStatus.STATUS_SUCCEEDED if success else GoalStatus.STATUS_ABORTED)

    def serve(self, idle_s: float, start_s: float) -> None:
        """Answer requests until the mission ends; an agent that goes quiet for ``idle_s`` (or never
        starts within ``start_s``) ends it with :class:`SimIdle`."""

        t0 = time.monotonic()
        while not self.sim.done:
            self._executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if not self.started and now - t0 > start_s:
                raise SimIdle(f"no agent sent a request within {start_s:.0f} s")
            if self.started and not self.sim.done and now - self.last_request > idle_s:
                raise SimIdle(f"the agent sent nothing for {idle_s:.0f} s; mission abandoned")
        end = time.monotonic() + 0.5  # let the last answers reach the agent
        while time.monotonic() < end:
            self._executor.spin_once(timeout_sec=0.05)
