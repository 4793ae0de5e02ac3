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
caller may ask rclpy: :mod:`gyro_platform.wire.inputs`), CORRUPT (too short, or lengths that
point past the end), BAD_QUATERNION (an Odometry whose pose orientation is not finite or not
within QUATERNION_TOLERANCE of unit norm: x is its norm, the gate counts it) or WRONG_FRAME (a
velocity or acceleration whose ``header.frame_id`` is neither empty nor the frame its numbers
must be in: ``frames`` = (the ENU frame, the odom frame) of :func:`input_frames`; the gate
counts it as ``rejected_frame``).  A NavSatFix's frame (the antenna) is not checked.

The velocity layouts give the ENU velocity of the base however it arrives: TwistStamped and
TwistWithCovarianceStamped already are ENU; an Odometry's twist is in its ``child_frame_id``
axes, rotated here into the odom frame by the pose's orientation (normalised), then into ENU
by the odom frame's heading (``rot`` = (cos, sin) of ``odometry_heading``, the angle from east
to the odom x axis, counter-clockwise: :func:`heading_rotation`).
"""
from __future__ import annotations

import math

from gyro_platform.core.gate import QUATERNION_TOLERANCE
from gyro_platform.core.kernel.face import ROW
from gyro_platform.core.kernel.quaternion import swing_twist
from gyro_platform.jit import jit, jit_inline
from gyro_platform.little_endian import f64, i32, put_f64, put_u32, u32
import numpy as np

# where the encoders find an output row's fields (kernel.face.ROW: starts by name)
ORIENTATION_AT, ERROR_AT, TILT_AT = ROW.orientation, ROW.error, ROW.tilt
ERROR_ANGLES_AT, RATE_AT, FORCE_AT = ROW.error_angles, ROW.angular_velocity, ROW.specific_force

DECODED, FOREIGN, CORRUPT, BAD_QUATERNION, WRONG_FRAME = 0, 1, 2, 3, 4
# what is read from a payload: the linear Vector3 of a TwistStamped or AccelStamped, the
# Vector3 of a Vector3Stamped, (latitude, longitude, status) of a NavSatFix, the linear
# Vector3 of a TwistWithCovarianceStamped, or the ENU velocity of an Odometry; the whole
# message must be there
STAMPED_VECTOR, NAVSATFIX, VECTOR3_STAMPED, TWIST_WITH_COVARIANCE, ODOMETRY = 1, 2, 3, 4, 5
COVARIANCE_BYTES = 8 * 36
# bytes from the (8-aligned) start of the pose of an Odometry: position (3 float64),
# orientation (x, y, z, w), the pose covariance, the twist (linear, angular), its covariance
ODOMETRY_ORIENTATION = 24
ODOMETRY_TWIST = ODOMETRY_ORIENTATION + 32 + COVARIANCE_BYTES
ODOMETRY_BYTES = ODOMETRY_TWIST + 48 + COVARIANCE_BYTES
# the messages of a state (their topics and types: gyro_platform.wire.outputs.OUTPUTS), the
# TF (tf2_msgs/msg/TFMessage) last, bags only
ORIENTATION, ERROR, TILT, IMU, TILT_ENU, TF = 0, 1, 2, 3, 4, 5
# the frame ids a state's messages carry: frames[FRAME_ENU] (orientation, tilt_enu, the TF's
# parent), frames[FRAME_PLATFORM] (the Imu, the TF's child), frames[FRAME_IDEAL] (the error's
# parent, the tilt's axes): see PlatformEncoder
FRAME_ENU, FRAME_PLATFORM, FRAME_IDEAL = 0, 1, 2
IMU_VALUES = 4 + 9 + 3 + 9 + 3 + 9      # sensor_msgs/Imu after its Header: all float64
NS_PER_S = 1_000_000_000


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
def frame_is(b, d, expected):
    """
    Return True when the Header's frame_id at b[d:] is empty or equals ``expected``.

    The caller has checked that the frame_id lies within the payload (:func:`header`); an
    empty ``expected`` accepts any frame.
    """
    if expected.shape[0] == 0:
        return True
    flen = u32(b, d + 12)           # with the NUL
    if flen <= 1:
        return True
    if flen - 1 != expected.shape[0]:
        return False
    for j in range(expected.shape[0]):
        if b[d + 16 + j] != expected[j]:
            return False
    return True


@jit_inline
def odometry_velocity(b, q, rot, tmp8, tmpf):
    """
    (status, east, north, up) of the Odometry pose + twist starting at b[q] (8-aligned).

    The twist's linear part (``child_frame_id`` axes) rotated by the pose's orientation,
    normalised, into the odom frame, then about the vertical by ``rot`` = (cos, sin) of the
    odom frame's heading into ENU.  BAD_QUATERNION (x = the norm) when the orientation is not
    finite or not within QUATERNION_TOLERANCE of unit norm.
    """
    o = q + ODOMETRY_ORIENTATION
    qx, qy = f64(b, o, tmp8, tmpf), f64(b, o + 8, tmp8, tmpf)
    qz, qw = f64(b, o + 16, tmp8, tmpf), f64(b, o + 24, tmp8, tmpf)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not (math.isfinite(norm) and abs(norm - 1.0) <= QUATERNION_TOLERANCE):
        return BAD_QUATERNION, norm, 0.0, 0.0
    if norm != 1.0:
        qx, qy, qz, qw = qx / norm, qy / norm, qz / norm, qw / norm
    o = q + ODOMETRY_TWIST
    vx, vy, vz = f64(b, o, tmp8, tmpf), f64(b, o + 8, tmp8, tmpf), f64(b, o + 16, tmp8, tmpf)
    # v_odom = R(q) v_body, R the rotation matrix of the unit quaternion (x, y, z, w)
    x = ((1.0 - 2.0 * (qy * qy + qz * qz)) * vx + 2.0 * (qx * qy - qw * qz) * vy
         + 2.0 * (qx * qz + qw * qy) * vz)
    y = (2.0 * (qx * qy + qw * qz) * vx + (1.0 - 2.0 * (qx * qx + qz * qz)) * vy
         + 2.0 * (qy * qz - qw * qx) * vz)
    z = (2.0 * (qx * qz - qw * qy) * vx + 2.0 * (qy * qz + qw * qx) * vy
         + (1.0 - 2.0 * (qx * qx + qy * qy)) * vz)
    c, s = rot[0], rot[1]
    return DECODED, c * x - s * y, s * x + c * y, z


@jit_inline
def decode_at(b, d, size, what, rot, frames, tmp8, tmpf):
    """
    (status, stamp ns, x, y, z) of the payload at b[d:d+size].

    ``frames`` = (ENU frame, odom frame) as uint8 arrays (:func:`input_frames`): a velocity
    or acceleration whose frame_id is neither empty nor frames[0] (for an Odometry, frames[1])
    decodes as WRONG_FRAME with its stamp (an empty array accepts any frame).

    ``what`` STAMPED_VECTOR: (x, y, z) of the linear part of a TwistStamped/AccelStamped;
    VECTOR3_STAMPED: of the Vector3; TWIST_WITH_COVARIANCE: of the twist's linear part of a
    TwistWithCovarianceStamped; ODOMETRY: the ENU velocity of a nav_msgs/Odometry (see
    :func:`odometry_velocity`; ``rot`` = (cos, sin) of the odom frame's heading; the other
    layouts do not read it); NAVSATFIX: (latitude, longitude, status).
    """
    st, ns, p = header(b, d, size)
    if st != DECODED:
        return st, ns, 0.0, 0.0, 0.0
    if what != NAVSATFIX and not frame_is(b, d, frames[1] if what == ODOMETRY else frames[0]):
        return WRONG_FRAME, ns, 0.0, 0.0, 0.0
    if what == NAVSATFIX:
        status_at = p                   # int8 status, then uint16 service aligned to 2
        q = align(align(p + 1, 2) + 2, 8)
        if q + 8 * 12 + 1 > size:       # latitude, longitude, altitude, covariance, its type
            return CORRUPT, ns, 0.0, 0.0, 0.0
        status = np.int64(b[d + status_at])
        return (DECODED, ns, f64(b, d + q, tmp8, tmpf), f64(b, d + q + 8, tmp8, tmpf),
                float(status - 256 if status >= 128 else status))
    if what == ODOMETRY:
        c = align(p, 4)                 # child_frame_id: uint32 length (with the NUL), chars
        if c + 4 > size:
            return CORRUPT, ns, 0.0, 0.0, 0.0
        q = c + 4 + u32(b, d + c)
        if q > size:
            return CORRUPT, ns, 0.0, 0.0, 0.0
        q = align(q, 8)
        if q + ODOMETRY_BYTES > size:
            return CORRUPT, ns, 0.0, 0.0, 0.0
        st, x, y, z = odometry_velocity(b, d + q, rot, tmp8, tmpf)
        return st, ns, x, y, z
    q = align(p, 8)
    need = 24 if what == VECTOR3_STAMPED else 48
    if what == TWIST_WITH_COVARIANCE:
        need = 48 + COVARIANCE_BYTES
    if q + need > size:
        return CORRUPT, ns, 0.0, 0.0, 0.0
    return (DECODED, ns, f64(b, d + q, tmp8, tmpf), f64(b, d + q + 8, tmp8, tmpf),
            f64(b, d + q + 16, tmp8, tmpf))


@jit
def decode_buffer(b, what, rot, frames):
    """:func:`decode_at` of a whole buffer (one message, e.g. from a raw subscription)."""
    tmp8 = np.empty(8, dtype=np.uint8)
    return decode_at(b, 0, b.shape[0], what, rot, frames, tmp8, tmp8.view(np.float64))


def frame_array(frame_id: str) -> np.ndarray:
    """Return a frame id as the (writable) uint8 array the kernels take."""
    return np.array(bytearray(frame_id.encode()), dtype=np.uint8)


def input_frames(enu_frame: str = '', odom_frame: str = '') -> tuple:
    """
    Return the ``frames`` argument of the decoders: the frames the inputs may name.

    A TwistStamped, TwistWithCovarianceStamped or AccelStamped must say ``enu_frame`` (or
    nothing), an Odometry ``odom_frame`` (or nothing); '' or '*' accepts any frame.
    """
    return tuple(frame_array('' if f == '*' else f) for f in (enu_frame, odom_frame))


def frame_id_of(data: bytes) -> str:
    """Return the Header's frame_id of a little-endian CDR payload ('' if unreadable)."""
    if len(data) < 16:
        return ''
    n = int.from_bytes(data[12:16], 'little')
    return data[16:16 + max(n - 1, 0)].decode(errors='replace')


