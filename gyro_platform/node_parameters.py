"""
Every parameter the node takes: one table, and a params file read against it.

One table, :data:`NODE_PARAMETERS` = the simulator's (``CORE_PARAMETERS``) + the input gate's
(``GATE_PARAMETERS``) + the node's own rows, feeds the node's ParameterDescriptors
(``gyro_platform.ros.params``), the replay, the other commands and the docs' tables
(``gyro_platform.parameter_docs``).

:func:`load_params_file` reads a ``config/*.yaml`` file as the node would: the blocks that
apply to a node named ``gyro_platform_node`` (``/**`` first, then its own), unknown names
reported and ignored, every value validated; the file itself is read within the bounds of
:mod:`gyro_platform.params_file`.
"""
from __future__ import annotations

import sys
from typing import Any

from gyro_platform.core.parameters import (CORE_PARAMETERS, GATE_PARAMETERS, ParameterError,
                                           ParamSpec)
from gyro_platform.params_file import read_params_document, ros_parameters
from gyro_platform.wire.topics import VELOCITY_INPUTS

NODE_NAME = 'gyro_platform_node'
_P = ParamSpec
NODE_OWN_PARAMETERS: tuple[ParamSpec, ...] = (
    _P('frame_id', 'frame', 'enu', '-',
       'The local east-north-up frame at the pivot (REP 103): header.frame_id of '
       'platform/orientation and platform/tilt_enu, the parent frame of the TF, and (unless '
       'input_frame_id says otherwise) the frame the velocity and acceleration inputs must '
       'name, or leave empty.'),
    _P('input_frame_id', 'str', '', '-',
       'The header.frame_id a TwistStamped, TwistWithCovarianceStamped or AccelStamped input '
       'must name (or leave empty) for its numbers to be taken as ENU; others are rejected '
       "(rejected_frame). '' = frame_id; a GNSS driver's antenna frame (e.g. gps) whose "
       "twist is ENU; '*' = any frame (no check).", structural=True),
    _P('platform_frame_id', 'frame', 'platform', '-',
       'header.frame_id of platform/imu: the platform (instrument) axes; the child frame of '
       'the TF and of platform/error.'),
    _P('ideal_frame_id', 'frame', 'platform_ideal', '-',
       'header.frame_id of platform/tilt and platform/error: the axes of the ideal '
       '(unperturbed) platform, ENU turned about the vertical by the ideal azimuth (for the '
       'azimuth-free platform it turns away from ENU at the Earth rate times sin(latitude)).'),
    _P('imu_orientation_covariance', 'variance', 1e-18, 'rad^2',
       'Diagonal of platform/imu orientation_covariance. The values are the simulated truth; '
       'the default is the numerical precision (REP 145 reads all zeros as unknown).',
       structural=True),
    _P('imu_angular_velocity_covariance', 'variance', 1e-18, '(rad/s)^2',
       'Diagonal of platform/imu angular_velocity_covariance (as above).', structural=True),
    _P('imu_linear_acceleration_covariance', 'variance', 1e-12, '(m/s^2)^2',
       'Diagonal of platform/imu linear_acceleration_covariance (as above).', structural=True),
    _P('record_tf', 'bool', True, '-',
       'When recording, also write /tf (tf2_msgs/msg/TFMessage, frame_id -> platform_frame_id, '
       'one per sample) for TF viewers; the node itself cannot publish /tf (no tf2_msgs type '
       'support here).', structural=True),
    _P('velocity_input', 'str', 'twist', '-',
       "Message type of base/velocity: 'twist' (geometry_msgs/TwistStamped, ENU), "
       "'twist_with_covariance' (geometry_msgs/TwistWithCovarianceStamped, ENU: GNSS drivers) "
       "or 'odometry' (nav_msgs/Odometry: the twist in child_frame_id axes, rotated into the "
       'world frame by the pose orientation; see odometry_heading). The replay reads the type '
       'from the bag instead.', choices=tuple(VELOCITY_INPUTS), structural=True),
    _P('odometry_heading', 'float', 0.0, 'deg',
       "With velocity_input 'odometry': the angle from east to the odom frame's x axis, "
       'counter-clockwise. REP 105 only says odom is world-fixed, not how it is turned: 0 '
       '(the default) assumes its x axis points east; the node says so at start.', low=-360.0,
       high=360.0, structural=True),
    _P('odom_frame_id', 'frame', 'odom', '-',
       "With velocity_input 'odometry': the header.frame_id an Odometry must name (or leave "
       'empty); others are rejected (rejected_frame).', structural=True),
    _P('status_period', 'float', 10.0, 's',
       'Period of the status line on the console (input rate, accepted, rejected, tilt), on '
       'the steady clock; 0: none.', low=0.0, high=86400.0, structural=True),
    _P('diagnostics_period', 'float', 1.0, 's',
       'Period of /diagnostics, on the steady (wall) clock so it also runs under use_sim_time.',
       low=0.01, high=3600.0, structural=True),
    _P('input_depth', 'int', 1000, '-',
       'History depth of the best-effort (sensor-data) input subscriptions: 1 s at 1 kHz, to '
       'absorb scheduler stalls (100 ms and more seen on 2-core VMs).', low=1, high=100000,
       structural=True),
    _P('input_reliability', 'str', 'best_effort', '-',
       "Reliability of the input subscriptions: 'best_effort' (sensor-data QoS: matches every "
       "publisher, drops what a busy machine cannot take) or 'reliable' (no loss from a "
       'reliable publisher: it resends; a best-effort publisher does not match).',
       choices=('best_effort', 'reliable'), structural=True),
    _P('record', 'bool', False, '-',
       'Record inputs and outputs into an MCAP rosbag2 bag (gyro_platform.bag.writer).',
       structural=True),
    _P('bag_path', 'str', '', '-',
       "Bag directory to create (must not exist). '' = bags/gyro_platform_<YYYYmmdd-HHMMSS> "
       'under the working directory.', structural=True),
    _P('use_events_executor', 'bool', False, '-',
       "Spin with rclpy's experimental EventsExecutor (about half to two thirds of the default "
       "executor's CPU); the command-line flag --events-executor does the same.",
       structural=True),
)
NODE_PARAMETERS: tuple[ParamSpec, ...] = CORE_PARAMETERS + GATE_PARAMETERS + NODE_OWN_PARAMETERS
NODE_BY_NAME = {spec.name: spec for spec in NODE_PARAMETERS}
CORE_NAMES = tuple(spec.name for spec in CORE_PARAMETERS)
GATE_NAMES = tuple(spec.name for spec in GATE_PARAMETERS)
# Parameters rclpy declares by itself; not "unknown" when they appear in a params file.
BUILTIN_NAMES = ('use_sim_time', 'start_type_description_service')


