"""
gyro_platform_node as a subprocess: outputs equal simulate(), bad input, sim time, shutdown.

The test process publishes base motion with its own rclpy node (conftest.RosHarness) and
collects the node's outputs.  Tolerances: outputs vs simulate() 1e-12 (absolute, per quaternion
component and per error angle); both compute the same float operations, so in practice they
are equal.
"""
import os
import signal

from builtin_interfaces.msg import Time
from conftest import REPO, wait_for
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import AccelStamped, QuaternionStamped, TwistStamped, Vector3Stamped
from gyro_platform import simulate
from gyro_platform.core.scenarios import make_scenario, sample_scenario
from gyro_platform.node_parameters import core_params, NODE_PARAMETERS
from gyro_platform.ros.diagnostics import values_of
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from ros_stamps import msg_to_quaternion, seconds_to_stamp, stamp_to_seconds
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import NavSatFix
import yaml

TOL = 1e-12
START_S = 120.0     # node start-up (numba compiles its kernels on a fresh install) + discovery
RUN_S = 30.0        # a batch of outputs
INS_CONFIG = os.path.join(REPO, 'config', 'ins_platform.yaml')


def on_stamps(t):
    """Return the float times the node sees for stamps made from t (rounded to whole ns)."""
    return np.array([stamp_to_seconds(seconds_to_stamp(x)) for x in t])


def defaults(**overrides):
    values = {s.name: s.default for s in NODE_PARAMETERS}
    values.update(overrides)
    return core_params(values)


class Io:
    """Publishers of the node's inputs and collectors of its outputs, in the test's harness."""

    def __init__(self, ros):
        self.ros = ros
        self.velocity = ros.publisher(TwistStamped, 'base/velocity')
        self.acceleration = ros.publisher(AccelStamped, 'base/acceleration')
        self.fix = ros.publisher(NavSatFix, 'base/fix')
        self.orientation = ros.collect(QuaternionStamped, 'platform/orientation')
        self.error = ros.collect(QuaternionStamped, 'platform/error')
        self.tilt = ros.collect(Vector3Stamped, 'platform/tilt')
        self.diagnostics = ros.collect(DiagnosticArray, '/diagnostics')

    def close(self):
        for entity in (self.velocity, self.acceleration, self.fix):
            self.ros.destroy(entity)
        for received in (self.orientation, self.error, self.tilt, self.diagnostics):
            self.ros.destroy(received.subscription)

    def wait_matched(self, node_proc):
        def matched():
            if node_proc.popen.poll() is not None:
                raise AssertionError('node exited early\n' + node_proc.logs())
            return (self.velocity.get_subscription_count() >= 1
                    and self.acceleration.get_subscription_count() >= 1
                    and self.orientation.subscription.get_publisher_count() >= 1
                    and self.tilt.subscription.get_publisher_count() >= 1
                    and self.diagnostics.subscription.get_publisher_count() >= 1)
        wait_for(matched, START_S, 'the node to match the test topics')
        # The node's own view: its best-effort readers drop samples of writers they have not
        # discovered yet, so wait until its diagnostics say it has matched ours.
        self.wait_diagnostics(
            lambda d: values_of(d).get('velocity_publishers', '0') != '0'
            and values_of(d).get('acceleration_publishers', '0') != '0'
            and values_of(d).get('fix_publishers', '0') != '0',
            'the node to see the test publishers', timeout=START_S)

    def send_velocity(self, t, v, stamp=None):
        msg = TwistStamped()
        msg.header.stamp = stamp or seconds_to_stamp(t)
        msg.header.frame_id = 'enu'
        msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = (float(c) for c in v)
        self.velocity.publish(msg)
        return msg.header.stamp

    def send_acceleration(self, t, a):
        msg = AccelStamped()
        msg.header.stamp = seconds_to_stamp(t)
        msg.accel.linear.x, msg.accel.linear.y, msg.accel.linear.z = (float(c) for c in a)
        self.acceleration.publish(msg)

    def send_fix(self, t, lat, lon):
        msg = NavSatFix()
        msg.header.stamp = seconds_to_stamp(t)
        msg.latitude, msg.longitude = float(lat), float(lon)
        self.fix.publish(msg)

    def wait_outputs(self, n, timeout=RUN_S):
        wait_for(lambda: len(self.orientation) >= n and len(self.error) >= n
                 and len(self.tilt) >= n, timeout, f'{n} outputs (have {len(self.orientation)})')

    def wait_diagnostics(self, predicate, what, timeout=RUN_S):
        def check():
            return next((values_of(d) for d in reversed(self.diagnostics) if predicate(d)), None)
        return wait_for(check, timeout, what)


