"""
QoS profiles in rosbag2's metadata form (``offered_qos_profiles``, version 9).

Version 9 writes policies as strings (``keep_last``, ``reliable``...) and durations as
``{sec, nsec}``; "unspecified" durations (0 ns, the rclpy default) are written as infinite,
which is what the middleware applies and what rosbag2's own test bags contain.
"""
from __future__ import annotations

from typing import Any

import yaml

INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}
_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
         'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def _duration(nanoseconds: int) -> dict:
    if nanoseconds <= 0 or nanoseconds >= 9223372036854775807:
        return dict(INFINITE_DURATION)
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def qos_profile_dict(qos: Any) -> dict:
    """
    One QoS profile as the rosbag2 v9 mapping.

    Parameters
    ----------
    qos
        An ``rclpy.qos.QoSProfile``, or a dict already in this form (missing keys get the
        defaults of ``QoSProfile(depth=10)``).

    """
    if isinstance(qos, dict):
        out = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
               'durability': 'volatile', 'deadline': dict(INFINITE_DURATION),
               'lifespan': dict(INFINITE_DURATION), 'liveliness': 'automatic',
               'liveliness_lease_duration': dict(INFINITE_DURATION),
               'avoid_ros_namespace_conventions': False}
        unknown = set(qos) - set(_KEYS)
        if unknown:
            raise ValueError(f'unknown QoS keys: {sorted(unknown)}; known: {list(_KEYS)}')
        out.update(qos)
        return out
    liveliness = qos.liveliness.short_key
    return {
        'history': qos.history.short_key,
        'depth': int(qos.depth),
        'reliability': qos.reliability.short_key,
        'durability': qos.durability.short_key,
        'deadline': _duration(qos.deadline.nanoseconds),
        'lifespan': _duration(qos.lifespan.nanoseconds),
        # system_default liveliness is AUTOMATIC in every DDS vendor
        'liveliness': 'automatic' if liveliness == 'system_default' else liveliness,
        'liveliness_lease_duration': _duration(qos.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def qos_yaml(profiles: list[dict]) -> str:
    """Return the channel-metadata string: a YAML list of v9 profile mappings."""
    return yaml.safe_dump(profiles, default_flow_style=None, sort_keys=False)
