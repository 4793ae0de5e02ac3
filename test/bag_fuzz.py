"""
Deterministic damaged bags for the hostile-input tests of ``gyro-platform`` (a library).

Everything is derived from a seed with ``numpy.random.default_rng``: the same seed and folder
give the same bags byte for byte (only ``meta_paths_absolute`` embeds the folder's path).

* Clean bags (:func:`build_bases`): ``/base/velocity`` (TwistStamped), ``/base/acceleration``
  (AccelStamped), ``/base/fix`` (NavSatFix) at 100 Hz and an unrelated ``/aux/status``
  (std_msgs/String, 10 Hz), written by the project's own ``BagWriter`` (``ours``, zstd chunks),
  by ``mcap.Writer`` (``lz4`` chunks; ``unchunked``), by ``rosbags.rosbag2.Writer``
  (``rosbags``), and a ``replayed`` bag that also carries ``/platform/*`` (for ``report``).
* A small MCAP model (:class:`McapModel`, :func:`parse_mcap`, :func:`serialize`) that takes a
  file apart into records, decompresses chunks (zstd, lz4) and writes it back with fresh
  lengths, CRCs, message indexes and summary, so that damage inside a chunk reaches the
  decoder instead of just failing a CRC.
* Damage operators, each returning a one-line description: byte operators ``f(data:
  bytearray, rng)`` edit the finished file, model operators ``f(model, rng)`` edit records
  before serialization, chunk-content operators ``f(raw: bytearray, rng)`` edit a chunk's
  decompressed records (CRC fixed afterwards), folder operators ``f(bag_dir, rng)`` damage
  ``metadata.yaml``.
* :func:`corpus` / :func:`fast_corpus`: damaged bag folders ``(name, path, description)``.
* :func:`independent_counts`: a tolerant decode (own record parser, CRCs not checked, rosbags'
  CDR deserializer) of what survives in a bag, the reference of the silent-loss rule.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import hashlib
import math
import os
import shutil
import struct
from typing import Callable, Iterator
import zlib

import numpy as np
import yaml

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT = 0x06, 0x07, 0x08, 0x09
OP_ATTACHMENT_INDEX, OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX = 0x0A, 0x0B, 0x0C, 0x0D
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F
VALID_OPCODES = (OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK,
                 OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX,
                 OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END)
OP_NAMES = {OP_HEADER: 'header', OP_FOOTER: 'footer', OP_SCHEMA: 'schema',
            OP_CHANNEL: 'channel', OP_MESSAGE: 'message', OP_CHUNK: 'chunk',
            OP_MESSAGE_INDEX: 'message_index', OP_CHUNK_INDEX: 'chunk_index',
            OP_ATTACHMENT: 'attachment', OP_ATTACHMENT_INDEX: 'attachment_index',
            OP_STATISTICS: 'statistics', OP_METADATA: 'metadata',
            OP_METADATA_INDEX: 'metadata_index', OP_SUMMARY_OFFSET: 'summary_offset',
            OP_DATA_END: 'data_end'}

VELOCITY, ACCELERATION, FIX, AUX = '/base/velocity', '/base/acceleration', '/base/fix', \
    '/aux/status'
ORIENTATION, ERROR, TILT = '/platform/orientation', '/platform/error', '/platform/tilt'
TWIST_T, ACCEL_T = 'geometry_msgs/msg/TwistStamped', 'geometry_msgs/msg/AccelStamped'
FIX_T, STRING_T = 'sensor_msgs/msg/NavSatFix', 'std_msgs/msg/String'
QUAT_T, VEC3_T = 'geometry_msgs/msg/QuaternionStamped', 'geometry_msgs/msg/Vector3Stamped'
INPUT_TOPICS = {VELOCITY: TWIST_T, ACCELERATION: ACCEL_T, FIX: FIX_T, AUX: STRING_T}
PLATFORM_TOPICS = {ORIENTATION: QUAT_T, ERROR: QUAT_T, TILT: VEC3_T}
T0_NS = 1_700_000_000_000_000_000
RATE_HZ = 100.0
SECONDS = 3.0
CHUNK_SIZE = 16 * 1024           # small chunks: several per bag
BASES = ('ours', 'lz4', 'unchunked', 'rosbags', 'replayed')

_REC_HEAD = struct.Struct('<BQ')
_MSG_HEAD = struct.Struct('<HIQQ')       # channel, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct('<QQQI')     # start, end, uncompressed size, crc
CDR_LE = b'\x00\x01\x00\x00'
CDR_BE = b'\x00\x00\x00\x00'


# =========================================================================== CDR encoding
class Cdr:
    """Plain CDR (XCDR1) writer; alignment is relative to the end of the 4-byte header."""

    def __init__(self, big_endian: bool = False):
        self.e = '>' if big_endian else '<'
        self.buf = bytearray()

    def _put(self, fmt: str, value, align: int) -> 'Cdr':
        self.buf += b'\x00' * ((-len(self.buf)) % align)
        self.buf += struct.pack(self.e + fmt, value)
        return self

    def i8(self, v):
        """Put an int8."""
        return self._put('b', v, 1)

    def u8(self, v):
        """Put a uint8."""
        return self._put('B', v, 1)

    def u16(self, v):
        """Put a uint16."""
        return self._put('H', v, 2)

    def i32(self, v):
        """Put an int32."""
        return self._put('i', v, 4)

    def u32(self, v):
        """Put a uint32."""
        return self._put('I', v, 4)

    def f64(self, v):
        """Put a float64."""
        return self._put('d', v, 8)

    def string(self, s: bytes, length: int | None = None):
        """Put a string: uint32 length (with the NUL), bytes, NUL; ``length`` overrides it."""
        self.u32(len(s) + 1 if length is None else length)
        self.buf += s + b'\x00'
        return self

    def header(self, sec: int, nanosec: int, frame: bytes = b'enu', length=None):
        """Put a std_msgs/Header."""
        return self.i32(sec).u32(nanosec).string(frame, length)

    def data(self) -> bytes:
        """Return the encapsulation header and the body."""
        return (CDR_BE if self.e == '>' else CDR_LE) + bytes(self.buf)


def split_ns(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp in ns."""
    return ns // 1_000_000_000, ns % 1_000_000_000


def twist_cdr(ns: int, linear, angular=(0.0, 0.0, 0.0), *, big_endian=False,
              frame=b'enu', sec=None, nanosec=None, frame_len=None) -> bytes:
    """CDR of a TwistStamped (or AccelStamped: same layout)."""
    s, n = split_ns(ns)
    c = Cdr(big_endian).header(s if sec is None else sec, n if nanosec is None else nanosec,
                               frame, frame_len)
    for v in (*linear, *angular):
        c.f64(v)
    return c.data()


def navsatfix_cdr(ns: int, lat: float, lon: float, alt: float = 100.0, status: int = 0, *,
                  big_endian=False, sec=None, nanosec=None) -> bytes:
    """CDR of a sensor_msgs/NavSatFix (service GPS, covariance unknown)."""
    s, n = split_ns(ns)
    c = Cdr(big_endian).header(s if sec is None else sec, n if nanosec is None else nanosec)
    c.i8(status).u16(1).f64(lat).f64(lon).f64(alt)
    for _ in range(9):
        c.f64(0.0)
    return c.u8(0).data()


def string_cdr(text: str) -> bytes:
    """CDR of a std_msgs/String."""
    return Cdr().string(text.encode()).data()


def vector3_cdr(ns: int, v) -> bytes:
    """CDR of a geometry_msgs/Vector3Stamped."""
    c = Cdr().header(*split_ns(ns))
    for x in v:
        c.f64(x)
    return c.data()


def quaternion_cdr(ns: int, q) -> bytes:
    """CDR of a geometry_msgs/QuaternionStamped (x, y, z, w)."""
    c = Cdr().header(*split_ns(ns))
    for x in q:
        c.f64(x)
    return c.data()


# =========================================================================== clean bags
def motion(i: int) -> tuple[int, tuple, tuple, tuple]:
    """Stamp (ns), ENU velocity, acceleration and (lat, lon) of tick ``i`` of the clean bags."""
    t = i / RATE_HZ
    ns = T0_NS + i * 10_000_000
    w = 0.5
    v = (5.0 + math.sin(w * t), 2.0 * math.cos(w * t), 0.0)
    a = (w * math.cos(w * t), -2.0 * w * math.sin(w * t), 0.0)
    lat = 45.0 + (2.0 * math.sin(w * t) / w) / 6_371_000.0 * 180.0 / math.pi
    lon = 7.0 + (5.0 * t) / (6_371_000.0 * math.cos(math.radians(45.0))) * 180.0 / math.pi
    return ns, v, a, (lat, lon)


