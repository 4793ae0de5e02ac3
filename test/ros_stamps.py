"""
Stamps and quaternions of ROS messages, for tests that read the node's outputs.

Stamps are int64 nanoseconds in the core: ``builtin_interfaces/msg/Time`` <-> seconds here
through integer ns (sec, nanosec = divmod(ns, 1e9)).  Quaternions: the core is scalar-first,
``(w, x, y, z)``; ``geometry_msgs/msg/Quaternion`` is ``(x, y, z, w)``.
"""
from __future__ import annotations

from builtin_interfaces.msg import Time
from gyro_platform.ros.messages import nanoseconds_to_stamp
import numpy as np

NS_PER_S = 1_000_000_000


def stamp_to_seconds(stamp: Time) -> float:
    """Float seconds of a ``builtin_interfaces/msg/Time`` (one rounding from integer ns)."""
    return (int(stamp.sec) * NS_PER_S + int(stamp.nanosec)) / NS_PER_S


def seconds_to_stamp(t: float) -> Time:
    """``builtin_interfaces/msg/Time`` nearest to ``t`` seconds (rounded to the nanosecond)."""
    return nanoseconds_to_stamp(round(float(t) * NS_PER_S))


def msg_to_quaternion(msg) -> np.ndarray:
    """Core scalar-first quaternion ``(w, x, y, z)`` of a ``geometry_msgs/msg/Quaternion``."""
    return np.array([msg.w, msg.x, msg.y, msg.z], dtype=float)
