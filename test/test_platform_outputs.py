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
from gyro_platform.bag_replay import replay
from gyro_platform.cli import main
from gyro_platform.node_parameters import core_params, node_values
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


def stationary_bag(path, seconds, rate_hz=1.0, frames=None):
    """Write a base at rest (TwistStamped, frame 'enu' unless ``frames`` says per sample)."""
    from geometry_msgs.msg import TwistStamped
    with BagWriter(path) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped')
        for i in range(int(seconds * rate_hz) + 1):
            ns = 1_700_000_000_000_000_000 + i * int(1e9 / rate_hz)
            m = TwistStamped()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            m.header.frame_id = 'enu' if frames is None else frames(i)
            w.write('/base/velocity', m, ns)
    return path


def vectors(path, topic):
    """(frame ids, stamps ns, (N, 3) vectors) of a Vector3Stamped topic of a bag."""
    from geometry_msgs.msg import Vector3Stamped
    msgs = [deserialize_message(d, Vector3Stamped)
            for _, _, _, d in BagReader(path).raw_messages([topic])]
    return ({m.header.frame_id for m in msgs},
            np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs]),
            np.array([[m.vector.x, m.vector.y, m.vector.z] for m in msgs]))


@pytest.fixture(scope='module')
def ins_six_hours(tmp_path_factory):
    """ins_platform at 45° N at rest for 6 h (1 Hz): its ideal axes turn -63.6° from ENU."""
    tmp = tmp_path_factory.mktemp('tilt_enu')
    bag = stationary_bag(tmp / 'input', 6 * 3600.0)
    params = {'system': 'ins_platform', 'initial_latitude': 45.0,
              'initial_error': [1.0e-4, 0.0, 0.0]}
    replay(bag, tmp / 'out', params, progress=False)
    return tmp / 'out'


def test_tilt_enu_is_the_tilt_about_east_and_north_of_the_orientation(ins_six_hours):
    """
    platform/tilt_enu against the orientation output: the platform's z axis in ENU.

    z = R(q) e3 = (z_E, z_N, z_U); a tilt θ about the horizontal axis (m_E, m_N) puts it at
    (sin θ m_N, -sin θ m_E, cos θ), so θ m_E = -θ z_N / h, θ m_N = θ z_E / h with
    h = hypot(z_E, z_N), θ = atan2(h, z_U) (docs/physics.md §2.3).  Tolerance 1e-15 rad
    absolute on tilts of 1e-4 rad (both are a few float operations on the same quaternion).
    The ideal-axes tilt is that vector turned by the ideal azimuth, which for the azimuth-free
    platform at rest runs at -U sin φ: checked to 1e-9 rad over the 6 h (a turn of 63.6°).
    """
    from geometry_msgs.msg import QuaternionStamped
    out = ins_six_hours
    frames, ns, enu = vectors(out, '/platform/tilt_enu')
    ideal_frames, ns_ideal, ideal = vectors(out, '/platform/tilt')
    assert frames == {'enu'} and ideal_frames == {'platform_ideal'}
    assert np.array_equal(ns, ns_ideal) and len(ns) == 6 * 3600 + 1
    ori = [deserialize_message(d, QuaternionStamped).quaternion
           for _, _, _, d in BagReader(out).raw_messages(['/platform/orientation'])]
    x, y, z, w = (np.array([getattr(q, c) for q in ori]) for c in 'xyzw')
    z_e, z_n, z_u = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)
    h = np.hypot(z_e, z_n)
    theta = np.arctan2(h, z_u)
    np.testing.assert_allclose(enu[:, 0], -theta * z_n / h, rtol=0, atol=1e-15)
    np.testing.assert_allclose(enu[:, 1], theta * z_e / h, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(enu[:, 2], ideal[:, 2])      # the azimuth error: shared z
    np.testing.assert_allclose(np.hypot(enu[:, 0], enu[:, 1]),
                               np.hypot(ideal[:, 0], ideal[:, 1]), rtol=1e-12, atol=0)
    t = (ns - ns[0]) / 1e9
    psi_id = -U * math.sin(math.radians(45.0)) * t
    turned = np.angle((ideal[:, 0] + 1j * ideal[:, 1]) * np.exp(1j * psi_id)
                      / (enu[:, 0] + 1j * enu[:, 1]))
    assert np.max(np.abs(turned)) < 1e-9
    assert abs(psi_id[-1]) > math.radians(60)         # the frames really part
    # the figures: at 6000 s the ideal-axes tilt and the tilt about east and north
    k = 6000
    arcmin = 180 * 60 / math.pi
    print('t=6000 s: tilt (ideal axes)', np.round(ideal[k, :2] * arcmin, 3),
          'tilt_enu', np.round(enu[k, :2] * arcmin, 3), 'arcmin')
    # turned by ψ_id(6000 s) = 17.7°: apart by 2 sin(ψ/2) = 0.31 of the tilt
    assert np.hypot(*(ideal[k, :2] - enu[k, :2])) > 0.3 * np.hypot(*ideal[k, :2])


def test_error_quaternion_names_the_ideal_frame_as_its_parent(ins_six_hours):
    """platform/error = ideal -> platform: orientation = q_z(ψ_id) ∘ error, ψ_id = -U sin φ t."""
    from geometry_msgs.msg import QuaternionStamped
    out = ins_six_hours
    msgs = {topic: [deserialize_message(d, QuaternionStamped)
                    for _, _, _, d in BagReader(out).raw_messages([topic])]
            for topic in ('/platform/error', '/platform/orientation')}
    assert {m.header.frame_id for m in msgs['/platform/error']} == {'platform_ideal'}
    assert {m.header.frame_id for m in msgs['/platform/orientation']} == {'enu'}
    k = len(msgs['/platform/error']) - 1
    e, o = msgs['/platform/error'][k].quaternion, msgs['/platform/orientation'][k].quaternion
    psi = -U * math.sin(math.radians(45.0)) * k
    c, s = math.cos(psi / 2), math.sin(psi / 2)
    # (c, 0, 0, s) ∘ (e.w, e.x, e.y, e.z), Hamilton product, scalar first
    prod = np.array([c * e.w - s * e.z, c * e.x - s * e.y, c * e.y + s * e.x, c * e.z + s * e.w])
    got = np.array([o.w, o.x, o.y, o.z])
    assert min(np.max(np.abs(prod - got)), np.max(np.abs(prod + got))) < 1e-9