ANY_FRAME = input_frames()


def heading_rotation(heading_deg: float) -> np.ndarray:
    """
    Return (cos, sin) of an odom frame's heading in degrees (east to its x axis, CCW).

    Exact for multiples of 90 degrees, so that a heading of 0 leaves an Odometry's velocity
    bit for bit as the pose's orientation makes it.
    """
    h = float(heading_deg) % 360.0
    exact = {0.0: (1.0, 0.0), 90.0: (0.0, 1.0), 180.0: (-1.0, 0.0), 270.0: (0.0, -1.0)}
    c, s = exact.get(h, (math.cos(math.radians(h)), math.sin(math.radians(h))))
    return np.array([c, s])


NO_ROTATION = heading_rotation(0.0)


def decode(b: np.ndarray, what: int, rot: np.ndarray = NO_ROTATION, frames=ANY_FRAME):
    """
    Decode one message: (status, stamp ns, x, y, z) of :func:`decode_at` over all of ``b``.

    ``rot``: :func:`heading_rotation` of ``odometry_heading`` (ODOMETRY only); ``frames``:
    :func:`input_frames` (default: any frame).
    """
    return decode_buffer(b, what, rot, frames)


# =========================================================================== encoding
def stamped_size(frame_len: int, values: int) -> int:
    """CDR bytes of a *Stamped message of ``values`` float64 with a frame_id of frame_len."""
    return align(16 + frame_len + 1, 8) + 8 * values


