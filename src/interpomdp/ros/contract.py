"""The ROS 2 contract both ends share: parameter defaults (topic names, frames, deadlines), QoS and the
conversions between grid poses and cells and ROS geometry.

Map coordinates: the ``map`` frame's x is the house JSON's x and its y is the JSON's z; a grid heading
``h`` is the yaw ``h * 45`` degrees. Every topic name is relative, so ``--ros-args -r __ns:=/robot1``
moves the whole contract into a namespace.

Messages (see ``docs/ros.md`` for the table):

- a motion primitive is a ``geometry_msgs/PoseStamped`` goal on ``goal_topic`` (the pose the base must
  reach: the next cell's centre, or the same cell turned by 45 degrees); its header stamp is its id. The
  base answers with an ``action_msgs/GoalStatus`` on ``status_topic`` whose ``goal_info.stamp`` is that
  id: SUCCEEDED when reached, ABORTED when blocked (a collision), with the blocking point as a
  ``geometry_msgs/PointStamped`` on ``bumper_topic`` first.
- a Sense is a ``std_msgs/Header`` on ``sense_topic``; the answer is the first ``sensor_msgs/LaserScan``
  and the first valid detections message stamped at or after it. The same request with ``frame_id``
  :data:`FRAME_REQUEST` asks for the camera's streamed frame (COS-POMDP's per-frame detector: no
  step, no detection), and with :data:`DECLARE_FOUND` followed by a target type declares that target
  found here (COS-POMDP's Done), answered with the frame in view.
- detections are a ``std_msgs/String`` holding JSON (:func:`detections_json`).
- a Declare is a ``std_msgs/Header`` on ``declare_topic``, answered (where the robot cares) by a
  GoalStatus with its stamp.
"""

from __future__ import annotations

import json
import math

import numpy as np

from interpomdp.robot import Pose
from interpomdp.world.grid import GridGeometry

FRAME_REQUEST = "interpomdp/frame"  # a sense request's frame_id asking for the streamed frame
DECLARE_FOUND = "interpomdp/declare_found:"  # ... declaring the type that follows found here

# ROS parameters of both nodes, with their defaults
PARAMETERS: dict[str, object] = {
    "map_frame": "map",
    "odom_frame": "odom",
    "base_frame": "base_link",
    "map_topic": "map",
    "odom_topic": "odom",
    "scan_topic": "scan",
    "detections_topic": "detections",
    "goal_topic": "primitive/goal",
    "status_topic": "primitive/status",
    "bumper_topic": "primitive/bumper",
    "sense_topic": "sense",
    "declare_topic": "declare",
    "cmd_vel_topic": "cmd_vel",
    "path_topic": "trajectory",
    "belief_topic": "belief",
    "goal_marker_topic": "goal",
    "rviz_period_s": 0.5,  # the shortest time between two RViz updates (each resends the whole path)
    "deadline_s": 5.0,  # the longest wait for any answer (a primitive, odometry, a scan, detections)
    "startup_s": 20.0,  # the longest wait for the map and the first odometry
    "executor": "single",  # single (rclpy's Python executor) or events (its experimental C++ one)
    "discovery_s": 2.0,  # after the base is heard, how long to listen for another agent driving it
}
AGENT_NODE, SIM_NODE = "interpomdp_agent", "interpomdp_sim"
SCAN_BINS = 3600  # the simulated LiDAR's beams over 360 degrees


def reliable(depth: int = 10, latched: bool = False):
    """The QoS of every topic: reliable; ``latched`` (transient local) for the map and odometry, so a
    late subscriber gets the last message."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def executor_for(node, kind: str):
    """One executor kept for the node's life (``rclpy.spin_once(node)`` adds the node to the global
    executor and removes it again at every call). ``events``: rclpy's C++ events executor (marked
    experimental in Jazzy; half the Python executor's time per primitive, ``docs/ros.md``);
    ``single``: the Python SingleThreadedExecutor."""
    from rclpy.executors import SingleThreadedExecutor

    if kind == "events":
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor(context=node.context)
    elif kind == "single":
        executor = SingleThreadedExecutor(context=node.context)
    else:
        from interpomdp.errors import ConfigError

        raise ConfigError(f"ROS parameter executor must be 'events' or 'single', got {kind!r}")
    executor.add_node(node)
    return executor


def declare_parameters(node) -> dict:
    """Declare :data:`PARAMETERS` on ``node`` and return their values (overridden by ``--ros-args -p``)."""
    return {name: node.declare_parameter(name, default).value for name, default in PARAMETERS.items()}


# -- geometry ---------------------------------------------------------------------------------------

def yaw_of(heading: int) -> float:
    return math.atan2(math.sin(heading * math.pi / 4), math.cos(heading * math.pi / 4))


def heading_of(yaw: float) -> int:
    return round(yaw / (math.pi / 4)) % 8


def pose_xy_yaw(geo: GridGeometry, pose: Pose) -> tuple[float, float, float]:
    """A grid pose as map (x, y, yaw): its cell's centre and its heading."""
    x, y = geo.to_world(pose.row, pose.col)
    return x, y, yaw_of(pose.heading)


def grid_pose(geo: GridGeometry, x: float, y: float, yaw: float) -> Pose:
    """A map (x, y, yaw) snapped to the grid pose it stands for."""
    r, c = geo.to_cell(x, y)
    return Pose(r, c, heading_of(yaw))


def quaternion_yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def set_pose(msg_pose, x: float, y: float, yaw: float) -> None:
    """Fill a ``geometry_msgs/Pose`` with a planar pose."""
    msg_pose.position.x, msg_pose.position.y, msg_pose.position.z = float(x), float(y), 0.0
    msg_pose.orientation.x = msg_pose.orientation.y = 0.0
    msg_pose.orientation.z, msg_pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


