"""
Stamps and quaternions between ROS messages and the core.

Stamps are int64 nanoseconds in the core: ``builtin_interfaces/msg/Time`` <-> ns here, bit for
bit (sec, nanosec = divmod(ns, 1e9), so nanosec is in [0, 1e9) for negative stamps too).

Quaternions: the core is scalar-first, ``(w, x, y, z)``; ``geometry_msgs/msg/Quaternion`` is
``(x, y, z, w)``.  The outputs are written in that order by ``gyro_platform.wire.cdr``
(``put_platform``, the one place the order changes on the way out); :func:`msg_to_quaternion`
is the way back in, for readers of the outputs.
"""
from __future__ import annotations

from builtin_interfaces.msg import Time
import numpy as np

NS_PER_S = 1_000_000_000


def stamp_to_nanoseconds(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/msg/Time``."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def stamp_to_seconds(stamp: Time) -> float:
    """Float seconds of a ``builtin_interfaces/msg/Time`` (one rounding from integer ns)."""
    return stamp_to_nanoseconds(stamp) / NS_PER_S


def nanoseconds_to_stamp(ns: int) -> Time:
    """``builtin_interfaces/msg/Time`` of integer nanoseconds (floor division: nanosec >= 0)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def seconds_to_stamp(t: float) -> Time:
    """``builtin_interfaces/msg/Time`` nearest to ``t`` seconds (rounded to the nanosecond)."""
    return nanoseconds_to_stamp(round(float(t) * NS_PER_S))


def msg_to_quaternion(msg) -> np.ndarray:
    """Core scalar-first quaternion ``(w, x, y, z)`` of a ``geometry_msgs/msg/Quaternion``."""
    return np.array([msg.w, msg.x, msg.y, msg.z], dtype=float)
