"""
The node's velocity inputs across processes: odometry and GNSS twists give what TwistStamped does.

Three ``gyro_platform_node`` processes, one per ``velocity_input`` (``twist``,
``twist_with_covariance``, ``odometry``), each in a namespace of its own, get the same motion
from the test's real rclpy publishers: ENU ``TwistStamped``, a GNSS receiver's
``TwistWithCovarianceStamped`` (with covariance) and a robot's ``nav_msgs/Odometry``
(``child_frame_id`` base_link, the twist in base_link axes of a yawing robot, covariances; every
seventh one big-endian CDR, which the node reads through rclpy).  Their outputs agree within
1e-12, and equal ``simulate()`` on the motion.  The odometry node also records: the replay of
its recording gives its published bytes again.  Odometry with unusable orientations is
rejected and counted (``rejected_orientation``, a worded ``last_rejection``).
"""
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import (QuaternionStamped, TwistStamped, TwistWithCovarianceStamped,
                               Vector3Stamped)
from gyro_platform import simulate
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag_replay import replay
from gyro_platform.node_parameters import core_params, load_params_file
from gyro_platform.ros.diagnostics import values_of
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from scipy.spatial.transform import Rotation

N = 300
STEP_NS = 20_000_000
T0_NS = 1_700_000_000_000_000_000
TOL = 1e-12
START_S = 120.0
PARAMS = """/**:
  ros__parameters:
    system: physical_pendulum
    equatorial_inertia: 10.0
    polar_inertia: 5.0
    max_step: 0.005
    initial_latitude: 45.0
    initial_error: [2.0e-4, -1.0e-4, 5.0e-5]
    diagnostics_period: 0.2
"""
CASES = {'twist': TwistStamped, 'twist_with_covariance': TwistWithCovarianceStamped,
         'odometry': Odometry}
OUTPUTS = (('platform/orientation', QuaternionStamped), ('platform/error', QuaternionStamped),
           ('platform/tilt', Vector3Stamped))


def robot_motion():
    """Stamps (ns), the attitude base_link -> odom (ENU-aligned), the body twist."""
    t = np.arange(N) * STEP_NS / 1e9
    yaw = -1.0 + 0.5 * t + 0.3 * np.sin(0.8 * t)
    pitch, roll = 0.02 * np.sin(1.7 * t), 0.03 * np.cos(1.2 * t)
    attitude = Rotation.from_euler('ZYX', np.stack([yaw, pitch, roll], 1))
    body = np.stack([2.0 + 0.5 * np.sin(0.6 * t), -0.04 * np.cos(1.1 * t), np.zeros(N)], 1)
    return T0_NS + np.arange(N, dtype=np.int64) * STEP_NS, attitude, body


def set_stamp(msg, ns, frame):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(ns), 10**9)
    msg.header.frame_id = frame


def set_vector(v, values):
    v.x, v.y, v.z = (float(c) for c in values)


def twist_message(ns, enu):
    m = TwistStamped()
    set_stamp(m, ns, 'enu')
    set_vector(m.twist.linear, enu)
    return m


def gnss_message(ns, enu):
    m = TwistWithCovarianceStamped()
    set_stamp(m, ns, 'gps')
    set_vector(m.twist.twist.linear, enu)
    m.twist.covariance = list(np.diag([0.05, 0.05, 0.2, -1.0, -1.0, -1.0]).ravel())
    return m


def odometry_message(ns, q, body):
    m = Odometry()
    set_stamp(m, ns, 'odom')
    m.child_frame_id = 'base_link'
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    m.pose.pose.position.x = 0.01 * ns / 1e9
    m.pose.covariance = list(np.diag([0.01, 0.01, 1e6, 1e6, 1e6, 0.03]).ravel())
    set_vector(m.twist.twist.linear, body)
    set_vector(m.twist.twist.angular, (0.0, 0.0, 0.5))
    m.twist.covariance = list(np.diag([0.002, 0.002, 1e6, 1e6, 1e6, 0.01]).ravel())
    return m


