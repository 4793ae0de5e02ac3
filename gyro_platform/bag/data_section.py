"""
The data section of one MCAP file, read strictly (every reader) or salvaging (bag repair).

Every command that reads messages (replay, report, info without a summary, bag repair) goes
through :class:`DataSection`, so they agree on what is damaged: what makes a strict read
fail ("try: gyro-platform bag repair") is exactly what a salvaging read skips and repairs.

* Records outside chunks come in buffers of about :data:`TOP_LEVEL_BATCH` bytes; each chunk
  gives one buffer (its decompressed records, size and CRC checked): memory is bounded by the
  chunk size.  Each buffer comes scanned (:class:`Records`: opcode, offset and body length of
  each record).
* Damage, strict: a :class:`~gyro_platform.bag.read_errors.BagReadError` (one line).  Salvaging:
  a chunk that does not decompress or check is skipped whole; of a chunk whose records do
  not fill it, the records before the damage are kept; a record that runs past the end of
  the file ends the read (a truncation).  Each is noted in :attr:`DataSection.damage`.
* Records of an opcode that has no place in a data section (an unknown one, or a summary
  record) are skipped, as the MCAP specification asks of readers, and counted in
  :attr:`DataSection.unexpected`: a damaged opcode byte looks like this, so the commands
  say how many they skipped.

Record layout (MCAP): opcode (1 byte), body length (uint64 LE), body.
"""
from __future__ import annotations

import os
import struct
from typing import Iterator
import zlib

from gyro_platform.bag.read_errors import BagReadError
from gyro_platform.jit import jit
from gyro_platform.little_endian import u16, u64
import numpy as np

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_ATTACHMENT, OP_METADATA, OP_DATA_END = 7, 9, 0x0C, 0x0F
RECORD_HEAD = 1 + 8                         # opcode, body length
# a Message body before its data: channel, sequence, log time, publish time
MESSAGE_FIELDS = 2 + 4 + 8 + 8
MESSAGE_HEAD = RECORD_HEAD + MESSAGE_FIELDS  # a Message record before its data
# records with a place at the top level of a data section, and their smallest body
_TOP_LEVEL = {OP_HEADER: 8, OP_SCHEMA: 2 + 4 + 4 + 4, OP_CHANNEL: 2 + 2 + 4 + 4 + 4,
              OP_MESSAGE: MESSAGE_FIELDS, OP_CHUNK: 8 + 8 + 8 + 4 + 4 + 8,
              OP_MESSAGE_INDEX: 2 + 4,
              OP_ATTACHMENT: 0, OP_METADATA: 0}
_IN_CHUNK = (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE)
_RECORD_HEAD = struct.Struct('<BQ')
_CHUNK_FIELDS = struct.Struct('<QQQI')     # start, end, uncompressed size, crc
TOP_LEVEL_BATCH = 1 << 20                   # bytes of loose records handed over at once
_ZSTD = []


class Records:
    """One buffer of whole records: ``buf`` (uint8) and per record ``op``, ``off``, ``length``."""

    __slots__ = ('data', 'buf', 'op', 'off', 'length', 'count')

    def __init__(self, data: bytes, op, off, length):
        self.data = data
        self.buf = np.frombuffer(data, dtype=np.uint8)
        self.op, self.off, self.length = op, off, length
        self.count = len(op)


@jit
def scan_records(buf, start, end, op, off, length):
    """
    (opcode, offset, body length) of every record of buf[start:end]; returns (count, stop).

    Stops early at a record that runs past ``end`` (the caller reports the damage) or when
    the output arrays are full.
    """
    n = 0
    o = start
    cap = op.shape[0]
    while o + 9 <= end and n < cap:
        ln = u64(buf, o + 1)
        if ln < 0 or ln > end - o - 9:          # not o + 9 + ln: that may overflow
            break
        op[n], off[n], length[n] = buf[o], o, ln
        n += 1
        o += 9 + ln
    return n, o


def scan(data: bytes) -> tuple[Records, int]:
    """Scan a buffer of records; return them and where the scan stopped (len(data): all)."""
    buf = np.frombuffer(data, dtype=np.uint8)
    cap = len(data) // 9 + 1
    op = np.empty(cap, dtype=np.uint8)
    off = np.empty(cap, dtype=np.int64)
    length = np.empty(cap, dtype=np.int64)
    count, stop = scan_records(buf, 0, len(data), op, off, length)
    return Records(data, op[:count], off[:count], length[:count]), int(stop)