def input_frame_names(values: dict[str, Any]) -> tuple[str, str]:
    """Return the frames the inputs may name: (ENU inputs', Odometry's); '*' = any."""
    return values['input_frame_id'] or values['frame_id'], values['odom_frame_id']


def imu_covariances(values: dict[str, Any]) -> tuple[float, float, float]:
    """Return the platform/imu covariance diagonals (orientation, rate, acceleration)."""
    return (values['imu_orientation_covariance'], values['imu_angular_velocity_covariance'],
            values['imu_linear_acceleration_covariance'])


def core_params(values: dict[str, Any]) -> dict[str, Any]:
    """Pick the simulator's parameters (``Simulator(params)``) from the node's values."""
    return {name: values[name] for name in CORE_NAMES}


def gate_values(values: dict[str, Any]) -> dict[str, Any]:
    """Pick the input gate's limits from the node's values."""
    return {name: values[name] for name in GATE_NAMES}


def node_values(params: dict | None, specs=NODE_PARAMETERS) -> dict:
    """Every parameter value of ``specs``: ``params`` (validated) over the defaults."""
    params = params or {}
    return {spec.name: spec.check(params[spec.name] if spec.name in params else spec.default)
            for spec in specs}


def check_params_file(path: str, node_name: str = NODE_NAME) -> None:
    """
    Refuse a ``--params-file`` the node would otherwise start with silently.

    rclpy applies a params file quietly even when it is empty or holds nothing for the node;
    the node calls this first.  Raises ParameterError (one line) for an unreadable, binary,
    malformed or empty file, or one without a ``ros__parameters`` block for ``node_name``
    (or ``/**``).
    """
    doc = read_params_document(path)
    ros_parameters(doc, str(path), node_name)
    names = []

    def walk(node: dict, path_names: tuple) -> None:
        for key, value in node.items():
            if key == 'ros__parameters':
                names.append(path_names[-1] if path_names else '')
            elif isinstance(value, dict):
                walk(value, path_names + (str(key),))
    walk(doc, ())
    if not any(n.strip('/') in (node_name, '**') for n in names):
        raise ParameterError('params', f"{path}: no block for node '{node_name}' (blocks for: "
                             f"{', '.join(map(repr, names))}); name it {node_name}: or /**:")


def load_params_file(path: str, specs=NODE_PARAMETERS, node_name: str = NODE_NAME) -> dict:
    """
    Parameter values from a ROS params file (``config/*.yaml`` format), validated.

    Returns every row of ``specs`` (defaults filled in).  Unknown names are reported on
    stderr and ignored, as the node does.

    Raises
    ------
    ParameterError
        For an unreadable, empty, binary or malformed file, or an invalid value (one line
        naming the parameter).

    """
    doc = read_params_document(path)
    given = ros_parameters(doc, str(path), node_name)
    known = {spec.name for spec in specs}
    unknown = sorted(str(k) for k in given if k not in known and k not in BUILTIN_NAMES)
    if unknown:
        print(f'gyro-platform: warning: {path}: unknown parameters ignored: '
              f"{', '.join(unknown)}", file=sys.stderr)
    return node_values(given, specs)
