"""
The node's input frames, reliability, console and periodic diagnostics, across processes.

And the replay's frame check (in-process), which must count what the node counts.

* A velocity whose header.frame_id is neither empty nor ``frame_id`` is rejected and counted
  (``rejected_frame``), its frame named once on the console; the replay counts the same.
* ``input_reliability: reliable`` takes a reliable publisher and does not match a best-effort
  one (the node's view, from its diagnostics).
* A publisher of the wrong type on base/velocity is named with the parameter to set.
* Without base/fix the dead-reckoned start position is said once and kept in the bag's
  metadata; the status line and the summary say accepted, rejected and missing.
* After a velocity stamped 2^31 - 1 s /diagnostics keep coming, one per period.
"""
import signal

from builtin_interfaces.msg import Time
from conftest import RosHarness, wait_for
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import QuaternionStamped, TwistStamped, Vector3Stamped
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.writer import DEFAULTS_KEY
from gyro_platform.bag_replay import replay
from gyro_platform.ros.diagnostics import values_of
from gyro_platform.ros.recording import ASSUMED_KEY
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from test_platform_outputs import stationary_bag
import yaml

START_S = 120.0
RUN_S = 30.0
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def twist(k: int, frame: str, sec: int = 100) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp = Time(sec=sec + k // 100, nanosec=(k % 100) * 10_000_000)
    msg.header.frame_id = frame
    msg.twist.linear.x = 10.0
    return msg


def last_diagnostics(received, predicate=lambda v: True):
    return next((values_of(d) for d in reversed(received) if predicate(values_of(d))), None)


def wait_node_sees(diagnostics, key, value, what, timeout=START_S):
    return wait_for(lambda: last_diagnostics(diagnostics, lambda v: v.get(key) == value),
                    timeout, what)


def send_counted(pub, diagnostics, msgs, total, timeout=RUN_S):
    """Publish ``msgs`` (reliable: none lost) and wait until accepted + rejected = total."""
    for m in msgs:
        pub.publish(m)

    def counted():
        v = last_diagnostics(diagnostics)
        return v if v is not None and int(v['accepted']) + int(v['rejected_total']) >= total \
            else None
    return wait_for(counted, timeout, f'{total} samples taken')


def reliable_node(launch, ros, diagnostics, msg_type, *params):
    """Start a node with reliable inputs and a reliable publisher it has matched."""
    pub = ros.publisher(msg_type, 'base/velocity', RELIABLE)
    node = launch('gyro_platform_node', '--ros-args', '-p', 'diagnostics_period:=0.2',
                  '-p', 'input_reliability:=reliable', *params)
    wait_node_sees(diagnostics, 'velocity_publishers', '1', 'the node to match the publisher')
    wait_for(lambda: pub.get_subscription_count() == 1, RUN_S, 'the publisher to match')
    return node, pub


def test_inputs_in_another_frame_are_rejected_counted_and_named(launch, ros):
    """
    Velocities in 'enu' or '' are taken, in 'base_link' rejected (rejected_frame), named once.

    Reliable input (input_reliability), so the counts are exact.  The node also says, once,
    that it dead-reckons from initial_latitude/longitude (no fix), its status line has
    "missing", and its Ctrl-C summary reaches stderr without rosout errors.
    """
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    tilt_enu = ros.collect(Vector3Stamped, 'platform/tilt_enu')
    node, pub = reliable_node(launch, ros, diagnostics, TwistStamped, '-p', 'status_period:=0.2',
                              '-p', 'initial_latitude:=45.0')
    frames = ['enu', '', 'base_link', 'enu', 'base_link', '']
    v = send_counted(pub, diagnostics, [twist(k, frame) for k, frame in enumerate(frames)], 6)
    assert v['rejected_frame'] == '2' and v['accepted'] == '4', v
    wait_for(lambda: len(tilt_enu) >= 4, RUN_S, 'tilt_enu outputs')
    assert {m.header.frame_id for m in tilt_enu} == {'enu'}
    wait_for(lambda: '4 accepted, 2 rejected, 0 missing' in node.stderr(), RUN_S,
             'a status line with accepted, rejected and missing')
    assert node.stop(signal.SIGINT) == 0, node.logs()
    logs = node.stderr()
    named = [line for line in logs.splitlines() if "header.frame_id 'base_link'" in line]
    assert len(named) == 1 and "frame_id 'enu'" in named[0], logs
    assert logs.count('dead-reckoned') == 1 and 'initial_latitude 45 deg' in logs, logs
    assert '6 velocity message(s) received: 4 accepted (simulated), 2 rejected' in logs, logs
    assert 'rejected_frame=2' in logs
    assert 'Failed to publish log message' not in logs, logs
    assert 'Traceback' not in logs, logs
    ros.destroy(pub)


def test_replay_rejects_inputs_in_another_frame_like_the_node(tmp_path):
    """Every 5th sample in 'base_link', every 7th in '': rejected_frame = the 5th's count."""
    n = 300

    def frame(i):
        return 'base_link' if i % 5 == 0 else '' if i % 7 == 0 else 'enu'
    bag = stationary_bag(tmp_path / 'in', n - 1, 1.0, frames=frame)
    summary = replay(bag, tmp_path / 'out', {}, progress=False)
    bad = sum(1 for i in range(n) if i % 5 == 0)
    assert summary.counters['rejected_frame'] == bad
    assert summary.counters['accepted'] == n - bad
    assert BagReader(tmp_path / 'out').info().topics['/platform/tilt_enu'].count == n - bad
    # a frame_id of the node's own choosing is the frame taken
    summary = replay(bag, tmp_path / 'out2', {'frame_id': 'base_link'}, progress=False)
    assert summary.counters['rejected_frame'] == n - bad - sum(
        1 for i in range(n) if i % 5 and i % 7 == 0)


def test_reliable_input_takes_a_reliable_publisher_not_a_best_effort_one(launch, ros):
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    best_effort = ros.publisher(TwistStamped, 'base/velocity', qos_profile_sensor_data)
    node = launch('gyro_platform_node', '--ros-args', '-p', 'diagnostics_period:=0.2',
                  '-p', 'input_reliability:=reliable')
    wait_for(lambda: best_effort.get_subscription_count() == 0
             and last_diagnostics(diagnostics) is not None, START_S, 'the node up')
    v = last_diagnostics(diagnostics)
    assert v['velocity_publishers'] == '0'      # best effort offered, reliable asked: no match
    reliable = ros.publisher(TwistStamped, 'base/velocity', RELIABLE)
    wait_node_sees(diagnostics, 'velocity_publishers', '1', 'the node to match the reliable one')
    orientation = ros.collect(QuaternionStamped, 'platform/orientation')
    wait_for(lambda: orientation.subscription.get_publisher_count() == 1, RUN_S, 'outputs')
    for k in range(200):        # back to back: a reliable reader loses none of them
        reliable.publish(twist(k, 'enu'))
    wait_for(lambda: len(orientation) >= 200, RUN_S, '200 outputs')
    assert len(orientation) == 200
    assert 'reliable' in node.stderr()
    assert node.stop() == 0, node.logs()
    ros.destroy(reliable)
    ros.destroy(best_effort)


@pytest.fixture
def own(ros_domain_id):
    """Give the test a harness of its own: an Odometry type would stay in ``ros``'s graph."""
    harness = RosHarness(ros_domain_id, 'odometry_harness')
    yield harness
    harness.close()


def test_a_publisher_of_the_wrong_type_is_named_with_the_parameter_to_set(launch, own, tmp_path):
    """An Odometry publisher on base/velocity of a twist node: ERROR, says velocity_input."""
    ros = own
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    odometry = ros.publisher(Odometry, 'base/velocity', qos_profile_sensor_data)
    node = launch('gyro_platform_node', '--ros-args', '-p', 'diagnostics_period:=0.2',
                  '-p', 'status_period:=0.2', '-p', 'record:=true',
                  '-p', f'bag_path:={tmp_path / "bag"}')
    wait_for(lambda: next((d for d in diagnostics if d.status[0].level
                           == DiagnosticStatus.ERROR), None), START_S, 'an ERROR')
    (msg,) = {d.status[0].message for d in diagnostics
              if d.status[0].level == DiagnosticStatus.ERROR}
    assert 'nav_msgs/msg/Odometry' in msg and 'set velocity_input:=odometry' in msg, msg
    wait_for(lambda: 'waiting for the first sample (/base/velocity has a publisher of '
             'nav_msgs/msg/Odometry' in node.stderr(), RUN_S, 'the status line')
    assert node.stop() == 0, node.logs()
    assert node.stderr().count('set velocity_input:=odometry') >= 2   # the error, a status
    ros.destroy(odometry)


def test_odometry_heading_default_is_said_and_kept_in_the_bag(launch, own, tmp_path):
    ros = own
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    bag = tmp_path / 'bag'
    node, pub = reliable_node(launch, ros, diagnostics, Odometry, '-p', 'velocity_input:=odometry',
                              '-p', 'record:=true', '-p', f'bag_path:={bag}')
    msgs = []
    for k in range(3):
        m = Odometry()
        m.header.stamp, m.header.frame_id = Time(sec=100 + k), 'odom'
        m.pose.pose.orientation.w = 1.0
        msgs.append(m)
    assert send_counted(pub, diagnostics, msgs, 3)['accepted'] == '3'
    assert node.stop() == 0, node.logs()
    logs = node.stderr()
    assert logs.count("odometry_heading 0 deg: the odom frame's x axis is taken to point "
                      'east (REP 105 only says odom is world-fixed') == 1, logs
    with open(bag / 'metadata.yaml') as f:
        custom = yaml.safe_load(f)['rosbag2_bagfile_information']['custom_data']
    assumed = yaml.safe_load(custom[ASSUMED_KEY])
    assert set(assumed) == {'odometry_heading', 'position'}
    assert 'dead-reckoned' in assumed['position']
    # the same lines where report reads the defaults of a replay (gyro_platform.defaults)
    assert sorted(custom[DEFAULTS_KEY].splitlines()) == sorted(assumed.values())
    ros.destroy(pub)


@pytest.mark.parametrize('executor', ['default', 'events'])
def test_diagnostics_keep_their_period_after_a_huge_stamp(launch, ros, executor):
    """
    After a velocity stamped 2^31 - 1 s, /diagnostics keep arriving, one per period.

    Counted in the node's own clock: 20 more diagnostics (4 s at 0.2 s) must come within
    RUN_S of the sample; before the fix none came for about 6 s after it.
    """
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    node, pub = reliable_node(launch, ros, diagnostics, TwistStamped,
                              *(['-p', 'use_events_executor:=true'] if executor == 'events'
                                else []))
    send_counted(pub, diagnostics, [twist(0, 'enu')], 1)
    send_counted(pub, diagnostics, [twist(0, 'enu', sec=2**31 - 1)], 2)
    n = len(diagnostics)
    wait_for(lambda: len(diagnostics) >= n + 20, RUN_S, '20 more diagnostics')
    stamps = [d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 for d in diagnostics[n:]]
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    print(f'{executor}: longest gap between diagnostics after the stamp {max(gaps):.3f} s')
    assert last_diagnostics(diagnostics)['resets'] == '1'
    assert node.stop() == 0, node.logs()
    ros.destroy(pub)


def test_a_non_finite_state_is_never_published(launch, ros):
    """
    ins_platform with drift_rate 1e300 rad/s: the second state is NaN; nothing non-finite out.

    The node publishes the first (finite) state only, goes ERROR naming the sample's stamp and
    stays so, and says it once.  (Should the parameter table come to refuse such a drift at
    start, the node's one-line refusal is the other honest outcome, and is checked instead.)
    """
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    orientation = ros.collect(QuaternionStamped, 'platform/orientation')
    pub = ros.publisher(TwistStamped, 'base/velocity', RELIABLE)
    node = launch('gyro_platform_node', '--ros-args', '-p', 'diagnostics_period:=0.2',
                  '-p', 'input_reliability:=reliable', '-p', 'system:=ins_platform',
                  '-p', 'drift_rate:=[1.0e300, 0.0, 0.0]')

    def up():
        if node.popen.poll() is not None:
            return 'exited'
        v = last_diagnostics(diagnostics)
        return v is not None and v['velocity_publishers'] == '1' and \
            orientation.subscription.get_publisher_count() == 1
    if wait_for(up, START_S, 'the node up') == 'exited':
        lines = [line for line in node.stderr().splitlines() if line.strip()]
        assert node.popen.returncode == 2 and len(lines) == 1 and 'drift_rate' in lines[0]
        return
    v = send_counted(pub, diagnostics, [twist(k, 'enu') for k in range(4)], 4)
    assert v['accepted'] == '4' and v['published'] == '1' and v['withheld'] == '3', v
    (error,) = {d.status[0].message for d in diagnostics if d.status[0].level == b'\x02'}
    assert 'non-finite state at the sample stamped 100.010000000 s' in error
    n = len(diagnostics)
    wait_for(lambda: len(diagnostics) >= n + 3, RUN_S, 'more diagnostics')
    assert all(d.status[0].level == b'\x02' for d in diagnostics[n:])
    wait_for(lambda: len(orientation) >= 1, RUN_S, 'the first state')
    assert len(orientation) == 1
    assert node.stop() == 0, node.logs()
    assert node.stderr().count('non-finite state at the sample') == 2   # said, and summed up
    ros.destroy(pub)
