"""
Velocity inputs in the replay: each message type gives what the same motion as TwistStamped does.

The bags are written by rosbags' own Writer (MCAP storage), with the messages as other drivers
fill them: a GNSS receiver's ``TwistWithCovarianceStamped`` (ENU, with covariance) and a robot's
``/odom`` (``nav_msgs/Odometry``: frame ``odom``, ``child_frame_id`` ``base_link``, the twist in
base_link axes, pose and twist covariances) of a yawing robot rolling and pitching on uneven
ground, beside its ``/tf`` and ``/joint_states``.  Each replays with one command, its type
detected from the bag, and gives one output per velocity message, equal within 1e-12 to the
replay of the same motion published as ``TwistStamped`` and to ``simulate()`` on the motion
converted by hand (scipy's rotations, not the package's).
"""
from gyro_platform import simulate
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.writer import PARAMETERS_KEY
from gyro_platform.bag_replay import replay
from gyro_platform.bag_report import report
from gyro_platform.cli import main
from gyro_platform.node_parameters import core_params, load_params_file, node_values
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from scipy.spatial.transform import Rotation
import yaml

N = 400
STEP_NS = 20_000_000                    # 50 Hz, as a wheel odometry publishes
T0_NS = 1_700_000_000_000_000_000
TOL = 1e-12
PARAMS = """gyro_platform_node:
  ros__parameters:
    system: physical_pendulum
    equatorial_inertia: 10.0
    polar_inertia: 5.0
    max_step: 0.005
    initial_latitude: 45.0
    initial_longitude: 7.5
    initial_error: [2.0e-4, -1.0e-4, 5.0e-5]
"""
TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
PLATFORM = ('/platform/orientation', '/platform/error', '/platform/tilt')


# ---------------------------------------------------------------- the motion and its bags
def robot_motion(n=N):
    """Stamps, the attitude (base_link -> ENU-aligned odom) and the body twist of a robot."""
    t = np.arange(n) * STEP_NS / 1e9
    yaw = 0.3 + 0.4 * t + 0.2 * np.sin(0.7 * t)
    pitch, roll = 0.03 * np.sin(1.3 * t), 0.02 * np.cos(1.1 * t)
    attitude = Rotation.from_euler('ZYX', np.stack([yaw, pitch, roll], 1))
    body = np.stack([1.5 + 0.5 * np.sin(0.5 * t), 0.05 * np.cos(0.9 * t),
                     0.01 * np.sin(2.0 * t)], 1)
    return T0_NS + np.arange(n, dtype=np.int64) * STEP_NS, attitude, body


def header(ns, frame):
    return T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=int(ns // 10**9), nanosec=int(ns % 10**9)),
        frame_id=frame)


def vector3(v):
    return T['geometry_msgs/msg/Vector3'](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def twist(linear):
    return T['geometry_msgs/msg/Twist'](linear=vector3(linear), angular=vector3((0, 0, 0.4)))


def covariance(scale):
    return np.diag(np.full(6, scale)).ravel().astype(np.float64)


def odometry_message(ns, q, body, position=(0.0, 0.0, 0.0)):
    """Make an Odometry as a wheeled robot's driver fills it."""
    pose = T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=float(position[0]), y=float(position[1]),
                                              z=float(position[2])),
        orientation=T['geometry_msgs/msg/Quaternion'](x=float(q[0]), y=float(q[1]),
                                                      z=float(q[2]), w=float(q[3])))
    return T['nav_msgs/msg/Odometry'](
        header=header(ns, 'odom'), child_frame_id='base_link',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=covariance(0.01)),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](
            twist=twist(body), covariance=covariance(0.002)))


