"""The node's parameter table, descriptors and config/*.yaml params files (in-process rclpy)."""
import glob
import math
import os

from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from gyro_platform import ParameterError, simulate
from gyro_platform.core.gate import gate_limits
from gyro_platform.core.parameters import CORE_PARAMETERS, GATE_PARAMETERS, SYSTEMS
from gyro_platform.core.scenarios import make_scenario, sample_scenario
from gyro_platform.node_parameters import (core_params, gate_values, NODE_BY_NAME, NODE_NAME,
                                           NODE_PARAMETERS)
from gyro_platform.ros.node import GyroPlatformNode
from gyro_platform.ros.params import descriptor
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
import rclpy
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = sorted(glob.glob(os.path.join(REPO, 'config', '*.yaml')))


@pytest.fixture(scope='module')
def context(ros_domain_id):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    yield ctx
    ctx.try_shutdown()


def make_node(context, *ros_args):
    return GyroPlatformNode(context=context, cli_args=['--ros-args', *ros_args])


def test_every_core_parameter_has_a_descriptor_with_unit_range_and_read_only():
    names = [s.name for s in NODE_PARAMETERS]
    assert len(names) == len(set(names))
    for spec in CORE_PARAMETERS:
        assert spec.name in NODE_BY_NAME
        d = descriptor(spec)
        assert d.name == spec.name
        assert f'Unit: {spec.unit}.' in d.description
        assert d.read_only == spec.structural
        if spec.kind == 'float':
            assert d.type == ParameterType.PARAMETER_DOUBLE
            (r,) = d.floating_point_range
            assert r.from_value == spec.low and r.to_value == spec.high
        if spec.kind == 'vector3':
            assert d.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert descriptor(NODE_BY_NAME['system']).read_only
    assert descriptor(NODE_BY_NAME['reference_trihedron']).read_only
    assert not descriptor(NODE_BY_NAME['frame_id']).read_only


def test_node_defaults_are_the_gate_defaults():
    assert gate_limits(gate_values({s.name: s.default for s in NODE_PARAMETERS})) == \
        {s.name: s.default for s in GATE_PARAMETERS}


def test_one_params_file_per_system():
    assert sorted(os.path.basename(f)[:-5] for f in CONFIGS) == sorted(SYSTEMS)


