"""
Compiled MCAP record scanning and CDR coding over whole chunks, for the bulk replay.

The per-message twins are :mod:`gyro_platform.bag.cdr` (struct-based) and rclpy; these do the
same over a decompressed chunk at once:

* :func:`scan_records` - the (opcode, offset, length) of every record in a buffer;
* :func:`decode_messages` - for each Message record its channel, log time, and for the three
  base-motion types the stamp and the fixed fields, read straight from little-endian plain
  CDR (``00 01 00 00``; any ``frame_id`` length).  Anything else (another encapsulation, a
  short buffer) is flagged :data:`NEEDS_PYTHON` and decoded by the caller's per-message path;
* :func:`ns_to_seconds` - int ns -> float s correctly rounded, as Python's ``ns / 10**9``;
* :func:`build_chunk` - the output chunk's records: the input messages copied (new channel
  id, sequence 0, publish time = log time, as :class:`~gyro_platform.bag.writer.BagWriter`
  writes them) with the three platform messages of each state after the input message that
  released it, plus the MessageIndex records.  The output CDR is byte for byte what rclpy
  serializes, except that alignment padding is zero (rclpy leaves it uninitialised).
"""
from __future__ import annotations

import math

from gyro_platform.core import compiled
from numba import njit
import numpy as np

jit = njit(cache=True, error_model='numpy')
jit_inline = njit(cache=True, error_model='numpy', inline='always')

OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX = 0x03, 0x04, 0x05, 0x06, 0x07
MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8        # opcode, length, channel, sequence, log, publish
INDEX_HEAD = 1 + 8 + 2 + 4                  # opcode, length, channel, records byte length
# channel kinds (per input channel id): not read, copied only, and the three gate inputs
SKIP, COPY, VELOCITY, ACCELERATION, FIX = -1, 0, 1, 2, 3
# decode status of an event
DECODED, NEEDS_PYTHON = 0, 1
NS_PER_S = 1_000_000_000


# =========================================================================== little endian
@jit_inline
def u16(b, o):
    return np.int64(b[o]) | (np.int64(b[o + 1]) << 8)


@jit_inline
def u32(b, o):
    return (np.int64(b[o]) | (np.int64(b[o + 1]) << 8) | (np.int64(b[o + 2]) << 16)
            | (np.int64(b[o + 3]) << 24))


@jit_inline
def i32(b, o):
    v = u32(b, o)
    return v - (np.int64(1) << 32) if v >= (np.int64(1) << 31) else v


@jit_inline
def u64(b, o):
    return u32(b, o) | (u32(b, o + 4) << 32)


@jit_inline
def f64(b, o, tmp8, tmpf):
    for j in range(8):
        tmp8[j] = b[o + j]
    return tmpf[0]


@jit_inline
def put_u32(b, o, v):
    for j in range(4):
        b[o + j] = (v >> (8 * j)) & 0xFF


@jit_inline
def put_u64(b, o, v):
    for j in range(8):
        b[o + j] = (v >> (8 * j)) & 0xFF


@jit_inline
def put_f64(b, o, x, tmp8, tmpf):
    tmpf[0] = x
    for j in range(8):
        b[o + j] = tmp8[j]


# =========================================================================== time
@jit
def ns_to_seconds(ns):
    """
    ``ns / 10**9`` as Python computes it for ints: the double nearest to the quotient.

    s + f with f = r / 1e9 (correctly rounded), then the exact residual of both roundings
    (TwoSum, Dekker's product) decides whether the nearest double is a neighbour.  Exact
    midpoints cannot occur below 2^44 s.
    """
    if ns < 0:
        return -ns_to_seconds(-ns)
    s = ns // NS_PER_S
    r = ns - s * NS_PER_S
    fs = float(s)
    f = float(r) / 1e9
    total = fs + f
    bp = total - fs
    err = (fs - (total - bp)) + (f - bp)          # total + err == fs + f exactly
    # residual of f: r - f * 1e9 exactly (Dekker split of f; 1e9 splits exactly)
    c = 134217729.0 * f
    fh = c - (c - f)
    fl = f - fh
    dh, dl = 999948288.0, 51712.0                 # 1e9 = dh + dl, both with <= 26 bits
    p = f * 1e9
    q = ((fh * dh - p) + fh * dl + fl * dh) + fl * dl
    rem = (float(r) - p) - q
    tail = err + rem / 1e9                        # x = total + tail (to ~2^-100 relative)
    if tail > 0.0:
        up = np.nextafter(total, math.inf)
        if 2.0 * tail > up - total:
            return up
    elif tail < 0.0:
        down = np.nextafter(total, -math.inf)
        if 2.0 * tail < down - total:
            return down
    return total


