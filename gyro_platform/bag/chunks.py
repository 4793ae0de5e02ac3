"""
MCAP data sections a chunk at a time, for the replay: reading, decoding, building.

* :class:`ChunkDecoder` turns one buffer of records (a
  :class:`~gyro_platform.bag.data_section.Records` from the strict
  :class:`~gyro_platform.bag.data_section.DataSection` read) into event arrays
  (:func:`decode_records`), keeping the Schema and Channel records it meets, counting
  messages of undeclared channels and payloads that do not decode;
* :func:`build_chunk` writes an output chunk: the input messages copied and the platform
  messages of each state after the input message that released it, with the MessageIndex
  records (:func:`message_indexes`).

A Message record: opcode (1 byte), body length (uint64 LE), then channel id (uint16), sequence
(uint32), log time, publish time (uint64), data.
"""
from __future__ import annotations

from typing import Callable

from gyro_platform.bag.data_section import (MESSAGE_HEAD, OP_CHANNEL, OP_MESSAGE, OP_SCHEMA,
                                            parse_channel, parse_schema, Records)
from gyro_platform.bag.read_errors import BagReadError, channel_redeclared
from gyro_platform.core.gate import ACCELERATION, BAD_FRAME, BAD_ORIENTATION, FIX, OTHER, VELOCITY
from gyro_platform.jit import jit, jit_inline
from gyro_platform.wire.cdr import (ANY_FRAME, BAD_QUATERNION, CORRUPT, decode_at, DECODED,
                                    FOREIGN, IMU_VALUES, NAVSATFIX, NO_ROTATION, put_platform,
                                    put_u32, put_u64, STAMPED_VECTOR, u16, u64, WRONG_FRAME)
import numpy as np

OP_MESSAGE_INDEX = 7
INDEX_HEAD = 1 + 8 + 2 + 4                  # opcode, length, channel, records byte length
SKIP = -1                                   # channel kind: not read at all (else a gate kind)
MAX_CHANNELS = 65536


# =========================================================================== decoding
@jit
def decode_records(buf, op, off, length, count, chan_kind, chan_layout, rot, frames, ev_rec,
                   ev_chan, ev_log, ev_kind, ev_ns, ev_vals, ev_status):
    """
    Turn the Message records among records [0, count) into events; return their count.

    chan_kind[channel id]: SKIP (not read), OTHER (copied), VELOCITY, ACCELERATION, FIX;
    chan_layout[channel id]: the :mod:`gyro_platform.wire.cdr` layout to decode, ``rot`` the
    odom frame's heading rotation (ODOMETRY).  Per event: the record index, channel, log
    time, kind, and for the gate's inputs the stamp and the values with the decode status.  A
    Message record too short for its header is CORRUPT; an Odometry with a bad orientation
    becomes a BAD_ORIENTATION event (values: the quaternion's norm), a velocity or
    acceleration in a frame not ``frames`` allows (:func:`gyro_platform.wire.cdr.input_frames`)
    a BAD_FRAME event, for the gate to count.
    """
    tmp8 = np.empty(8, dtype=np.uint8)
    tmpf = tmp8.view(np.float64)
    n = 0
    for r in range(count):
        if op[r] != OP_MESSAGE:
            continue
        o = off[r]
        ev_rec[n] = r
        ev_ns[n] = 0
        ev_vals[n, 0], ev_vals[n, 1], ev_vals[n, 2] = 0.0, 0.0, 0.0
        if length[r] < 22:
            ev_chan[n], ev_log[n], ev_kind[n], ev_status[n] = -1, 0, OTHER, CORRUPT
            n += 1
            continue
        cid = u16(buf, o + 9)
        kind = chan_kind[cid]
        if kind == SKIP:
            continue
        ev_chan[n], ev_log[n], ev_kind[n], ev_status[n] = cid, u64(buf, o + 15), kind, DECODED
        if kind != OTHER:
            st, ns, x, y, z = decode_at(buf, o + MESSAGE_HEAD, length[r] - 22,
                                        chan_layout[cid], rot, frames, tmp8, tmpf)
            if st == BAD_QUATERNION:
                st, ev_kind[n] = DECODED, BAD_ORIENTATION
            elif st == WRONG_FRAME:
                st, ev_kind[n] = DECODED, BAD_FRAME
            ev_status[n], ev_ns[n] = st, ns
            ev_vals[n, 0], ev_vals[n, 1], ev_vals[n, 2] = x, y, z
        n += 1
    return n


