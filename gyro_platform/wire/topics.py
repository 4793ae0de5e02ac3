"""
The node's input topics and their types, shared by the node and the replay.

Names are relative in the node (remappable, under its namespace) and absolute in bags.  The
outputs of a state are :data:`gyro_platform.wire.outputs.OUTPUTS`.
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

DIAGNOSTICS_TOPIC = '/diagnostics'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'


def absolute(topic: str) -> str:
    """Return the topic as it appears in the bag of a node without namespace: ``/`` + name."""
    return topic if topic.startswith('/') else '/' + topic
