"""
Core state <-> ROS messages: THE one place where quaternions change component order.

The core is scalar-first, ``(w, x, y, z)``; ``geometry_msgs/msg/Quaternion`` is ``(x, y, z, w)``.
Every conversion between the two goes through :func:`quaternion_to_msg` /
:func:`msg_to_quaternion` in this module (the live node and the offline bag replay both import
it, so both produce identical messages).

Stamps: ``builtin_interfaces/msg/Time`` <-> float seconds.  The integer nanoseconds are converted
to float in one rounding, so ``stamp_to_seconds`` gives the float nearest to the stamp.
"""
from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion, QuaternionStamped, Vector3Stamped
import numpy as np

NS_PER_S = 1_000_000_000
# sensor_msgs/NavSatStatus.STATUS_NO_FIX.  Only such fixes are ignored: STATUS_UNKNOWN (-2, the
# message default, 'not yet set') is what sources that do not fill the status send.
STATUS_NO_FIX = -1


def fix_is_usable(status: int) -> bool:
    """Whether a NavSatFix with this ``status.status`` positions the base (node and replay)."""
    return status != STATUS_NO_FIX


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
    """
    ``builtin_interfaces/msg/Time`` nearest to ``t`` seconds (rounded to the nanosecond).

    ``seconds_to_stamp(stamp_to_seconds(s)) == s`` holds for stamps below about 9e6 s (where a
    float still resolves 1 ns); for epoch-sized stamps keep the original stamp instead.
    """
    return nanoseconds_to_stamp(round(float(t) * NS_PER_S))


def quaternion_to_msg(q_wxyz) -> Quaternion:
    """``geometry_msgs/msg/Quaternion`` (x, y, z, w) of a core scalar-first quaternion."""
    w, x, y, z = (float(c) for c in q_wxyz)
    return Quaternion(x=x, y=y, z=z, w=w)


def msg_to_quaternion(msg: Quaternion) -> np.ndarray:
    """Core scalar-first quaternion ``(w, x, y, z)`` of a ``geometry_msgs/msg/Quaternion``."""
    return np.array([msg.w, msg.x, msg.y, msg.z], dtype=float)


def state_to_messages(state, frame_id: str, stamp: Time | None = None):
    """
    Return the three output messages of one :class:`~gyro_platform.PlatformState`.

    Parameters
    ----------
    state : PlatformState
        ``t`` (s), ``orientation`` and ``error`` (w, x, y, z), ``error_angles`` (3,) rad.
    frame_id : str
        ``header.frame_id`` of all three messages (the local ENU frame, default ``enu``).
    stamp : builtin_interfaces/msg/Time, optional
        The input sample's own stamp.  Default: ``seconds_to_stamp(state.t)``.  The node passes
        the received stamp so that outputs carry it bit for bit even at epoch-sized times.

    Returns
    -------
    orientation : geometry_msgs/msg/QuaternionStamped
        Platform frame relative to local ENU (rotates platform components into ENU).
    error : geometry_msgs/msg/QuaternionStamped
        Error quaternion, actual platform frame relative to the ideal one.
    tilt : geometry_msgs/msg/Vector3Stamped
        ``state.error_angles`` in rad: x, y = tilt about the ideal x0, y0 axes; z = azimuth
        error (swing-twist decomposition of ``error``).

    """
    if stamp is None:
        stamp = seconds_to_stamp(state.t)
    orientation = QuaternionStamped()
    orientation.header.stamp = stamp
    orientation.header.frame_id = frame_id
    orientation.quaternion = quaternion_to_msg(state.orientation)
    error = QuaternionStamped()
    error.header.stamp = stamp
    error.header.frame_id = frame_id
    error.quaternion = quaternion_to_msg(state.error)
    tilt = Vector3Stamped()
    tilt.header.stamp = stamp
    tilt.header.frame_id = frame_id
    ex, ey, ez = (float(c) for c in state.error_angles)
    tilt.vector.x, tilt.vector.y, tilt.vector.z = ex, ey, ez
    return orientation, error, tilt


def vector3_to_array(v) -> np.ndarray:
    """``(3,)`` float array of a ``geometry_msgs/msg/Vector3``."""
    return np.array([v.x, v.y, v.z], dtype=float)
