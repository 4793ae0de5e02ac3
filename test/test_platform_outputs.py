"""
The outputs a ROS stack reads: platform/imu (sensor_msgs/Imu, REP 145) and /tf in bags.

* ``simulate()`` returns the platform's absolute angular velocity and the specific force at
  the pivot in platform axes: (0, 0, +g) and 0 for a level platform at rest with
  ``earth_rate: 0``; the horizontal Earth rate U cos φ at rest on the rotating Earth (the
  azimuth-free platform does not turn about the vertical); and, on a moving base, what the
  first-order reference computes (test_instrument_errors).
* The replay writes ``/platform/imu`` with those numbers, the orientation of
  ``/platform/orientation``, frame ``platform_frame_id`` and the covariance diagonals of the
  parameters (-1 in element 0 for "not provided"), and ``/tf`` (tf2_msgs/msg/TFMessage with
  its full ros2msg schema) read by rosbags with its Jazzy typestore; ``--no-tf`` leaves it out.
"""
from __future__ import annotations

import math

from gyro_platform import simulate
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.writer import BagWriter
from gyro_platform.cli import main
from gyro_platform.config import core_params, node_values
from gyro_platform.replay import replay
from mcap.reader import make_reader
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Imu

G, U = 9.81, 7.292115e-5
N = 200


def test_level_at_rest_reads_g_up_and_no_rate():
    t = np.arange(0.0, 100.0, 1.0)
    v = np.zeros((len(t), 3))
    r = simulate({'earth_rate': 0.0}, t, v, v)
    assert np.array_equal(r.specific_force, np.tile([0.0, 0.0, G], (len(t), 1)))
    assert np.array_equal(r.angular_velocity, np.zeros((len(t), 3)))


def test_at_rest_on_the_rotating_earth_the_gyros_read_the_horizontal_earth_rate():
    """|ω| = U cos φ, ω_z = 0 (azimuth free); f = g less the centripetal part, tilted 0."""
    lat = 48.0
    t = np.arange(0.0, 3600.0, 10.0)
    v = np.zeros((len(t), 3))
    r = simulate({'system': 'schuler_pendulum', 'initial_latitude': lat}, t, v, v)
    c = math.cos(math.radians(lat))
    assert np.linalg.norm(r.angular_velocity, axis=1) == pytest.approx(U * c, rel=1e-9)
    assert np.max(np.abs(r.angular_velocity[:, 2])) < 1e-15
    up = G - U * U * 6_371_000.0 * c * c
    assert r.specific_force[:, 2] == pytest.approx(up, rel=1e-12)


def moving_bag(path):
    """Write a turning base at 100 Hz (TwistStamped only), epoch stamps."""
    from geometry_msgs.msg import TwistStamped
    with BagWriter(path) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped')
        for i in range(N):
            ns = 1_700_000_000_000_000_000 + i * 10_000_000
            m = TwistStamped()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            m.header.frame_id = 'enu'
            tt = i * 0.01
            m.twist.linear.x, m.twist.linear.y = 15 * math.cos(0.5 * tt), 15 * math.sin(0.5 * tt)
            w.write('/base/velocity', m, ns)
    return path


@pytest.fixture(scope='module')
def replayed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('outputs')
    bag = moving_bag(tmp / 'input')
    params = {'initial_latitude': 30.0, 'platform_frame_id': 'imu_link',
              'imu_angular_velocity_covariance': -1.0, 'initial_error': [1e-3, 0.0, 0.0]}
    replay(bag, tmp / 'out', params, progress=False)
    return tmp, bag, params


def test_imu_carries_orientation_rate_and_specific_force(replayed):
    tmp, bag, params = replayed
    msgs = {}
    for topic, _, _, data in BagReader(tmp / 'out').raw_messages(
            ['/platform/imu', '/platform/orientation']):
        msgs.setdefault(topic, []).append(data)
    imu = [deserialize_message(d, Imu) for d in msgs['/platform/imu']]
    assert len(imu) == N
    from geometry_msgs.msg import QuaternionStamped
    ori = [deserialize_message(d, QuaternionStamped) for d in msgs['/platform/orientation']]
    t = np.arange(N) * 10_000_000 / 1e9            # the sample times as the gate makes them
    tt = np.arange(N) * 0.01                        # as the bag's velocities were made
    vel = np.stack([15 * np.cos(0.5 * tt), 15 * np.sin(0.5 * tt), 0 * tt], axis=1)
    ref = simulate(core_params(node_values(params)), t, vel)
    for k, (m, o) in enumerate(zip(imu, ori)):
        assert m.header.frame_id == 'imu_link' and m.header.stamp == o.header.stamp
        assert m.orientation == o.quaternion
        w, f = m.angular_velocity, m.linear_acceleration
        assert [w.x, w.y, w.z] == ref.angular_velocity[k].tolist()
        assert [f.x, f.y, f.z] == ref.specific_force[k].tolist()
    m = imu[-1]
    assert list(m.orientation_covariance) == [1e-18, 0, 0, 0, 1e-18, 0, 0, 0, 1e-18]
    assert list(m.angular_velocity_covariance) == [-1.0] + [0.0] * 8        # not provided
    assert list(m.linear_acceleration_covariance) == [1e-12, 0, 0, 0, 1e-12, 0, 0, 0, 1e-12]
    # the base turns on a circle at 7.5 m/s²: the accelerometers feel it (and g)
    assert abs(m.linear_acceleration.z - G) < 0.1 and np.hypot(
        m.linear_acceleration.x, m.linear_acceleration.y) > 1.0


def test_tf_is_read_by_rosbags_jazzy_typestore(replayed):
    tmp, _, params = replayed
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([tmp / 'out'], default_typestore=store) as reader:
        conns = [c for c in reader.connections if c.topic == '/tf']
        assert len(conns) == 1 and conns[0].msgtype == 'tf2_msgs/msg/TFMessage'
        tfs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
        oris = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(
            [c for c in reader.connections if c.topic == '/platform/orientation'])]
    assert len(tfs) == len(oris) == N
    for tf, o in zip(tfs, oris):
        (x,) = tf.transforms
        assert x.header.frame_id == 'enu' and x.child_frame_id == 'imu_link'
        assert (x.header.stamp.sec, x.header.stamp.nanosec) == (o.header.stamp.sec,
                                                                o.header.stamp.nanosec)
        r = x.transform.rotation
        assert (r.x, r.y, r.z, r.w) == (o.quaternion.x, o.quaternion.y, o.quaternion.z,
                                        o.quaternion.w)
        assert (x.transform.translation.x, x.transform.translation.y,
                x.transform.translation.z) == (0.0, 0.0, 0.0)
    # the schema is the full ros2msg text, its dependency geometry_msgs/TransformStamped too
    with open(tmp / 'out' / 'out_0.mcap', 'rb') as f:
        schemas = make_reader(f).get_summary().schemas
    (schema,) = [s for s in schemas.values() if s.name == 'tf2_msgs/msg/TFMessage']
    text = schema.data.decode()
    assert schema.encoding == 'ros2msg'
    assert text.startswith('geometry_msgs/TransformStamped[] transforms\n')
    assert 'MSG: geometry_msgs/TransformStamped\n' in text and 'MSG: std_msgs/Header\n' in text


def test_no_tf(replayed, tmp_path):
    _, bag, _ = replayed
    assert main(['replay', str(bag), '-o', str(tmp_path / 'no_tf'), '--no-tf', '-q']) == 0
    topics = BagReader(tmp_path / 'no_tf').info().topics
    assert '/tf' not in topics and topics['/platform/imu'].count == N