@jit
def seconds_of(ns, count, out):
    """out[i] = ns_to_seconds(ns[i])."""
    for i in range(count):
        out[i] = ns_to_seconds(ns[i])


# =========================================================================== reading
@jit
def scan_records(buf, start, end, op, off, length):
    """
    Scan the records of buf[start:end]: opcode, offset, body length; return (count, stop offset).

    Stops early at a record that runs past ``end`` (the caller reports the corruption) or
    when the output arrays are full.
    """
    n = 0
    o = start
    cap = op.shape[0]
    while o + 9 <= end and n < cap:
        ln = u64(buf, o + 1)
        if ln < 0 or o + 9 + ln > end:
            break
        op[n], off[n], length[n] = buf[o], o, ln
        n += 1
        o += 9 + ln
    return n, o


@jit_inline
def cdr_header(b, d, size):
    """(ok, stamp ns, offset after the header's frame_id relative to d) of plain LE CDR."""
    if size < 16 or b[d] != 0 or b[d + 1] != 1 or b[d + 2] != 0 or b[d + 3] != 0:
        return False, 0, 0
    sec = i32(b, d + 4)
    nanosec = u32(b, d + 8)
    flen = u32(b, d + 12)
    return True, sec * NS_PER_S + nanosec, 16 + flen


@jit_inline
def align8(o):
    """Offset (relative to the data start) aligned to 8 within the CDR body (after byte 4)."""
    return 4 + ((o - 4 + 7) & ~7)


@jit
def decode_messages(buf, op, off, length, count, chan_kind, ev_rec, ev_chan, ev_log, ev_kind,
                    ev_ns, ev_t, ev_vals, ev_status):
    """
    Message records among records [0, count) -> events; returns the event count.

    chan_kind[channel id]: SKIP (not read at all), COPY, VELOCITY, ACCELERATION, FIX.  For
    the last three ev_ns / ev_t / ev_vals get the stamp and (x, y, z) of the vector, or (lat,
    lon, status) of a NavSatFix; ev_status NEEDS_PYTHON when the bytes are not plain LE CDR
    the fast path knows.  ev_rec is the record index of each event.
    """
    tmp8 = np.empty(8, dtype=np.uint8)
    tmpf = tmp8.view(np.float64)
    n = 0
    for r in range(count):
        if op[r] != OP_MESSAGE or length[r] < 22:
            continue
        o = off[r]
        cid = u16(buf, o + 9)
        kind = chan_kind[cid]
        if kind == SKIP:
            continue
        ev_rec[n] = r
        ev_chan[n] = cid
        ev_log[n] = u64(buf, o + 15)
        ev_kind[n] = kind
        ev_status[n] = DECODED
        ev_ns[n] = 0
        ev_t[n] = 0.0
        ev_vals[n, 0], ev_vals[n, 1], ev_vals[n, 2] = 0.0, 0.0, 0.0
        if kind != COPY:
            d = o + MESSAGE_HEAD
            size = length[r] - 22
            ok, stamp, p = cdr_header(buf, d, size)
            if ok:
                if kind == FIX:
                    status_at = p                # int8 status
                    p += 1
                    p += (p - 4) & 1             # uint16 service, aligned to 2
                    q = align8(p + 2)
                    ok = q + 16 <= size
                    if ok:
                        ev_vals[n, 0] = f64(buf, d + q, tmp8, tmpf)
                        ev_vals[n, 1] = f64(buf, d + q + 8, tmp8, tmpf)
                        st = np.int64(buf[d + status_at])
                        ev_vals[n, 2] = float(st - 256 if st >= 128 else st)
                else:
                    q = align8(p)
                    ok = q + 24 <= size
                    if ok:
                        for j in range(3):
                            ev_vals[n, j] = f64(buf, d + q + 8 * j, tmp8, tmpf)
            if ok:
                ev_ns[n] = stamp
                ev_t[n] = ns_to_seconds(stamp)
            else:
                ev_status[n] = NEEDS_PYTHON
        n += 1
    return n