def clean_messages(seconds: float = SECONDS, platform: bool = False
                   ) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log time ns, CDR) of the clean bags in file order (log time = stamp)."""
    for i in range(int(round(seconds * RATE_HZ))):
        ns, v, a, (lat, lon) = motion(i)
        yield VELOCITY, ns, twist_cdr(ns, v)
        yield ACCELERATION, ns, twist_cdr(ns, a)
        yield FIX, ns, navsatfix_cdr(ns, lat, lon)
        if i % 10 == 0:
            yield AUX, ns, string_cdr(f'tick {i}')
        if platform:
            e = 1e-5 * i
            half = 0.5 * e
            yield ORIENTATION, ns, quaternion_cdr(ns, (0.0, 0.0, math.sin(half), math.cos(half)))
            yield ERROR, ns, quaternion_cdr(ns, (math.sin(half), 0.0, 0.0, math.cos(half)))
            yield TILT, ns, vector3_cdr(ns, (e, 0.5 * e, 0.1 * e))


def write_ours(bag_dir: str, seconds: float = SECONDS, platform: bool = False) -> str:
    """Write a clean bag with the project's ``BagWriter`` (zstd chunks of 16 KiB)."""
    from gyro_platform.bag.writer import BagWriter
    topics = dict(INPUT_TOPICS, **(PLATFORM_TOPICS if platform else {}))
    w = BagWriter(bag_dir, flush_period_s=1e9, chunk_size=CHUNK_SIZE)
    for topic, msg_type in topics.items():
        w.add_topic(topic, msg_type)
    for topic, ns, data in clean_messages(seconds, platform):
        w.write(topic, data, ns)
    w.close()
    if w.failed:
        raise OSError(w.error)
    return bag_dir


