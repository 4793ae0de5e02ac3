"""
Byte-exact fast CDR for the few fixed-layout messages a replay handles per sample.

``rclpy.serialization`` costs about 6 µs to serialize and 18 µs to deserialize one small
message; these struct-based twins cost about 1 µs.  They cover only little-endian plain CDR
(encapsulation ``00 01 00 00``, what Fast DDS and rosbags write) and return None otherwise, so
callers fall back to rclpy.  ``test/test_bag_cdr.py`` checks them against rclpy (equal
length, equal values; rclpy leaves alignment padding uninitialised, ours is zero).

Layout (XCDR1): after the 4-byte encapsulation header, ``std_msgs/Header`` is int32 sec,
uint32 nanosec, uint32 length (with NUL) + chars; float64 fields are aligned to 8 bytes
relative to the end of the encapsulation header.
"""
from __future__ import annotations

import struct

_CDR_LE = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iiI')          # sec, nanosec, frame_id length (at offset 4)
_VEC3 = struct.Struct('<3d')
_VEC4 = struct.Struct('<4d')
_NAVSAT_POS = struct.Struct('<2d')


def _after_header(data: bytes) -> tuple[int, int, int] | None:
    """(sec, nanosec, offset of the first field after Header, relative to data start)."""
    if data[:4] != _CDR_LE:
        return None
    sec, nanosec, length = _STAMP.unpack_from(data, 4)
    return sec, nanosec & 0xFFFFFFFF, 16 + length


def _align8(offset: int) -> int:
    # alignment is relative to the CDR body, which starts at byte 4
    return 4 + ((offset - 4 + 7) & ~7)


def stamped_vector(data: bytes):
    """
    ``(stamp_ns, x, y, z)`` of the first Vector3 of a TwistStamped/AccelStamped/Vector3Stamped.

    None when ``data`` is not little-endian plain CDR.
    """
    head = _after_header(data)
    if head is None:
        return None
    sec, nanosec, offset = head
    x, y, z = _VEC3.unpack_from(data, _align8(offset))
    return sec * 1_000_000_000 + nanosec, x, y, z


def navsatfix(data: bytes):
    """``(stamp_ns, status, latitude, longitude)`` of a sensor_msgs/NavSatFix, or None."""
    head = _after_header(data)
    if head is None:
        return None
    sec, nanosec, offset = head
    status = struct.unpack_from('<b', data, offset)[0]
    offset = offset + 1
    offset += (offset - 4) & 1               # uint16 service, aligned to 2
    lat, lon = _NAVSAT_POS.unpack_from(data, _align8(offset + 2))
    return sec * 1_000_000_000 + nanosec, status, lat, lon


def _header_bytes(header) -> bytes:
    frame = header.frame_id.encode()
    n = len(frame) + 1
    out = _CDR_LE + _STAMP.pack(header.stamp.sec, header.stamp.nanosec, n) + frame + b'\x00'
    pad = (-(len(out) - 4)) % 8
    return out + b'\x00' * pad


def quaternion_stamped(msg) -> bytes:
    """CDR of a geometry_msgs/QuaternionStamped (rclpy reads it back equal; padding is zeroed)."""
    q = msg.quaternion
    return _header_bytes(msg.header) + _VEC4.pack(q.x, q.y, q.z, q.w)


def vector3_stamped(msg) -> bytes:
    """CDR of a geometry_msgs/Vector3Stamped (rclpy reads it back equal; padding is zeroed)."""
    v = msg.vector
    return _header_bytes(msg.header) + _VEC3.pack(v.x, v.y, v.z)