def tf_size(parent_len: int, child_len: int) -> int:
    """CDR bytes of a TFMessage of one TransformStamped (frame ids of these lengths)."""
    return align(align(20 + parent_len + 1, 4) + 4 + child_len + 1, 8) + 8 * 7


def message_size(which: int, frame_lens) -> int:
    """CDR bytes of message ``which`` of a state; ``frame_lens`` those of ``frames``."""
    enu, child, ideal = (frame_lens[FRAME_ENU], frame_lens[FRAME_PLATFORM],
                         frame_lens[FRAME_IDEAL])
    if which == TF:
        return tf_size(enu, child)
    if which == IMU:
        return stamped_size(child, IMU_VALUES)
    if which == TILT_ENU:
        return stamped_size(enu, 3)
    if which == TILT:
        return stamped_size(ideal, 3)
    return stamped_size(enu if which == ORIENTATION else ideal, 4)


@jit_inline
def put_string(out, o, text):
    """Write a CDR string (uint32 length with the NUL, the chars, NUL) at o; the end."""
    put_u32(out, o, text.shape[0] + 1)
    o += 4
    for j in range(text.shape[0]):
        out[o + j] = text[j]
    o += text.shape[0]
    out[o] = 0
    return o + 1


@jit_inline
def pad(out, d, o, size):
    """Zero the padding from o to the next multiple of ``size`` (payload at d); the end."""
    end = d + align(o - d, size)
    while o < end:
        out[o] = 0
        o += 1
    return o


