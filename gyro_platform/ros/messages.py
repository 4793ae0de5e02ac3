"""
Stamps of ROS messages from the core's: ``builtin_interfaces/msg/Time`` of int64 nanoseconds.

Bit for bit: sec, nanosec = divmod(ns, 1e9), so nanosec is in [0, 1e9) for negative stamps
too.  The outputs' stamps are written by :mod:`gyro_platform.wire.cdr` (``put_header``, the
same floor division); this is for messages built with rclpy (the base-motion publisher).
"""
from __future__ import annotations

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def nanoseconds_to_stamp(ns: int) -> Time:
    """``builtin_interfaces/msg/Time`` of integer nanoseconds (floor division: nanosec >= 0)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)