def write_rosbags(bag_dir: str, seconds: float = SECONDS) -> str:
    """Write a clean bag with ``rosbags.rosbag2.Writer`` (version 9, MCAP storage)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {topic: writer.add_connection(topic, msg_type, typestore=ts)
                 for topic, msg_type in INPUT_TOPICS.items()}
        for topic, ns, data in clean_messages(seconds):
            # through rosbags' own (de)serializer, so the bytes are rosbags' encoding
            msg = ts.deserialize_cdr(data, INPUT_TOPICS[topic])
            writer.write(conns[topic], ns, ts.serialize_cdr(msg, INPUT_TOPICS[topic]))
    return bag_dir


def write_mcap_variant(src_dir: str, bag_dir: str, *, use_chunking: bool,
                       compression: str = 'zstd') -> str:
    """Copy a clean bag through ``mcap.Writer`` (lz4 chunks, or no chunks at all)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer
    src = mcap_files(src_dir)[0]
    name = os.path.basename(bag_dir.rstrip(os.sep))
    os.makedirs(bag_dir)
    dst = os.path.join(bag_dir, f'{name}_0.mcap')
    comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
            '': CompressionType.NONE}[compression]
    with open(src, 'rb') as fin, open(dst, 'wb') as fout:
        reader = make_reader(fin)
        writer = Writer(fout, chunk_size=CHUNK_SIZE, compression=comp,
                        use_chunking=use_chunking)
        writer.start('ros2', 'bag_fuzz')
        schema_ids, channel_ids = {}, {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema.id not in schema_ids:
                schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                               schema.data)
            if channel.id not in channel_ids:
                channel_ids[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schema_ids[schema.id],
                    dict(channel.metadata))
            writer.add_message(channel_ids[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        writer.finish()
    with open(os.path.join(src_dir, 'metadata.yaml'), encoding='utf-8') as f:
        meta = yaml.safe_load(f)
    info = meta['rosbag2_bagfile_information']
    info['relative_file_paths'] = [os.path.basename(dst)]
    info['files'][0]['path'] = os.path.basename(dst)
    with open(os.path.join(bag_dir, 'metadata.yaml'), 'w', encoding='utf-8') as f:
        yaml.safe_dump(meta, f, sort_keys=False)
    return bag_dir


def build_bases(folder: str, seconds: float = SECONDS) -> dict[str, str]:
    """Write (once) the clean bags of :data:`BASES` under ``folder``; return name -> path."""
    os.makedirs(folder, exist_ok=True)
    paths = {name: os.path.join(folder, name) for name in BASES}
    makers = {'ours': lambda p: write_ours(p, seconds),
              'lz4': lambda p: write_mcap_variant(paths['ours'], p, use_chunking=True,
                                                  compression='lz4'),
              'unchunked': lambda p: write_mcap_variant(paths['ours'], p, use_chunking=False),
              'rosbags': lambda p: write_rosbags(p, seconds),
              'replayed': lambda p: write_ours(p, seconds, platform=True)}
    for name in BASES:
        if not os.path.isdir(paths[name]):
            # written under a temporary parent, so that the .mcap gets the bag's own name
            tmp = os.path.join(folder, '.tmp')
            shutil.rmtree(tmp, ignore_errors=True)
            os.makedirs(tmp)
            makers[name](os.path.join(tmp, name))
            os.rename(os.path.join(tmp, name), paths[name])
            os.rmdir(tmp)
    return paths


def mcap_files(bag_dir: str) -> list[str]:
    """Return the ``.mcap`` files of a bag folder (sorted), or ``[bag_dir]`` for a file."""
    if os.path.isfile(bag_dir):
        return [bag_dir]
    return sorted(os.path.join(bag_dir, f) for f in os.listdir(bag_dir) if f.endswith('.mcap'))


# =========================================================================== MCAP model
@dataclass
class Rec:
    """One record: opcode and body."""

    op: int
    body: bytes

    def encode(self) -> bytes:
        """Return opcode, length and body."""
        return _REC_HEAD.pack(self.op, len(self.body)) + self.body


@dataclass
class ChunkModel:
    """A chunk: its inner records, the compression used and the name written."""

    records: list
    compression: str = 'zstd'
    label: str | None = None            # compression name written (None: ``compression``)


@dataclass
class McapModel:
    """An MCAP file as records; MessageIndex, DataEnd and the summary are regenerated."""

    header: Rec
    data: list = field(default_factory=list)   # Rec or ChunkModel, file order


def split_records(buf: bytes, start: int, end: int) -> tuple[list, int]:
    """Split ``buf[start:end]`` into ``(op, offset, body)``; stop where framing breaks."""
    out, o = [], start
    while o + 9 <= end:
        op, length = _REC_HEAD.unpack_from(buf, o)
        if o + 9 + length > end:
            break
        out.append((op, o, bytes(buf[o + 9:o + 9 + length])))
        o += 9 + length
        if op == OP_FOOTER:
            break
    return out, o


def _string(body: bytes, o: int) -> tuple[str, int]:
    (n,) = struct.unpack_from('<I', body, o)
    return bytes(body[o + 4:o + 4 + n]).decode('utf-8', 'replace'), o + 4 + n


def decompress(compression: str, data: bytes, size: int) -> bytes:
    """Decompress a chunk body (zstd, lz4 or none); raises for other names."""
    if compression == '':
        return bytes(data)
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=max(size, 1))
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise ValueError(f'unknown compression {compression!r}')


def compress(compression: str, data: bytes) -> bytes:
    """Compress a chunk body (zstd level 3, lz4 frame, or none)."""
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdCompressor(level=3).compress(data)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.compress(data)
    return bytes(data)


def chunk_fields(body: bytes) -> dict:
    """Return the fields of a Chunk body (times, size, crc, compression, data offset/len)."""
    start, end, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    compression, o = _string(body, 28)
    (n,) = struct.unpack_from('<Q', body, o)
    return {'start': start, 'end': end, 'size': size, 'crc': crc, 'compression': compression,
            'data_at': o + 8, 'data_len': n}


def parse_mcap(data: bytes) -> McapModel:
    """Take a clean MCAP file apart (summary and message indexes are dropped)."""
    if data[:8] != MAGIC:
        raise ValueError('not an MCAP file')
    records, _ = split_records(data, 8, len(data))
    header, rest = records[0], records[1:]
    model = McapModel(Rec(header[0], header[2]))
    for op, _, body in rest:
        if op == OP_DATA_END:
            break
        if op == OP_MESSAGE_INDEX:
            continue
        if op == OP_CHUNK:
            f = chunk_fields(body)
            raw = decompress(f['compression'], body[f['data_at']:f['data_at'] + f['data_len']],
                             f['size'])
            inner, _ = split_records(raw, 0, len(raw))
            model.data.append(ChunkModel([Rec(o, b) for o, _, b in inner], f['compression']))
        else:
            model.data.append(Rec(op, body))
    return model


def message_fields(body: bytes) -> tuple[int, int, int, int, bytes]:
    """(channel, sequence, log time, publish time, data) of a Message body."""
    cid, seq, log, pub = _MSG_HEAD.unpack_from(body, 0)
    return cid, seq, log, pub, bytes(body[22:])


def message_body(cid: int, seq: int, log: int, pub: int, data: bytes) -> bytes:
    """Encode a Message body."""
    return _MSG_HEAD.pack(cid, seq, log, pub) + bytes(data)


def _prefixed(s: str | bytes) -> bytes:
    b = s.encode() if isinstance(s, str) else s
    return struct.pack('<I', len(b)) + b


def _map(d: dict) -> bytes:
    inner = b''.join(_prefixed(k) + _prefixed(v) for k, v in d.items())
    return struct.pack('<I', len(inner)) + inner


def schema_body(sid: int, name: str | bytes, encoding: str, data: bytes) -> bytes:
    """Encode a Schema body."""
    return struct.pack('<H', sid) + _prefixed(name) + _prefixed(encoding) + _prefixed(data)


def schema_fields(body: bytes) -> tuple[int, str, str, bytes]:
    """(id, name, encoding, data) of a Schema body."""
    (sid,) = struct.unpack_from('<H', body, 0)
    name, o = _string(body, 2)
    encoding, o = _string(body, o)
    (n,) = struct.unpack_from('<I', body, o)
    return sid, name, encoding, bytes(body[o + 4:o + 4 + n])


def channel_body(cid: int, sid: int, topic: str | bytes, encoding: str, metadata: dict) -> bytes:
    """Encode a Channel body."""
    return struct.pack('<HH', cid, sid) + _prefixed(topic) + _prefixed(encoding) + _map(metadata)


def channel_fields(body: bytes) -> tuple[int, int, str, str, dict]:
    """(id, schema id, topic, message encoding, metadata) of a Channel body."""
    cid, sid = struct.unpack_from('<HH', body, 0)
    topic, o = _string(body, 4)
    encoding, o = _string(body, o)
    (n,) = struct.unpack_from('<I', body, o)
    o += 4
    end, meta = o + n, {}
    while o < end:
        k, o = _string(body, o)
        v, o = _string(body, o)
        meta[k] = v
    return cid, sid, topic, encoding, meta


def all_records(model: McapModel) -> Iterator[tuple[list, int, Rec]]:
    """Every record of the data section as (containing list, index, record), file order."""
    for i, item in enumerate(model.data):
        if isinstance(item, ChunkModel):
            for j, rec in enumerate(item.records):
                yield item.records, j, rec
        else:
            yield model.data, i, item


def channel_topics(model: McapModel) -> dict[int, str]:
    """Channel id -> topic."""
    return {channel_fields(r.body)[0]: channel_fields(r.body)[2]
            for _, _, r in all_records(model) if r.op == OP_CHANNEL}


def messages_on(model: McapModel, topic: str | None) -> list[tuple[list, int, Rec]]:
    """Return the Message records of ``topic`` (None: all) as (list, index, record)."""
    ids = {c for c, t in channel_topics(model).items() if topic is None or t == topic}
    return [(lst, j, r) for lst, j, r in all_records(model)
            if r.op == OP_MESSAGE and message_fields(r.body)[0] in ids]


def serialize(model: McapModel, *, chunked: bool | None = None, compression: str | None = None,
              summary: bool = True, chunk_hook: Callable | None = None,
              chunk_crc: dict | None = None, chunk_size_field: dict | None = None,
              data_crc: bool = True) -> bytes:
    """
    Write ``model`` as an MCAP file with consistent lengths, CRCs, indexes and summary.

    ``chunked`` False unpacks every chunk into top-level records; True with a model without
    chunks packs all data records into one chunk.  ``chunk_hook(i, raw) -> raw`` edits the
    decompressed records of chunk ``i`` before the CRC and size are computed (so the damage
    reaches the decoder); ``chunk_crc`` / ``chunk_size_field`` {i: value} override the CRC /
    uncompressed-size fields written for chunk ``i``.
    """
    items = list(model.data)
    if chunked is False:
        items = [r for item in items
                 for r in (item.records if isinstance(item, ChunkModel) else [item])]
    elif chunked and not any(isinstance(i, ChunkModel) for i in items):
        inner = [r for r in items if r.op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE)]
        items = [ChunkModel(inner, compression or 'zstd')] + [r for r in items if r not in inner]
    out = bytearray(MAGIC) + model.header.encode()
    schemas, channels, chunk_indexes, metadata_indexes = {}, {}, [], []
    counts: dict[int, int] = {}
    times: list[int] = []
    n_meta = n_attach = 0

    def note(rec: Rec) -> None:
        nonlocal n_attach
        try:
            if rec.op == OP_SCHEMA:
                schemas.setdefault(struct.unpack_from('<H', rec.body)[0], rec)
            elif rec.op == OP_CHANNEL:
                channels.setdefault(struct.unpack_from('<H', rec.body)[0], rec)
            elif rec.op == OP_MESSAGE:
                cid, _, log, _, _ = message_fields(rec.body)
                counts[cid] = counts.get(cid, 0) + 1
                times.append(log)
            elif rec.op == OP_ATTACHMENT:
                n_attach += 1
        except struct.error:
            pass

    n_chunk = 0
    for item in items:
        if not isinstance(item, ChunkModel):
            if item.op == OP_METADATA:
                name, _ = _string(item.body, 0)
                metadata_indexes.append(struct.pack('<QQ', len(out), 9 + len(item.body))
                                        + _prefixed(name))
                n_meta += 1
            note(item)
            out += item.encode()
            continue
        raw = bytearray()
        index: dict[int, list] = {}
        c_times = []
        for rec in item.records:
            note(rec)
            if rec.op == OP_MESSAGE and len(rec.body) >= 22:
                cid, _, log, _, _ = message_fields(rec.body)
                index.setdefault(cid, []).append((log, len(raw)))
                c_times.append(log)
            raw += rec.encode()
        raw = bytes(raw)
        if chunk_hook is not None:
            raw = bytes(chunk_hook(n_chunk, bytearray(raw)))
        comp = compression if compression is not None else item.compression
        packed = compress(comp, raw)
        crc = zlib.crc32(raw)
        if chunk_crc and n_chunk in chunk_crc:
            crc = chunk_crc[n_chunk]
        size = len(raw)
        if chunk_size_field and n_chunk in chunk_size_field:
            size = chunk_size_field[n_chunk]
        label = item.label if item.label is not None else comp
        start, end = (min(c_times), max(c_times)) if c_times else (0, 0)
        body = (_CHUNK_HEAD.pack(start, end, size, crc) + _prefixed(label)
                + struct.pack('<Q', len(packed)) + packed)
        chunk_start = len(out)
        out += Rec(OP_CHUNK, body).encode()
        chunk_length = len(out) - chunk_start
        index_start = len(out)
        offsets = {}
        for cid, entries in index.items():
            offsets[cid] = len(out)
            pairs = b''.join(struct.pack('<QQ', t, o) for t, o in entries)
            out += Rec(OP_MESSAGE_INDEX, struct.pack('<HI', cid, len(pairs)) + pairs).encode()
        offs = b''.join(struct.pack('<HQ', c, o) for c, o in offsets.items())
        chunk_indexes.append(Rec(OP_CHUNK_INDEX, struct.pack('<QQQQ', start, end, chunk_start,
                                                             chunk_length)
                                 + struct.pack('<I', len(offs)) + offs
                                 + struct.pack('<Q', len(out) - index_start) + _prefixed(label)
                                 + struct.pack('<QQ', len(packed), len(raw))))
        n_chunk += 1
    out += Rec(OP_DATA_END, struct.pack('<I', zlib.crc32(out) if data_crc else 0)).encode()
    if not summary:
        footer = struct.pack('<QQI', 0, 0, 0)
        return bytes(out + Rec(OP_FOOTER, footer).encode() + MAGIC)
    summary_start = len(out)
    groups = []

    def group(op: int, records: list) -> None:
        begin = len(out)
        for rec in records:
            out.extend(rec.encode())
        if records:
            groups.append((op, begin, len(out) - begin))

    group(OP_SCHEMA, list(schemas.values()))
    group(OP_CHANNEL, list(channels.values()))
    cmc = b''.join(struct.pack('<HQ', c, n) for c, n in counts.items())
    stats = (struct.pack('<QHIIII', sum(counts.values()), len(schemas), len(channels),
                         n_attach, n_meta, n_chunk)
             + struct.pack('<QQ', min(times) if times else 0, max(times) if times else 0)
             + struct.pack('<I', len(cmc)) + cmc)
    group(OP_STATISTICS, [Rec(OP_STATISTICS, stats)])
    group(OP_CHUNK_INDEX, chunk_indexes)
    group(OP_METADATA_INDEX, [Rec(OP_METADATA_INDEX, m) for m in metadata_indexes])
    offset_start = len(out)
    for op, begin, length in groups:
        out += Rec(OP_SUMMARY_OFFSET, struct.pack('<BQQ', op, begin, length)).encode()
    head = struct.pack('<BQQQ', OP_FOOTER, 20, summary_start, offset_start)
    crc = zlib.crc32(head, zlib.crc32(bytes(out[summary_start:])))
    return bytes(out + head + struct.pack('<I', crc) + MAGIC)


def layout(data: bytes) -> list[tuple[int, int, int]]:
    """Top-level records ``(op, offset, body length)`` of a file, as far as framing holds."""
    recs, _ = split_records(data, 8, len(data))
    return [(op, off, len(body)) for op, off, body in recs]


# =========================================================================== rng helpers
def _pick(rng, seq):
    return seq[int(rng.integers(len(seq)))]


def _records_of(data: bytes, ops) -> list[tuple[int, int, int]]:
    return [r for r in layout(data) if r[0] in ops]


# =========================================================================== byte operators
TRUNCATE_REGIONS = ('header', 'schema', 'channel', 'chunk', 'message', 'message_index',
                    'data_end', 'summary', 'footer', 'magic')


