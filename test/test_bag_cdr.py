"""
The CDR kernels (gyro_platform.wire.cdr) against rclpy.serialization.

The velocity layouts: TwistWithCovarianceStamped, and Odometry rotated into ENU checked
against scipy's rotations; the quaternion tolerance; the rclpy path for big-endian payloads.
"""
from geometry_msgs.msg import (AccelStamped, QuaternionStamped, TwistStamped,
                               TwistWithCovarianceStamped, Vector3Stamped)
from gyro_platform.core.gate import QUATERNION_TOLERANCE
from gyro_platform.core.kernel.layout import O_ANG, O_ERR, O_ORI, OUT_SIZE
from gyro_platform.wire import cdr
from gyro_platform.wire.inputs import foreign_decoder
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import NavSatFix

FRAMES = ['', 'e', 'enu', 'abcdefg', 'abcdefgh', 'x' * 13, 'unicode-ä']


def decode(data: bytes, layout: int):
    return cdr.decode(np.frombuffer(data, dtype=np.uint8), layout)


@pytest.mark.parametrize('frame', FRAMES)
def test_platform_encoder_reads_back_equal(frame):
    """The platform messages: rclpy reads them back equal, and they are rclpy's length."""
    row = np.zeros(OUT_SIZE)
    row[O_ORI:O_ORI + 4] = 0.7, 0.1, -0.2, 1e-300     # (w, x, y, z)
    row[O_ERR:O_ERR + 4] = 1.0, 0.0, 2e-9, -3e-9
    row[O_ANG:O_ANG + 3] = 1.0 / 3.0, -2.5, 3.5e-12
    ns = -5_000_000_001       # a negative stamp: sec -6, nanosec 999999999
    ideal = 'i' + frame[::-1]       # the error and the tilt are in the ideal frame
    encoder = cdr.PlatformEncoder(frame, ideal_frame_id=ideal)
    for which, cls in ((cdr.ORIENTATION, QuaternionStamped), (cdr.ERROR, QuaternionStamped),
                       (cdr.TILT, Vector3Stamped), (cdr.TILT_ENU, Vector3Stamped)):
        data = encoder.encode(which, ns, row)
        msg = deserialize_message(data, cls)
        assert len(data) == len(serialize_message(msg))
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (-6, 999_999_999)
        assert msg.header.frame_id == (ideal if which in (cdr.ERROR, cdr.TILT) else frame)
        if which == cdr.TILT_ENU:
            continue        # its values: test_platform_outputs
        if cls is QuaternionStamped:
            q = msg.quaternion
            base = O_ORI if which == cdr.ORIENTATION else O_ERR
            assert (q.w, q.x, q.y, q.z) == tuple(row[base:base + 4])   # the order changes here
        else:
            assert (msg.vector.x, msg.vector.y, msg.vector.z) == tuple(row[O_ANG:O_ANG + 3])


@pytest.mark.parametrize('frame', FRAMES)
def test_decoders_match_rclpy(frame):
    for cls, field in ((TwistStamped, 'twist'), (AccelStamped, 'accel')):
        m = cls()
        m.header.frame_id = frame
        m.header.stamp.sec, m.header.stamp.nanosec = 7, 5
        lin = getattr(m, field).linear
        lin.x, lin.y, lin.z = 1.5, -1.0 / 3.0, 1e-300
        getattr(m, field).angular.x = 9.0
        assert decode(serialize_message(m), cdr.STAMPED_VECTOR) == (
            cdr.DECODED, 7_000_000_005, 1.5, -1.0 / 3.0, 1e-300)
    f = NavSatFix()
    f.header.frame_id = frame
    f.header.stamp.sec, f.header.stamp.nanosec = -3, 3
    f.status.status, f.status.service = -1, 3
    f.latitude, f.longitude, f.altitude = 45.25, -120.125, 9.0
    assert decode(serialize_message(f), cdr.NAVSATFIX) == (
        cdr.DECODED, -3 * 1_000_000_000 + 3, 45.25, -120.125, -1.0)


def test_other_encapsulations_and_damage():
    data = bytearray(serialize_message(TwistStamped()))
    data[1] = 0x00   # big-endian CDR: rclpy's to decode
    assert decode(bytes(data), cdr.STAMPED_VECTOR)[0] == cdr.FOREIGN
    good = serialize_message(TwistStamped())
    for damaged in (b'', good[:3], good[:15], good[:-1], good[:16] + b'\xff' * 4):
        assert decode(damaged, cdr.STAMPED_VECTOR)[0] == cdr.CORRUPT
    huge = bytearray(good)
    huge[12:16] = (2**32 - 1).to_bytes(4, 'little')   # a frame_id past the end
    assert decode(bytes(huge), cdr.STAMPED_VECTOR)[0] == cdr.CORRUPT