# =========================================================================== writing
@jit_inline
def put_message_head(out, o, channel, log_time, data_len):
    out[o] = OP_MESSAGE
    put_u64(out, o + 1, 22 + data_len)
    out[o + 9], out[o + 10] = channel & 0xFF, (channel >> 8) & 0xFF
    put_u32(out, o + 11, 0)
    put_u64(out, o + 15, log_time)
    put_u64(out, o + 23, log_time)
    return o + MESSAGE_HEAD


@jit_inline
def put_stamped(out, o, ns, frame, values, count, tmp8, tmpf):
    """CDR of a *Stamped message: header (stamp ns, frame) then ``count`` float64 values."""
    d = o
    out[o], out[o + 1], out[o + 2], out[o + 3] = 0, 1, 0, 0
    sec = ns // NS_PER_S
    put_u32(out, o + 4, sec & 0xFFFFFFFF)
    put_u32(out, o + 8, ns - sec * NS_PER_S)
    put_u32(out, o + 12, frame.shape[0] + 1)
    o += 16
    for j in range(frame.shape[0]):
        out[o + j] = frame[j]
    o += frame.shape[0]
    out[o] = 0
    o += 1
    end = d + align8(o - d)
    while o < end:
        out[o] = 0
        o += 1
    for j in range(count):
        put_f64(out, o, values[j], tmp8, tmpf)
        o += 8
    return o


@jit_inline
def note(idx_chan, idx_log, idx_off, m, channel, log_time, offset):
    idx_chan[m], idx_log[m], idx_off[m] = channel, log_time, offset
    return m + 1


@jit
def build_chunk(buf, off, length, ev_rec, ev_chan, ev_log, n_events, chan_out, st_event,
                st_ns, st_out, n_states, out_channels, frame, out, idx_chan, idx_log,
                idx_off):
    """
    Build the output chunk's records into ``out``; return (bytes, message count).

    Event i (input record ev_rec[i]) is copied when chan_out[ev_chan[i]] >= 0; then come the
    orientation, error and tilt messages (channels out_channels[0..2], log time = stamp) of
    the states with st_event == i; states with st_event == n_events come last.  idx_* get
    each message's channel, log time and offset in the chunk (for the MessageIndex).
    """
    tmp8 = np.empty(8, dtype=np.uint8)
    tmpf = tmp8.view(np.float64)
    q_len = align8(16 + frame.shape[0] + 1) + 32
    v_len = align8(16 + frame.shape[0] + 1) + 24
    values = np.empty(4)
    o = 0
    m = 0
    k = 0
    for i in range(n_events + 1):
        if i < n_events:
            cid = chan_out[ev_chan[i]]
            if cid >= 0:
                r = ev_rec[i]
                src = off[r] + MESSAGE_HEAD
                data_len = length[r] - 22
                m = note(idx_chan, idx_log, idx_off, m, cid, ev_log[i], o)
                o = put_message_head(out, o, cid, ev_log[i], data_len)
                for j in range(data_len):
                    out[o + j] = buf[src + j]
                o += data_len
        while k < n_states and st_event[k] == i:
            ns = st_ns[k]
            for which in range(2):
                base = compiled.O_ORI if which == 0 else compiled.O_ERR
                values[0], values[1] = st_out[k, base + 1], st_out[k, base + 2]
                values[2], values[3] = st_out[k, base + 3], st_out[k, base]
                m = note(idx_chan, idx_log, idx_off, m, out_channels[which], ns, o)
                o = put_message_head(out, o, out_channels[which], ns, q_len)
                o = put_stamped(out, o, ns, frame, values, 4, tmp8, tmpf)
            for j in range(3):
                values[j] = st_out[k, compiled.O_ANG + j]
            m = note(idx_chan, idx_log, idx_off, m, out_channels[2], ns, o)
            o = put_message_head(out, o, out_channels[2], ns, v_len)
            o = put_stamped(out, o, ns, frame, values, 3, tmp8, tmpf)
            k += 1
    return o, m


