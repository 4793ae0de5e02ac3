"""
Bulk reading of MCAP files for the bulk replay: a chunk at a time, decoded in compiled code.

:func:`record_buffers` walks a file's data section in file order and yields each chunk's
decompressed records (zstd, lz4 or none; CRC checked as the reference reader does) and runs
of records outside chunks, so memory is bounded by the chunk size.  :class:`ChunkDecoder`
turns one buffer into event arrays (:func:`gyro_platform.bag.bulk_cdr.decode_messages`),
handling Schema and Channel records as :mod:`gyro_platform.bag.reader` does and decoding
the messages the compiled path does not know with the per-message decoders.
"""
from __future__ import annotations

import struct
from typing import Callable, Iterator

from gyro_platform.bag import bulk_cdr
from gyro_platform.bag.bulk_cdr import (ACCELERATION, COPY, FIX, NEEDS_PYTHON, OP_CHANNEL,
                                        OP_CHUNK, OP_MESSAGE, OP_SCHEMA, SKIP, VELOCITY)
from gyro_platform.bag.reader import BagReadError, MAGIC
import numpy as np

_RECORD_HEAD = struct.Struct('<BQ')
_CHUNK_FIELDS = struct.Struct('<QQQI')    # start, end, uncompressed size, crc
OP_DATA_END, OP_FOOTER = 0x0F, 0x02
TOP_LEVEL_BATCH = 1 << 20                 # bytes of loose records handed over at once


_ZSTD = []


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        if not _ZSTD:
            import zstandard
            _ZSTD.append(zstandard.ZstdDecompressor())
        return _ZSTD[0].decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression '{compression}'")


def record_buffers(file: str) -> Iterator[bytes]:
    """
    Return the records of ``file``'s data section in file order, in buffers (bytes).

    Each chunk gives one buffer (its decompressed records); records outside chunks come in
    buffers of about :data:`TOP_LEVEL_BATCH` bytes.  Raises :class:`BagReadError` (one line)
    for anything corrupt.
    """
    import zlib
    try:
        with open(file, 'rb', buffering=1 << 20) as f:
            if f.read(len(MAGIC)) != MAGIC:
                raise BagReadError(f'{file}: not an MCAP file (bad magic at the start)')
            loose = bytearray()
            while True:
                head = f.read(9)
                if len(head) < 9:
                    raise EOFError('the data section ends inside a record')
                op, length = _RECORD_HEAD.unpack(head)
                if op == OP_CHUNK:
                    if loose:
                        yield bytes(loose)
                        loose.clear()
                    body = f.read(length)
                    if len(body) != length:
                        raise EOFError('a chunk runs past the end of the file')
                    _, _, size, crc = _CHUNK_FIELDS.unpack_from(body, 0)
                    (n,) = struct.unpack_from('<I', body, 28)
                    compression = body[32:32 + n].decode()
                    (records_len,) = struct.unpack_from('<Q', body, 32 + n)
                    start = 40 + n
                    data = _decompress(compression, body[start:start + records_len], size)
                    if len(data) != size:
                        raise ValueError(f'chunk decompressed to {len(data)} bytes, its '
                                         f'header says {size}')
                    if crc and zlib.crc32(data) != crc:
                        raise ValueError('chunk CRC mismatch')
                    yield data
                elif op in (OP_MESSAGE, OP_SCHEMA, OP_CHANNEL):
                    body = f.read(length)
                    if len(body) != length:
                        raise EOFError('a record runs past the end of the file')
                    loose += head
                    loose += body
                    if len(loose) >= TOP_LEVEL_BATCH:
                        yield bytes(loose)
                        loose.clear()
                elif op in (OP_DATA_END, OP_FOOTER):
                    break
                else:
                    f.seek(length, 1)
            if loose:
                yield bytes(loose)
    except BagReadError:
        raise
    except Exception as err:  # noqa: BLE001 - zstd, lz4, struct, EOF: all mean corrupt
        raise BagReadError(f'{file}: corrupt MCAP data ({type(err).__name__}: {err}); try: '
                           f'gyro-platform bag repair {file}') from None


class Events:
    """One buffer's decoded messages (arrays of ``count`` events, file order)."""

    __slots__ = ('buf', 'off', 'length', 'count', 'rec', 'chan', 'log', 'kind', 'ns', 't',
                 'vals', 'status')


