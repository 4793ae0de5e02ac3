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

from gyro_platform.core.parameters import ParameterError, ParamSpec
from gyro_platform.node_parameters import BUILTIN_NAMES, NODE_PARAMETERS
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterException

_ROS_TYPE = {
    'float': ParameterType.PARAMETER_DOUBLE,
    'int': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'str': ParameterType.PARAMETER_STRING,
    'frame': ParameterType.PARAMETER_STRING,
    'vector3': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'variance': ParameterType.PARAMETER_DOUBLE,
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


def declare_node_parameters(node) -> dict[str, Any]:
    """Declare every row of :data:`NODE_PARAMETERS` on ``node``; return ``{name: value}``."""
    return declare_specs(node, NODE_PARAMETERS)


def declare_specs(node, specs) -> dict[str, Any]:
    """
    Declare each :class:`ParamSpec` of ``specs`` on ``node``; return ``{name: value}``.

    The node must be created with ``automatically_declare_parameters_from_overrides=True``:
    rclpy then declares every ``--params-file`` / ``-p`` value with its own type, which is
    read here (public API), checked with ``spec.check`` (ints accepted for floats, one-line
    errors), undeclared and declared again with the spec's descriptor and the checked value.

    Raises
    ------
    ParameterError
        For a value outside what the spec allows (one line: name and allowed values).

    """
    values = {}
    for spec in specs:
        given = node.has_parameter(spec.name)
        raw = node.get_parameter(spec.name).value if given else spec.default
        if hasattr(raw, 'tolist'):  # rclpy hands arrays over as array.array
            raw = raw.tolist()
        value = spec.check(raw)
        if spec.kind == 'vector3':
            value = [float(v) for v in value]
        if given:
            node.undeclare_parameter(spec.name)
        try:
            node.declare_parameter(spec.name, value, descriptor(spec), ignore_override=True)
        except ParameterException as err:  # should not happen after check(); keep one line
            raise ParameterError(spec.name, f'{err}; allowed: {spec.allowed()}') from None
        values[spec.name] = value
    return values


def unknown_overrides(node, specs=NODE_PARAMETERS) -> list[str]:
    """Names given in a params file or with -p that the node does not know (likely typos)."""
    known = {spec.name for spec in specs}
    return sorted(n for n in node.get_parameters_by_prefix('') if n not in known
                  and n not in BUILTIN_NAMES and not n.startswith('qos_overrides.'))