def _string(buf: bytes, o: int, end: int) -> tuple[str, int]:
    if o + 4 > end:
        raise ValueError('a string runs past its record')
    (n,) = struct.unpack_from('<I', buf, o)
    if n > end - o - 4:
        raise ValueError('a string runs past its record')
    return bytes(buf[o + 4:o + 4 + n]).decode(), o + 4 + n


def _string_map(data: bytes, o: int, end: int) -> dict[str, str]:
    """Read a map<string, string> at ``o``: its byte length (uint32), then key, value, ...."""
    if o + 4 > end:
        raise ValueError('a record too short for its fields')
    (n,) = struct.unpack_from('<I', data, o)
    o += 4
    if n > end - o:
        raise ValueError('a map runs past its record')
    stop, items = o + n, {}
    while o < stop:
        key, o = _string(data, o, stop)
        items[key], o = _string(data, o, stop)
    return items


def parse_schema(data: bytes, off: int, length: int) -> tuple[int, str, str, bytes]:
    """Parse a Schema record at ``off``: (id, name, encoding, data); ValueError if malformed."""
    o, end = off + 9, off + 9 + length
    if length < _TOP_LEVEL[OP_SCHEMA]:
        raise ValueError('a Schema record too short for its fields')
    (sid,) = struct.unpack_from('<H', data, o)
    name, o = _string(data, o + 2, end)
    encoding, o = _string(data, o, end)
    if o + 4 > end:
        raise ValueError('a Schema record too short for its fields')
    (n,) = struct.unpack_from('<I', data, o)
    if n > end - o - 4:
        raise ValueError('a Schema record whose data runs past it')
    return sid, name, encoding, bytes(data[o + 4:o + 4 + n])


def parse_channel(data: bytes, off: int, length: int) -> tuple[int, int, str, str, dict]:
    """Parse a Channel record: (id, schema id, topic, message encoding, metadata)."""
    o, end = off + 9, off + 9 + length
    if length < _TOP_LEVEL[OP_CHANNEL]:
        raise ValueError('a Channel record too short for its fields')
    cid, sid = struct.unpack_from('<HH', data, o)
    topic, o = _string(data, o + 4, end)
    encoding, o = _string(data, o, end)
    return cid, sid, topic, encoding, _string_map(data, o, end)


def parse_metadata(data: bytes, off: int, length: int) -> tuple[str, dict]:
    """Parse a Metadata record: (name, metadata); ValueError if malformed."""
    o, end = off + 9, off + 9 + length
    name, o = _string(data, o, end)
    return name, _string_map(data, o, end)


def message_fields(records: Records, r: int) -> tuple[int, int, bytes]:
    """Return Message record ``r``'s (channel id, log time, data) (body >= MESSAGE_FIELDS)."""
    o = int(records.off[r])
    cid = int(u16(records.buf, o + 9))
    log_time = int.from_bytes(records.data[o + 15:o + 23], 'little')
    return cid, log_time, records.data[o + MESSAGE_HEAD:o + RECORD_HEAD
                                       + int(records.length[r])]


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


def _chunk_records(body: bytes) -> bytes:
    """Decompress a Chunk body's records, size and CRC checked; ValueError if damaged."""
    if len(body) < _TOP_LEVEL[OP_CHUNK]:
        raise ValueError('a Chunk record too short for its fields')
    _, _, size, crc = _CHUNK_FIELDS.unpack_from(body, 0)
    compression, o = _string(body, 28, len(body))
    (records_len,) = struct.unpack_from('<Q', body, o) if o + 8 <= len(body) else (-1,)
    if records_len < 0 or records_len > len(body) - o - 8:
        raise ValueError("a chunk's records run past the chunk")
    try:
        data = _decompress(compression, body[o + 8:o + 8 + records_len], size)
    except ValueError:
        raise
    except Exception as err:  # noqa: BLE001 - zstd and lz4 raise their own error types
        raise ValueError(f'chunk does not decompress ({type(err).__name__}: {err})') from None
    if len(data) != size:
        raise ValueError(f'chunk decompressed to {len(data)} bytes, its header says {size}')
    if crc and zlib.crc32(data) != crc:
        raise ValueError('chunk CRC mismatch')
    return data