def write_robot_bag(path, stamps, quaternions, body, big_endian_every=0):
    """Write a robot's recording: /odom, /tf (odom -> base_link), /joint_states; rosbags MCAP."""
    odom_type, tf_type = 'nav_msgs/msg/Odometry', 'tf2_msgs/msg/TFMessage'
    joints_type = 'sensor_msgs/msg/JointState'
    position = np.zeros(3)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        c_odom = writer.add_connection('/odom', odom_type, typestore=TS)
        c_tf = writer.add_connection('/tf', tf_type, typestore=TS)
        c_joints = writer.add_connection('/joint_states', joints_type, typestore=TS)
        for k, (ns, q, v) in enumerate(zip(stamps, quaternions, body)):
            ns = int(ns)
            joints = T[joints_type](header=header(ns, ''), name=['left_wheel', 'right_wheel'],
                                    position=np.array([0.1 * k, 0.1 * k]),
                                    velocity=np.array([v[0] / 0.1, v[0] / 0.1]),
                                    effort=np.zeros(2))
            writer.write(c_joints, ns, TS.serialize_cdr(joints, joints_type))
            msg = odometry_message(ns, q, v, position)
            little = k % big_endian_every != 0 if big_endian_every else True
            writer.write(c_odom, ns, TS.serialize_cdr(msg, odom_type, little_endian=little))
            tf = T[tf_type](transforms=[T['geometry_msgs/msg/TransformStamped'](
                header=header(ns, 'odom'), child_frame_id='base_link',
                transform=T['geometry_msgs/msg/Transform'](
                    translation=vector3(position), rotation=msg.pose.pose.orientation))])
            writer.write(c_tf, ns, TS.serialize_cdr(tf, tf_type))
            if np.all(np.isfinite(q)) and np.linalg.norm(q) > 0:      # the driver's pose
                position = position + Rotation.from_quat(q).apply(v) * STEP_NS / 1e9
    return path


def write_enu_bag(path, topic, msg_type, stamps, velocity, acceleration=None):
    """ENU velocity as TwistStamped or TwistWithCovarianceStamped (a GNSS receiver's)."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(topic, msg_type, typestore=TS)
        conn_a = (writer.add_connection('/base/acceleration', 'geometry_msgs/msg/AccelStamped',
                                        typestore=TS) if acceleration is not None else None)
        for k, (ns, v) in enumerate(zip(stamps, velocity)):
            ns = int(ns)
            if msg_type.endswith('TwistStamped'):
                msg = T[msg_type](header=header(ns, 'enu'), twist=twist(v))
            else:
                msg = T[msg_type](header=header(ns, 'gps'), twist=T[
                    'geometry_msgs/msg/TwistWithCovariance'](twist=twist(v),
                                                             covariance=covariance(0.05)))
            writer.write(conn, ns, TS.serialize_cdr(msg, msg_type))
            if conn_a is not None:
                a = T['geometry_msgs/msg/AccelStamped'](
                    header=header(ns, 'enu'), accel=T['geometry_msgs/msg/Accel'](
                        linear=vector3(acceleration[k]), angular=vector3((0, 0, 0))))
                writer.write(conn_a, ns, TS.serialize_cdr(a, 'geometry_msgs/msg/AccelStamped'))
    return path


def heading(deg):
    return Rotation.from_euler('z', deg, degrees=True)


def outputs(bag):
    """(stamps ns, orientation (w, x, y, z), error (w, x, y, z), tilt) of a replayed bag."""
    got = {topic: [] for topic in PLATFORM}
    for topic, _, _, m in BagReader(bag).messages(PLATFORM):
        got[topic].append(m)
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                       for m in got['/platform/tilt']], dtype=np.int64)
    quat = [np.array([[m.quaternion.w, m.quaternion.x, m.quaternion.y, m.quaternion.z]
                      for m in got[topic]]) for topic in PLATFORM[:2]]
    tilt = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in got['/platform/tilt']])
    return stamps, quat[0], quat[1], tilt


def assert_same_outputs(a, b, tol=TOL):
    np.testing.assert_array_equal(a[0], b[0])
    for x, y in zip(a[1:], b[1:]):
        np.testing.assert_allclose(x, y, rtol=0, atol=tol)


def assert_equals_simulate(out, values, stamps, velocity, acceleration=None):
    ref = simulate(core_params(values), (stamps - stamps[0]) / 1e9, velocity, acceleration)
    got = outputs(out)
    np.testing.assert_array_equal(got[0], stamps)
    np.testing.assert_allclose(got[1], ref.orientation, rtol=0, atol=TOL)
    np.testing.assert_allclose(got[2], ref.error, rtol=0, atol=TOL)
    np.testing.assert_allclose(got[3], ref.error_angles, rtol=0, atol=TOL)
    return ref


def by_hand(bag, topic='/odom', heading_deg=0.0):
    """Stamps and ENU velocity of a bag's Odometry, read and rotated with rosbags and scipy."""
    stamps, enu = [], []
    with AnyReader([bag], default_typestore=TS) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            o, v = m.pose.pose.orientation, m.twist.twist.linear
            q = np.array([o.x, o.y, o.z, o.w])
            if not (np.all(np.isfinite(q)) and abs(np.linalg.norm(q) - 1.0) <= 1e-3):
                continue                       # the documented rule: rejected
            stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
            enu.append(heading(heading_deg).apply(Rotation.from_quat(q).apply(
                [v.x, v.y, v.z])))
    return np.array(stamps, dtype=np.int64), np.array(enu)


