"""
The CDR layout of the messages the package reads and writes on every sample, in one place.

Plain little-endian CDR (XCDR1, encapsulation ``00 01 00 00``, what Fast DDS, rosbag2 and
rosbags write): after the 4-byte encapsulation header, ``std_msgs/Header`` is int32 sec,
uint32 nanosec, uint32 length (with the NUL) + chars; then the fields, each aligned to its
size relative to the end of the encapsulation header.  The functions here are kernels
(numba where installed): the replay calls them a chunk at a time, the node one message at a
time, so both write the same bytes.  Output bytes equal rclpy's ``serialize_message`` except
for the alignment padding, which is zero here (rclpy leaves it uninitialised).

Decoding returns a status: DECODED, FOREIGN (another encapsulation, e.g. big-endian: the
caller may ask rclpy) or CORRUPT (too short, or lengths that point past the end).
"""
from __future__ import annotations

from gyro_platform.core.kernel.jit import jit, jit_inline
from gyro_platform.core.kernel.layout import O_ANG, O_ERR, O_ORI
import numpy as np

DECODED, FOREIGN, CORRUPT = 0, 1, 2
# what is read from a payload: the linear Vector3 of a TwistStamped or AccelStamped, the
# Vector3 of a Vector3Stamped, or (latitude, longitude, status) of a NavSatFix; the whole
# message must be there
STAMPED_VECTOR, NAVSATFIX, VECTOR3_STAMPED = 1, 2, 3
# the platform messages of a state (topics of gyro_platform.ros.topics.PLATFORM_TOPICS)
ORIENTATION, ERROR, TILT = 0, 1, 2
NS_PER_S = 1_000_000_000


# =========================================================================== little endian
@jit_inline
def u16(b, o):
    """uint16 at b[o]."""
    return np.int64(b[o]) | (np.int64(b[o + 1]) << 8)


@jit_inline
def u32(b, o):
    """uint32 at b[o]."""
    return (np.int64(b[o]) | (np.int64(b[o + 1]) << 8) | (np.int64(b[o + 2]) << 16)
            | (np.int64(b[o + 3]) << 24))


@jit_inline
def i32(b, o):
    """int32 at b[o]."""
    v = u32(b, o)
    return v - (np.int64(1) << 32) if v >= (np.int64(1) << 31) else v


@jit_inline
def u64(b, o):
    """uint64 at b[o] (as int64: lengths and times below 2^63)."""
    return u32(b, o) | (u32(b, o + 4) << 32)


@jit_inline
def f64(b, o, tmp8, tmpf):
    """float64 at b[o]; tmpf is a float64 view of the 8-byte scratch tmp8."""
    for j in range(8):
        tmp8[j] = b[o + j]
    return tmpf[0]


@jit_inline
def put_u32(b, o, v):
    """Write uint32 v at b[o]."""
    for j in range(4):
        b[o + j] = (v >> (8 * j)) & 0xFF


@jit_inline
def put_u64(b, o, v):
    """Write uint64 v at b[o]."""
    for j in range(8):
        b[o + j] = (v >> (8 * j)) & 0xFF


@jit_inline
def put_f64(b, o, x, tmp8, tmpf):
    """Write float64 x at b[o]."""
    tmpf[0] = x
    for j in range(8):
        b[o + j] = tmp8[j]


@jit_inline
def align(o, size):
    """Offset o (relative to the payload start) aligned to ``size`` within the CDR body."""
    return 4 + ((o - 4 + size - 1) & ~(size - 1))


# =========================================================================== decoding
@jit_inline
def header(b, d, size):
    """(status, stamp ns, offset after the Header relative to d) of the payload at b[d:d+size]."""
    if size < 4:
        return CORRUPT, 0, 0
    if b[d] != 0 or b[d + 1] != 1 or b[d + 2] != 0 or b[d + 3] != 0:
        return FOREIGN, 0, 0
    if size < 16:
        return CORRUPT, 0, 0
    flen = u32(b, d + 12)
    if 16 + flen > size:
        return CORRUPT, 0, 0
    return DECODED, i32(b, d + 4) * NS_PER_S + u32(b, d + 8), 16 + flen


