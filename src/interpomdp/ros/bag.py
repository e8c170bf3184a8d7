"""Missions as rosbag2 folders (MCAP storage, written with the pure-Python ``rosbags``): every message
the simulated robot sent or heard, plus the episode's trace (:mod:`interpomdp.eval.trace`) as one
``std_msgs/String`` per trace line on :data:`TRACE_TOPIC`, which ``interpomdp replay DIR`` plays."""

from __future__ import annotations

import json
import time
from pathlib import Path

from interpomdp.errors import ConfigError
from interpomdp.eval.trace import TraceRecorder

TRACE_TOPIC = "/interpomdp/trace"


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _msgtype(msg) -> str:
    return f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"


class BagRecorder:
    """Records one simulated mission into the rosbag2 folder ``path`` (which must not exist yet)."""

    def __init__(self, path: Path, simulator, method: str, seed: int):
        from rosbags.rosbag2 import StoragePlugin, Writer

        path = Path(path)
        if path.exists():
            raise ConfigError(f"--bag {path}: already exists; give a new folder name")
        if not path.parent.is_dir():
            raise ConfigError(f"--bag {path}: folder {path.parent} does not exist")
        self.path = path
        self.typestore = _typestore()
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.trace = TraceRecorder()
        self.trace.start(simulator, method, seed)

    def _connection(self, topic: str, msgtype: str):
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, msgtype, typestore=self.typestore)
        return self.connections[topic]

    def message(self, topic: str, msg) -> None:
        from rclpy.serialization import serialize_message

        name = topic if topic.startswith("/") else f"/{topic}"
        self.writer.write(self._connection(name, _msgtype(msg)), time.time_ns(), serialize_message(msg))

    def close(self, result: dict) -> None:
        self.trace.write({"kind": "result", "result": result})
        conn = self._connection(TRACE_TOPIC, "std_msgs/msg/String")
        String = self.typestore.types["std_msgs/msg/String"]
        now = time.time_ns()
        for i, record in enumerate(self.trace.records):
            data = self.typestore.serialize_cdr(String(data=json.dumps(record, separators=(",", ":"))),
                                                "std_msgs/msg/String")
            self.writer.write(conn, now + i, data)
        self.writer.close()


def is_bag(path: Path) -> bool:
    return Path(path).is_dir() and (Path(path) / "metadata.yaml").is_file()


def trace_lines(path: Path) -> list[str]:
    """The trace lines a bag written by ``interpomdp ros sim --bag`` holds."""
    try:
        from rosbags.rosbag2 import Reader
    except ImportError:
        raise ConfigError(f"{path}: reading a rosbag2 needs the ros extra: "
                          "pip install 'interpomdp[ros]'") from None
    typestore = _typestore()
    lines = []
    try:
        with Reader(path) as reader:
            conns = [c for c in reader.connections if c.topic == TRACE_TOPIC]
            if not conns:
                raise ConfigError(f"{path}: a rosbag2 without {TRACE_TOPIC}; record one with "
                                  "`interpomdp ros sim --bag DIR`")
            for conn, _, raw in reader.messages(connections=conns):
                lines.append(typestore.deserialize_cdr(raw, conn.msgtype).data)
    except ConfigError:
        raise
    except Exception as exc:  # rosbags' own errors: a damaged or foreign folder
        raise ConfigError(f"{path}: cannot read the rosbag2 ({exc})") from None
    return lines