@pytest.fixture(scope='module')
def motion():
    return robot_motion()


@pytest.fixture(scope='module')
def twist_replay(tmp_path_factory, motion):
    """Replay the reference: the motion as TwistStamped ENU on /base/velocity."""
    stamps, attitude, body = motion
    d = tmp_path_factory.mktemp('twist')
    bag = write_enu_bag(d / 'in', '/base/velocity', 'geometry_msgs/msg/TwistStamped', stamps,
                        attitude.apply(body))
    params = d / 'params.yaml'
    params.write_text(PARAMS)
    replay(bag, d / 'out', load_params_file(params), progress=False)
    return outputs(d / 'out')


# ---------------------------------------------------------------- the tests
def test_a_robots_odometry_bag_replays_with_one_command(tmp_path, motion, twist_replay, capsys):
    """Done-when: a robot's /odom (rosbags MCAP) replays with one command, as simulate()."""
    stamps, attitude, body = motion
    bag = write_robot_bag(tmp_path / 'robot', stamps, attitude.as_quat(), body)
    params = tmp_path / 'params.yaml'
    params.write_text(PARAMS)
    out = tmp_path / 'out'
    assert main(['replay', str(bag), '--params', str(params), '-o', str(out),
                 '--velocity-topic', '/odom']) == 0
    assert f'{N} input samples -> {N} platform states' in capsys.readouterr().out
    info = BagReader(out).info()
    # the robot's /tf is copied apart, as /input/tf; /tf holds the platform's transforms
    assert {k: v.count for k, v in info.topics.items()} == {
        '/odom': N, '/tf': N, '/input/tf': N, '/joint_states': N, '/platform/orientation': N,
        '/platform/error': N, '/platform/tilt': N, '/platform/imu': N, '/platform/tilt_enu': N}
    assert info.topics['/odom'].type == 'nav_msgs/msg/Odometry'
    stored = yaml.safe_load(BagReader(out).custom_data()[PARAMETERS_KEY])
    assert stored['velocity_input'] == 'odometry' and stored['odometry_heading'] == 0.0
    # one output per odometry message, equal to simulate() on the motion converted by hand
    hand_stamps, enu = by_hand(bag)
    assert len(hand_stamps) == N
    values = load_params_file(params)
    ref = assert_equals_simulate(out, values, hand_stamps, enu)
    # ... and to the same motion published as TwistStamped
    assert_same_outputs(outputs(out), twist_replay)
    # the comparison can fail: the body twist taken as ENU gives another platform
    wrong = simulate(core_params(values), (hand_stamps - hand_stamps[0]) / 1e9, body)
    assert np.abs(wrong.error_angles - ref.error_angles).max() > 1e-4
    assert np.abs(ref.error_angles).max() > 1e-3     # the platform moved


def test_gnss_twist_with_covariance_matches_twist(tmp_path, motion, twist_replay, capsys):
    stamps, attitude, body = motion
    bag = write_enu_bag(tmp_path / 'gnss', '/gps/vel',
                        'geometry_msgs/msg/TwistWithCovarianceStamped', stamps,
                        attitude.apply(body))
    params = tmp_path / 'params.yaml'
    params.write_text(PARAMS + '    input_frame_id: gps\n')    # the antenna frame, ENU twist
    out = tmp_path / 'out'
    assert main(['replay', str(bag), '--params', str(params), '-o', str(out), '-q',
                 '--velocity-topic', '/gps/vel']) == 0
    assert_same_outputs(outputs(out), twist_replay)
    stored = yaml.safe_load(BagReader(out).custom_data()[PARAMETERS_KEY])
    assert stored['velocity_input'] == 'twist_with_covariance'