@jit_inline
def put_header(out, o, ns, frame):
    """Write a std_msgs/Header (stamp ns, frame_id) at o; the end (unaligned)."""
    sec = ns // NS_PER_S                # floor: nanosec in [0, 1e9) for negative stamps too
    put_u32(out, o, sec & 0xFFFFFFFF)
    put_u32(out, o + 4, ns - sec * NS_PER_S)
    return put_string(out, o + 8, frame)


@jit_inline
def put_values(out, o, values, count, tmp8, tmpf):
    """Write ``count`` float64 values at o; the end."""
    for j in range(count):
        put_f64(out, o, values[j], tmp8, tmpf)
        o += 8
    return o


@jit_inline
def put_stamped(out, o, ns, frame, values, count, tmp8, tmpf):
    """Write a *Stamped message (header: stamp ns, frame) with ``count`` float64 values."""
    d = o
    out[o], out[o + 1], out[o + 2], out[o + 3] = 0, 1, 0, 0
    o = pad(out, d, put_header(out, o + 4, ns, frame), 8)
    return put_values(out, o, values, count, tmp8, tmpf)


@jit_inline
def put_covariance(values, at, variance):
    """Write a 3x3 covariance: the variance on the diagonal; -1 in element 0: not provided."""
    for j in range(9):
        values[at + j] = 0.0
    if variance < 0.0:
        values[at] = -1.0
    else:
        values[at], values[at + 4], values[at + 8] = variance, variance, variance


@jit_inline
def put_imu(out, o, ns, child, cov, row, values, tmp8, tmpf):
    """
    sensor_msgs/Imu (REP 145) of a state, in platform axes, frame ``child``.

    orientation: the platform relative to ENU; angular_velocity: its absolute rate; linear
    acceleration: the specific force at the pivot; the covariances' diagonals from cov.
    """
    values[0], values[1], values[2], values[3] = (row[ORIENTATION_AT + 1], row[ORIENTATION_AT + 2],
                                                  row[ORIENTATION_AT + 3], row[ORIENTATION_AT])
    put_covariance(values, 4, cov[0])
    for j in range(3):
        values[13 + j] = row[RATE_AT + j]
        values[25 + j] = row[FORCE_AT + j]
    put_covariance(values, 16, cov[1])
    put_covariance(values, 28, cov[2])
    return put_stamped(out, o, ns, child, values, IMU_VALUES, tmp8, tmpf)


@jit_inline
def put_tf(out, o, ns, frame, child, row, values, tmp8, tmpf):
    """tf2_msgs/TFMessage of one transform: ``frame`` -> ``child``, no translation."""
    d = o
    out[o], out[o + 1], out[o + 2], out[o + 3] = 0, 1, 0, 0
    put_u32(out, o + 4, 1)                          # one TransformStamped
    o = pad(out, d, put_header(out, o + 8, ns, frame), 4)
    o = pad(out, d, put_string(out, o, child), 8)
    values[0], values[1], values[2] = 0.0, 0.0, 0.0
    values[3], values[4], values[5], values[6] = (row[ORIENTATION_AT + 1], row[ORIENTATION_AT + 2],
                                                  row[ORIENTATION_AT + 3], row[ORIENTATION_AT])
    return put_values(out, o, values, 7, tmp8, tmpf)


@jit_inline
def tilt_enu(row):
    """
    Return the tilt about east and north, and the azimuth error: (θ n_E, θ n_N, ψ_e).

    The swing of the orientation's swing-twist split (docs/physics.md §2.3): orientation =
    q_z(ψ_id)∘s∘t = (q_z(ψ_id)∘s∘q̄_z(ψ_id))∘(q_z(ψ_id)∘t), so its swing is the error's swing
    turned by the ideal frame's azimuth ψ_id about the vertical: the same tilt θ about the
    same axis, whose components are now on east and north.  ψ_e (about the common vertical)
    is the error angles' third.
    """
    ex, ey, _ = swing_twist(row[ORIENTATION_AT], row[ORIENTATION_AT + 1],
                            row[ORIENTATION_AT + 2], row[ORIENTATION_AT + 3], row[TILT_AT])
    return ex, ey, row[ERROR_ANGLES_AT + 2]