def _region_records(data: bytes, region: str):
    recs = layout(data)
    if region == 'summary':
        return [r for r in recs if r[0] in (OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA_INDEX,
                                            OP_SUMMARY_OFFSET)]
    op = {v: k for k, v in OP_NAMES.items()}.get(region)
    return [r for r in recs if r[0] == op]


def truncate(data: bytearray, rng, region: str | None = None) -> str:
    """Cut the file at a random offset inside a record of ``region`` (or anywhere)."""
    size = len(data)
    if region == 'magic':
        cut = size - 1 - int(rng.integers(7))
    else:
        recs = _region_records(data, region) if region else []
        if recs:
            op, off, length = _pick(rng, recs)
            cut = off + int(rng.integers(9 + length))
        else:
            region = 'anywhere'
            cut = int(rng.integers(1, size))
    del data[cut:]
    return f'truncated to {cut} of {size} bytes (inside {region})'


def flip_bytes(data: bytearray, rng, burst: int = 1, region: str | None = None) -> str:
    """XOR ``burst`` consecutive bytes with random non-zero masks (in ``region`` or anywhere)."""
    recs = _region_records(data, region) if region else []
    if recs:
        _, off, length = _pick(rng, recs)
        lo, hi = off, off + 9 + length
    else:
        region, lo, hi = 'anywhere', 8, len(data) - 8
    at = int(rng.integers(lo, max(lo + 1, hi - burst + 1)))
    for k in range(burst):
        if at + k < len(data):
            data[at + k] ^= int(rng.integers(1, 256))
    return f'flipped {burst} byte(s) at {at} ({region})'


def zero_range(data: bytearray, rng, what: str = 'random') -> str:
    """Zero a whole chunk's compressed body, or a random range of the file."""
    if what == 'chunk_body':
        chunks = _records_of(data, (OP_CHUNK,))
        if chunks:
            _, off, _ = _pick(rng, chunks)
            f = chunk_fields(bytes(data[off + 9:off + 9 + 64 + 256]))
            at = off + 9 + f['data_at']
            data[at:at + f['data_len']] = bytes(f['data_len'])
            return f'zeroed the compressed body of the chunk at {off} ({f["data_len"]} bytes)'
    n = int(rng.integers(1, 4096))
    at = int(rng.integers(8, max(9, len(data) - n)))
    data[at:at + n] = bytes(len(data[at:at + n]))
    return f'zeroed {n} bytes at {at}'


def bad_length(data: bytearray, rng, kind: str = 'huge', region: str | None = None) -> str:
    """Set the length field of a top-level record: huge, zero, or just past the end."""
    recs = _region_records(data, region) if region else layout(data)
    op, off, length = _pick(rng, recs)
    if kind == 'huge':
        value = int(_pick(rng, [2 ** 64 - 1, 2 ** 63 - 1, 2 ** 40, 2 ** 32 + 5]))
    elif kind == 'zero':
        value = 0
    else:
        value = len(data) - (off + 9) + int(rng.integers(1, 1000))
    struct.pack_into('<Q', data, off + 1, value)
    return f'length of the {OP_NAMES.get(op, hex(op))} record at {off} set to {value} ' \
           f'(was {length})'


def change_opcode(data: bytearray, rng, region: str | None = None) -> str:
    """Replace the opcode of a top-level record by another (valid, unknown or reserved)."""
    recs = _region_records(data, region) if region else layout(data)
    op, off, _ = _pick(rng, recs)
    choices = [x for x in VALID_OPCODES + (0x00, 0x10, 0x7F, 0x80, 0xFF) if x != op]
    new = int(_pick(rng, choices))
    data[off] = new
    return f'opcode of the {OP_NAMES.get(op, hex(op))} record at {off} changed to {new:#04x}'