def test_odometry_heading_and_acceleration(tmp_path, motion):
    """An odom frame 30 deg north of east, with odometry_heading: 30; paired accelerations."""
    stamps, attitude, body = motion
    h = 30.0
    enu = attitude.apply(body)
    acc = np.gradient(enu, STEP_NS / 1e9, axis=0)
    values = node_values({**load_params_yaml(), 'odometry_heading': h})
    # the odom frame's attitude: ENU attitude turned back by the heading
    odom_attitude = heading(-h) * attitude
    robot = write_robot_bag(tmp_path / 'robot', stamps, odom_attitude.as_quat(), body)
    with_acc = tmp_path / 'with_acc'
    # the robot's odometry with the ENU acceleration of another source beside it
    merge_acceleration(robot, with_acc, stamps, acc)
    replay(with_acc, tmp_path / 'odom_out', values, velocity_topic='/odom', progress=False)
    twist = write_enu_bag(tmp_path / 'twist', '/base/velocity',
                          'geometry_msgs/msg/TwistStamped', stamps, enu, acc)
    replay(twist, tmp_path / 'twist_out', values, progress=False)
    got = outputs(tmp_path / 'odom_out')
    assert len(got[0]) == N
    assert_same_outputs(got, outputs(tmp_path / 'twist_out'))
    hand_stamps, hand = by_hand(with_acc, heading_deg=h)
    assert_equals_simulate(tmp_path / 'odom_out', values, hand_stamps, hand, acc)
    # without the heading the same bag is another motion
    replay(with_acc, tmp_path / 'no_heading', node_values(load_params_yaml()),
           velocity_topic='/odom', progress=False)
    assert np.abs(outputs(tmp_path / 'no_heading')[3] - got[3]).max() > 1e-6


def test_big_endian_odometry_goes_through_rclpy_with_the_same_result(tmp_path, motion):
    stamps, attitude, body = motion
    little = write_robot_bag(tmp_path / 'le', stamps, attitude.as_quat(), body)
    mixed = write_robot_bag(tmp_path / 'mixed', stamps, attitude.as_quat(), body,
                            big_endian_every=3)
    values = node_values(load_params_yaml())
    for bag in (little, mixed):
        s = replay(bag, tmp_path / (bag.name + '_out'), values, velocity_topic='/odom',
                   progress=False)
        assert s.states == N and not s.undecodable
    a = dict_of_bytes(tmp_path / 'le_out')
    b = dict_of_bytes(tmp_path / 'mixed_out')
    for topic in PLATFORM:
        assert a[topic] == b[topic], topic


def test_unusable_orientations_are_rejected_and_counted(tmp_path, motion, capsys):
    """
    Quaternions not finite or off unit norm by more than 1e-3: rejected_orientation.

    A driver that leaves the pose empty (0, 0, 0, 0), one off by 1 %, NaN and Inf; within the
    tolerance (off by 5e-4) the quaternion is normalised and the sample taken.
    """
    stamps, attitude, body = motion
    q = attitude.as_quat()
    q[10] = 0.0
    q[50] *= 1.01
    q[51] *= 0.99
    q[90] = (np.nan, 0.0, 0.0, 1.0)
    q[91] = (0.0, 0.0, np.inf, 1.0)
    q[120] *= 1 + 5e-4                      # normalised, accepted
    q[121] *= 1 - 5e-4
    bag = write_robot_bag(tmp_path / 'robot', stamps, q, body)
    params = tmp_path / 'params.yaml'
    params.write_text(PARAMS)
    out = tmp_path / 'out'
    assert main(['replay', str(bag), '--params', str(params), '-o', str(out),
                 '--velocity-topic', '/odom']) == 0
    text = capsys.readouterr().out
    assert f'{N} input samples -> {N - 5} platform states' in text
    assert 'rejected_orientation=5' in text
    s = replay(bag, tmp_path / 'again', load_params_file(params), velocity_topic='/odom',
               progress=False)
    assert s.counters['rejected_orientation'] == 5 and s.counters['accepted'] == N - 5
    hand_stamps, enu = by_hand(bag)
    assert len(hand_stamps) == N - 5
    assert_equals_simulate(out, load_params_file(params), hand_stamps, enu)


def test_rejection_is_worded_in_the_gate():
    from gyro_platform.core.gate import BAD_ORIENTATION, Gate, VELOCITY
    gate = Gate({})
    gate.push(VELOCITY, 0, 1.0, 0.0, 0.0)
    gate.push(BAD_ORIENTATION, 10_000_000, 0.5, 0.0, 0.0)
    assert gate.counters['rejected_orientation'] == 1 and gate.rejected == 1
    assert gate.last_rejection == ('at t=0.010000000 s: odometry: pose orientation has norm 0.5, '
                                   'not a unit quaternion within 0.001 (or not finite)')
    gate.push(BAD_ORIENTATION, -1, 0.5, 0.0, 0.0)           # before 1970: the stamp first
    assert gate.counters['rejected_stamp'] == 1 and gate.counters['rejected_orientation'] == 1