@pytest.fixture
def io(ros):
    channels = Io(ros)
    yield channels
    channels.close()


def paced(ros, items, rate_hz=400.0):
    """Yield items no faster than rate_hz (the input is best effort: do not flood it)."""
    import time
    start = time.monotonic()
    for k, item in enumerate(items):
        delay = start + k / rate_hz - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        yield item


def assert_outputs_match(io, result, first=0):
    """Assert the node's outputs [first:first+N] equal simulate()'s result within TOL."""
    n = len(result.t)
    got_t = np.array([stamp_to_seconds(m.header.stamp) for m in io.orientation[first:first + n]])
    np.testing.assert_array_equal(got_t, result.t)
    q = np.array([msg_to_quaternion(m.quaternion) for m in io.orientation[first:first + n]])
    e = np.array([msg_to_quaternion(m.quaternion) for m in io.error[first:first + n]])
    ang = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in io.tilt[first:first + n]])
    np.testing.assert_allclose(q, result.orientation, rtol=0, atol=TOL)
    np.testing.assert_allclose(e, result.error, rtol=0, atol=TOL)
    np.testing.assert_allclose(ang, result.error_angles, rtol=0, atol=TOL)
    assert {m.header.frame_id for m in io.orientation[first:first + n]} == {'enu'}


@pytest.mark.parametrize('executor', ['default', 'events'])
@pytest.mark.parametrize('with_acceleration', [True, False], ids=['paired', 'differentiated'])
def test_outputs_match_simulate(launch, io, ros, executor, with_acceleration):
    extra = ['--events-executor'] if executor == 'events' else []
    node = launch('gyro_platform_node', *extra, '--ros-args', '--params-file', INS_CONFIG,
                  '-p', 'initial_error:=[1.0e-4, -2.0e-4, 3.0e-4]', '-p', 'initial_latitude:=45.0')
    io.wait_matched(node)
    s = sample_scenario(make_scenario('ship', initial_latitude=45.0),
                        on_stamps(np.arange(300) * 0.02))
    for k in paced(ros, range(300)):
        if with_acceleration:
            io.send_acceleration(s['t'][k], s['acceleration'][k])
        io.send_velocity(s['t'][k], s['velocity'][k])
    io.wait_outputs(300)
    with open(INS_CONFIG) as f:
        params = yaml.safe_load(f)['gyro_platform_node']['ros__parameters']
    params = defaults(**{**params, 'initial_error': [1.0e-4, -2.0e-4, 3.0e-4],
                         'initial_latitude': 45.0})
    result = simulate(params, s['t'], s['velocity'],
                      s['acceleration'] if with_acceleration else None)
    assert len(io.orientation) == 300
    assert_outputs_match(io, result)
    assert np.max(np.abs(result.error_angles)) > 1e-4  # the test compares something non-trivial
    diag = io.wait_diagnostics(lambda d: values_of(d).get('accepted') == '300', '300 accepted')
    assert diag['unpaired'] == '0'
    assert diag['rejected_total'] == '0'
    assert node.stop(signal.SIGINT) == 0, node.logs()


