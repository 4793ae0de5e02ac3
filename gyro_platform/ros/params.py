"""
The node's ROS parameters: every core parameter plus the node's own rows, with descriptors.

One table, :data:`NODE_PARAMETERS` (same :class:`ParamSpec` as the core's table), feeds the
ParameterDescriptors, the validation of overrides and the parameter table in the README.

Overrides (``--params-file``, ``-p name:=value``) are validated with ``ParamSpec.check`` before
they reach rclpy, so

* an integer written for a float parameter (``max_step: 1``) is accepted and converted;
* a bad value raises :class:`~gyro_platform.ParameterError` whose text is one line naming the
  parameter and the allowed values (the node prints it and exits non-zero).

Every parameter is ``read_only`` (they fix the model, the gate or the recording at start-up)
except ``frame_id``, which may be changed at run time.
"""
from __future__ import annotations

import sys
from typing import Any

from gyro_platform.core.input_gate import GateLimits
from gyro_platform.core.parameters import CORE_PARAMETERS, ParameterError, ParamSpec
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterException

_P = ParamSpec
_GATE = GateLimits()  # the gate's defaults are the node's: live and replay agree
NODE_OWN_PARAMETERS: tuple[ParamSpec, ...] = (
    _P('frame_id', 'str', 'enu', '-',
       'header.frame_id of platform/orientation, platform/error and platform/tilt: the local '
       'east-north-up frame at the pivot (REP 103).'),
    _P('max_speed', 'float', _GATE.max_speed, 'm/s',
       'A base/velocity sample faster than this is rejected (counted as rejected_speed).',
       low=0.0, high=1e6, open_low=True, structural=True),
    _P('max_acceleration', 'float', _GATE.max_acceleration, 'm/s^2',
       'A base/acceleration sample larger than this is rejected (rejected_acceleration).',
       low=0.0, high=1e7, open_low=True, structural=True),
    _P('max_gap', 'float', _GATE.max_gap, 's',
       'A time step between accepted samples longer than this is a gap: counted and warned '
       'about (see the README for what the simulator does across it).',
       low=0.0, high=1e9, open_low=True, structural=True),
    _P('reset_threshold', 'float', _GATE.reset_threshold, 's',
       'A stamp that goes back by more than this (a looping bag) resets the simulation with a '
       'warning; smaller backward steps are rejected.', low=0.0, high=1e9, open_low=True,
       structural=True),
    _P('diagnostics_period', 'float', 1.0, 's',
       'Period of /diagnostics, on the steady (wall) clock so it also runs under use_sim_time.',
       low=0.01, high=3600.0, structural=True),
    _P('input_depth', 'int', 1000, '-',
       'History depth of the best-effort (sensor-data) input subscriptions: 1 s at 1 kHz, to '
       'absorb scheduler stalls (100 ms and more seen on 2-core VMs).', low=1, high=100000,
       structural=True),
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
NODE_PARAMETERS: tuple[ParamSpec, ...] = CORE_PARAMETERS + NODE_OWN_PARAMETERS
NODE_BY_NAME = {spec.name: spec for spec in NODE_PARAMETERS}
CORE_NAMES = tuple(spec.name for spec in CORE_PARAMETERS)
GATE_NAMES = ('max_speed', 'max_acceleration', 'max_gap', 'reset_threshold')
# Parameters rclpy declares by itself; not "unknown" when they appear in a params file.
BUILTIN_NAMES = ('use_sim_time', 'start_type_description_service')

_ROS_TYPE = {
    'float': ParameterType.PARAMETER_DOUBLE,
    'int': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'str': ParameterType.PARAMETER_STRING,
    'vector3': ParameterType.PARAMETER_DOUBLE_ARRAY,
}
_BIG = sys.float_info.max


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Build the ParameterDescriptor of one spec: type, description with unit, range, read_only."""
    desc = ParameterDescriptor(
        name=spec.name,
        type=_ROS_TYPE[spec.kind],
        description=f'{spec.description} Unit: {spec.unit}.',
        additional_constraints=f'allowed: {spec.allowed()}',
        read_only=spec.structural,
    )
    if spec.kind == 'float':
        desc.floating_point_range = [FloatingPointRange(
            from_value=-_BIG if spec.low is None else float(spec.low),
            to_value=_BIG if spec.high is None else float(spec.high), step=0.0)]
    elif spec.kind == 'int':
        desc.integer_range = [IntegerRange(
            from_value=-2**63 if spec.low is None else int(spec.low),
            to_value=2**63 - 1 if spec.high is None else int(spec.high), step=1)]
    return desc


def _override_value(node, name: str) -> tuple[bool, Any]:
    """
    Return the value given for ``name`` by --params-file / -p, if any.

    rclpy keeps them per node.
    """
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    if name not in overrides:
        return False, None
    value = overrides[name].value
    if hasattr(value, 'tolist'):  # rclpy hands arrays over as array.array
        value = value.tolist()
    return True, value


def declare_node_parameters(node) -> dict[str, Any]:
    """Declare every row of :data:`NODE_PARAMETERS` on ``node``; return ``{name: value}``."""
    return declare_specs(node, NODE_PARAMETERS)


def declare_specs(node, specs) -> dict[str, Any]:
    """
    Declare each :class:`ParamSpec` of ``specs`` on ``node``; return ``{name: value}``.

    Overrides are checked with ``spec.check`` first (ints accepted for floats).

    Raises
    ------
    ParameterError
        For a value outside what the spec allows (one line: name and allowed values).

    """
    values = {}
    for spec in specs:
        given, raw = _override_value(node, spec.name)
        value = spec.check(raw if given else spec.default)
        if spec.kind == 'vector3':
            value = [float(v) for v in value]
        try:
            node.declare_parameter(spec.name, value, descriptor(spec), ignore_override=True)
        except ParameterException as err:  # should not happen after check(); keep one line
            raise ParameterError(spec.name, f'{err}; allowed: {spec.allowed()}') from None
        values[spec.name] = value
    return values


def unknown_overrides(node, specs=NODE_PARAMETERS) -> list[str]:
    """Names given in a params file or with -p that the node does not know (likely typos)."""
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    known = {spec.name for spec in specs}
    return sorted(n for n in overrides if n not in known and n not in BUILTIN_NAMES)


def core_params(values: dict[str, Any]) -> dict[str, Any]:
    """Return the dict for ``Simulator(params)``: the core rows of ``values``."""
    return {name: values[name] for name in CORE_NAMES}


def gate_limit_values(values: dict[str, Any]) -> dict[str, float]:
    """``{max_speed, max_acceleration, max_gap, reset_threshold}`` of ``values``."""
    return {name: float(values[name]) for name in GATE_NAMES}


def gate_limits(values: dict[str, Any]) -> GateLimits:
    """``GateLimits`` for the core's ``InputGate`` from the node's parameter values."""
    return GateLimits(**gate_limit_values(values))


def check_frame_id(value: Any) -> str | None:
    """Reason why ``value`` is not a usable frame_id, or None when it is."""
    if not isinstance(value, str) or not value or value != value.strip():
        return "parameter 'frame_id': allowed: a non-empty string without surrounding blanks"
    return None