@jit
def message_indexes(idx_chan, idx_log, idx_off, count, n_channels, out, offsets):
    """
    Write the MessageIndex records (channels in order of first appearance) into ``out``.

    offsets[c] = offset of channel c's record in ``out`` (-1: no message).  Returns bytes.
    """
    counts = np.zeros(n_channels + 1, dtype=np.int64)
    order = np.empty(n_channels + 1, dtype=np.int64)
    n_order = 0
    for i in range(count):
        c = idx_chan[i]
        if counts[c] == 0:
            order[n_order] = c
            n_order += 1
        counts[c] += 1
    starts = np.zeros(n_channels + 1, dtype=np.int64)
    o = 0
    for j in range(n_order):
        c = order[j]
        offsets[c] = o
        out[o] = OP_MESSAGE_INDEX
        put_u64(out, o + 1, 6 + 16 * counts[c])
        out[o + 9], out[o + 10] = c & 0xFF, (c >> 8) & 0xFF
        put_u32(out, o + 11, 16 * counts[c])
        starts[c] = o + INDEX_HEAD
        o += INDEX_HEAD + 16 * counts[c]
    for i in range(count):
        c = idx_chan[i]
        put_u64(out, starts[c], idx_log[i])
        put_u64(out, starts[c] + 8, idx_off[i])
        starts[c] += 16
    return o


def stamped_size(frame_len: int, values: int) -> int:
    """CDR bytes of a *Stamped message with a frame_id of ``frame_len`` bytes."""
    return 4 + ((16 + frame_len + 1 - 4 + 7) & ~7) + 8 * values


def warm() -> None:
    """Compile (or load from the cache) the kernels of this module."""
    ns = np.array([1_700_000_000_123_456_789, 5], dtype=np.int64)
    out = np.empty(2)
    seconds_of(ns, 2, out)
    buf = np.zeros(64, dtype=np.uint8)
    op = np.zeros(4, dtype=np.uint8)
    off = np.zeros(4, dtype=np.int64)
    ln = np.zeros(4, dtype=np.int64)
    scan_records(buf, 0, 64, op, off, ln)
    kind = np.full(65536, SKIP, dtype=np.int8)
    ev_i = np.zeros(4, dtype=np.int64)
    ev_k = np.zeros(4, dtype=np.int8)
    ev_f = np.zeros(4)
    ev_v = np.zeros((4, 3))
    decode_messages(buf, op, off, ln, 0, kind, ev_i, ev_i, ev_i, ev_k, ev_i, ev_f, ev_v, ev_k)
    st = np.zeros((1, compiled.OUT_SIZE))
    chan = np.zeros(65536, dtype=np.int64)
    outc = np.array([1, 2, 3], dtype=np.int64)
    frame = np.frombuffer(b'enu', dtype=np.uint8)
    big = np.zeros(1024, dtype=np.uint8)
    build_chunk(buf, off, ln, ev_i, ev_i, ev_i, 0, chan, ev_i, ev_i, st, 0, outc, frame, big,
                ev_i, ev_i, ev_i)
    message_indexes(ev_i, ev_i, ev_i, 0, 3, big, np.full(4, -1, dtype=np.int64))