def test_fix_replaces_dead_reckoned_position(launch, io, ros):
    """
    A fix between samples 19 and 20 sets the position of sample 20, as in simulate().

    Reliable input, and events instead of time: samples 0-19 are taken before the fix goes,
    and the fix before sample 20 (a NO_FIX fix sent after it, on the same topic, is counted
    once it has been taken), whatever the scheduling of the node's callbacks.
    """
    node = launch('gyro_platform_node', '--ros-args', '-p', 'system:=ins_platform',
                  '-p', 'input_reliability:=reliable', '-p', 'diagnostics_period:=0.2')
    io.wait_matched(node)
    t = on_stamps(np.arange(50) * 0.05)
    v = np.tile([30.0, 40.0, 0.0], (50, 1))
    for k in paced(ros, range(50)):
        if k == 20:     # the fix applies to the sample of its stamp, whenever it is taken
            io.send_fix(t[k], 10.0, 20.0)
            io.wait_diagnostics(lambda d: values_of(d).get('fixes') == '1', 'the fix taken')
        io.send_velocity(t[k], v[k])
    io.wait_outputs(50)
    pos = np.full((50, 2), np.nan)
    pos[20] = (10.0, 20.0)
    assert_outputs_match(io, simulate(defaults(system='ins_platform'), t, v, None, pos))
    node.stop()


def test_bad_input_is_rejected_counted_and_state_stays_sane(launch, io, ros):
    node = launch('gyro_platform_node', '--ros-args', '-p', 'system:=ins_platform',
                  '-p', 'max_speed:=100.0', '-p', 'max_acceleration:=10.0',
                  '-p', 'max_gap:=0.5', '-p', 'reset_threshold:=1.0',
                  '-p', 'diagnostics_period:=0.2',
                  '-p', 'initial_error:=[1.0e-3, 0.0, 0.0]')
    io.wait_matched(node)
    good = [10.0, 5.0, 0.0]
    # (kind, t, vector): the accepted ones, in order, form two segments split by the reset.
    script = [('v', 0.00, good), ('v', 0.05, good), ('v', 0.10, good),
              ('v', 0.15, [np.nan, 0.0, 0.0]),       # NaN -> rejected_nonfinite
              ('v', 0.15, [np.inf, 0.0, 0.0]),       # Inf -> rejected_nonfinite
              ('v', 0.15, [200.0, 0.0, 0.0]),        # speed 200 > 100 -> rejected_speed
              ('a', 0.15, [50.0, 0.0, 0.0]),         # |a| 50 > 10 -> rejected_acceleration
              ('v', 0.15, good),
              ('v', 0.12, good),                     # back 0.03 s -> rejected_backwards
              ('v', 0.15, good),                     # same stamp -> rejected_duplicate
              ('v', 0.20, good),
              ('v', 2.20, good),                     # 2 s > max_gap -> accepted, gap
              ('v', 2.25, good),
              ('v', 0.30, good),                     # back 1.95 s > 1 s -> reset, accepted
              ('v', 0.35, good), ('v', 0.40, good)]
    for kind, t, vec in paced(ros, script, rate_hz=50.0):
        (io.send_velocity if kind == 'v' else io.send_acceleration)(t, vec)
    segment1 = [0.0, 0.05, 0.10, 0.15, 0.20, 2.20, 2.25]
    segment2 = [0.30, 0.35, 0.40]
    io.wait_outputs(len(segment1) + len(segment2))
    diag = io.wait_diagnostics(
        lambda d: values_of(d).get('accepted') == '10', 'diagnostics with 10 accepted')
    expected = {'rejected_nonfinite': '2', 'rejected_speed': '1', 'rejected_acceleration': '1',
                'rejected_backwards': '1', 'rejected_duplicate': '1', 'gaps': '1',
                'resets': '1', 'rejected_total': '6', 'published': '10'}
    assert {k: diag[k] for k in expected} == expected
    params = defaults(system='ins_platform', initial_error=[1.0e-3, 0.0, 0.0])
    for segment, first in ((segment1, 0), (segment2, len(segment1))):
        t = on_stamps(segment)
        assert_outputs_match(io, simulate(params, t, np.tile(good, (len(t), 1))), first)
    assert len(io.orientation) == 10
    warned = [d for d in io.diagnostics if d.status[0].level == DiagnosticStatus.WARN]
    assert any('rejected' in d.status[0].message for d in warned)
    assert any('reset' in d.status[0].message for d in warned)
    assert node.stop() == 0
    log = node.stderr() + node.stdout()
    assert 'simulation restarted' in log and 'rejected' in log


