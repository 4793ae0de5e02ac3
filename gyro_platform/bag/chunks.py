"""
MCAP records a buffer at a time, for readers and writers of whole chunks.

* :class:`Channels` keeps the Schema and Channel records of one file as a strict read
  (:class:`~gyro_platform.bag.data_section.DataSection`) meets them, and counts the messages
  of channels never declared;
* :func:`put_message_head` and :func:`message_indexes` write the Message record heads and the
  MessageIndex records of an output chunk (the records' data are the caller's: the replay's
  chunks are built by :func:`gyro_platform.wire.chunk_builder.build_chunk`).

A Message record: opcode (1 byte), body length (uint64 LE), then channel id (uint16), sequence
(uint32), log time, publish time (uint64), data.  Nothing here knows what a message holds.
"""
from __future__ import annotations

from gyro_platform.bag.data_section import (MESSAGE_FIELDS, MESSAGE_HEAD, OP_CHANNEL, OP_MESSAGE,
                                            OP_MESSAGE_INDEX, OP_SCHEMA, parse_channel,
                                            parse_schema, Records)
from gyro_platform.bag.read_errors import BagReadError, channel_redeclared
from gyro_platform.jit import jit, jit_inline
from gyro_platform.little_endian import put_u32, put_u64
import numpy as np

INDEX_HEAD = 1 + 8 + 2 + 4                  # opcode, length, channel, records byte length
MAX_CHANNELS = 65536


class Channels:
    """
    The channels of one file: id -> topic, schema id -> type name, undeclared messages.

    ``topic_of`` maps channel ids to topics, ``schemas`` schema ids to type names;
    ``unknown_channel`` counts messages whose channel was never declared (``declared``: per
    channel id).  ``file`` is for error messages.
    """

    def __init__(self, file: str):
        self.file = file
        self.topic_of: dict[int, str] = {}
        self.schemas: dict[int, str] = {}
        self.declared = np.zeros(MAX_CHANNELS, dtype=bool)
        self.unknown_channel = 0

    def register(self, records: Records) -> list[int]:
        """
        Keep the buffer's Schema and Channel records; count its undeclared messages.

        Returns the ids of the Channel records met, in order.

        Raises
        ------
        BagReadError
            A malformed record, a channel id declared again with another topic, or a message
            encoding other than cdr.

        """
        op = records.op
        met = []
        for r in np.flatnonzero((op == OP_SCHEMA) | (op == OP_CHANNEL)):
            cid = self._schema_or_channel(records, int(r))
            if cid is not None:
                met.append(cid)
        self.unknown_channel += self._undeclared(records)
        return met

    def _schema_or_channel(self, records: Records, r: int) -> int | None:
        data, off, length = records.data, int(records.off[r]), int(records.length[r])
        try:
            if records.op[r] == OP_SCHEMA:
                sid, name, _, _ = parse_schema(data, off, length)
                self.schemas[sid] = name
                return None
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
        self.declared[cid] = True
        return cid

    def _undeclared(self, records: Records) -> int:
        buf, op, off, length = records.buf, records.op, records.off, records.length
        msgs = np.flatnonzero((op == OP_MESSAGE) & (length >= MESSAGE_FIELDS))
        if not msgs.size:
            return 0
        cids = buf[off[msgs] + 9].astype(np.int64) | (buf[off[msgs] + 10].astype(np.int64) << 8)
        return int(np.count_nonzero(~self.declared[cids]))


# =========================================================================== writing
@jit_inline
def put_message_head(out, o, channel, log_time, data_len):
    """Write a Message record's head (sequence 0, publish time = log time); its data offset."""
    out[o] = OP_MESSAGE
    put_u64(out, o + 1, MESSAGE_FIELDS + data_len)
    out[o + 9], out[o + 10] = channel & 0xFF, (channel >> 8) & 0xFF
    put_u32(out, o + 11, 0)
    put_u64(out, o + 15, log_time)
    put_u64(out, o + 23, log_time)
    return o + MESSAGE_HEAD


@jit_inline
def note_message(idx_chan, idx_log, idx_off, m, channel, log_time, offset):
    """Note message ``m`` for the MessageIndex records (:func:`message_indexes`); m + 1."""
    idx_chan[m], idx_log[m], idx_off[m] = channel, log_time, offset
    return m + 1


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


__all__ = ['Channels', 'INDEX_HEAD', 'MAX_CHANNELS', 'message_indexes', 'note_message',
           'put_message_head']