class ChunkDecoder:
    """
    Buffers of records -> :class:`Events`, with the channels of one file.

    Parameters
    ----------
    kinds
        Topic -> VELOCITY / ACCELERATION / FIX for the gate's inputs; other topics are COPY.
    skip_copy
        Topics read (counted) but not copied (the output topics of an input bag).
    fallback
        Kind -> function(CDR bytes) -> (stamp ns, x, y, z) or (stamp ns, status, lat, lon):
        the per-message decoders, for what the compiled path flags.
    file
        For error messages.

    """

    def __init__(self, kinds: dict[str, int], fallback: dict[int, Callable], file: str):
        self.kinds = kinds
        self.fallback = fallback
        self.file = file
        self.chan_kind = np.full(65536, SKIP, dtype=np.int8)
        self.topic_of: dict[int, str] = {}
        self.schemas: dict[int, str] = {}

    def _schema_or_channel(self, buf: bytes, off: int) -> None:
        op = buf[off]
        o = off + 9
        if op == OP_SCHEMA:
            (sid,) = struct.unpack_from('<H', buf, o)
            name, _ = _string(buf, o + 2)
            self.schemas[sid] = name
            return
        cid, _sid = struct.unpack_from('<HH', buf, o)
        topic, o = _string(buf, o + 4)
        encoding, o = _string(buf, o)
        if encoding != 'cdr':
            raise BagReadError(f'{self.file}: topic {topic} has message encoding '
                               f"'{encoding}', only cdr is supported")
        self.topic_of[cid] = topic
        self.chan_kind[cid] = self.kinds.get(topic, COPY)

    def decode(self, data: bytes) -> Events:
        """Scan, register channels, decode; events of SKIP channels are left out."""
        buf = np.frombuffer(data, dtype=np.uint8)
        cap = len(data) // 9 + 1
        op = np.empty(cap, dtype=np.uint8)
        off = np.empty(cap, dtype=np.int64)
        length = np.empty(cap, dtype=np.int64)
        count, stop = bulk_cdr.scan_records(buf, 0, len(data), op, off, length)
        if stop != len(data):
            raise BagReadError(f'{self.file}: corrupt MCAP data (a record runs past the end '
                               f'of its chunk); try: gyro-platform bag repair {self.file}')
        op, off, length = op[:count], off[:count], length[:count]
        for r in np.flatnonzero((op == OP_SCHEMA) | (op == OP_CHANNEL)):
            self._schema_or_channel(data, int(off[r]))
        n_msg = count
        ev = Events()
        ev.buf, ev.off, ev.length = buf, off, length
        ev.rec = np.empty(n_msg, dtype=np.int64)
        ev.chan = np.empty(n_msg, dtype=np.int64)
        ev.log = np.empty(n_msg, dtype=np.int64)
        ev.kind = np.empty(n_msg, dtype=np.int8)
        ev.ns = np.empty(n_msg, dtype=np.int64)
        ev.t = np.empty(n_msg)
        ev.vals = np.empty((n_msg, 3))
        ev.status = np.empty(n_msg, dtype=np.int8)
        ev.count = bulk_cdr.decode_messages(buf, op, off, length, count, self.chan_kind,
                                            ev.rec, ev.chan, ev.log, ev.kind, ev.ns, ev.t,
                                            ev.vals, ev.status)
        for i in np.flatnonzero(ev.status[:ev.count] == NEEDS_PYTHON):
            r = ev.rec[i]
            start = int(off[r]) + bulk_cdr.MESSAGE_HEAD
            payload = data[start:start + int(length[r]) - 22]
            ns, a, b, c = self.fallback[int(ev.kind[i])](payload)
            ev.ns[i], ev.t[i] = ns, ns / bulk_cdr.NS_PER_S
            ev.vals[i] = (b, c, a) if ev.kind[i] == FIX else (a, b, c)
        return ev


def _string(buf: bytes, o: int) -> tuple[str, int]:
    (n,) = struct.unpack_from('<I', buf, o)
    return bytes(buf[o + 4:o + 4 + n]).decode(), o + 4 + n


__all__ = ['ACCELERATION', 'COPY', 'ChunkDecoder', 'Events', 'FIX', 'VELOCITY',
           'record_buffers']
