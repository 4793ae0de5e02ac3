"""
Every parameter the node takes, and ROS parameter files read without ROS.

One table, :data:`NODE_PARAMETERS` = the simulator's (``CORE_PARAMETERS``) + the input gate's
(``GATE_PARAMETERS``) + the node's own rows, feeds the node's ParameterDescriptors
(``gyro_platform.ros.params``), the replay, the other commands and the README's tables.

:func:`load_params_file` reads a ``config/*.yaml`` file as the node would: the blocks that
apply to a node named ``gyro_platform_node`` (``/**`` first, then its own), unknown names
reported and ignored, every value validated.
"""
from __future__ import annotations

import os
import stat
import sys
from typing import Any

from gyro_platform.core.parameters import (CORE_PARAMETERS, GATE_PARAMETERS, ParameterError,
                                           ParamSpec)
from gyro_platform.wire.topics import VELOCITY_INPUTS
import yaml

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


def _ros_parameters(doc: Any, path: str, node_name: str) -> dict:
    """Merge the ``ros__parameters`` blocks that apply to the node: ``/**`` first, then it."""
    if doc is None:
        raise ParameterError('params', f'{path}: the file is empty (expected '
                                       f'{node_name}: {{ros__parameters: {{...}}}})')
    if not isinstance(doc, dict):
        raise ParameterError('params', f'{path}: not a ROS parameters file (top level is not a '
                                       'mapping)')
    blocks = []

    def walk(node: dict, names: tuple) -> None:
        for key, value in node.items():
            if key == 'ros__parameters':
                if not isinstance(value, dict):
                    raise ParameterError('params', f"{path}: 'ros__parameters' under "
                                         f"{'/'.join(names) or 'the top'} is not a mapping")
                blocks.append((names, value))
            elif isinstance(value, dict):
                walk(value, names + (str(key),))
    walk(doc, ())
    if not blocks:
        raise ParameterError('params', f'{path}: no ros__parameters block')
    wildcard = [b for n, b in blocks if n and n[-1] in ('/**', '**')]
    ours = [b for n, b in blocks if n and n[-1].strip('/') == node_name]
    others = [b for n, b in blocks if b not in wildcard and b not in ours]
    merged: dict = {}
    for block in wildcard + (ours or (others if len(others) == 1 else [])):
        merged.update(block)
    return merged


