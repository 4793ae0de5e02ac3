"""
The node's interface: its topics, their types and QoS, shared by the node and the replay.

Names are relative in the node (remappable, under its namespace) and absolute in bags.  The
order of :data:`PLATFORM_TOPICS` is the order of :mod:`gyro_platform.wire.cdr`'s ORIENTATION,
ERROR, TILT, IMU, TILT_ENU; its TF comes after them.
"""
from __future__ import annotations

VELOCITY_TOPIC = 'base/velocity'
ACCELERATION_TOPIC = 'base/acceleration'
FIX_TOPIC = 'base/fix'
VELOCITY_TYPE = 'geometry_msgs/msg/TwistStamped'
TWIST_WITH_COVARIANCE_TYPE = 'geometry_msgs/msg/TwistWithCovarianceStamped'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
# the node's parameter velocity_input -> the type of base/velocity (README "Velocity inputs")
VELOCITY_INPUTS = {'twist': VELOCITY_TYPE, 'twist_with_covariance': TWIST_WITH_COVARIANCE_TYPE,
                   'odometry': ODOMETRY_TYPE}
ACCELERATION_TYPE = 'geometry_msgs/msg/AccelStamped'
FIX_TYPE = 'sensor_msgs/msg/NavSatFix'

PLATFORM_TOPICS = ('platform/orientation', 'platform/error', 'platform/tilt', 'platform/imu',
                   'platform/tilt_enu')
PLATFORM_TYPES = ('geometry_msgs/msg/QuaternionStamped', 'geometry_msgs/msg/QuaternionStamped',
                  'geometry_msgs/msg/Vector3Stamped', 'sensor_msgs/msg/Imu',
                  'geometry_msgs/msg/Vector3Stamped')
# TF goes into bags only: tf2_msgs has no type support on these registries, so its .msg text
# (ros2/geometry2 tf2_msgs/msg/TFMessage.msg) is here; geometry_msgs provides the rest.
TF_TOPIC = '/tf'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
TF_MSG_TEXT = 'geometry_msgs/TransformStamped[] transforms\n'
DIAGNOSTICS_TOPIC = '/diagnostics'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'

# Outputs: reliable, volatile, depth 10 (a best-effort subscriber matches them too).
OUTPUT_QOS = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
              'durability': 'volatile'}


def absolute(topic: str) -> str:
    """Return the topic as it appears in the bag of a node without namespace: ``/`` + name."""
    return topic if topic.startswith('/') else '/' + topic