# ---------------------------------------------------------------- velocity inputs
def odometry(frame='odom', child='base_link', q=(0.0, 0.0, 0.0, 1.0), v=(1.0, 2.0, 3.0),
             stamp=(11, 22)):
    """Make an Odometry as a robot driver fills it: frames, pose, covariances, angular rates."""
    m = Odometry()
    m.header.frame_id, m.child_frame_id = frame, child
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = 12.5, -3.0, 0.1
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    m.pose.covariance = [0.01 * (i + 1) for i in range(36)]
    t = m.twist.twist
    t.linear.x, t.linear.y, t.linear.z = (float(c) for c in v)
    t.angular.x, t.angular.y, t.angular.z = 0.01, -0.02, 0.3
    m.twist.covariance = [1e-3 * (36 - i) for i in range(36)]
    return m


def random_unit_quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1)[:, None]


@pytest.mark.parametrize('frame', FRAMES)
def test_twist_with_covariance_decodes_its_linear_twist(frame):
    m = TwistWithCovarianceStamped()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = 1_700_000_000, 999_999_999
    lin = m.twist.twist.linear
    lin.x, lin.y, lin.z = 1.5, -1.0 / 3.0, 1e-300
    m.twist.twist.angular.z = 9.0
    m.twist.covariance = [float(i) for i in range(36)]
    data = serialize_message(m)
    assert decode(data, cdr.TWIST_WITH_COVARIANCE) == (
        cdr.DECODED, 1_700_000_000_999_999_999, 1.5, -1.0 / 3.0, 1e-300)
    assert decode(data[:-1], cdr.TWIST_WITH_COVARIANCE)[0] == cdr.CORRUPT   # covariance cut


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('child', ['', 'base_link', 'abc', 'robot_1/base_footprint'])
def test_odometry_twist_rotated_into_enu_as_scipy_does(frame, child):
    """The body twist rotated by the pose orientation, then by the odom frame's heading."""
    rng = np.random.default_rng(len(frame) * 31 + len(child))
    for q in random_unit_quaternions(rng, 20):
        v = rng.normal(scale=20.0, size=3)
        heading = float(rng.uniform(-360.0, 360.0))
        data = serialize_message(odometry(frame, child, q, v))
        rot = cdr.heading_rotation(heading)
        st, ns, *enu = cdr.decode(np.frombuffer(data, dtype=np.uint8), cdr.ODOMETRY, rot)
        assert (st, ns) == (cdr.DECODED, 11_000_000_022)
        expected = Rotation.from_euler('z', heading, degrees=True).apply(
            Rotation.from_quat(q).apply(v))               # scipy: (x, y, z, w)
        np.testing.assert_allclose(enu, expected, rtol=0, atol=1e-12)
        assert abs(np.linalg.norm(enu) - np.linalg.norm(v)) < 1e-12


def test_odometry_identity_and_exact_headings_leave_the_twist_bit_for_bit():
    v = (1.0 / 3.0, -7.25, 1e-9)
    data = serialize_message(odometry(q=(0.0, 0.0, 0.0, 1.0), v=v))
    assert decode(data, cdr.ODOMETRY) == (cdr.DECODED, 11_000_000_022, *v)
    for heading, (e, n) in ((90.0, (7.25, 1.0 / 3.0)), (-90.0, (-7.25, -1.0 / 3.0)),
                            (180.0, (-1.0 / 3.0, 7.25)), (360.0, v[:2]), (-360.0, v[:2])):
        got = cdr.decode(np.frombuffer(data, dtype=np.uint8), cdr.ODOMETRY,
                         cdr.heading_rotation(heading))
        assert got == (cdr.DECODED, 11_000_000_022, e, n, v[2]), heading
    # a yaw of 90 degrees: the robot's x axis points north
    half = np.sqrt(0.5)
    st, _, e, n, u = decode(serialize_message(odometry(q=(0, 0, half, half), v=(2, 0, 0))),
                            cdr.ODOMETRY)
    assert st == cdr.DECODED and abs(e) < 1e-15 and abs(n - 2.0) < 1e-15 and u == 0.0