# The limits of a params file (and of any YAML text the package reads): a ROS params file of
# this package is a few kB; these bound the time and memory a hostile or mistaken file costs.
MAX_FILE_BYTES = 1 << 20        # 1 MiB
MAX_DEPTH = 32                  # nesting of mappings and sequences
MAX_NODES = 20_000              # scalars, mappings and sequences together
INT_LIMIT = 2 ** 63             # |integer| below this (the int64 of a ROS integer parameter)


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases and bounds nesting, node count and integer size."""

    source = '<text>'

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0

    def _refuse(self, what: str):
        mark = self.peek_event().start_mark if self.check_event() else None
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise ParameterError('params', f'{self.source}{where}: {what}')

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            # an alias can expand exponentially ("billion laughs") or loop: refused outright
            self._refuse(f'YAML alias *{self.peek_event().anchor} refused (aliases and anchors '
                         'are not allowed in a parameters file)')
        self._nodes += 1
        if self._nodes > MAX_NODES:
            self._refuse(f'more than {MAX_NODES} YAML nodes (limit {MAX_NODES})')
        if self.check_event(yaml.SequenceStartEvent, yaml.MappingStartEvent):
            self._depth += 1
            if self._depth > MAX_DEPTH:
                self._refuse(f'nested deeper than {MAX_DEPTH} levels (limit {MAX_DEPTH})')
            try:
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)

    def construct_yaml_int(self, node):
        """Return an int, refusing one beyond int64 (float() of it would overflow)."""
        value = super().construct_yaml_int(node)
        if abs(value) >= INT_LIMIT:
            key = getattr(self, '_key_of', {}).get(id(node), '')
            raise ParameterError(key or 'params', f'{self.source} (line '
                                 f'{node.start_mark.line + 1}): integer of {len(str(abs(value)))} '
                                 f'digits out of range (limit |value| < 2^63)')
        return value

    def construct_mapping(self, node, deep=False):
        """Note which key each value belongs to, so that an error can name it."""
        self._key_of = getattr(self, '_key_of', {})
        for key_node, value_node in node.value:
            if isinstance(key_node, yaml.ScalarNode):
                self._key_of[id(value_node)] = str(key_node.value)[:80]
                if isinstance(value_node, yaml.SequenceNode):
                    for item in value_node.value:
                        self._key_of[id(item)] = str(key_node.value)[:80]
        return super().construct_mapping(node, deep=deep)


_BoundedLoader.add_constructor('tag:yaml.org,2002:int', _BoundedLoader.construct_yaml_int)


def load_yaml_text(text: str, source: str = '<text>'):
    """
    Parse YAML ``text`` with the limits of a params file; ParameterError (one line) if not.

    No aliases (an alias loop or an alias bomb), at most :data:`MAX_DEPTH` levels and
    :data:`MAX_NODES` nodes, integers below 2^63; ``source`` names the text in the errors.
    """
    if len(text) > MAX_FILE_BYTES:
        raise ParameterError('params', f'{source}: {len(text)} characters, more than the limit '
                                       f'of {MAX_FILE_BYTES} bytes (1 MiB)')
    loader = _BoundedLoader(text)
    loader.source = source
    try:
        return loader.get_single_data()
    except yaml.YAMLError as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ParameterError('params', f'{source}: invalid YAML ({first})') from None
    except RecursionError:       # not reached within MAX_DEPTH; a last guard, still one line
        raise ParameterError('params', f'{source}: nested too deeply') from None
    finally:
        loader.dispose()


def read_text_file(path: str, limit: int = MAX_FILE_BYTES, what: str = 'file') -> str:
    """
    Return the UTF-8 text of a regular file of at most ``limit`` bytes, else ParameterError.

    Reads at most ``limit + 1`` bytes whatever the file claims, so a growing file, a device
    or a huge file cost bounded time and memory.
    """
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise ParameterError('params', f'{path}: not a regular file: expected a {what}')
        if st.st_size > limit:
            raise ParameterError('params', f'{path}: {st.st_size} bytes, more than the limit '
                                           f'of {limit} bytes for a {what}')
        with open(path, 'rb') as f:
            data = f.read(limit + 1)
    except OSError as err:
        raise ParameterError('params', f'cannot read {path}: {err.strerror or err}') from None
    if len(data) > limit:
        raise ParameterError('params', f'{path}: more than the limit of {limit} bytes for a '
                                       f'{what}')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError:
        raise ParameterError('params', f'{path}: not a text file (not UTF-8): expected a '
                                       f'{what}') from None


def _read_params_document(path: str):
    """Read the YAML document of a params file; ParameterError (one line) for any problem."""
    text = read_text_file(path, what='ROS parameters YAML file')
    return load_yaml_text(text, str(path))


def check_params_file(path: str, node_name: str = NODE_NAME) -> None:
    """
    Refuse a ``--params-file`` the node would otherwise start with silently.

    rclpy applies a params file quietly even when it is empty or holds nothing for the node;
    the node calls this first.  Raises ParameterError (one line) for an unreadable, binary,
    malformed or empty file, or one without a ``ros__parameters`` block for ``node_name``
    (or ``/**``).
    """
    doc = _read_params_document(path)
    _ros_parameters(doc, str(path), node_name)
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
    doc = _read_params_document(path)
    given = _ros_parameters(doc, str(path), node_name)
    known = {spec.name for spec in specs}
    unknown = sorted(str(k) for k in given if k not in known and k not in BUILTIN_NAMES)
    if unknown:
        print(f'gyro-platform: warning: {path}: unknown parameters ignored: '
              f"{', '.join(unknown)}", file=sys.stderr)
    return node_values(given, specs)