class Events:
    """One buffer's decoded messages: arrays of ``count`` events in file order."""

    __slots__ = ('buf', 'off', 'length', 'count', 'rec', 'chan', 'log', 'kind', 'ns', 'vals',
                 'status')


class ChunkDecoder:
    """
    Buffers of records -> :class:`Events`, with the channels of one file.

    Parameters
    ----------
    kinds
        Topic -> (gate kind VELOCITY / ACCELERATION / FIX, cdr layout) for the gate's
        inputs; other topics are copied (OTHER).
    fallback
        Gate kind -> function(CDR bytes) -> (status, stamp ns, x, y, z) or None, for payloads
        in another encapsulation (FOREIGN): rclpy's deserializer
        (:func:`gyro_platform.bag.foreign.foreign_decoder`).
    file
        For error messages.
    rot
        (cos, sin) of the odom frame's heading (:func:`gyro_platform.wire.cdr.heading_rotation`)
        for an ODOMETRY layout.
    frames
        The frames the inputs may name (:func:`gyro_platform.wire.cdr.input_frames`; default:
        any).

    ``topic_of`` maps channel ids to topics; ``unknown_channel`` counts messages whose
    channel was never declared (not copied), ``undecodable`` counts per topic the gate inputs
    whose payload does not decode (copied, not simulated), with ``first_undecodable`` = (topic,
    log time) of the first.

    """

    def __init__(self, kinds: dict[str, tuple[int, int]], fallback: dict[int, Callable],
                 file: str, rot: np.ndarray = NO_ROTATION, frames=ANY_FRAME):
        self.kinds = kinds
        self.rot = np.asarray(rot, dtype=np.float64)
        self.frames = frames
        self.fallback = fallback
        self.file = file
        self.chan_kind = np.full(MAX_CHANNELS, SKIP, dtype=np.int8)
        self.chan_layout = np.zeros(MAX_CHANNELS, dtype=np.int8)
        self.topic_of: dict[int, str] = {}
        self.schemas: dict[int, str] = {}
        self.unknown_channel = 0
        self.undecodable: dict[str, int] = {}
        self.first_undecodable: tuple[str, int] | None = None

    def _schema_or_channel(self, records: Records, r: int) -> None:
        data, off, length = records.data, int(records.off[r]), int(records.length[r])
        try:
            if records.op[r] == OP_SCHEMA:
                sid, name, _, _ = parse_schema(data, off, length)
                self.schemas[sid] = name
                return
            cid, _sid, topic, encoding, _ = parse_channel(data, off, length)
        except (ValueError, UnicodeDecodeError) as err:
            raise BagReadError(f'{self.file}: corrupt MCAP data ({err}); try: gyro-platform '
                               f'bag repair {self.file}') from None
        known = self.topic_of.get(cid)
        if known is not None and known != topic:
            raise channel_redeclared(self.file, cid, known, topic)
        if encoding != 'cdr':
            raise BagReadError(f'{self.file}: topic {topic} has message encoding '
                               f"'{encoding}', only cdr is supported")
        self.topic_of[cid] = topic
        kind, layout = self.kinds.get(topic, (OTHER, 0))
        self.chan_kind[cid], self.chan_layout[cid] = kind, layout

    def decode(self, records: Records) -> Events:
        """Register channels, decode; events of undeclared channels are counted."""
        buf, op, off, length = records.buf, records.op, records.off, records.length
        for r in np.flatnonzero((op == OP_SCHEMA) | (op == OP_CHANNEL)):
            self._schema_or_channel(records, int(r))
        ev = Events()
        ev.buf, ev.off, ev.length = buf, off, length
        n_msg = int(np.count_nonzero(op == OP_MESSAGE))
        ev.rec, ev.chan, ev.log = (np.empty(n_msg, dtype=np.int64) for _ in range(3))
        ev.kind, ev.status = np.empty(n_msg, dtype=np.int8), np.empty(n_msg, dtype=np.int8)
        ev.ns, ev.vals = np.empty(n_msg, dtype=np.int64), np.empty((n_msg, 3))
        declared = self.chan_kind != SKIP
        self.unknown_channel += self._undeclared(buf, op, off, length, declared)
        ev.count = decode_records(buf, op, off, length, records.count, self.chan_kind,
                                  self.chan_layout, self.rot, self.frames, ev.rec, ev.chan,
                                  ev.log, ev.kind,
                                  ev.ns, ev.vals, ev.status)
        for i in np.flatnonzero(ev.status[:ev.count] != DECODED):
            self._fix_up(ev, int(i), records.data)
        return ev

    @staticmethod
    def _undeclared(buf, op, off, length, declared) -> int:
        msgs = np.flatnonzero((op == OP_MESSAGE) & (length >= 22))
        if not msgs.size:
            return 0
        cids = buf[off[msgs] + 9].astype(np.int64) | (buf[off[msgs] + 10].astype(np.int64) << 8)
        return int(np.count_nonzero(~declared[cids]))

    def _fix_up(self, ev: Events, i: int, data: bytes) -> None:
        """Decode an event the kernel did not: rclpy for FOREIGN, else count it undecodable."""
        kind = int(ev.kind[i])
        if ev.status[i] == FOREIGN and kind in self.fallback:
            r = ev.rec[i]
            start = int(ev.off[r]) + MESSAGE_HEAD
            decoded = self.fallback[kind](data[start:start + int(ev.length[r]) - 22])
            if decoded is not None:
                status, ev.ns[i], ev.vals[i] = decoded[0], decoded[1], decoded[2:]
                ev.status[i] = DECODED
                if status == BAD_QUATERNION:
                    ev.kind[i] = BAD_ORIENTATION
                elif status == WRONG_FRAME:
                    ev.kind[i] = BAD_FRAME
                return
        ev.status[i] = CORRUPT
        topic = self.topic_of.get(int(ev.chan[i]), '?')
        self.undecodable[topic] = self.undecodable.get(topic, 0) + 1
        if self.first_undecodable is None:
            self.first_undecodable = (topic, int(ev.log[i]))
        ev.kind[i] = OTHER      # copied as it is, not given to the gate


