"""What RViz shows of a mission: the trajectory (``nav_msgs/Path``), the agent's belief over where the
missing targets are (``nav_msgs/OccupancyGrid``, 0-100 scaled to its maximum) and its peak as a goal
marker (``visualization_msgs/MarkerArray``), all in the map frame. Each update resends the whole path
and grid, so updates come at most every ``rviz_period_s`` (RViz draws at a few hertz anyway) and once
more at the end (:meth:`flush`): publishing every step made a mission's cost grow with its square."""

from __future__ import annotations

import time

import numpy as np

from interpomdp.ros import contract


class RvizView:
    def __init__(self, node, robot, params: dict):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import OccupancyGrid, Path
        from visualization_msgs.msg import Marker, MarkerArray

        self.robot, self.p = robot, params
        self.geo = robot.known.plan.geometry
        self.types = {"PoseStamped": PoseStamped, "OccupancyGrid": OccupancyGrid, "Marker": Marker,
                      "MarkerArray": MarkerArray}
        latched = contract.reliable(1, latched=True)
        self._path_pub = node.create_publisher(Path, params["path_topic"], latched)
        self._belief_pub = node.create_publisher(OccupancyGrid, params["belief_topic"], latched)
        self._goal_pub = node.create_publisher(MarkerArray, params["goal_marker_topic"], latched)
        self.path = Path()
        self.path.header.frame_id = params["map_frame"]
        self._period_ns = int(float(params["rviz_period_s"]) * 1e9)
        self._last_path_ns = self._last_belief_ns = -self._period_ns
        self._heat = None  # the newest belief not yet published
        robot.on_pose = self.pose
        self.pose(robot.pose)

    def _stamp(self, header) -> None:
        header.frame_id = self.p["map_frame"]
        contract.set_stamp(header.stamp, time.time_ns())

    def pose(self, pose) -> None:
        ps = self.types["PoseStamped"]()
        self._stamp(ps.header)
        contract.set_pose(ps.pose, *contract.pose_xy_yaw(self.geo, pose))
        self.path.poses.append(ps)
        self.path.header.stamp = ps.header.stamp
        if self._due("_last_path_ns"):
            self._path_pub.publish(self.path)

    def _due(self, last: str) -> bool:
        now = time.monotonic_ns()
        if now - getattr(self, last) < self._period_ns:
            return False
        setattr(self, last, now)
        return True

    def watch(self, agent) -> None:
        """Publish ``agent``'s belief at its high-level decisions (at most every ``rviz_period_s``)."""
        def on_decision(level: str) -> None:
            if level == "high" and self._due("_last_belief_ns"):
                self.belief(agent.belief_heatmap())
        agent.stats.on_decision = on_decision
        self._agent = agent

    def flush(self) -> None:
        """Publish the whole path and the last belief: the mission's end."""
        self._path_pub.publish(self.path)
        agent = getattr(self, "_agent", None)
        if agent is not None:
            self.belief(agent.belief_heatmap())

    def belief(self, heat) -> None:
        if heat is None:
            return
        heat = np.clip(np.nan_to_num(np.asarray(heat, dtype=float)), 0.0, None)
        top = float(heat.max()) if heat.size else 0.0
        grid = self.types["OccupancyGrid"]()
        self._stamp(grid.header)
        grid.info.resolution = float(self.geo.cell)
        grid.info.height, grid.info.width = (int(v) for v in heat.shape)
        contract.set_pose(grid.info.origin, self.geo.origin[0], self.geo.origin[1], 0.0)
        grid.data = np.rint(100 * heat / top if top > 0 else heat).astype(np.int8).reshape(-1).tolist()
        self._belief_pub.publish(grid)
        if top <= 0:
            return
        r, c = np.unravel_index(int(np.argmax(heat)), heat.shape)
        marker = self.types["Marker"]()
        self._stamp(marker.header)
        marker.ns, marker.id = "interpomdp_goal", 0
        marker.type, marker.action = marker.CYLINDER, marker.ADD
        contract.set_pose(marker.pose, *self.geo.to_world(int(r), int(c)), 0.0)
        marker.scale.x = marker.scale.y = float(self.geo.cell)
        marker.scale.z = 0.5
        marker.color.r, marker.color.g, marker.color.a = 1.0, 0.5, 0.9
        self._goal_pub.publish(self.types["MarkerArray"](markers=[marker]))
