"""
A rosbag2 MCAP bag written from prebuilt chunks (the bulk replay's output).

The file has the layout of :class:`~gyro_platform.bag.writer.BagWriter`'s (``mcap.Writer``):
magic, Header (profile ``ros2``), the Schema and Channel records, zstd Chunks each followed by
its MessageIndex records, the ``rosbag2`` Metadata record, DataEnd, and the summary (Schema,
Channel, Statistics, ChunkIndex, MetadataIndex groups with their SummaryOffsets), Footer,
magic; then ``metadata.yaml``.  Schemas, QoS, type hashes and the BagMetadata come from the
same functions as ``BagWriter`` uses.  The chunk contents (records and indexes) are built by
:func:`gyro_platform.bag.bulk_cdr.build_chunk`; this class frames, compresses and indexes
them.  Chunk compression runs in a worker thread (zstandard releases the GIL), overlapping
the next chunk's computation.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import os
import struct
import threading
from typing import Any
import zlib

from gyro_platform.bag.qos import qos_profile_dict, qos_yaml
from gyro_platform.bag.schemas import full_definition, type_hash
from gyro_platform.bag.writer import bag_metadata, create_bag_file, write_metadata_yaml
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
import numpy as np
import yaml
import zstandard

MAGIC = b'\x89MCAP0\r\n'
ZSTD_LEVEL = 3           # zstandard.compress's default, what mcap.Writer uses
_CHUNK_HEAD = struct.Struct('<BQQQQI')   # opcode, length, start, end, uncompressed size, crc


class BulkBagWriter:
    """
    Write a rosbag2 bag from chunks built in bulk.

    Parameters
    ----------
    bag_dir
        Folder to create; its last component names the bag (``<bag>_0.mcap``).

    Raises
    ------
    BagExistsError, BagWriteError
        As :class:`~gyro_platform.bag.writer.BagWriter`.

    I/O errors while writing do not raise: ``failed`` becomes True and ``error`` says why.

    """

    def __init__(self, bag_dir: str):
        self.bag_dir = os.path.abspath(os.fspath(bag_dir))
        self.name = os.path.basename(self.bag_dir.rstrip(os.sep))
        self.file_name = f'{self.name}_0.mcap'
        self.path = os.path.join(self.bag_dir, self.file_name)
        self.failed = False
        self.error: str | None = None
        self.written = 0
        self._topics: list[dict] = []
        self._schemas: dict[str, Schema] = {}
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts: dict[int, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._closed = False
        self._started = False
        self._file = create_bag_file(self.bag_dir, self.path, buffering=1 << 20)
        self._offset = 0               # bytes written so far (tell() would flush the buffer)
        self._pool = ThreadPoolExecutor(max_workers=1)
        self._pending = None           # the chunk being compressed: (future, framing)

    # -- topics --------------------------------------------------------------------------
    def add_topic(self, topic: str, msg_type: str, qos: Any = None) -> int:
        """Register ``topic`` (as ``BagWriter.add_topic``); returns its channel id."""
        profiles = qos if isinstance(qos, (list, tuple)) else [{} if qos is None else qos]
        profiles = [qos_profile_dict(p) for p in profiles]
        definition = full_definition(msg_type)
        thash = type_hash(msg_type)
        if msg_type not in self._schemas:
            self._schemas[msg_type] = Schema(id=len(self._schemas) + 1, name=msg_type,
                                             encoding='ros2msg', data=definition.encode())
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding='cdr',
                          schema_id=self._schemas[msg_type].id,
                          metadata={'offered_qos_profiles': qos_yaml(profiles),
                                    'topic_type_hash': thash})
        self._channels.append(channel)
        self._topics.append({'name': topic, 'type': msg_type, 'qos': profiles,
                             'type_hash': thash, 'channel_id': channel.id})
        self._counts[channel.id] = 0
        return channel.id

    # -- chunks --------------------------------------------------------------------------
    def _write(self, data) -> None:
        if self.failed:
            return
        try:
            self._file.write(data)
            self._offset += len(data)
        except (OSError, ValueError) as err:
            self._fail(err)

    def _fail(self, err: BaseException) -> None:
        if not self.failed:
            self.failed = True
            reason = getattr(err, 'strerror', None) or str(err) or type(err).__name__
            self.error = f'writing {self.path} stopped: {reason}'

    def _start(self) -> None:
        self._started = True
        builder = RecordBuilder()
        Header(profile='ros2', library='gyro_platform').write(builder)
        for schema in self._schemas.values():
            schema.write(builder)
        for channel in self._channels:
            channel.write(builder)
        self._write(MAGIC + builder.end())

    def write_chunk(self, records: np.ndarray, indexes: np.ndarray, index_offsets: np.ndarray,
                    counts: np.ndarray, start_ns: int, end_ns: int) -> None:
        """
        One chunk: its uncompressed records and MessageIndex bytes (from bulk_cdr).

        ``index_offsets[c]`` is channel c's MessageIndex offset in ``indexes`` (-1: none);
        ``counts[c]`` its message count in the chunk; start/end: log-time range (ns).
        """
        if not self._started:
            self._start()
        n = int(counts.sum())
        if n == 0:
            return
        data = records.tobytes()
        future = self._pool.submit(_compress, data)
        self._flush_pending()
        framing = (len(data), start_ns, end_ns, indexes.tobytes(),
                   {int(c): int(o) for c, o in enumerate(index_offsets) if o >= 0})
        self._pending = (future, framing)
        for c in np.flatnonzero(counts):
            self._counts[int(c)] += int(counts[c])
        self.written += n
        self._start_ns = start_ns if self._start_ns is None else min(self._start_ns, start_ns)
        self._end_ns = max(self._end_ns, end_ns)

    def _flush_pending(self) -> None:
        if self._pending is None:
            return
        future, (size, start, end, indexes, offsets) = self._pending
        self._pending = None
        compressed, crc = future.result()
        if self.failed:
            return
        chunk_start = self._offset
        tail = struct.pack('<I', 4) + b'zstd' + struct.pack('<Q', len(compressed))
        length = 8 + 8 + 8 + 4 + len(tail) + len(compressed)
        self._write(_CHUNK_HEAD.pack(Opcode.CHUNK, length, start, end, size, crc) + tail)
        self._write(compressed)
        chunk_length = 9 + length
        index_start = chunk_start + chunk_length
        self._write(indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
            chunk_length=chunk_length,
            message_index_offsets={c: index_start + o for c, o in offsets.items()},
            message_index_length=len(indexes), compression='zstd',
            compressed_size=len(compressed), uncompressed_size=size))

    # -- the end ---------------------------------------------------------------------------
    def metadata(self) -> dict:
        """Return the BagMetadata mapping (as ``BagWriter.metadata``)."""
        start = self._start_ns or 0
        files = [{'path': self.file_name, 'start_ns': start,
                  'end_ns': max(self._end_ns, start), 'message_count': self.written}]
        topics = [dict(t, message_count=self._counts[t['channel_id']]) for t in self._topics]
        return bag_metadata(self.name, files, topics)

    def close(self) -> None:
        """Finish the file (metadata record, summary, footer) and write ``metadata.yaml``."""
        if self._closed:
            return
        self._closed = True
        try:
            if not self._started:
                self._start()
            self._flush_pending()
        finally:
            self._pool.shutdown(wait=True)
        if not self.failed:
            self._finish()
        try:
            self._file.close()
        except (OSError, ValueError) as err:
            self._fail(err)
        if not self.failed:
            try:
                write_metadata_yaml(self.bag_dir, self.metadata())
            except OSError as err:
                self._fail(err)

    def _finish(self) -> None:
        builder = RecordBuilder()
        meta_offset = self._offset
        info = self.metadata()
        Metadata(name='rosbag2',
                 metadata={'serialized_metadata': yaml.safe_dump(info, sort_keys=False)}
                 ).write(builder)
        meta_length = builder.count
        DataEnd(data_section_crc=0).write(builder)
        self._write(builder.end())
        summary_start = meta_offset + meta_length + 9 + 4
        summary = RecordBuilder()
        offsets = []

        def group(opcode, records):
            begin = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                         group_length=summary.count - begin))
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels)
        times = (self._start_ns or 0, self._end_ns)
        group(Opcode.STATISTICS, [Statistics(
            message_count=self.written, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0, metadata_count=1,
            chunk_count=len(self._chunk_indexes), message_start_time=times[0],
            message_end_time=times[1], channel_message_counts=dict(self._counts))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, [MetadataIndex(offset=meta_offset, length=meta_length,
                                                    name='rosbag2')])
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(data)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                     offset_start), crc)
        footer = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offset_start,
               summary_crc=crc).write(footer)
        self._write(data + footer.end() + MAGIC)


_COMPRESSOR = threading.local()


def _compress(data: bytes) -> tuple[bytes, int]:
    """(zstd frame, CRC32) of a chunk's records; runs in the writer's worker thread."""
    compressor = getattr(_COMPRESSOR, 'zstd', None)
    if compressor is None:
        compressor = _COMPRESSOR.zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
    return compressor.compress(data), zlib.crc32(data)