@jit_inline
def decode_at(b, d, size, what, tmp8, tmpf):
    """
    (status, stamp ns, x, y, z) of the payload at b[d:d+size].

    ``what`` STAMPED_VECTOR: (x, y, z) of the linear part of a TwistStamped/AccelStamped;
    VECTOR3_STAMPED: of the Vector3; NAVSATFIX: (latitude, longitude, status).
    """
    st, ns, p = header(b, d, size)
    if st != DECODED:
        return st, ns, 0.0, 0.0, 0.0
    if what == NAVSATFIX:
        status_at = p                   # int8 status, then uint16 service aligned to 2
        q = align(align(p + 1, 2) + 2, 8)
        if q + 8 * 12 + 1 > size:       # latitude, longitude, altitude, covariance, its type
            return CORRUPT, ns, 0.0, 0.0, 0.0
        status = np.int64(b[d + status_at])
        return (DECODED, ns, f64(b, d + q, tmp8, tmpf), f64(b, d + q + 8, tmp8, tmpf),
                float(status - 256 if status >= 128 else status))
    q = align(p, 8)
    if q + (24 if what == VECTOR3_STAMPED else 48) > size:
        return CORRUPT, ns, 0.0, 0.0, 0.0
    return (DECODED, ns, f64(b, d + q, tmp8, tmpf), f64(b, d + q + 8, tmp8, tmpf),
            f64(b, d + q + 16, tmp8, tmpf))


@jit
def decode(b, what):
    """:func:`decode_at` of a whole buffer (one message, e.g. from a raw subscription)."""
    tmp8 = np.empty(8, dtype=np.uint8)
    return decode_at(b, 0, b.shape[0], what, tmp8, tmp8.view(np.float64))


# =========================================================================== encoding
def stamped_size(frame_len: int, values: int) -> int:
    """CDR bytes of a *Stamped message of ``values`` float64 with a frame_id of frame_len."""
    return align(16 + frame_len + 1, 8) + 8 * values


@jit_inline
def put_stamped(out, o, ns, frame, values, count, tmp8, tmpf):
    """Write a *Stamped message (header: stamp ns, frame) with ``count`` float64 values."""
    d = o
    out[o], out[o + 1], out[o + 2], out[o + 3] = 0, 1, 0, 0
    sec = ns // NS_PER_S                # floor: nanosec in [0, 1e9) for negative stamps too
    put_u32(out, o + 4, sec & 0xFFFFFFFF)
    put_u32(out, o + 8, ns - sec * NS_PER_S)
    put_u32(out, o + 12, frame.shape[0] + 1)
    o += 16
    for j in range(frame.shape[0]):
        out[o + j] = frame[j]
    o += frame.shape[0]
    out[o] = 0
    o += 1
    end = d + align(o - d, 8)
    while o < end:
        out[o] = 0
        o += 1
    for j in range(count):
        put_f64(out, o, values[j], tmp8, tmpf)
        o += 8
    return o


@jit_inline
def put_platform(out, o, ns, frame, row, which, values, tmp8, tmpf):
    """
    Write platform message ``which`` of the state ``row`` (the simulator's output vector).

    ORIENTATION, ERROR: geometry_msgs/QuaternionStamped, (x, y, z, w) from the core's
    (w, x, y, z): the one place the component order changes.  TILT: Vector3Stamped of the
    error angles.
    """
    if which == TILT:
        for j in range(3):
            values[j] = row[O_ANG + j]
        return put_stamped(out, o, ns, frame, values, 3, tmp8, tmpf)
    base = O_ORI if which == ORIENTATION else O_ERR
    values[0], values[1], values[2], values[3] = (row[base + 1], row[base + 2], row[base + 3],
                                                  row[base])
    return put_stamped(out, o, ns, frame, values, 4, tmp8, tmpf)


@jit
def encode_platform(frame, ns, row, which, out):
    """Write platform message ``which`` of one state into ``out``; returns its length."""
    tmp8 = np.empty(8, dtype=np.uint8)
    values = np.empty(4)
    return put_platform(out, 0, ns, frame, row, which, values, tmp8, tmp8.view(np.float64))


class PlatformEncoder:
    """
    The platform messages of a state as CDR bytes, for one frame_id (the node's path).

    ``encode(which, ns, row)`` returns the bytes of message ``which`` (ORIENTATION, ERROR,
    TILT) of the state ``row`` stamped ``ns``.
    """

    def __init__(self, frame_id: str):
        self.frame = np.frombuffer(frame_id.encode(), dtype=np.uint8)
        self._buf = np.empty(stamped_size(len(self.frame), 4), dtype=np.uint8)

    def encode(self, which: int, ns: int, row: np.ndarray) -> bytes:
        """Return the CDR bytes of one platform message."""
        n = encode_platform(self.frame, ns, row, which, self._buf)
        return self._buf[:n].tobytes()