def big_endian(msg) -> bytes:
    """Serialise as big-endian CDR (rosbags' serializer), as a foreign DDS stack sends it."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    name = 'nav_msgs/msg/Odometry'
    return bytes(ts.serialize_cdr(ts.deserialize_cdr(serialize_message(msg), name), name,
                                  little_endian=False))


class Node:
    """One node process, its input publisher and its output collectors."""

    def __init__(self, ros, launch, velocity_input, params, bag=None):
        self.ns = '/' + velocity_input
        self.ros = ros
        args = ['--ros-args', '-r', f'__ns:={self.ns}', '--params-file', str(params),
                '-p', f'velocity_input:={velocity_input}']
        if velocity_input == 'twist_with_covariance':   # a GNSS driver's antenna frame, ENU twist
            args += ['-p', 'input_frame_id:=gps']
        if bag is not None:
            args += ['-p', 'record:=true', '-p', f'bag_path:={bag}']
        self.proc = launch('gyro_platform_node', *args)
        self.pub = ros.publisher(CASES[velocity_input], f'{self.ns}/base/velocity',
                                 qos_profile_sensor_data)
        self.out = {name: ros.collect(cls, f'{self.ns}/{name}', raw=True)
                    for name, cls in OUTPUTS}
        self.name = f'{self.ns}/gyro_platform_node'

    def matched(self):
        if self.proc.popen.poll() is not None:
            raise AssertionError('node exited early\n' + self.proc.logs())
        return (self.pub.get_subscription_count() >= 1
                and all(o.subscription.get_publisher_count() >= 1 for o in self.out.values()))

    @property
    def count(self):
        return min(len(o) for o in self.out.values())

    def arrays(self):
        """Stamps, orientation and error (w, x, y, z), tilt of the outputs."""
        msgs = {name: [deserialize_message(d, cls) for d in self.out[name]]
                for name, cls in OUTPUTS}
        stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                           for m in msgs['platform/tilt']])
        q = [np.array([[m.quaternion.w, m.quaternion.x, m.quaternion.y, m.quaternion.z]
                       for m in msgs[name]]) for name in ('platform/orientation',
                                                          'platform/error')]
        tilt = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in msgs['platform/tilt']])
        return stamps, q[0], q[1], tilt


def send_in_lock_step(nodes, messages):
    """
    Send message i to each node until its output comes back, then message i + 1.

    The inputs are best effort (sensor QoS): a sample lost on the way is sent again; the
    outputs are reliable, so a processed sample is not sent twice (were it, the gate would
    reject it as a duplicate).
    """
    for i in range(len(messages[0])):
        for _attempt in range(20):
            waiting = [k for k, node in enumerate(nodes) if node.count <= i]
            if not waiting:
                break
            for k in waiting:
                nodes[k].pub.publish(messages[k][i])
            try:
                wait_for(lambda: all(node.count > i for node in nodes), 0.5, f'output {i}')
            except AssertionError:
                continue
        for node in nodes:
            assert node.count == i + 1, f'{node.ns}: sample {i} got no output\n' + \
                node.proc.logs()


def test_odometry_and_gnss_twist_nodes_match_the_twist_node(tmp_path, ros, launch):
    params = tmp_path / 'params.yaml'
    params.write_text(PARAMS)
    bag = tmp_path / 'robot_recording'
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    nodes = [Node(ros, launch, 'twist', params), Node(ros, launch, 'twist_with_covariance',
                                                      params),
             Node(ros, launch, 'odometry', params, bag)]
    wait_for(lambda: all(node.matched() for node in nodes), START_S, 'the nodes to match')
    stamps, attitude, body = robot_motion()
    enu = attitude.apply(body)
    quaternions = attitude.as_quat()
    odometry = [odometry_message(ns, q, v) for ns, q, v in zip(stamps, quaternions, body)]
    messages = [[twist_message(ns, v) for ns, v in zip(stamps, enu)],
                [gnss_message(ns, v) for ns, v in zip(stamps, enu)],
                [big_endian(m) if i % 7 == 3 else m for i, m in enumerate(odometry)]]
    send_in_lock_step(nodes, messages)

    got = [node.arrays() for node in nodes]
    for other in got[1:]:
        np.testing.assert_array_equal(other[0], got[0][0])
        for x, y in zip(other[1:], got[0][1:]):
            np.testing.assert_allclose(x, y, rtol=0, atol=TOL)
    values = load_params_file(params)
    ref = simulate(core_params(values), (stamps - stamps[0]) / 1e9, enu)
    np.testing.assert_array_equal(got[2][0], stamps)
    np.testing.assert_allclose(got[2][1], ref.orientation, rtol=0, atol=TOL)
    np.testing.assert_allclose(got[2][2], ref.error, rtol=0, atol=TOL)
    np.testing.assert_allclose(got[2][3], ref.error_angles, rtol=0, atol=TOL)
    assert np.abs(ref.error_angles).max() > 1e-3     # the platform moved
    wrong = simulate(core_params(values), (stamps - stamps[0]) / 1e9, body)
    assert np.abs(wrong.error_angles - ref.error_angles).max() > 1e-4  # rotation matters

    # unusable orientations on the odometry node: rejected, counted, worded; no output
    robot = nodes[2]
    later = int(stamps[-1]) + STEP_NS
    bad = [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.01), (np.nan, 0.0, 0.0, 1.0)]
    for k, q in enumerate(bad):
        robot.pub.publish(odometry_message(later + k * STEP_NS, q, body[0]))

    def rejected():
        return next((values_of(d) for d in reversed(diagnostics)
                     if d.status[0].name.startswith(robot.name)
                     and int(values_of(d).get('rejected_orientation', 0)) >= 3), None)
    try:
        diag = wait_for(rejected, 10.0, 'three rejected orientations')
    except AssertionError:      # best effort: a lost one is sent again (a duplicate would be
        for k, q in enumerate(bad):                     # rejected for its orientation too)
            robot.pub.publish(odometry_message(later + k * STEP_NS, q, body[0]))
        diag = wait_for(rejected, 10.0, 'three rejected orientations')
    assert 'orientation has norm' in diag['last_rejection']
    assert 'not a unit quaternion within 0.001' in diag['last_rejection']
    assert diag['accepted'] == str(N) and diag['published'] == str(N)
    assert int(diag['rejected_total']) >= 3
    assert robot.count == N
    for node in nodes:
        assert node.proc.stop() == 0, node.proc.logs()
    assert 'rejected at t=' in robot.proc.stderr() + robot.proc.stdout()

    # the recording holds the odometry as received; its replay publishes the same bytes
    info = BagReader(bag).info()
    assert info.topics['/odometry/base/velocity'].type == 'nav_msgs/msg/Odometry'
    out = tmp_path / 'replayed'
    summary = replay(bag, out, values, velocity_topic='/odometry/base/velocity',
                     progress=False)
    assert summary.states == N and summary.counters['rejected_orientation'] >= 3
    replayed = {}
    for topic, _, _, data in BagReader(out).raw_messages(['/' + n for n, _ in OUTPUTS]):
        replayed.setdefault(topic[1:], []).append(data)
    for name, _ in OUTPUTS:
        assert replayed[name] == list(robot.out[name]), f'{name}: live and replay differ'