@pytest.mark.parametrize('args, name', [
    (('-p', 'max_step:=-1.0'), 'max_step'),
    (('-p', 'system:=pendulum'), 'system'),
    (('-p', 'pendulosity:=-1.0'), 'pendulosity'),
    (('-p', 'reset_threshold:=0.0'), 'reset_threshold'),
    (('-p', 'velocity_input:=imu'), 'velocity_input'),
])
def test_invalid_parameter_exits_nonzero_with_one_line(launch, args, name):
    node = launch('gyro_platform_node', '--ros-args', *args)
    assert node.wait(timeout=START_S) == 2
    lines = [line for line in node.stderr().splitlines() if line.strip()]
    assert len(lines) == 1, node.logs()
    assert lines[0].startswith('gyro_platform_node: invalid parameter')
    assert f"parameter '{name}'" in lines[0]
    if name != 'pendulosity':  # a range/choice error states the allowed values
        assert 'allowed' in lines[0]


def test_sim_time_outputs_carry_input_stamps_and_diagnostics_tick(launch, io, ros):
    clock = ros.publisher(Clock, '/clock')
    node = launch('gyro_platform_node', '--ros-args', '-p', 'use_sim_time:=true',
                  '-p', 'diagnostics_period:=0.2')
    io.wait_matched(node)
    wait_for(lambda: clock.get_subscription_count() >= 1, START_S, 'the node on /clock')
    clock.publish(Clock(clock=Time(sec=1000)))  # then /clock stands still
    stamps = [Time(sec=1_700_000_000 + k // 10, nanosec=(k % 10) * 100_000_000 + 7)
              for k in range(20)]
    for k, stamp in paced(ros, list(enumerate(stamps)), rate_hz=100.0):
        io.send_velocity(None, [1.0, 0.0, 0.0], stamp=stamp)
    io.wait_outputs(20)
    assert [m.header.stamp for m in io.orientation] == stamps  # bit for bit
    assert [m.header.stamp for m in io.tilt] == stamps
    # Diagnostics keep coming on the steady clock while sim time stands at 1000 s.
    n = len(io.diagnostics)
    wait_for(lambda: len(io.diagnostics) >= n + 2, 10.0, 'two more diagnostics')
    assert io.diagnostics[-1].header.stamp == Time(sec=1000)
    ros.destroy(clock)
    assert node.stop(signal.SIGTERM) == 0


def test_sigterm_closes_recording_with_inputs_and_outputs(launch, io, ros, tmp_path):
    """
    SIGTERM while recording: a finished bag with every input and output, /tf too.

    And the node talks: its start lines, a status line every status_period, a summary at
    the end.
    """
    bag = tmp_path / 'rec'
    node = launch('gyro_platform_node', '--ros-args', '-p', 'record:=true',
                  '-p', f'bag_path:={bag}', '-p', 'status_period:=0.2')
    io.wait_matched(node)
    for k in paced(ros, range(40)):
        io.send_velocity(k * 0.01, [1.0, 2.0, 0.0])
    io.wait_outputs(40)
    wait_for(lambda: '40 accepted, 0 rejected, 0 missing; tilt' in node.stderr(), 10.0,
             'a status line with the 40 samples')
    assert node.stop(signal.SIGTERM) == 0, node.logs()
    with open(bag / 'metadata.yaml') as f:
        info = yaml.safe_load(f)['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts['/base/velocity'] == 40
    assert counts['/platform/orientation'] == counts['/platform/error'] == 40
    assert counts['/platform/tilt'] == counts['/platform/imu'] == counts['/tf'] == 40
    assert (bag / 'rec_0.mcap').stat().st_size > 0
    logs = node.stderr()
    for line in ('system schuler_pendulum in the azimuth_free trihedron',
                 'inputs: /base/velocity (geometry_msgs/msg/TwistStamped)',
                 '/platform/imu', f'recording into {bag}', 'waiting for samples on',
                 'waiting for the first sample',
                 '40 velocity message(s) received: 40 accepted (simulated), 0 rejected, '
                 '0 missing',
                 f'bag {bag}: '):
        assert line in logs, f'{line!r} not in the logs\n{logs}'


def _unusable_bag_path(tmp_path, case):
    """Make a bag path that cannot be created; (path, words of the reason)."""
    if case == 'existing folder':
        (tmp_path / 'taken').mkdir()
        return tmp_path / 'taken', 'already exists'
    if case == 'existing file':
        (tmp_path / 'taken').write_text('a file')
        return tmp_path / 'taken', 'already exists'
    if case == 'under a file':
        (tmp_path / 'a_file').write_text('not a folder')
        return tmp_path / 'a_file' / 'bag', 'Not a directory'
    if case == 'read-only folder':
        (tmp_path / 'ro').mkdir()
        (tmp_path / 'ro').chmod(0o500)
        return tmp_path / 'ro' / 'bag', 'Permission denied'
    return tmp_path / ('b' * 300), 'File name too long'


@pytest.mark.parametrize('case', ['existing folder', 'existing file', 'under a file',
                                  'read-only folder', 'name too long'])
def test_unusable_bag_path_refuses_to_start_with_one_line(launch, tmp_path, case):
    """record:=true into a path that cannot be made: exit 2, one line; nothing is recorded."""
    if case == 'read-only folder' and os.geteuid() == 0:
        pytest.skip('root writes into read-only folders')
    path, why = _unusable_bag_path(tmp_path, case)
    before = sorted(p.name for p in tmp_path.iterdir())
    node = launch('gyro_platform_node', '--ros-args', '-p', 'record:=true',
                  '-p', f'bag_path:={path}')
    assert node.wait(START_S) == 2, node.logs()
    lines = [line for line in node.stderr().splitlines() if line.strip()]
    assert len(lines) == 1, node.logs()
    assert lines[0].startswith("gyro_platform_node: invalid parameter 'bag_path': cannot "
                               f'record into {path}'), lines[0]
    assert why in lines[0], lines[0]
    after = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith('gyro_'))
    assert after == [p for p in before if not p.startswith('gyro_')]   # nothing created


def test_best_effort_publisher_matches(launch, ros):
    pub = ros.publisher(TwistStamped, 'base/velocity', qos_profile_sensor_data)
    out = ros.collect(QuaternionStamped, 'platform/orientation')
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    node = launch('gyro_platform_node', '--ros-args', '-p', 'diagnostics_period:=0.2')
    wait_for(lambda: pub.get_subscription_count() >= 1
             and out.subscription.get_publisher_count() >= 1, START_S, 'matching')
    wait_for(lambda: any(values_of(d)['velocity_publishers'] == '1' for d in diagnostics),
             START_S, 'the node to see the best-effort publisher')
    ros.destroy(diagnostics.subscription)
    for k in paced(ros, range(10)):
        msg = TwistStamped()
        msg.header.stamp = seconds_to_stamp(k * 0.01)
        pub.publish(msg)
    wait_for(lambda: len(out) >= 10, RUN_S, '10 outputs from a best-effort input')
    ros.destroy(pub)
    ros.destroy(out.subscription)
    assert node.stop() == 0


@pytest.mark.parametrize('content, why', [
    (b'', 'empty'),
    (b'\x89PNG\r\n\x1a\n\x00\x00', 'not UTF-8'),
    (b'gyro_platform_node:\n  ros__parameters: [1, 2\n', 'invalid YAML'),
    (b'other_node:\n  ros__parameters:\n    max_step: 0.5\n', 'no block for node'),
])
def test_bad_params_files_exit_nonzero_with_one_line(launch, tmp_path, content, why):
    """An empty, binary, malformed or foreign params file: exit 2, one line (rclpy is silent)."""
    path = tmp_path / 'params.yaml'
    path.write_bytes(content)
    node = launch('gyro_platform_node', '--ros-args', '--params-file', str(path))
    assert node.wait(timeout=START_S) == 2
    lines = [line for line in node.stderr().splitlines() if line.strip()]
    assert len(lines) == 1, node.logs()
    assert lines[0].startswith("gyro_platform_node: invalid parameter 'params'")
    assert why in lines[0]


def test_absurd_stamps_cost_bounded_work_and_the_node_stays_responsive(launch, io, ros):
    """
    A velocity stamped sec = 2**31 - 1, then a jump back, then 1e6 s ahead: restarts, not hangs.

    Each stamp beyond max_bridge (600 s) restarts the simulation at it; the node answers every
    sample and /diagnostics keeps ticking; SIGTERM ends it at once.
    """
    node = launch('gyro_platform_node', '--ros-args', '-p', 'diagnostics_period:=0.2')
    io.wait_matched(node)
    good = [10.0, 5.0, 0.0]
    script = [Time(sec=100 + k // 10, nanosec=(k % 10) * 100_000_000) for k in range(10)]
    script += [Time(sec=2**31 - 1, nanosec=0), Time(sec=102, nanosec=0),
               Time(sec=1_000_102, nanosec=0), Time(sec=1_000_102, nanosec=500_000_000)]
    for stamp in paced(ros, script, rate_hz=50.0):
        io.send_velocity(None, good, stamp=stamp)
    io.wait_outputs(len(script), timeout=10.0)
    assert [m.header.stamp for m in io.orientation] == script
    diag = io.wait_diagnostics(lambda d: values_of(d).get('accepted') == str(len(script)),
                               'every sample accepted', timeout=10.0)
    assert diag['resets'] == '3'          # forward 2.1e9 s, back 2.1e9 s, forward 1e6 s
    assert 'jumped forward' in diag['last_rejection']
    n = len(io.diagnostics)
    wait_for(lambda: len(io.diagnostics) >= n + 3, 10.0, 'diagnostics to keep ticking')
    assert node.stop(signal.SIGTERM, timeout=5.0) == 0, node.logs()


def test_samples_lost_before_the_node_are_counted(launch, io, ros):
    """
    Samples lost before the node, by a recorder or by its input queue, show in diagnostics.

    A burst of 5000 samples stamped 1 ms apart, 40 of them never sent (a recorder that
    dropped), the rest published at once, faster than the node may take them (its best-effort
    input queue may overflow too).  Then, after a pause, one more, so that losses at the end of
    the burst show as well: accepted + missing_estimated = 5001, whatever the queue lost
    after sample 0, which is sent until it arrives (nothing can count losses before the first
    stamp).  input_rate is given: a queue that lets every 20th sample through for a while
    looks like a 50 Hz stream from the stamps alone, and the estimate then undercounts, as
    documented.
    """
    node = launch('gyro_platform_node', '--ros-args', '-p', 'diagnostics_period:=0.2',
                  '-p', 'input_depth:=100', '-p', 'input_rate:=1000.0')
    io.wait_matched(node)
    n = 5000
    never_sent = set(range(1000, 1040, 2)) | set(range(3000, 3020))

    def arrived(k):     # send sample k until the node has taken it (it is best effort)
        def taken():
            io.send_velocity(None, [10.0, 0.0, 0.0],
                             stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000))
            return next((values_of(d) for d in reversed(io.diagnostics)
                         if values_of(d).get('last_sample_time_s') == repr(k / 1000)), None)
        return wait_for(taken, RUN_S, f'sample {k} taken', poll=0.2)
    arrived(0)      # the stamps count what is lost after the first sample, not before it
    for k in range(1, n):
        if k in never_sent:
            continue
        stamp = Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)
        io.send_velocity(None, [10.0, 0.0, 0.0], stamp=stamp)
    io.wait_diagnostics(lambda d: values_of(d).get('input_rate_hz') == '0.000'
                        and values_of(d).get('received') != '0', 'the burst to end',
                        timeout=RUN_S)
    diag = arrived(n)
    assert int(diag['accepted']) + int(diag['missing_estimated']) == n + 1, diag
    assert int(diag['missing_estimated']) >= len(never_sent)
    assert node.stop() == 0
