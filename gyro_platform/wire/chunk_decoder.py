"""
The gate's events of an MCAP buffer of records, decoded in compiled code (the replay's path).

:class:`ChunkDecoder` turns one buffer of records (a
:class:`~gyro_platform.bag.data_section.Records` from the strict
:class:`~gyro_platform.bag.data_section.DataSection` read) into event arrays
(:func:`decode_records`), with the file's channels kept by
:class:`~gyro_platform.bag.chunks.Channels`; payloads of the gate's inputs that do not
decode are counted per topic.  What a decode status means is
:func:`gyro_platform.wire.inputs.gate_event`'s.
"""
from __future__ import annotations

from typing import Callable

from gyro_platform.bag.chunks import Channels, MAX_CHANNELS
from gyro_platform.bag.data_section import MESSAGE_FIELDS, MESSAGE_HEAD, OP_MESSAGE, Records
from gyro_platform.core.gate import OTHER
from gyro_platform.jit import jit
from gyro_platform.little_endian import u16, u64
from gyro_platform.wire.cdr import ANY_FRAME, CORRUPT, decode_at, DECODED, FOREIGN, NO_ROTATION
from gyro_platform.wire.inputs import gate_event
import numpy as np

SKIP = -1                                   # channel kind: not read at all (else a gate kind)


@jit
def decode_records(buf, op, off, length, count, chan_kind, chan_layout, rot, frames, ev_rec,
                   ev_chan, ev_log, ev_kind, ev_ns, ev_vals, ev_status):
    """
    Turn the Message records among records [0, count) into events; return their count.

    chan_kind[channel id]: SKIP (not read), OTHER (copied), VELOCITY, ACCELERATION, FIX;
    chan_layout[channel id]: the :mod:`gyro_platform.wire.cdr` layout to decode, ``rot`` the
    odom frame's heading rotation (ODOMETRY).  Per event: the record index, channel, log
    time, kind, and for the gate's inputs the stamp and the values with the decode status,
    as :func:`~gyro_platform.wire.inputs.gate_event` makes them (an Odometry with a bad
    orientation a BAD_ORIENTATION event, values: the quaternion's norm; a velocity or
    acceleration in a frame not ``frames`` allows a BAD_FRAME event).  A Message record too
    short for its header is CORRUPT.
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
        if length[r] < MESSAGE_FIELDS:
            ev_chan[n], ev_log[n], ev_kind[n], ev_status[n] = -1, 0, OTHER, CORRUPT
            n += 1
            continue
        cid = u16(buf, o + 9)
        kind = chan_kind[cid]
        if kind == SKIP:
            continue
        ev_chan[n], ev_log[n], ev_kind[n], ev_status[n] = cid, u64(buf, o + 15), kind, DECODED
        if kind != OTHER:
            st, ns, x, y, z = decode_at(buf, o + MESSAGE_HEAD, length[r] - MESSAGE_FIELDS,
                                        chan_layout[cid], rot, frames, tmp8, tmpf)
            ev_kind[n], ev_status[n] = gate_event(kind, st)
            ev_ns[n] = ns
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
        (:func:`gyro_platform.wire.inputs.foreign_decoder`).
    file
        For error messages.
    rot
        (cos, sin) of the odom frame's heading (:func:`gyro_platform.wire.cdr.heading_rotation`)
        for an ODOMETRY layout.
    frames
        The frames the inputs may name (:func:`gyro_platform.wire.cdr.input_frames`; default:
        any).

    ``topic_of`` maps channel ids to topics and ``unknown_channel`` counts messages whose
    channel was never declared (not copied), both from :attr:`channels`; ``undecodable``
    counts per topic the gate inputs whose payload does not decode (copied, not simulated).

    """

    def __init__(self, kinds: dict[str, tuple[int, int]], fallback: dict[int, Callable],
                 file: str, rot: np.ndarray = NO_ROTATION, frames=ANY_FRAME):
        self.kinds = kinds
        self.rot = np.asarray(rot, dtype=np.float64)
        self.frames = frames
        self.fallback = fallback
        self.channels = Channels(file)
        self.topic_of = self.channels.topic_of
        self.chan_kind = np.full(MAX_CHANNELS, SKIP, dtype=np.int8)
        self.chan_layout = np.zeros(MAX_CHANNELS, dtype=np.int8)
        self.undecodable: dict[str, int] = {}

    @property
    def unknown_channel(self) -> int:
        """Messages read whose channel was never declared."""
        return self.channels.unknown_channel

    def decode(self, records: Records) -> Events:
        """Register channels, decode; events of undeclared channels are counted."""
        for cid in self.channels.register(records):
            kind, layout = self.kinds.get(self.topic_of[cid], (OTHER, 0))
            self.chan_kind[cid], self.chan_layout[cid] = kind, layout
        buf, op, off, length = records.buf, records.op, records.off, records.length
        ev = Events()
        ev.buf, ev.off, ev.length = buf, off, length
        n_msg = int(np.count_nonzero(op == OP_MESSAGE))
        ev.rec, ev.chan, ev.log = (np.empty(n_msg, dtype=np.int64) for _ in range(3))
        ev.kind, ev.status = np.empty(n_msg, dtype=np.int8), np.empty(n_msg, dtype=np.int8)
        ev.ns, ev.vals = np.empty(n_msg, dtype=np.int64), np.empty((n_msg, 3))
        ev.count = decode_records(buf, op, off, length, records.count, self.chan_kind,
                                  self.chan_layout, self.rot, self.frames, ev.rec, ev.chan,
                                  ev.log, ev.kind, ev.ns, ev.vals, ev.status)
        for i in np.flatnonzero(ev.status[:ev.count] != DECODED):
            self._fix_up(ev, int(i), records.data)
        return ev

    def _fix_up(self, ev: Events, i: int, data: bytes) -> None:
        """Decode an event the kernel did not: rclpy for FOREIGN, else count it undecodable."""
        kind = int(ev.kind[i])
        if ev.status[i] == FOREIGN and kind in self.fallback:
            r = ev.rec[i]
            start = int(ev.off[r]) + MESSAGE_HEAD
            decoded = self.fallback[kind](data[start:start + int(ev.length[r]) - MESSAGE_FIELDS])
            if decoded is not None:
                ev.ns[i], ev.vals[i] = decoded[1], decoded[2:]
                ev.kind[i], ev.status[i] = gate_event(kind, decoded[0])
                return
        ev.status[i] = CORRUPT
        topic = self.topic_of.get(int(ev.chan[i]), '?')
        self.undecodable[topic] = self.undecodable.get(topic, 0) + 1
        ev.kind[i] = OTHER      # copied as it is, not given to the gate


__all__ = ['ChunkDecoder', 'decode_records', 'Events', 'SKIP']