@pytest.mark.parametrize('path', CONFIGS, ids=os.path.basename)
def test_params_file_is_valid_and_simulates(path):
    with open(path) as f:
        doc = yaml.safe_load(f)
    assert list(doc) == [NODE_NAME]
    given = doc[NODE_NAME]['ros__parameters']
    unknown = set(given) - set(NODE_BY_NAME)
    assert not unknown, f'unknown parameters {unknown}'
    values = {s.name: s.check(given.get(s.name, s.default)) for s in NODE_PARAMETERS}
    assert values['system'] == os.path.basename(path)[:-5]
    # A few seconds of a turn: the file describes a system the core accepts and integrates.
    s = sample_scenario(make_scenario('circle'), np.arange(0.0, 2.0, 0.05))
    result = simulate(core_params(values), s['t'], s['velocity'], s['acceleration'])
    assert np.all(np.isfinite(result.orientation))
    assert np.allclose(np.linalg.norm(result.orientation, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize('path', CONFIGS, ids=os.path.basename)
def test_node_loads_params_file(context, path):
    node = make_node(context, '--params-file', path)
    try:
        system = os.path.basename(path)[:-5]
        assert node.get_parameter('system').value == system
        assert node.values['system'] == system
        with open(path) as f:
            given = yaml.safe_load(f)[NODE_NAME]['ros__parameters']
        for name, value in given.items():
            got = node.get_parameter(name).value
            if isinstance(value, list):
                assert list(got) == [float(v) for v in value], name
            else:
                assert got == value, name
    finally:
        node.destroy_node()


def test_integer_for_float_parameter_is_accepted(context):
    node = make_node(context, '-p', 'max_step:=1', '-p', 'initial_error:=[0, 0, 1]')
    try:
        assert node.get_parameter('max_step').type_ == rclpy.Parameter.Type.DOUBLE
        assert node.get_parameter('max_step').value == 1.0
        assert list(node.get_parameter('initial_error').value) == [0.0, 0.0, 1.0]
    finally:
        node.destroy_node()


@pytest.mark.parametrize('args, name', [
    (('-p', 'max_step:=-0.5'), 'max_step'),
    (('-p', 'system:=pendulum'), 'system'),
    (('-p', 'max_speed:=fast'), 'max_speed'),
    (('-p', 'initial_error:=[0.0, 1.0]'), 'initial_error'),
    (('-p', 'pendulosity:=-1.0'), 'pendulosity'),  # the core's cross-check (not a range)
    (('-p', 'velocity_input:=imu'), 'velocity_input'),
    (('-p', 'odometry_heading:=400.0'), 'odometry_heading'),
    (('-p', 'input_reliability:=sometimes'), 'input_reliability'),
    (('-p', 'ideal_frame_id:=a b'), 'ideal_frame_id'),
])
def test_invalid_parameter_raises_one_line_naming_it(context, args, name):
    with pytest.raises(ParameterError) as err:
        make_node(context, *args).destroy_node()
    text = str(err.value)
    assert '\n' not in text
    assert f"'{name}'" in text
    assert err.value.name == name


def test_read_only_parameters_refuse_changes_frame_id_accepts(context):
    node = make_node(context)
    try:
        result = node.set_parameters([rclpy.Parameter('max_step', value=0.5)])[0]
        assert not result.successful
        assert node.get_parameter('max_step').value == 0.01
        assert node.set_parameters([rclpy.Parameter('frame_id', value='map')])[0].successful
        assert node.frame_id == 'map'
        assert not node.set_parameters([rclpy.Parameter('frame_id', value='')])[0].successful
        assert node.frame_id == 'map'
    finally:
        node.destroy_node()


def test_velocity_input_picks_the_subscription_type_and_is_read_only(context):
    from geometry_msgs.msg import TwistStamped, TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry
    for value, cls in (('twist', TwistStamped),
                       ('twist_with_covariance', TwistWithCovarianceStamped),
                       ('odometry', Odometry)):
        args = ('-p', f'velocity_input:={value}', '-p', 'odometry_heading:=90')
        node = make_node(context, *args)
        try:
            assert node.sub_velocity.msg_type is cls
            assert node.values['velocity_input'] == value
            assert node.values['odometry_heading'] == 90.0
            np.testing.assert_array_equal(node.rot, [0.0, 1.0])     # exact: north
            assert descriptor(NODE_BY_NAME['velocity_input']).read_only
            assert descriptor(NODE_BY_NAME['odometry_heading']).read_only
            result = node.set_parameters([rclpy.Parameter('velocity_input', value='twist')])[0]
            assert not result.successful
            assert node.get_parameter('velocity_input').value == value
        finally:
            node.destroy_node()


def test_unknown_parameter_is_reported(context):
    from gyro_platform.ros.params import unknown_overrides
    node = make_node(context, '-p', 'max_stepp:=0.1')
    try:
        assert unknown_overrides(node) == ['max_stepp']
    finally:
        node.destroy_node()


def test_descriptor_ranges_hold_the_core_limits():
    for spec in NODE_PARAMETERS:
        if spec.kind == 'float' and spec.low is not None:
            (r,) = descriptor(spec).floating_point_range
            assert math.isfinite(r.from_value) and r.from_value == spec.low


def test_input_reliability_sets_the_subscriptions_qos(context):
    from rclpy.qos import ReliabilityPolicy
    for value, policy in (('best_effort', ReliabilityPolicy.BEST_EFFORT),
                          ('reliable', ReliabilityPolicy.RELIABLE)):
        node = make_node(context, '-p', f'input_reliability:={value}')
        try:
            for sub in (node.sub_velocity, node.sub_acceleration, node.sub_fix):
                assert sub.qos_profile.reliability == policy
                assert sub.qos_profile.depth == 1000
            assert descriptor(NODE_BY_NAME['input_reliability']).read_only
        finally:
            node.destroy_node()


def test_frames_change_at_run_time_the_inputs_frame_too(context):
    """frame_id, platform_frame_id, ideal_frame_id: outputs and the input check follow."""
    from geometry_msgs.msg import TwistStamped
    from gyro_platform.wire.cdr import ERROR, TILT, TILT_ENU
    from rclpy.serialization import deserialize_message, serialize_message
    node = make_node(context)
    try:
        assert node.set_parameters([rclpy.Parameter('frame_id', value='local_enu'),
                                    rclpy.Parameter('ideal_frame_id', value='ideal')])[0] \
            .successful
        row = np.zeros(24)
        row[1] = row[5] = 1.0
        frames = [deserialize_message(node.encoder.encode(w, 0, row), cls).header.frame_id
                  for w, cls in ((ERROR, QuaternionStamped), (TILT, Vector3Stamped),
                                 (TILT_ENU, Vector3Stamped))]
        assert frames == ['ideal', 'ideal', 'local_enu']
        for frame, counted in (('enu', 'rejected_frame'), ('local_enu', 'accepted')):
            msg = TwistStamped()
            msg.header.frame_id, msg.header.stamp.sec = frame, 10 + len(frame)
            node._on_velocity(serialize_message(msg))
            assert node.gate.counters[counted] == 1
    finally:
        node.destroy_node()


def test_a_non_finite_state_is_published_nowhere_and_stays_error(context):
    """
    A state with a NaN (an absurd drift_rate gives one): withheld, said once, ERROR that stays.

    Through the node's own path: the gate's released rows go to _publish, which checks them.
    """
    from geometry_msgs.msg import TwistStamped
    from gyro_platform.ros.diagnostics import assess
    from rclpy.serialization import serialize_message
    node = make_node(context, '-p', 'record:=false')
    try:
        good = np.zeros(24)
        good[1] = good[5] = 1.0
        node._publish(1_000_000_000, good)
        bad = good.copy()
        bad[2] = np.nan
        node._publish(2_500_000_000, bad)
        node._publish(3_000_000_000, bad)
        assert node.published == 1 and node.withheld == 2
        level, message = assess(node.snapshot())
        assert level == 2 and 'non-finite state at the sample stamped 2.500000000 s' in message
        msg = TwistStamped()        # a good sample later: the ERROR stays (the state is lost)
        msg.header.stamp.sec = 4
        node._on_velocity(serialize_message(msg))
        assert assess(node.snapshot())[0] == 2
    finally:
        node.destroy_node()


def test_shutdown_lines_of_every_severity_go_through_one_helper(context, capfd):
    """
    say() logs info, warning and error lines in turn.

    rclpy refuses a call site whose severity changes: the node's failed-recording summary
    died on it before.
    """
    from gyro_platform.ros.process import say
    node = rclpy.create_node('say_severities', context=context)
    try:
        for level in ('info', 'error', 'warning', 'info', 'error'):
            say(node, level, f'a {level} line')
    finally:
        node.destroy_node()
    err = capfd.readouterr().err
    assert err.count('a error line') == 2 and err.count('a warning line') == 1, err