def test_odometry_quaternion_within_tolerance_is_normalised_else_rejected():
    rng = np.random.default_rng(5)
    q = random_unit_quaternions(rng, 1)[0]
    v = (3.0, -4.0, 0.5)
    unit = decode(serialize_message(odometry(q=q, v=v)), cdr.ODOMETRY)
    tol = QUATERNION_TOLERANCE
    for scale in (1 + 0.9 * tol, 1 - 0.9 * tol, 1 + 1e-9):
        got = decode(serialize_message(odometry(q=q * scale, v=v)), cdr.ODOMETRY)
        assert got[0] == cdr.DECODED
        np.testing.assert_allclose(got[2:], unit[2:], rtol=0, atol=1e-12)
    for scale in (1 + 1.1 * tol, 1 - 1.1 * tol, 0.0, 2.0):
        st, ns, norm, _, _ = decode(serialize_message(odometry(q=q * scale, v=v)), cdr.ODOMETRY)
        assert (st, ns) == (cdr.BAD_QUATERNION, 11_000_000_022)
        assert norm == pytest.approx(scale, abs=1e-12)
    for bad in ((np.nan, 0, 0, 1), (0, np.inf, 0, 1), (0, 0, 0, -np.inf)):
        st, _, norm, _, _ = decode(serialize_message(odometry(q=bad, v=v)), cdr.ODOMETRY)
        assert st == cdr.BAD_QUATERNION and not np.isfinite(norm)
    # a bad twist with a good orientation is decoded: the gate counts it (rejected_nonfinite)
    st, _, e, n, u = decode(serialize_message(odometry(v=(np.nan, 1.0, 0.0))), cdr.ODOMETRY)
    assert st == cdr.DECODED and np.isnan(e)


def test_odometry_damage_and_other_encapsulations():
    good = serialize_message(odometry(frame='odom', child='base_link'))
    for damaged in (good[:15], good[:-1], good[:40], good[:16] + b'\xff' * 4):
        assert decode(damaged, cdr.ODOMETRY)[0] == cdr.CORRUPT
    child_len = bytearray(good)
    at = 16 + len('odom') + 1
    at = 4 + ((at - 4 + 3) & ~3)
    child_len[at:at + 4] = (2**32 - 1).to_bytes(4, 'little')   # child_frame_id past the end
    assert decode(bytes(child_len), cdr.ODOMETRY)[0] == cdr.CORRUPT


def test_foreign_decoder_reads_big_endian_as_the_kernel_reads_little_endian():
    """Big-endian CDR (rosbags writes it) goes through rclpy and then the same kernel."""
    from rosbags.typesys import get_typestore, Stores
    ts = get_typestore(Stores.ROS2_JAZZY)
    rng = np.random.default_rng(9)
    rot = cdr.heading_rotation(33.0)
    cases = [('nav_msgs/msg/Odometry', cdr.ODOMETRY,
              odometry(q=random_unit_quaternions(rng, 1)[0], v=(5.0, -1.0, 0.25))),
             ('nav_msgs/msg/Odometry', cdr.ODOMETRY, odometry(q=(0.0, 0.0, 0.0, 0.5))),
             ('geometry_msgs/msg/TwistStamped', cdr.STAMPED_VECTOR, TwistStamped()),
             ('sensor_msgs/msg/NavSatFix', cdr.NAVSATFIX, NavSatFix(latitude=45.0))]
    for msg_type, layout, msg in cases:
        little = serialize_message(msg)
        big = bytes(ts.serialize_cdr(ts.deserialize_cdr(little, msg_type), msg_type,
                                     little_endian=False))
        assert big[:4] == b'\x00\x00\x00\x00'
        assert cdr.decode(np.frombuffer(big, dtype=np.uint8), layout, rot)[0] == cdr.FOREIGN
        expected = cdr.decode(np.frombuffer(little, dtype=np.uint8), layout, rot)
        assert foreign_decoder(msg_type, layout, rot)(big) == expected
    assert foreign_decoder('nav_msgs/msg/Odometry', cdr.ODOMETRY, rot)(b'\x00\x00\x00') is None
    assert foreign_decoder('no_msgs/msg/Nothing', cdr.ODOMETRY, rot)(big) is None


def test_heading_rotation():
    for deg in (0.0, -0.0, 90.0, 180.0, 270.0, -90.0, 450.0, 720.0):
        c, s = cdr.heading_rotation(deg)
        assert {c, s} <= {0.0, 1.0, -1.0} and c * c + s * s == 1.0
    c, s = cdr.heading_rotation(30.0)
    assert (c, s) == pytest.approx((np.sqrt(3) / 2, 0.5), abs=3e-16)