# =========================================================================== writing
@jit_inline
def put_message_head(out, o, channel, log_time, data_len):
    """Write a Message record's head (sequence 0, publish time = log time); its data offset."""
    out[o] = OP_MESSAGE
    put_u64(out, o + 1, 22 + data_len)
    out[o + 9], out[o + 10] = channel & 0xFF, (channel >> 8) & 0xFF
    put_u32(out, o + 11, 0)
    put_u64(out, o + 15, log_time)
    put_u64(out, o + 23, log_time)
    return o + MESSAGE_HEAD


@jit_inline
def _note(idx_chan, idx_log, idx_off, m, channel, log_time, offset):
    idx_chan[m], idx_log[m], idx_off[m] = channel, log_time, offset
    return m + 1


@jit
def build_chunk(buf, off, length, ev_rec, ev_chan, ev_log, n_events, chan_out, st_event,
                st_ns, st_out, n_states, out_channels, frames, cov, out, idx_chan, idx_log,
                idx_off, log_offset):
    """
    Build the output chunk's records in ``out``; return (bytes, message count).

    Event i (input record ev_rec[i]) is copied when chan_out[ev_chan[i]] >= 0 (its channel
    in the output); then come the messages of the states with st_event == i on
    out_channels[which] (-1: not written; which as :func:`put_platform`, with its frames
    and cov), log time = the stamp + ``log_offset`` (0 unless the input logs on another
    clock than its stamps); states with st_event == n_events come last.  idx_* get each
    message's channel, log time and offset.
    """
    tmp8 = np.empty(8, dtype=np.uint8)
    tmpf = tmp8.view(np.float64)
    values = np.empty(IMU_VALUES)
    o = 0
    m = 0
    k = 0
    for i in range(n_events + 1):
        if i < n_events and ev_chan[i] >= 0:
            cid = chan_out[ev_chan[i]]
            if cid >= 0:
                r = ev_rec[i]
                src = off[r] + MESSAGE_HEAD
                data_len = length[r] - 22
                m = _note(idx_chan, idx_log, idx_off, m, cid, ev_log[i], o)
                o = put_message_head(out, o, cid, ev_log[i], data_len)
                for j in range(data_len):
                    out[o + j] = buf[src + j]
                o += data_len
        while k < n_states and st_event[k] == i:
            ns = st_ns[k]
            for which in range(out_channels.shape[0]):
                cid = out_channels[which]
                if cid < 0:
                    continue
                m = _note(idx_chan, idx_log, idx_off, m, cid, ns + log_offset, o)
                start = put_message_head(out, o, cid, ns + log_offset, 0)
                end = put_platform(out, start, ns, frames, cov, st_out[k], which, values, tmp8,
                                   tmpf)
                put_u64(out, o + 1, 22 + end - start)
                o = end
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


__all__ = ['ACCELERATION', 'ChunkDecoder', 'CORRUPT', 'DECODED', 'Events', 'FIX', 'NAVSATFIX',
           'OTHER', 'STAMPED_VECTOR', 'VELOCITY', 'build_chunk', 'message_indexes']
