"""ROS 2 bridge: a :class:`~interpomdp.robot.Robot` over ROS 2 topics (:mod:`interpomdp.ros.robot`) and
the simulator served as a ROS 2 robot (:mod:`interpomdp.ros.sim_node`), on standard message types only.

The topic, frame and parameter contract lives in :mod:`interpomdp.ros.contract` and ``docs/ros.md``.
Everything here needs the ``ros`` extra (``pip install 'interpomdp[ros]'``): :func:`require` says so in
one line where it is missing.
"""

from __future__ import annotations

from interpomdp.errors import ConfigError

INSTALL_HINT = "the ROS 2 bridge needs the ros extra: pip install 'interpomdp[ros]'"


def require() -> None:
    """Fail in one line, naming what to install, where rclpy or the message packages are missing."""
    try:
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import rclpy  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"{INSTALL_HINT} ({exc})") from None