def test_a_velocity_topic_of_another_type_is_a_clear_error(tmp_path, capsys):
    imu_type = 'sensor_msgs/msg/Imu'
    with Writer(tmp_path / 'imu', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/imu', imu_type, typestore=TS)
        writer.write(conn, 1, TS.serialize_cdr(T[imu_type](
            header=header(1, 'imu'),
            orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.zeros(9), angular_velocity=vector3((0, 0, 0)),
            angular_velocity_covariance=np.zeros(9), linear_acceleration=vector3((0, 0, 0)),
            linear_acceleration_covariance=np.zeros(9)), imu_type))
    with pytest.raises(SystemExit) as exit_info:
        main(['replay', str(tmp_path / 'imu'), '-o', str(tmp_path / 'out'),
              '--velocity-topic', '/imu'])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1
    assert ("velocity topic '/imu' has type sensor_msgs/msg/Imu, expected "
            'geometry_msgs/msg/TwistStamped, geometry_msgs/msg/TwistWithCovarianceStamped or '
            'nav_msgs/msg/Odometry') in err
    assert not (tmp_path / 'out').exists()


def test_report_dead_reckons_the_odometry(tmp_path, motion):
    stamps, attitude, body = motion
    values = node_values({**load_params_yaml(), 'odometry_heading': 90.0})
    robot = write_robot_bag(tmp_path / 'robot', stamps, (heading(-90.0) * attitude).as_quat(),
                            body)
    replay(robot, tmp_path / 'odom_out', values, velocity_topic='/odom', progress=False)
    twist = write_enu_bag(tmp_path / 'twist', '/base/velocity',
                          'geometry_msgs/msg/TwistStamped', stamps, attitude.apply(body))
    replay(twist, tmp_path / 'twist_out', values, progress=False)
    a = report(str(tmp_path / 'odom_out'), str(tmp_path / 'r1'), velocity_topic='/odom')
    b = report(str(tmp_path / 'twist_out'), str(tmp_path / 'r2'))
    assert a.track_source.startswith('/odom (dead-reckoned from 45, 7.5 deg)')
    assert a.samples == b.samples == N
    assert a.max_tilt == pytest.approx(b.max_tilt, abs=TOL)
    assert a.rms_tilt == pytest.approx(b.rms_tilt, abs=TOL)


# ---------------------------------------------------------------- helpers
def load_params_yaml():
    return yaml.safe_load(PARAMS)['gyro_platform_node']['ros__parameters']


def dict_of_bytes(bag):
    got = {}
    for topic, _, _, data in BagReader(bag).raw_messages(PLATFORM):
        got.setdefault(topic, []).append(data)
    return got


def merge_acceleration(robot, path, stamps, acc):
    """Copy a robot bag and add /base/acceleration (AccelStamped, ENU) at the odometry stamps."""
    accel_type = 'geometry_msgs/msg/AccelStamped'
    with AnyReader([robot], default_typestore=TS) as reader, \
            Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=TS)
                 for c in reader.connections}
        c_acc = writer.add_connection('/base/acceleration', accel_type, typestore=TS)
        k = 0
        for conn, ns, raw in reader.messages():
            writer.write(conns[conn.id], ns, raw)
            if conn.topic == '/odom':
                a = T[accel_type](header=header(int(stamps[k]), 'enu'),
                                  accel=T['geometry_msgs/msg/Accel'](
                                      linear=vector3(acc[k]), angular=vector3((0, 0, 0))))
                writer.write(c_acc, ns, TS.serialize_cdr(a, accel_type))
                k += 1
    return path


def test_campaign_base_motion_of_an_odometry_bag(tmp_path, motion):
    """``gyro-platform sweep --bag`` reads an Odometry velocity as the replay does."""
    from gyro_platform.campaign_runner import bag_motion
    stamps, attitude, body = motion
    robot = write_robot_bag(tmp_path / 'robot', stamps, (heading(-45.0) * attitude).as_quat(),
                            body, big_endian_every=4)
    m = bag_motion(str(robot), velocity_topic='/odom', odometry_heading=45.0)
    np.testing.assert_array_equal(m.t, stamps / 1e9)
    np.testing.assert_allclose(m.velocity, attitude.apply(body), rtol=0, atol=1e-12)
    assert m.source['odometry_heading'] == 45.0 and m.acceleration is None
    q = attitude.as_quat()
    q[7] = 0.0
    bad = write_robot_bag(tmp_path / 'bad', stamps, q, body)
    with pytest.raises(ValueError, match='norm 0, not a unit quaternion'):
        bag_motion(str(bad), velocity_topic='/odom')
    with pytest.raises(ValueError, match="topic '/tf' has type tf2_msgs/msg/TFMessage"):
        bag_motion(str(bad), velocity_topic='/tf')
