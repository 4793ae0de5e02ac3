"""The struct-based CDR twins agree with rclpy.serialization."""
from geometry_msgs.msg import AccelStamped, QuaternionStamped, TwistStamped, Vector3Stamped
from gyro_platform.bag import cdr
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import NavSatFix

FRAMES = ['', 'e', 'enu', 'abcdefg', 'abcdefgh', 'x' * 13, 'unicode-ä']


@pytest.mark.parametrize('frame', FRAMES)
def test_encoders_read_back_equal(frame):
    q = QuaternionStamped()
    q.header.frame_id = frame
    q.header.stamp.sec, q.header.stamp.nanosec = -5, 999_999_999
    q.quaternion.x, q.quaternion.y, q.quaternion.z, q.quaternion.w = 0.1, -0.2, 1e-300, 0.7
    ours = cdr.quaternion_stamped(q)
    assert len(ours) == len(serialize_message(q))
    assert deserialize_message(ours, QuaternionStamped) == q
    v = Vector3Stamped()
    v.header.frame_id = frame
    v.header.stamp.sec = 1_700_000_000
    v.vector.x, v.vector.y, v.vector.z = 1.0 / 3.0, -2.5, 3.5e-12
    ours = cdr.vector3_stamped(v)
    assert len(ours) == len(serialize_message(v))
    assert deserialize_message(ours, Vector3Stamped) == v


@pytest.mark.parametrize('frame', FRAMES)
def test_decoders_match_rclpy(frame):
    for cls, field in ((TwistStamped, 'twist'), (AccelStamped, 'accel')):
        m = cls()
        m.header.frame_id = frame
        m.header.stamp.sec, m.header.stamp.nanosec = 7, 5
        lin = getattr(m, field).linear
        lin.x, lin.y, lin.z = 1.5, -1.0 / 3.0, 1e-300
        getattr(m, field).angular.x = 9.0
        assert cdr.stamped_vector(serialize_message(m)) == (7_000_000_005, 1.5, -1.0 / 3.0, 1e-300)
    f = NavSatFix()
    f.header.frame_id = frame
    f.header.stamp.nanosec = 3
    f.status.status, f.status.service = -1, 3
    f.latitude, f.longitude, f.altitude = 45.25, -120.125, 9.0
    assert cdr.navsatfix(serialize_message(f)) == (3, -1, 45.25, -120.125)


def test_not_little_endian_cdr_falls_back():
    data = bytearray(serialize_message(TwistStamped()))
    data[1] = 0x00   # big-endian CDR: not ours to decode
    assert cdr.stamped_vector(bytes(data)) is None
    assert cdr.navsatfix(bytes(data)) is None
