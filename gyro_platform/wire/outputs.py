"""
The one table of outputs: per state of the simulator, the messages the node and the replay write.

Each :class:`Output` says its topic (relative in the node, remappable under its namespace;
:attr:`Output.bag_topic` in a bag of a node without namespace), message type, the message
of :func:`gyro_platform.wire.cdr.put_platform` that encodes it, the frame its header names
(a ``FRAME_*`` of :func:`gyro_platform.wire.cdr.platform_frames`) and whether it is
published or goes into bags only.  The node's publishers and recording, the replay's output
channels and the Foxglove layout's topics come from :data:`OUTPUTS`; all share
:data:`OUTPUT_QOS`.
"""
from __future__ import annotations

from dataclasses import dataclass

from gyro_platform.wire.cdr import (ERROR, FRAME_ENU, FRAME_IDEAL, FRAME_PLATFORM, IMU,
                                    ORIENTATION, TF, TILT, TILT_ENU)
from gyro_platform.wire.topics import absolute

# TF goes into bags only: tf2_msgs has no type support on these registries, so its .msg text
# (ros2/geometry2 tf2_msgs/msg/TFMessage.msg) is here; geometry_msgs provides the rest.
TF_TOPIC = '/tf'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
TF_MSG_TEXT = 'geometry_msgs/TransformStamped[] transforms\n'
# Outputs: reliable, volatile, depth 10 (a best-effort subscriber matches them too).
OUTPUT_QOS = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
              'durability': 'volatile'}


@dataclass(frozen=True)
class Output:
    """One output message of a state: topic, type, encoder message, header frame."""

    topic: str
    msg_type: str
    message: int                    # put_platform's ``which``
    frame: int                      # FRAME_ENU, FRAME_PLATFORM or FRAME_IDEAL
    published: bool = True          # False: into bags only
    definition: str | None = None   # the .msg text of a type not installed here

    @property
    def bag_topic(self) -> str:
        """Return the topic in a bag of a node without namespace (or of a replay)."""
        return absolute(self.topic)


# in the order of put_platform's messages (the replay indexes its channels by message)
OUTPUTS = (
    Output('platform/orientation', 'geometry_msgs/msg/QuaternionStamped', ORIENTATION,
           FRAME_ENU),
    Output('platform/error', 'geometry_msgs/msg/QuaternionStamped', ERROR, FRAME_IDEAL),
    Output('platform/tilt', 'geometry_msgs/msg/Vector3Stamped', TILT, FRAME_IDEAL),
    Output('platform/imu', 'sensor_msgs/msg/Imu', IMU, FRAME_PLATFORM),
    Output('platform/tilt_enu', 'geometry_msgs/msg/Vector3Stamped', TILT_ENU, FRAME_ENU),
    Output(TF_TOPIC, TF_TYPE, TF, FRAME_ENU, published=False, definition=TF_MSG_TEXT),
)
PUBLISHED = tuple(o for o in OUTPUTS if o.published)
PLATFORM_TYPES = tuple(o.msg_type for o in PUBLISHED)


__all__ = ['OUTPUT_QOS', 'OUTPUTS', 'Output', 'PLATFORM_TYPES', 'PUBLISHED', 'TF_MSG_TEXT',
           'TF_TOPIC', 'TF_TYPE']