def chunk_header_field(data: bytearray, rng, which: str = 'crc') -> str:
    """Damage a chunk's CRC or uncompressed-size field in place (body untouched)."""
    chunks = _records_of(data, (OP_CHUNK,))
    if not chunks:
        return flip_bytes(data, rng)
    _, off, _ = _pick(rng, chunks)
    if which == 'crc':
        old = struct.unpack_from('<I', data, off + 9 + 24)[0]
        new = old ^ int(rng.integers(1, 2 ** 32))
        struct.pack_into('<I', data, off + 9 + 24, new)
        return f'CRC of the chunk at {off} changed {old:#010x} -> {new:#010x}'
    old = struct.unpack_from('<Q', data, off + 9 + 16)[0]
    new = int(_pick(rng, [0, 1, old // 2, old + 1, 2 ** 40, 2 ** 63 - 1]))
    struct.pack_into('<Q', data, off + 9 + 16, new)
    return f'uncompressed size of the chunk at {off} changed {old} -> {new}'


def footer_crc(data: bytearray, rng) -> str:
    """Damage the summary CRC of the footer."""
    at = len(data) - 8 - 4
    data[at] ^= int(rng.integers(1, 256))
    return 'footer summary CRC damaged'


def data_end_crc(data: bytearray, rng) -> str:
    """Damage the data-section CRC of DataEnd."""
    recs = _records_of(data, (OP_DATA_END,))
    if not recs:
        return footer_crc(data, rng)
    _, off, _ = recs[0]
    data[off + 9] ^= int(rng.integers(1, 256))
    return f'data-section CRC of DataEnd at {off} damaged'


def footer_offsets(data: bytearray, rng) -> str:
    """Point the footer's summary_start / summary_offset_start somewhere wrong."""
    at = len(data) - 8 - 20
    which = int(rng.integers(2))
    value = int(_pick(rng, [len(data) + 100, 2 ** 63, 9, len(data) - 20]))
    struct.pack_into('<Q', data, at + 8 * which, value)
    return f"footer {('summary_start', 'summary_offset_start')[which]} set to {value}"


# =========================================================================== chunk contents
def inner_flip(raw: bytearray, rng, burst: int = 1) -> str:
    """Flip bytes inside a chunk's decompressed records."""
    at = int(rng.integers(0, max(1, len(raw) - burst)))
    for k in range(burst):
        if at + k < len(raw):
            raw[at + k] ^= int(rng.integers(1, 256))
    return f'flipped {burst} byte(s) at {at} of the decompressed chunk (CRC fixed)'


def inner_truncate(raw: bytearray, rng) -> str:
    """Cut a chunk's records short inside a record (size and CRC fixed)."""
    recs, _ = split_records(raw, 0, len(raw))
    _, off, body = _pick(rng, recs)
    cut = off + int(rng.integers(1, 9 + len(body)))
    del raw[cut:]
    return f'decompressed chunk cut to {cut} bytes inside a record (size, CRC fixed)'


def inner_bad_length(raw: bytearray, rng, kind: str = 'huge') -> str:
    """Set the length of a record inside a chunk (CRC fixed)."""
    recs, _ = split_records(raw, 0, len(raw))
    op, off, body = _pick(rng, recs)
    value = {'huge': 2 ** 63 - 1, 'zero': 0,
             'past': len(raw) - off - 9 + int(rng.integers(1, 500)),
             'short': max(0, len(body) - int(rng.integers(1, 9)))}[kind]
    struct.pack_into('<Q', raw, off + 1, value)
    return f'length of the {OP_NAMES.get(op, hex(op))} record at {off} in the chunk set to ' \
           f'{value} (was {len(body)}; CRC fixed)'


def inner_opcode(raw: bytearray, rng) -> str:
    """Change the opcode of a record inside a chunk (CRC fixed)."""
    recs, _ = split_records(raw, 0, len(raw))
    op, off, _ = _pick(rng, recs)
    new = int(_pick(rng, [x for x in VALID_OPCODES + (0x00, 0x7F, 0xFF) if x != op]))
    raw[off] = new
    return f'opcode of the {OP_NAMES.get(op, hex(op))} record at {off} in the chunk -> ' \
           f'{new:#04x} (CRC fixed)'


def inner_zero(raw: bytearray, rng) -> str:
    """Zero a random range inside a chunk's decompressed records (CRC fixed)."""
    n = int(rng.integers(1, 512))
    at = int(rng.integers(0, max(1, len(raw) - n)))
    raw[at:at + n] = bytes(len(raw[at:at + n]))
    return f'zeroed {n} bytes at {at} of the decompressed chunk (CRC fixed)'


# =========================================================================== model operators
def _schema_recs(model: McapModel, msg_type: str | None = None):
    out = []
    for lst, j, r in all_records(model):
        if r.op == OP_SCHEMA and (msg_type is None or schema_fields(r.body)[1] == msg_type):
            out.append((lst, j, r))
    return out


def _channel_recs(model: McapModel, topic: str | None = None):
    return [(lst, j, r) for lst, j, r in all_records(model)
            if r.op == OP_CHANNEL and (topic is None or channel_fields(r.body)[2] == topic)]


def bad_schema(model: McapModel, rng, kind: str = 'empty', msg_type: str = TWIST_T) -> str:
    """Damage the schema of ``msg_type``: empty text, wrong name, other encoding, id 0/missing."""
    recs = _schema_recs(model, msg_type) or _schema_recs(model)
    lst, j, r = recs[0]
    sid, name, encoding, text = schema_fields(r.body)
    if kind == 'empty':
        lst[j] = Rec(OP_SCHEMA, schema_body(sid, name, encoding, b''))
        return f'schema {name}: empty definition text'
    if kind == 'name':
        new = _pick(rng, ['geometry_msgs/msg/Twist', 'geometry_msgs/msg/NoSuchType',
                          'nonexistent_pkg/msg/Thing', '', 'not a type', 'geometry_msgs/Twist',
                          'geometry_msgs/msg/TwistStamped/extra', '../../etc/passwd'])
        lst[j] = Rec(OP_SCHEMA, schema_body(sid, new, encoding, text))
        return f'schema {name} renamed {new!r}'
    if kind == 'name_bytes':
        lst[j] = Rec(OP_SCHEMA, schema_body(sid, b'geometry_msgs/msg/\xff\xfe', encoding, text))
        return f'schema {name}: name not UTF-8'
    if kind == 'encoding':
        new = _pick(rng, ['ros2idl', 'jsonschema', 'protobuf', '', 'ros1msg'])
        lst[j] = Rec(OP_SCHEMA, schema_body(sid, name, new, text))
        return f'schema {name}: encoding {new!r} instead of ros2msg'
    # kind == 'missing': the channels of this schema refer to a schema id that is not there
    new_sid = int(_pick(rng, [0, 999]))
    for lst2, j2, r2 in _channel_recs(model):
        cid, csid, topic, enc, meta = channel_fields(r2.body)
        if csid == sid:
            lst2[j2] = Rec(OP_CHANNEL, channel_body(cid, new_sid, topic, enc, meta))
    return f'channels of schema {name} refer to schema id {new_sid} (not declared)'


def bad_channel(model: McapModel, rng, kind: str = 'encoding', topic: str = VELOCITY) -> str:
    """Damage the channel of ``topic``: message encoding, topic name, redeclared id."""
    recs = _channel_recs(model, topic) or _channel_recs(model)
    lst, j, r = recs[0]
    cid, sid, name, enc, meta = channel_fields(r.body)
    if kind == 'encoding':
        new = _pick(rng, ['json', 'ros1', 'protobuf', '', 'CDR', 'cdr2'])
        lst[j] = Rec(OP_CHANNEL, channel_body(cid, sid, name, new, meta))
        return f'channel {name}: message_encoding {new!r} instead of cdr'
    if kind == 'topic_bytes':
        lst[j] = Rec(OP_CHANNEL, channel_body(cid, sid, b'/base/\xff\xfe', enc, meta))
        return f'channel {name}: topic name not UTF-8'
    if kind == 'qos':
        meta = dict(meta, offered_qos_profiles=_pick(
            rng, ['- {history: [unclosed', '{a: 1}', '- depth: -5\n  history: bogus', '!!python',
                  '- 3\n- 4']))
        lst[j] = Rec(OP_CHANNEL, channel_body(cid, sid, name, enc, meta))
        return f'channel {name}: offered_qos_profiles {meta["offered_qos_profiles"]!r}'
    # kind == 'redeclared': a second Channel record with the same id and another topic
    other = _pick(rng, [AUX, '/base/other', FIX])
    lst.insert(j + 1, Rec(OP_CHANNEL, channel_body(cid, sid, other, enc, meta)))
    return f'channel id {cid} ({name}) declared a second time as {other}'


def late_channel(model: McapModel, rng) -> str:
    """Move the velocity channel record after the first chunk/messages that use it."""
    lst, j, r = _channel_recs(model, VELOCITY)[0]
    del lst[j]
    if lst is model.data or len(model.data) < 2:
        lst.append(r)
    else:
        target = [i for i in model.data if isinstance(i, ChunkModel)][-1]
        target.records.append(r)
    return 'the velocity Channel record comes after the messages that use it'


def undeclared_channel(model: McapModel, rng, fraction: float = 0.1,
                       topic: str = VELOCITY) -> str:
    """Move some messages of ``topic`` to a channel id no Channel record declares."""
    used = set(channel_topics(model))
    new = int(_pick(rng, [c for c in (77, 999, 65535, 0) if c not in used]))
    msgs = messages_on(model, topic)
    k = max(1, int(round(fraction * len(msgs))))
    for i in sorted(rng.choice(len(msgs), size=k, replace=False)):
        lst, j, r = msgs[i]
        cid, seq, log, pub, data = message_fields(r.body)
        lst[j] = Rec(OP_MESSAGE, message_body(new, seq, log, pub, data))
    return f'{k} of {len(msgs)} {topic} messages on undeclared channel id {new}'


CDR_DAMAGES = ('empty', 'short', 'garbage', 'big_endian', 'encapsulation', 'header_only',
               'frame_len_past_end', 'frame_len_zero', 'frame_not_utf8', 'trailing_garbage',
               'xcdr2')


def values_offset(data: bytes, topic: str) -> int:
    """Offset of the first float64 (vector x, or NavSatFix latitude) in plain CDR ``data``."""
    (flen,) = struct.unpack_from('<I', data, 12)
    body = 12 + flen                       # relative to the end of the encapsulation header
    if topic == FIX:
        body = body + 1
        body += body & 1                   # uint16 service, aligned to 2
        body += 2
    return 4 + ((body + 7) & ~7)


def _damaged_payload(kind: str, topic: str, data: bytes, rng) -> bytes:
    ns = T0_NS
    try:
        s, n = struct.unpack_from('<iI', data, 4)
        ns = s * 1_000_000_000 + n
    except struct.error:
        pass
    if kind == 'empty':
        return b''
    if kind == 'short':
        n_bytes = int(rng.integers(1, 16))
        return (CDR_LE + data[4:])[:n_bytes]
    if kind == 'garbage':
        return rng.integers(0, 256, size=len(data), dtype=np.uint8).tobytes()
    if kind == 'encapsulation':
        return _pick(rng, [b'\x00\x07', b'\x12\x34', b'\xff\xff', b'\x00\x03']) + data[2:]
    if kind == 'xcdr2':
        return b'\x00\x0b' + data[2:]
    if kind == 'header_only':
        return data[:16 + struct.unpack_from('<I', data, 12)[0]]
    if kind == 'frame_len_past_end':
        out = bytearray(data)
        struct.pack_into('<I', out, 12, int(_pick(rng, [len(data) + 100, 2 ** 31, 2 ** 32 - 1])))
        return bytes(out)
    if kind == 'frame_len_zero':
        out = bytearray(data)
        struct.pack_into('<I', out, 12, 0)
        return bytes(out)
    if kind == 'frame_not_utf8':
        out = bytearray(data)
        out[16:19] = b'\xff\xfe\xfd'
        return bytes(out)
    if kind == 'trailing_garbage':
        return data + rng.integers(0, 256, size=int(rng.integers(1, 64)), dtype=np.uint8
                                   ).tobytes()
    # big_endian: the same message, correctly encoded big-endian
    if topic == FIX:
        lat, lon = struct.unpack_from('<dd', data, values_offset(data, topic))
        return navsatfix_cdr(ns, lat, lon, big_endian=True)
    if topic in (VELOCITY, ACCELERATION):
        vals = struct.unpack_from('<6d', data, values_offset(data, topic))
        return twist_cdr(ns, vals[:3], vals[3:], big_endian=True)
    return data


def bad_cdr(model: McapModel, rng, kind: str = 'garbage', topic: str = VELOCITY,
            how_many: str = 'one') -> str:
    """Replace the CDR of one, some or all messages of ``topic`` (see :data:`CDR_DAMAGES`)."""
    msgs = messages_on(model, topic)
    k = {'one': 1, 'some': max(2, len(msgs) // 20), 'all': len(msgs)}[how_many]
    idx = sorted(rng.choice(len(msgs), size=k, replace=False))
    for i in idx:
        lst, j, r = msgs[i]
        cid, seq, log, pub, data = message_fields(r.body)
        lst[j] = Rec(OP_MESSAGE, message_body(cid, seq, log, pub,
                                              _damaged_payload(kind, topic, data, rng)))
    where = f'#{idx[0]}' if k == 1 else f'{k} of {len(msgs)}'
    return f'CDR of {topic} message {where}: {kind}'


STAMP_DAMAGES = ('sec_max', 'sec_negative', 'nanosec_big', 'nanosec_max', 'zero', 'log_max',
                 'log_zero')


def bad_stamp(model: McapModel, rng, kind: str = 'sec_max', topic: str = VELOCITY,
              how_many: str = 'one') -> str:
    """Absurd header stamps (sec = 2**31-1, negative, nanosec >= 1e9) or log times."""
    msgs = messages_on(model, topic)
    k = {'one': 1, 'some': max(2, len(msgs) // 20), 'all': len(msgs)}[how_many]
    idx = sorted(rng.choice(len(msgs), size=k, replace=False))
    for i in idx:
        lst, j, r = msgs[i]
        cid, seq, log, pub, data = message_fields(r.body)
        out = bytearray(data)
        if kind == 'sec_max':
            struct.pack_into('<i', out, 4, 2 ** 31 - 1)
        elif kind == 'sec_negative':
            struct.pack_into('<i', out, 4, int(_pick(rng, [-1, -5, -2 ** 31])))
        elif kind == 'nanosec_big':
            struct.pack_into('<I', out, 8, 1_000_000_000 + int(rng.integers(0, 10 ** 9)))
        elif kind == 'nanosec_max':
            struct.pack_into('<I', out, 8, 2 ** 32 - 1)
        elif kind == 'zero':
            struct.pack_into('<iI', out, 4, 0, 0)
        elif kind == 'log_max':
            log = pub = 2 ** 64 - 1
        else:
            log = pub = 0
        lst[j] = Rec(OP_MESSAGE, message_body(cid, seq, log, pub, bytes(out)))
    where = f'#{idx[0]}' if k == 1 else f'{k} of {len(msgs)}'
    return f'stamp of {topic} message {where}: {kind}'


def nonfinite(model: McapModel, rng, value: float = math.nan, topic: str = VELOCITY,
              how_many: str = 'one') -> str:
    """Put NaN or +-Inf into the vector (or latitude/longitude) of some messages."""
    msgs = messages_on(model, topic)
    k = {'one': 1, 'some': max(2, len(msgs) // 20), 'all': len(msgs)}[how_many]
    idx = sorted(rng.choice(len(msgs), size=k, replace=False))
    comp = int(rng.integers(3 if topic != FIX else 2))
    for i in idx:
        lst, j, r = msgs[i]
        cid, seq, log, pub, data = message_fields(r.body)
        out = bytearray(data)
        struct.pack_into('<d', out, values_offset(data, topic) + 8 * comp, value)
        lst[j] = Rec(OP_MESSAGE, message_body(cid, seq, log, pub, bytes(out)))
    where = f'#{idx[0]}' if k == 1 else f'{k} of {len(msgs)}'
    return f'{topic} message {where}: component {comp} = {value}'


def duplicate_messages(model: McapModel, rng, topic: str | None = VELOCITY,
                       how_many: int = 5) -> str:
    """Insert exact copies of some messages right after them."""
    msgs = messages_on(model, topic)
    idx = sorted(rng.choice(len(msgs), size=min(how_many, len(msgs)), replace=False),
                 reverse=True)
    for i in idx:
        lst, j, r = msgs[i]
        lst.insert(j + 1, Rec(r.op, r.body))
    return f'{len(idx)} {topic or "any-topic"} messages duplicated in place'


def reorder_messages(model: McapModel, rng, kind: str = 'swap', topic: str = VELOCITY) -> str:
    """Swap pairs of messages, reverse a block, or move a block back in time."""
    msgs = messages_on(model, topic)
    if kind == 'swap':
        n = 0
        for i in sorted(rng.choice(len(msgs) - 1, size=5, replace=False)):
            (l1, j1, r1), (l2, j2, r2) = msgs[i], msgs[i + 1]
            l1[j1], l2[j2] = r2, r1
            n += 1
        return f'{n} pairs of consecutive {topic} messages swapped'
    # reverse a block of the messages of topic, within the file order
    start = int(rng.integers(0, len(msgs) - 20))
    block = msgs[start:start + 20]
    recs = [r for _, _, r in block][::-1]
    for (lst, j, _), r in zip(block, recs):
        lst[j] = r
    return f'{topic} messages {start}..{start + 19} in reverse order'


# =========================================================================== folder operators
META_DAMAGES = ('missing', 'empty', 'not_utf8', 'invalid_yaml', 'top_list', 'info_scalar',
                'info_list', 'paths_string', 'paths_null', 'paths_int', 'paths_missing_file',
                'paths_empty', 'paths_dir', 'paths_absolute', 'paths_outside', 'paths_twice',
                'paths_key_missing', 'storage_sqlite3', 'storage_empty', 'storage_list',
                'binary', 'huge_alias', 'tab_yaml')


def bad_metadata(bag_dir: str, rng, kind: str = 'missing') -> str:
    """Damage ``metadata.yaml`` (see :data:`META_DAMAGES`)."""
    path = os.path.join(bag_dir, 'metadata.yaml')
    with open(path, encoding='utf-8') as f:
        text = f.read()
    doc = yaml.safe_load(text)
    info = doc['rosbag2_bagfile_information']
    raw: bytes | None = None
    if kind == 'missing':
        os.remove(path)
        return 'metadata.yaml removed'
    if kind == 'empty':
        raw = b''
    elif kind == 'not_utf8':
        raw = text.encode().replace(b'mcap', b'mc\xe4p', 1)
    elif kind == 'binary':
        raw = rng.integers(0, 256, size=512, dtype=np.uint8).tobytes()
    elif kind == 'invalid_yaml':
        raw = text[:int(rng.integers(10, len(text)))].encode() + b'\n  - : : [unclosed\n'
    elif kind == 'tab_yaml':
        raw = b'rosbag2_bagfile_information:\n\tversion: 9\n'
    elif kind == 'huge_alias':
        lines = ['a: &a ["x","x","x","x","x","x","x","x","x","x"]']
        for k in range(1, 9):
            lines.append(f'{chr(97 + k)}: &{chr(97 + k)} [' + ','.join(
                [f'*{chr(96 + k)}'] * 10) + ']')
        raw = ('\n'.join(lines) + '\nrosbag2_bagfile_information: *i\n').encode()
    elif kind == 'top_list':
        doc = [doc]
    elif kind == 'info_scalar':
        doc = {'rosbag2_bagfile_information': 9}
    elif kind == 'info_list':
        doc = {'rosbag2_bagfile_information': [info]}
    elif kind == 'paths_key_missing':
        del info['relative_file_paths']
    elif kind.startswith('paths_'):
        files = info['relative_file_paths']
        info['relative_file_paths'] = {
            'paths_string': files[0], 'paths_null': [None], 'paths_int': [7],
            'paths_missing_file': files + ['nope_1.mcap'], 'paths_empty': [],
            'paths_dir': ['.'], 'paths_absolute': [os.path.abspath(os.path.join(bag_dir,
                                                                                files[0]))],
            'paths_outside': ['../' + os.path.basename(bag_dir) + '/' + files[0]],
            'paths_twice': files + files}[kind]
    elif kind == 'storage_sqlite3':
        info['storage_identifier'] = 'sqlite3'
    elif kind == 'storage_empty':
        info['storage_identifier'] = ''
    elif kind == 'storage_list':
        info['storage_identifier'] = ['mcap']
    if raw is None:
        raw = yaml.safe_dump(doc, sort_keys=False).encode()
    with open(path, 'wb') as f:
        f.write(raw)
    return f'metadata.yaml: {kind}'


# =========================================================================== the corpus
@dataclass(frozen=True)
class Damage:
    """One kind of damage: name, how it applies, on which bases."""

    name: str
    level: str            # 'bytes', 'model', 'chunk' (inner), 'folder'
    apply: Callable       # f(target, rng) -> str
    bases: tuple = BASES
    serialize_kw: tuple = ()


def _d(name, level, apply, bases=BASES, **kw) -> Damage:
    return Damage(name, level, apply, tuple(bases), tuple(sorted(kw.items())))


CHUNKED = ('ours', 'lz4', 'rosbags', 'replayed')


def damages() -> list[Damage]:
    """Every damage kind of the corpus, in a fixed order."""
    out: list[Damage] = []
    for region in TRUNCATE_REGIONS:
        bases = CHUNKED if region == 'message_index' else BASES
        if region == 'message':
            bases = ('unchunked',)
        out.append(_d(f'truncate_{region}', 'bytes',
                      lambda d, r, g=region: truncate(d, r, g), bases))
    out.append(_d('truncate_anywhere', 'bytes', truncate))
    for burst in (1, 2, 8, 64):
        out.append(_d(f'flip_{burst}', 'bytes', lambda d, r, b=burst: flip_bytes(d, r, b)))
    for region in ('header', 'chunk', 'channel', 'schema', 'summary', 'footer', 'message'):
        bases = ('unchunked',) if region == 'message' else BASES
        out.append(_d(f'flip_in_{region}', 'bytes',
                      lambda d, r, g=region: flip_bytes(d, r, int(r.integers(1, 4)), g), bases))
    out.append(_d('zero_chunk_body', 'bytes', lambda d, r: zero_range(d, r, 'chunk_body'),
                  CHUNKED))
    out.append(_d('zero_random', 'bytes', zero_range))
    for kind in ('huge', 'zero', 'past'):
        out.append(_d(f'length_{kind}', 'bytes', lambda d, r, k=kind: bad_length(d, r, k)))
        for region in ('chunk', 'message'):
            bases = CHUNKED if region == 'chunk' else ('unchunked',)
            out.append(_d(f'length_{kind}_{region}', 'bytes',
                          lambda d, r, k=kind, g=region: bad_length(d, r, k, g), bases))
    out.append(_d('opcode', 'bytes', change_opcode))
    for region in ('chunk', 'header', 'footer', 'data_end', 'message'):
        bases = ('unchunked',) if region == 'message' else BASES
        out.append(_d(f'opcode_{region}', 'bytes',
                      lambda d, r, g=region: change_opcode(d, r, g), bases))
    out.append(_d('chunk_crc', 'bytes', lambda d, r: chunk_header_field(d, r, 'crc'), CHUNKED))
    out.append(_d('chunk_size_field', 'bytes', lambda d, r: chunk_header_field(d, r, 'size'),
                  CHUNKED))
    out.append(_d('footer_crc', 'bytes', footer_crc))
    out.append(_d('data_end_crc', 'bytes', data_end_crc))
    out.append(_d('footer_offsets', 'bytes', footer_offsets))
    # inside a chunk, CRC and size fixed
    for burst in (1, 4, 32):
        out.append(_d(f'inner_flip_{burst}', 'chunk',
                      lambda d, r, b=burst: inner_flip(d, r, b), CHUNKED))
    out.append(_d('inner_truncate', 'chunk', inner_truncate, CHUNKED))
    for kind in ('huge', 'zero', 'past', 'short'):
        out.append(_d(f'inner_length_{kind}', 'chunk',
                      lambda d, r, k=kind: inner_bad_length(d, r, k), CHUNKED))
    out.append(_d('inner_opcode', 'chunk', inner_opcode, CHUNKED))
    out.append(_d('inner_zero', 'chunk', inner_zero, CHUNKED))
    # model level
    for comp in ('brotli', '', 'ZSTD', 'lz4', 'zstd\x00'):
        out.append(_d(f'compression_{comp.strip(chr(0)) or "none"}'
                      + ('_nul' if '\x00' in comp else ''), 'model',
                      lambda m, r, c=comp: _label(m, r, c), CHUNKED))
    for kind in ('empty', 'name', 'name_bytes', 'encoding', 'missing'):
        out.append(_d(f'schema_{kind}', 'model', lambda m, r, k=kind: bad_schema(m, r, k)))
    out.append(_d('schema_name_aux', 'model',
                  lambda m, r: bad_schema(m, r, 'name', STRING_T)))
    out.append(_d('schema_encoding_fix', 'model',
                  lambda m, r: bad_schema(m, r, 'encoding', FIX_T)))
    for kind in ('encoding', 'topic_bytes', 'qos', 'redeclared'):
        out.append(_d(f'channel_{kind}', 'model', lambda m, r, k=kind: bad_channel(m, r, k)))
    out.append(_d('channel_encoding_aux', 'model',
                  lambda m, r: bad_channel(m, r, 'encoding', AUX)))
    out.append(_d('channel_late', 'model', late_channel))
    for frac in (0.01, 0.3, 1.0):
        out.append(_d(f'undeclared_channel_{int(frac * 100)}pct', 'model',
                      lambda m, r, f=frac: undeclared_channel(m, r, f)))
    out.append(_d('undeclared_channel_aux', 'model',
                  lambda m, r: undeclared_channel(m, r, 0.5, AUX)))
    for kind in CDR_DAMAGES:
        for topic in (VELOCITY, ACCELERATION, FIX):
            out.append(_d(f'cdr_{kind}_{topic.rsplit("/", 1)[1]}', 'model',
                          lambda m, r, k=kind, t=topic: bad_cdr(
                              m, r, k, t, _pick(r, ['one', 'some', 'all']))))
    out.append(_d('cdr_garbage_aux', 'model', lambda m, r: bad_cdr(m, r, 'garbage', AUX)))
    out.append(_d('cdr_garbage_tilt', 'model', lambda m, r: bad_cdr(m, r, 'garbage', TILT),
                  ('replayed',)))
    out.append(_d('cdr_short_tilt', 'model', lambda m, r: bad_cdr(m, r, 'short', TILT),
                  ('replayed',)))
    for kind in STAMP_DAMAGES:
        for topic in (VELOCITY, ACCELERATION, FIX):
            out.append(_d(f'stamp_{kind}_{topic.rsplit("/", 1)[1]}', 'model',
                          lambda m, r, k=kind, t=topic: bad_stamp(
                              m, r, k, t, _pick(r, ['one', 'some', 'all']))))
    out.append(_d('stamp_sec_max_tilt', 'model', lambda m, r: bad_stamp(m, r, 'sec_max', TILT),
                  ('replayed',)))
    for value in (math.nan, math.inf, -math.inf):
        for topic in (VELOCITY, ACCELERATION, FIX):
            out.append(_d(f'nonfinite_{value}_{topic.rsplit("/", 1)[1]}', 'model',
                          lambda m, r, v=value, t=topic: nonfinite(
                              m, r, v, t, _pick(r, ['one', 'some', 'all']))))
    out.append(_d('nonfinite_nan_tilt', 'model',
                  lambda m, r: nonfinite(m, r, math.nan, TILT, 'some'), ('replayed',)))
    for topic in (VELOCITY, ACCELERATION, None):
        out.append(_d(f'duplicate_{topic.rsplit("/", 1)[1] if topic else "any"}', 'model',
                      lambda m, r, t=topic: duplicate_messages(m, r, t, int(r.integers(1, 30)))))
    for kind in ('swap', 'reverse'):
        for topic in (VELOCITY, ACCELERATION):
            out.append(_d(f'reorder_{kind}_{topic.rsplit("/", 1)[1]}', 'model',
                          lambda m, r, k=kind, t=topic: reorder_messages(m, r, k, t)))
    out.append(_d('no_summary', 'model', lambda m, r: 'no summary section', BASES,
                  summary=False))
    out.append(_d('unchunked_rewrite', 'model', lambda m, r: 'rewritten without chunks',
                  CHUNKED, chunked=False))
    # folder level
    for kind in META_DAMAGES:
        out.append(_d(f'meta_{kind}', 'folder', lambda p, r, k=kind: bad_metadata(p, r, k),
                      ('ours', 'rosbags', 'replayed')))
    return out


def _label(model: McapModel, rng, label: str) -> str:
    chunks = [c for c in model.data if isinstance(c, ChunkModel)]
    which = _pick(rng, ['first', 'last', 'all'])
    targets = {'first': chunks[:1], 'last': chunks[-1:], 'all': chunks}[which]
    for c in targets:
        c.label = label
    return (f'compression name of {which} chunk(s) written as {label!r} '
            f'({c.compression or "uncompressed"} data)')


def make_case(damage: Damage, base_dir: str, out_dir: str, rng) -> str:
    """Copy ``base_dir`` to ``out_dir`` and apply ``damage``; return the description."""
    shutil.copytree(base_dir, out_dir)
    files = mcap_files(out_dir)
    if damage.level == 'folder':
        return damage.apply(out_dir, rng)
    path = files[0]
    with open(path, 'rb') as f:
        data = f.read()
    kw = dict(damage.serialize_kw)
    if damage.level == 'bytes':
        buf = bytearray(data)
        desc = damage.apply(buf, rng)
        data = bytes(buf)
    elif damage.level == 'chunk':
        model = parse_mcap(data)
        n_chunks = sum(isinstance(i, ChunkModel) for i in model.data)
        target = int(rng.integers(n_chunks))
        notes = []

        def hook(i, raw):
            if i == target:
                notes.append(damage.apply(raw, rng))
            return raw
        data = serialize(model, chunk_hook=hook)
        desc = f'chunk {target} of {n_chunks}: {notes[0]}'
    else:
        model = parse_mcap(data)
        desc = damage.apply(model, rng)
        data = serialize(model, **kw)
    with open(path, 'wb') as f:
        f.write(data)
    return desc


def _digest(path: str) -> str:
    h = hashlib.sha256()
    for root, dirs, files in sorted(os.walk(path)):
        dirs.sort()
        for name in sorted(files):
            h.update(name.encode())
            with open(os.path.join(root, name), 'rb') as f:
                h.update(f.read())
    return h.hexdigest()


def _plan(seed: int, count: int, kinds: list[Damage]) -> Iterator[tuple[Damage, str, int]]:
    """(damage, base, sub-seed): every kind once (base drawn), then random kinds."""
    rng = np.random.default_rng(seed)
    i = 0
    while True:
        order = kinds if i == 0 else [kinds[int(k)] for k in rng.permutation(len(kinds))]
        for damage in order:
            # the replayed bag twice as often: it is the only one ``report`` gets far with
            base = _pick(rng, [b for b in damage.bases
                               for _ in range(2 if b == 'replayed' else 1)])
            yield damage, base, int(rng.integers(2 ** 62))
        i += 1


def corpus(seed: int, count: int, folder: str, kinds: list[Damage] | None = None
           ) -> Iterator[tuple[str, str, str]]:
    """
    Yield ``(name, path, description)`` for ``count`` distinct damaged bags under ``folder``.

    The first ``len(damages())`` cases cover every damage kind once; after that kinds are
    drawn at random.  A case whose files equal an earlier one's (same damage twice) is
    replaced by the next draw.  The clean bags are kept in ``folder/_bases``.
    """
    kinds = kinds if kinds is not None else damages()
    bases = build_bases(os.path.join(folder, '_bases'))
    seen: set[str] = set()
    made = 0
    tries = 0
    for damage, base, sub_seed in _plan(seed, count, kinds):
        if made >= count or tries > 20 * count:
            return
        tries += 1
        name = f'{made:04d}_{damage.name}_{base}'
        path = os.path.join(folder, name)
        shutil.rmtree(path, ignore_errors=True)
        desc = make_case(damage, bases[base], path, np.random.default_rng(sub_seed))
        digest = _digest(path)
        if digest in seen:
            shutil.rmtree(path)
            continue
        seen.add(digest)
        made += 1
        yield name, path, f'[{damage.name} on {base}] {desc}'


FAST_KINDS = ('truncate_header', 'truncate_chunk', 'truncate_footer', 'truncate_schema',
              'truncate_message', 'flip_1', 'flip_8', 'zero_chunk_body', 'length_huge_chunk',
              'length_zero', 'length_past_message', 'opcode_chunk', 'chunk_crc',
              'chunk_size_field', 'inner_flip_4', 'inner_truncate', 'inner_length_huge',
              'inner_opcode', 'compression_brotli', 'compression_none', 'schema_empty',
              'schema_name', 'schema_encoding', 'schema_name_aux', 'channel_encoding',
              'undeclared_channel_30pct', 'cdr_empty_velocity', 'cdr_short_acceleration',
              'cdr_garbage_fix', 'cdr_big_endian_velocity', 'cdr_encapsulation_velocity',
              'cdr_header_only_fix', 'cdr_frame_len_past_end_velocity',
              'stamp_sec_max_velocity', 'stamp_sec_negative_velocity',
              'stamp_nanosec_big_acceleration', 'nonfinite_nan_velocity',
              'duplicate_velocity', 'reorder_swap_velocity', 'meta_missing', 'meta_not_utf8',
              'meta_invalid_yaml', 'meta_info_list', 'meta_paths_missing_file',
              'meta_storage_sqlite3', 'channel_redeclared', 'channel_late')


def fast_corpus(seed: int, folder: str) -> Iterator[tuple[str, str, str]]:
    """About 40 chosen cases (one per main damage kind) for a unit-test run."""
    kinds = [d for d in damages() if d.name in FAST_KINDS]
    return corpus(seed, len(kinds), folder, kinds)


# =========================================================================== independent decode
_TYPESTORE = []


def _typestore():
    if not _TYPESTORE:
        from rosbags.typesys import get_typestore, Stores
        _TYPESTORE.append(get_typestore(Stores.ROS2_JAZZY))
    return _TYPESTORE[0]


def decodes(data: bytes, msg_type: str) -> bool:
    """Tell whether rosbags deserializes ``data`` as ``msg_type`` (the independent check)."""
    try:
        _typestore().deserialize_cdr(bytes(data), msg_type)
        return True
    except Exception:  # noqa: BLE001 - any failure means "does not decode"
        return False


def _meta_files(bag: str) -> list[str]:
    if os.path.isfile(bag):
        return [bag]
    try:
        with open(os.path.join(bag, 'metadata.yaml'), encoding='utf-8') as f:
            info = yaml.safe_load(f)['rosbag2_bagfile_information']
        files = [os.path.join(bag, p) for p in info['relative_file_paths']]
        if all(os.path.isfile(f) for f in files):
            return files
    except Exception:  # noqa: BLE001 - unusable metadata: fall back to the folder listing
        pass
    return mcap_files(bag)


@dataclass
class Counts:
    """What a tolerant decode finds in a bag (the reference for the silent-loss rule)."""

    per_topic: dict = field(default_factory=dict)     # topic -> messages on declared channels
    decodable: dict = field(default_factory=dict)     # topic -> messages rosbags decodes
    undeclared: int = 0                               # messages on ids declared nowhere
    late: dict = field(default_factory=dict)          # topic -> messages before its Channel
    strays: int = 0                                   # records that do not belong or parse
    skipped_chunks: int = 0                           # chunks that do not decompress
    complete: bool = True                             # framing held up to the footer


_IN_CHUNK = (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE)
_TOP_LEVEL = (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_MESSAGE_INDEX, OP_ATTACHMENT, OP_METADATA)


def independent_counts(bag: str, decode_topics: dict | None = None) -> Counts:
    """
    Count the messages that survive in ``bag``, reading as leniently as is sound.

    Own record parser; chunks are decompressed without CRC checks and skipped when they do
    not decompress; reading a file stops where its framing breaks (``complete`` False, also
    when bytes lie between DataEnd and the summary).  Records that have no place in the
    data section or do not parse as their opcode says are counted in ``strays``.  The
    messages of ``decode_topics`` (topic -> type) are also decoded with rosbags' CDR
    deserializer (``decodable``).  Files: those of metadata.yaml when it is usable, else
    every ``.mcap`` in the folder.
    """
    decode_topics = decode_topics or {}
    result = Counts()
    for file in _meta_files(bag):
        try:
            with open(file, 'rb') as f:
                data = f.read()
        except OSError:
            result.complete = False
            continue
        if data[:8] != MAGIC:
            result.complete = False
            continue
        channels: dict[int, str] = {}

        def take(op, body, allowed):
            if op not in allowed:
                result.strays += 1
            elif op == OP_CHANNEL:
                try:
                    cid, sid, topic, enc, meta = channel_fields(body)
                    assert channel_body(cid, sid, topic, enc, meta) == body
                except (struct.error, IndexError, AssertionError):
                    result.strays += 1     # e.g. another record with a Channel opcode
                    return
                channels.setdefault(cid, topic)
            elif op == OP_SCHEMA:
                try:
                    assert schema_body(*schema_fields(body)) == body
                except (struct.error, IndexError, AssertionError):
                    result.strays += 1
            elif op == OP_MESSAGE and len(body) < 22:
                result.strays += 1
            elif op == OP_MESSAGE:
                cid = struct.unpack_from('<H', body)[0]
                topic = channels.get(cid)
                if topic is None:
                    late.append(cid)    # its Channel may come later in the file
                    return
                result.per_topic[topic] = result.per_topic.get(topic, 0) + 1
                if topic in decode_topics and decodes(body[22:], decode_topics[topic]):
                    result.decodable[topic] = result.decodable.get(topic, 0) + 1

        late: list[int] = []

        records, stop = split_records(data, 8, len(data))
        ended = False
        for op, off, body in records[1:]:
            if op == OP_DATA_END:
                # the summary (if any) must start right after DataEnd, else data was skipped
                ended = True
                try:
                    start = struct.unpack_from('<Q', data, len(data) - 8 - 20)[0]
                    ended = start in (0, off + 9 + len(body))
                except struct.error:
                    pass
                break
            if op == OP_FOOTER:
                ended = True
                break
            if op == OP_CHUNK:
                try:
                    cf = chunk_fields(body)
                    raw = decompress(cf['compression'],
                                     body[cf['data_at']:cf['data_at'] + cf['data_len']],
                                     min(cf['size'], 1 << 28))
                except Exception:  # noqa: BLE001 - any decompression failure
                    result.skipped_chunks += 1
                    continue
                inner, end = split_records(raw, 0, len(raw))
                if end != len(raw):
                    result.strays += 1     # the chunk's records do not fill it
                for iop, _, ibody in inner:
                    take(iop, ibody, _IN_CHUNK)
            else:
                take(op, body, _TOP_LEVEL)
        if not ended:
            result.complete = False
        # a message whose Channel comes later in the file (against the MCAP spec) belongs to
        # that topic: a reader may take it (in the same buffer) or drop it and say so
        for cid in late:
            topic = channels.get(cid)
            if topic is None:
                result.undeclared += 1
            else:
                result.late[topic] = result.late.get(topic, 0) + 1
    return result


def summary_counts(bag: str) -> dict[str, int]:
    """
    Topic -> message count according to the files' own summaries (Statistics + Channels).

    Tolerant: a file whose footer or summary does not parse contributes nothing.
    """
    counts: dict[str, int] = {}
    for file in _meta_files(bag):
        try:
            with open(file, 'rb') as f:
                data = f.read()
            if len(data) < 8 + 29 + 8 or data[-8:] != MAGIC or data[-37] != OP_FOOTER:
                continue
            start, offsets = struct.unpack_from('<QQ', data, len(data) - 8 - 20)
            if not 8 < start < len(data) - 37:
                continue
            recs, _ = split_records(data, start, len(data) - 8)
            topics, stats = {}, None
            for op, _, body in recs:
                if op == OP_CHANNEL:
                    cid, _, topic, _, _ = channel_fields(body)
                    topics[cid] = topic
                elif op == OP_STATISTICS:
                    stats = body
            if stats is None:
                continue
            (n,) = struct.unpack_from('<I', stats, 42)
            for k in range(0, n, 10):
                cid, count = struct.unpack_from('<HQ', stats, 46 + k)
                if cid in topics:
                    counts[topics[cid]] = counts.get(topics[cid], 0) + count
        except (OSError, struct.error, IndexError, ValueError):
            continue
    return counts


__all__ = ['BASES', 'ChunkModel', 'Counts', 'Damage', 'McapModel', 'Rec', 'build_bases',
           'corpus', 'damages', 'fast_corpus', 'independent_counts', 'make_case', 'parse_mcap',
           'serialize', 'summary_counts']