# -- the LiDAR --------------------------------------------------------------------------------------

def scan_ranges(geo: GridGeometry, pose: Pose, cells: np.ndarray, ids: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """A 360-degree scan (:data:`SCAN_BINS` beams from -pi, in the base frame) whose beam endpoints
    are the centres of ``cells`` (flat indices of the obstacle cells seen), intensities their obstacle
    ``ids`` + 1 (so that beams on one object group). Two cells on one bearing take neighbouring beams,
    which still end in the same cell."""
    cols = geo.shape[1]
    ranges = np.full(SCAN_BINS, np.inf, np.float32)
    intensities = np.zeros(SCAN_BINS, np.float32)
    inc = 2 * math.pi / SCAN_BINS
    yaw = yaw_of(pose.heading)
    rc = np.stack(np.divmod(np.asarray(cells, np.int64), cols), axis=1)
    order = np.argsort(np.hypot(rc[:, 0] - pose.row, rc[:, 1] - pose.col), kind="stable")
    for k in order:
        r, c = (int(v) for v in rc[k])
        dx, dy = (c - pose.col) * geo.cell, (r - pose.row) * geo.cell
        dist = math.hypot(dx, dy)
        centre = round(((math.atan2(dy, dx) - yaw + math.pi) % (2 * math.pi)) / inc)
        for shift in (0, 1, -1, 2, -2, 3, -3, 4, -4):
            b = (centre + shift) % SCAN_BINS
            angle = yaw - math.pi + b * inc
            end = (pose.row + 0.5 + dist * math.sin(angle) / geo.cell,
                   pose.col + 0.5 + dist * math.cos(angle) / geo.cell)
            if np.isinf(ranges[b]) and (math.floor(end[0]), math.floor(end[1])) == (r, c):
                ranges[b], intensities[b] = dist, float(ids[k]) + 1.0
                break
        else:
            raise RuntimeError(f"no free beam for the obstacle cell ({r}, {c})")
    return ranges, intensities


def scan_cells(geo: GridGeometry, pose: Pose, angle_min: float, angle_increment: float,
               ranges, intensities, range_min: float, range_max: float) -> dict[int, int]:
    """The cells a scan's beams end in, seen from ``pose``: flat index -> object id (the beam's
    intensity - 1 where it carries one, else a distinct id per cell)."""
    r = np.asarray(ranges, dtype=float)
    ok = np.isfinite(r) & (r >= range_min) & (r <= range_max)
    idx = np.flatnonzero(ok)
    yaw = yaw_of(pose.heading)
    angle = yaw + angle_min + idx * angle_increment
    row = np.floor(pose.row + 0.5 + r[idx] * np.sin(angle) / geo.cell).astype(np.int64)
    col = np.floor(pose.col + 0.5 + r[idx] * np.cos(angle) / geo.cell).astype(np.int64)
    inside = geo.inside(row, col)
    inten = np.asarray(intensities, dtype=float)
    out: dict[int, int] = {}
    rows_, cols = geo.shape
    for i, rr, cc, keep in zip(idx, row, col, inside, strict=True):
        if not keep:
            continue
        flat = int(rr) * cols + int(cc)
        tag = inten[i] if i < inten.size else 0.0
        out[flat] = int(tag) - 1 if tag >= 1 and float(tag).is_integer() else rows_ * cols + flat
    return out


# -- detections ------------------------------------------------------------------------------------

def detections_json(stamp: int, frame: str, detections) -> str:
    """The detections message body: ``{"header": {"stamp": {"sec", "nanosec"}, "frame_id"},
    "detections": [{"class", "score", "position": {"x", "y", "z"}}]}``, positions in ``frame``."""
    sec, nanosec = divmod(int(stamp), 1_000_000_000)
    return json.dumps({"header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame},
                       "detections": [{"class": t, "score": float(s),
                                       "position": {"x": float(x), "y": float(y), "z": 0.0}}
                                      for t, x, y, s in detections]}, separators=(",", ":"))


class BadDetections(ValueError):
    """A detections message that cannot be read at all (not JSON, no header, wrong frame)."""


def parse_detections(text: str, frame: str, known_types
                     ) -> tuple[int, list[tuple[str, float, float]], list[str]]:
    """``(stamp, [(class, x, y)], problems)`` of a detections message: entries with an unknown class or
    a non-finite position are left out and named in ``problems``; a message that cannot be read at all
    raises :class:`BadDetections`."""
    try:
        body = json.loads(text)
        header = body["header"]
        stamp = int(header["stamp"]["sec"]) * 1_000_000_000 + int(header["stamp"]["nanosec"])
        got_frame = header["frame_id"]
        entries = body["detections"]
        if not isinstance(entries, list):
            raise TypeError("detections is not a list")
    except (ValueError, KeyError, TypeError) as exc:
        raise BadDetections(f"unreadable detections message ({exc})") from None
    if got_frame != frame:
        raise BadDetections(f"detections in frame {got_frame!r}, expected {frame!r}")
    good, problems = [], []
    for e in entries:
        try:
            cls, p = e["class"], e["position"]
            x, y = float(p["x"]), float(p["y"])
        except (KeyError, TypeError, ValueError):
            problems.append(f"unreadable entry {str(e)[:60]}")
            continue
        if cls not in known_types:
            problems.append(f"unknown class {str(cls)[:40]!r}")
        elif not (math.isfinite(x) and math.isfinite(y)):
            problems.append(f"non-finite position for {cls}")
        else:
            good.append((cls, x, y))
    return stamp, good, problems
