"""The CDR kernels (gyro_platform.bag.cdr) against rclpy.serialization."""
from geometry_msgs.msg import AccelStamped, QuaternionStamped, TwistStamped, Vector3Stamped
from gyro_platform.bag import cdr
from gyro_platform.core.kernel.layout import O_ANG, O_ERR, O_ORI, OUT_SIZE
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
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
    encoder = cdr.PlatformEncoder(frame)
    for which, cls in ((cdr.ORIENTATION, QuaternionStamped), (cdr.ERROR, QuaternionStamped),
                       (cdr.TILT, Vector3Stamped)):
        data = encoder.encode(which, ns, row)
        msg = deserialize_message(data, cls)
        assert len(data) == len(serialize_message(msg))
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (-6, 999_999_999)
        assert msg.header.frame_id == frame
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