@jit_inline
def put_platform(out, o, ns, frames, cov, row, which, values, tmp8, tmpf):
    """
    Write message ``which`` of the state ``row`` (the simulator's output vector).

    ORIENTATION (platform relative to ENU, frame ``frames[FRAME_ENU]``) and ERROR (the
    platform relative to its ideal, frame ``frames[FRAME_IDEAL]``): geometry_msgs/
    QuaternionStamped, (x, y, z, w) from the core's (w, x, y, z): the one place the component
    order changes.  TILT: Vector3Stamped of the error angles (on the ideal axes,
    ``frames[FRAME_IDEAL]``); TILT_ENU: of :func:`tilt_enu` (``frames[FRAME_ENU]``).  IMU
    (``frames[FRAME_PLATFORM]``) and TF (ENU -> platform) as :func:`put_imu` and
    :func:`put_tf`; cov the Imu's three covariance diagonals.  ``values``: scratch of
    IMU_VALUES floats.
    """
    enu, child, ideal = frames[FRAME_ENU], frames[FRAME_PLATFORM], frames[FRAME_IDEAL]
    if which == IMU:
        return put_imu(out, o, ns, child, cov, row, values, tmp8, tmpf)
    if which == TF:
        return put_tf(out, o, ns, enu, child, row, values, tmp8, tmpf)
    if which == TILT:
        for j in range(3):
            values[j] = row[ERROR_ANGLES_AT + j]
        return put_stamped(out, o, ns, ideal, values, 3, tmp8, tmpf)
    if which == TILT_ENU:
        values[0], values[1], values[2] = tilt_enu(row)
        return put_stamped(out, o, ns, enu, values, 3, tmp8, tmpf)
    base = ORIENTATION_AT if which == ORIENTATION else ERROR_AT
    values[0], values[1], values[2], values[3] = (row[base + 1], row[base + 2], row[base + 3],
                                                  row[base])
    return put_stamped(out, o, ns, enu if which == ORIENTATION else ideal, values, 4, tmp8,
                       tmpf)


@jit
def encode_platform(frames, cov, ns, row, which, out):
    """Write message ``which`` of one state into ``out``; returns its length."""
    tmp8 = np.empty(8, dtype=np.uint8)
    values = np.empty(IMU_VALUES)
    return put_platform(out, 0, ns, frames, cov, row, which, values, tmp8,
                        tmp8.view(np.float64))


def platform_frames(frame_id: str, platform_frame_id: str, ideal_frame_id: str) -> tuple:
    """Return the ``frames`` of :func:`put_platform` (FRAME_ENU, FRAME_PLATFORM, FRAME_IDEAL)."""
    return (frame_array(frame_id), frame_array(platform_frame_id),
            frame_array(ideal_frame_id))


class PlatformEncoder:
    """
    The messages of a state as CDR bytes (the node's path; the replay builds the same bytes).

    ``frame_id``: ENU, the frame of the orientation and of tilt_enu, TF's parent;
    ``platform_frame_id`` the Imu's frame and TF's child; ``ideal_frame_id`` the ideal
    platform's axes, the frame of the tilt and the parent of the error (whose child is the
    platform); ``covariances``: the Imu's orientation, angular velocity and linear
    acceleration covariance diagonals (rad², (rad/s)², (m/s²)²; -1: not provided).
    ``encode(which, ns, row)`` returns the bytes of message ``which`` (ORIENTATION, ERROR,
    TILT, IMU, TILT_ENU, TF) of the state ``row`` stamped ``ns``.
    """

    def __init__(self, frame_id: str, platform_frame_id: str = 'platform',
                 covariances=(0.0, 0.0, 0.0), ideal_frame_id: str = 'platform_ideal'):
        self.frames = platform_frames(frame_id, platform_frame_id, ideal_frame_id)
        self.cov = np.array(covariances, dtype=np.float64)
        lens = [len(f) for f in self.frames]
        self._buf = np.empty(max(message_size(w, lens) for w in range(TF + 1)), dtype=np.uint8)

    def encode(self, which: int, ns: int, row: np.ndarray) -> bytes:
        """Return the CDR bytes of one message."""
        n = encode_platform(self.frames, self.cov, ns, row, which, self._buf)
        return self._buf[:n].tobytes()