class DataSection:
    """
    Read the data section of ``file`` in scanned buffers of records.

    Parameters
    ----------
    file
        An ``.mcap`` file.
    salvage
        False (every reader): damage raises :class:`BagReadError`.  True (bag repair): damage
        is noted in :attr:`damage` and skipped as the module docstring says.

    Attributes (complete once :meth:`buffers` is exhausted): ``unexpected`` (opcode ->
    records skipped), ``damage`` (one line each), ``skipped_chunks``, ``partial_chunks``,
    ``truncated`` (the read ended at damage before DataEnd / Footer).

    """

    def __init__(self, file: str, salvage: bool = False):
        self.file = file
        self.salvage = salvage
        self.unexpected: dict[int, int] = {}
        self.damage: list[str] = []
        self.skipped_chunks = 0
        self.partial_chunks = 0
        self.truncated = False

    def _damaged(self, what: str) -> None:
        """Strict: raise; salvaging: note it."""
        if not self.salvage:
            raise BagReadError(f'{self.file}: corrupt MCAP data ({what}); try: '
                               f'gyro-platform bag repair {self.file}')
        self.damage.append(what)

    def _unexpected(self, op: int) -> None:
        self.unexpected[op] = self.unexpected.get(op, 0) + 1

    def buffers(self) -> Iterator[Records]:
        """Yield the data section's records in file order, one scanned buffer at a time."""
        try:
            with open(self.file, 'rb', buffering=1 << 20) as f:
                if f.read(len(MAGIC)) != MAGIC:
                    if not self.salvage:
                        raise BagReadError(f'{self.file}: not an MCAP file (bad magic at the '
                                           'start)')
                    self.damage.append('bad magic at the start')
                yield from self._read(f, os.fstat(f.fileno()).st_size)
        except OSError as err:
            raise BagReadError(f'{self.file}: cannot read: {err.strerror or err}') from None

    def _read(self, f, size: int) -> Iterator[Records]:
        loose = bytearray()
        offset = len(MAGIC)
        while True:
            head = f.read(9)
            if len(head) < 9:
                yield from self._loose(loose)
                self.truncated = True
                self._damaged(f'the data section ends inside a record at byte {offset}')
                return
            op, length = _RECORD_HEAD.unpack(head)
            if op in (OP_DATA_END, OP_FOOTER):
                yield from self._loose(loose)
                return
            body = f.read(length) if length <= size - offset - 9 else b''
            if len(body) != length:
                yield from self._loose(loose)
                self.truncated = True
                self._damaged(f'a record of {length} bytes at byte {offset} runs past the end '
                              'of the file')
                return
            at, offset = offset, offset + 9 + length
            if op not in _TOP_LEVEL:
                self._unexpected(op)
            elif length < _TOP_LEVEL[op]:
                self._damaged(f'a record of opcode 0x{op:02x} at byte {at} is too short '
                              f'({length} bytes)')
            elif op == OP_CHUNK:
                yield from self._loose(loose)
                try:
                    data = _chunk_records(body)
                except (ValueError, struct.error, UnicodeDecodeError) as err:
                    self.skipped_chunks += 1
                    self._damaged(f'the chunk at byte {at}: {err}')
                    continue
                yield from self._chunk(data, at)
            elif op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_METADATA):
                loose += head
                loose += body
                if len(loose) >= TOP_LEVEL_BATCH:
                    yield from self._loose(loose)

    def _loose(self, loose: bytearray) -> Iterator[Records]:
        if loose:
            records, _ = scan(bytes(loose))     # whole records by construction
            loose.clear()
            yield records

    def _chunk(self, data: bytes, at: int) -> Iterator[Records]:
        records, stop = scan(data)
        if stop != len(data):
            self.partial_chunks += 1
            self._damaged(f'in the chunk at byte {at}, a record at offset {stop} runs past '
                          'the end of the chunk')
        short = (records.op == OP_MESSAGE) & (records.length < _TOP_LEVEL[OP_MESSAGE])
        if short.any():
            self._damaged(f'in the chunk at byte {at}, {int(short.sum())} Message record(s) '
                          'too short for their fields')
        inside = np.isin(records.op, _IN_CHUNK) & ~short
        if not inside.all():
            for op in records.op[~inside & ~short].tolist():
                self._unexpected(op)
            keep = np.flatnonzero(inside)
            records.op, records.off = records.op[keep], records.off[keep]
            records.length, records.count = records.length[keep], len(keep)
        yield records

    def unexpected_text(self) -> str | None:
        """One line on the records skipped for their opcode, or None."""
        if not self.unexpected:
            return None
        ops = ', '.join(f'0x{op:02x}' for op in sorted(self.unexpected))
        return (f'{sum(self.unexpected.values())} record(s) with an opcode that has no place '
                f'in a data section ({ops}) in {self.file}: skipped')


__all__ = ['DataSection', 'MAGIC', 'MESSAGE_FIELDS', 'MESSAGE_HEAD', 'OP_CHANNEL', 'OP_CHUNK',
           'OP_MESSAGE', 'OP_METADATA', 'OP_SCHEMA', 'Records', 'message_fields', 'parse_channel',
           'parse_metadata', 'parse_schema', 'scan', 'scan_records']
