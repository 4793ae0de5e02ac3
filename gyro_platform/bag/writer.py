"""
rosbag2-compatible MCAP bags: ``<bag>/metadata.yaml`` beside ``<bag>/<bag>_0.mcap``.

The layout is the one rosbag2_storage_mcap (Jazzy) writes: profile ``ros2``, ``ros2msg``
schemas with the complete definition text, ``cdr`` messages, channel metadata
``offered_qos_profiles`` (v9 YAML) and ``topic_type_hash``, one ``rosbag2`` metadata record,
and ``metadata.yaml`` version 9 written at close.  Two writers share :class:`BagFile` (the
folder, the topics, the failure state, the metadata):

* :class:`BagWriter` stores one message at a time (``mcap.Writer``): the node and the
  recorder.  Chunks are small (64 KiB) and flushed at least every ``flush_period_s``, so a
  SIGKILLed recorder loses about one flush period at most (``gyro-platform bag repair``
  rebuilds the file).
* :class:`ChunkWriter` stores prebuilt chunks (the replay's:
  :func:`gyro_platform.wire.chunk_builder.build_chunk`).

Nothing recorded is lost silently: an I/O error (disk full, EIO, unwritable path) never
raises from ``write`` or ``close``; the writer enters a failed state, keeps ``error`` and
counts every message it could not store in ``dropped``.  An existing bag is never
overwritten (:class:`BagExistsError`).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import os
import struct
import threading
import time
from typing import Any, BinaryIO
import zlib

from gyro_platform.bag.data_section import MAGIC
from gyro_platform.bag.qos import qos_profile_dict, qos_yaml
from gyro_platform.bag.schemas import (full_definition, SchemaError,  # noqa: F401
                                       split_type, type_hash)
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import CompressionType, Writer as McapWriter
import numpy as np
import yaml
import zstandard

__all__ = ['BagExistsError', 'BagFile', 'BagWriteError', 'BagWriter', 'ChunkWriter',
           'DEFAULTS_KEY', 'INCOMPLETE_KEY', 'LOG_OFFSET_KEY', 'LOSSES_KEY', 'PARAMETERS_KEY',
           'REPAIRED_KEY', 'bag_metadata',
           'free_name', 'SchemaError', 'write_metadata_yaml']

ROSBAG2_VERSION = 9
# custom_data keys of gyro_platform's bags: the node's parameter values (YAML), and why a bag
# is incomplete (an interrupted replay)
PARAMETERS_KEY = 'gyro_platform.parameters'
INCOMPLETE_KEY = 'gyro_platform.incomplete'
# custom_data key of the defaults that changed the physics because data were missing (and
# hints on the input), one per line: said once on the console, kept here for ``report``
DEFAULTS_KEY = 'gyro_platform.defaults'
# custom_data key ``bag repair`` writes: topic -> [messages kept, messages the damaged file's
# summary counted] (YAML), for the topics that lost messages; a replay counts them as lost
REPAIRED_KEY = 'gyro_platform.repaired'
# custom_data keys a replay writes: the velocity samples that gave no state and why (one line
# per cause), and the offset (ns) from the samples' stamps to the log times of our outputs
LOSSES_KEY = 'gyro_platform.losses'
LOG_OFFSET_KEY = 'gyro_platform.log_time_offset_ns'
CHUNK_SIZE = 64 * 1024
ZSTD_LEVEL = 3           # zstandard.compress's default, what mcap.Writer uses
_CHUNK_HEAD = struct.Struct('<BQQQQI')   # opcode, length, start, end, uncompressed size, crc


class BagExistsError(FileExistsError):
    """The bag folder already exists; bags are never overwritten."""


class BagWriteError(OSError):
    """The bag folder or file could not be created (the message says where and why)."""


def bag_metadata(files: list[dict], topics: list[dict], custom_data: dict | None = None,
                 ros_distro: str = 'jazzy') -> dict:
    """
    Return the ``rosbag2_bagfile_information`` mapping (BagMetadata version 9).

    ``files``: ``{'path', 'start_ns', 'end_ns', 'message_count'}`` per storage file;
    ``topics``: ``{'name', 'type', 'qos': [v9 profile dicts], 'type_hash', 'message_count'}``;
    ``custom_data``: string keys and values (rosbag2's ``custom_data``).
    """
    starts = [f['start_ns'] for f in files if f['message_count']]
    ends = [f['end_ns'] for f in files if f['message_count']]
    start = min(starts) if starts else 0
    end = max(ends) if ends else 0
    return {
        'version': ROSBAG2_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f['message_count'] for f in files),
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t['name'],
                'type': t['type'],
                'serialization_format': 'cdr',
                'offered_qos_profiles': t['qos'],
                'type_description_hash': t['type_hash'],
            }, 'message_count': t['message_count']}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f['path'] for f in files],
        'files': [{
            'path': f['path'],
            'starting_time': {'nanoseconds_since_epoch': f['start_ns']},
            'duration': {'nanoseconds': f['end_ns'] - f['start_ns']},
            'message_count': f['message_count'],
        } for f in files],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ros_distro,
    }


def free_name(path: str) -> str:
    """Return ``path``, or ``path.1``, ``path.2``, ... : the first that does not exist."""
    n, name = 0, path
    while os.path.lexists(name):
        n += 1
        name = f'{path}.{n}'
    return name


def write_metadata_yaml(bag_dir: str, info: dict) -> None:
    """Write ``<bag_dir>/metadata.yaml`` atomically (temp file + rename)."""
    path = os.path.join(bag_dir, 'metadata.yaml')
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as f:
        yaml.safe_dump({'rosbag2_bagfile_information': info}, f, sort_keys=False)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class _Topic:
    __slots__ = ('name', 'type', 'channel_id', 'qos', 'type_hash', 'count')

    def __init__(self, name, msg_type, channel_id, qos, thash):
        self.name, self.type, self.channel_id = name, msg_type, channel_id
        self.qos, self.type_hash, self.count = qos, thash, 0


def _create(bag_dir: str, path: str, buffering: int = -1) -> BinaryIO:
    """Create the bag folder and its .mcap file, refusing to overwrite anything."""
    if os.path.lexists(bag_dir):
        raise BagExistsError(f'bag {bag_dir} already exists; bags are never overwritten: '
                             'choose another bag_path or remove it')
    try:
        os.makedirs(bag_dir)
        return open(path, 'xb', buffering=buffering)
    except FileExistsError:
        raise BagExistsError(f'bag {bag_dir} already exists; bags are never overwritten') \
            from None
    except OSError as err:
        raise BagWriteError(err.errno, f'cannot create bag {bag_dir}: '
                            f'{err.strerror or err}') from None


class BagFile:
    """
    What both writers share: the bag folder, its topics, the failure state, the metadata.

    Parameters
    ----------
    bag_dir
        Folder to create; its last component names the bag (``<bag>_0.mcap``) unless
        ``name`` is given.
    name
        The bag's name (the file ``<name>_0.mcap``), e.g. when writing into a temporary
        folder that is renamed at the end.
    stream
        Write the MCAP to this binary stream instead of the file (tests, pipes).

    ``custom_data`` (a dict of strings) goes into metadata.yaml's ``custom_data``.

    """

    def __init__(self, bag_dir: str, *, name: str | None = None,
                 stream: BinaryIO | None = None, buffering: int = -1):
        self.bag_dir = os.path.abspath(os.fspath(bag_dir))
        self.name = name or os.path.basename(self.bag_dir.rstrip(os.sep))
        self.file_name = f'{self.name}_0.mcap'
        self.path = os.path.join(self.bag_dir, self.file_name)
        self.failed = False
        self.error: str | None = None
        self.dropped = 0
        self.written = 0
        self.custom_data: dict[str, str] = {}
        self._topics: dict[str, _Topic] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._closed = False
        self._stream = stream if stream is not None else _create(self.bag_dir, self.path,
                                                                 buffering)
        self._owns_stream = stream is None

    # -- state ---------------------------------------------------------------------------
    def _fail(self, err: BaseException) -> None:
        if not self.failed:
            self.failed = True
            reason = getattr(err, 'strerror', None) or str(err) or type(err).__name__
            self.error = f'writing {self.path} stopped: {reason}'

    def _guard(self, func, *args) -> bool:
        if self.failed:
            return False
        try:
            func(*args)
            return True
        except (OSError, ValueError) as err:   # ValueError: write to a closed stream
            self._fail(err)
            return False

    def _span(self, start_ns: int, end_ns: int) -> None:
        self._start_ns = start_ns if self._start_ns is None else min(self._start_ns, start_ns)
        self._end_ns = max(self._end_ns, end_ns)

    # -- topics --------------------------------------------------------------------------
    def add_topic(self, topic: str, msg_type: str, qos: Any = None,
                  definition: str | None = None, thash: str = '') -> int:
        """
        Register ``topic`` with its type (``pkg/msg/Name``) and offered QoS; its channel id.

        ``qos`` is an rclpy ``QoSProfile``, a v9 dict, a list of either (one per publisher,
        as a recorder sees them), or None (reliable, volatile, depth 10).  The type's
        definition and hash come from the installed ``.msg`` and ``.json`` files, or, for a
        type not installed here (a topic copied from another bag), from ``definition`` and
        ``thash``.  Adding a topic twice with the same type is a no-op.

        Raises
        ------
        ValueError
            If the topic exists with another type.
        SchemaError
            If the type's ``.msg`` definition is not installed and none is given.

        """
        known = self._topics.get(topic)
        if known is not None:
            if known.type != msg_type:
                raise ValueError(f"topic '{topic}' already recorded as {known.type}, not "
                                 f'{msg_type}')
            return known.channel_id
        profiles = qos if isinstance(qos, (list, tuple)) else [{} if qos is None else qos]
        profiles = [qos_profile_dict(p) for p in profiles]
        try:
            definition, thash = full_definition(msg_type), type_hash(msg_type)
        except SchemaError:
            if not definition:
                raise
            split_type(msg_type)              # a name rosbag2 can read, or SchemaError
        metadata = {'offered_qos_profiles': qos_yaml(profiles), 'topic_type_hash': thash}
        channel_id = self._register(topic, msg_type, definition, metadata)
        self._topics[topic] = _Topic(topic, msg_type, channel_id, profiles, thash)
        return channel_id

    def _register(self, topic: str, msg_type: str, definition: str, metadata: dict) -> int:
        raise NotImplementedError

    @property
    def topics(self) -> dict[str, int]:
        """Messages stored so far per topic."""
        return {name: t.count for name, t in self._topics.items()}

    # -- the end ---------------------------------------------------------------------------
    def metadata(self) -> dict:
        """Return the BagMetadata mapping of what has been stored so far."""
        start = self._start_ns or 0
        files = [{'path': self.file_name, 'start_ns': start,
                  'end_ns': max(self._end_ns, start), 'message_count': self.written}]
        topics = [{'name': t.name, 'type': t.type, 'qos': t.qos, 'type_hash': t.type_hash,
                   'message_count': t.count} for t in self._topics.values()]
        return bag_metadata(files, topics, self.custom_data)

    def close(self) -> None:
        """
        Finish the MCAP and write ``metadata.yaml``; idempotent, never raises.

        After a failure the MCAP cannot be finished; what reached the disk can be rebuilt with
        ``gyro-platform bag repair``.
        """
        if self._closed:
            return
        self._closed = True
        self._finish()
        if self._owns_stream:
            try:
                self._stream.close()
            except (OSError, ValueError) as err:
                self._fail(err)
        if self.failed:
            if self.error and 'bag repair' not in self.error:
                self.error += ('; recover what reached the disk with: gyro-platform bag '
                               f'repair {self.bag_dir}')
            return
        try:
            write_metadata_yaml(self.bag_dir, self.metadata())
        except OSError as err:
            self._fail(err)

    def _finish(self) -> None:
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _DiskFile:
    """
    The bag file without a buffer of its own: every write reaches the OS at once.

    ``completed`` counts the writes that got out whole (mcap.Writer writes a chunk record in
    one write, its MessageIndex records in the next), so the writer knows which messages are on
    disk, also when ENOSPC stops the write after a chunk.
    """

    def __init__(self, raw):
        self.raw = raw
        self.reached = 0
        self.completed = 0

    def write(self, data) -> int:
        view = memoryview(data)
        if not view:
            return 0
        while view:
            n = self.raw.write(view)
            if not n:
                raise OSError(f'write to {self.raw.name} made no progress')
            self.reached += n
            view = view[n:]
        self.completed += 1
        return len(data)

    def tell(self) -> int:
        return self.reached

    def flush(self) -> None:
        """Nothing to flush: nothing is buffered here."""

    def close(self) -> None:
        self.raw.close()


class BagWriter(BagFile):
    """
    Write a bag one message at a time (the node, the recorder).

    ``flush_period_s``: wall-time period (s) of the forced flush checked on every
    :meth:`write` (call :meth:`flush` from a timer too when messages may stop coming);
    ``chunk_size``: uncompressed chunk size (bytes) at which a chunk is written out.
    ``written`` counts the messages stored (after a failure: those that reached the disk),
    ``on_disk`` those whose chunk has reached the OS (what ``bag repair`` gets back after a
    SIGKILL), ``dropped`` those lost to a failure.

    Raises
    ------
    BagExistsError
        If ``bag_dir`` exists.
    BagWriteError
        If the folder or the file cannot be created.

    """

    def __init__(self, bag_dir: str, *, flush_period_s: float = 1.0,
                 chunk_size: int = CHUNK_SIZE, stream: BinaryIO | None = None,
                 name: str | None = None):
        super().__init__(bag_dir, name=name, stream=stream, buffering=0)
        self.flush_period_s = float(flush_period_s)
        self.on_disk = 0
        self._schemas: dict[str, int] = {}
        if self._owns_stream:
            self._stream = _DiskFile(self._stream)
        self._mcap = McapWriter(self._stream, chunk_size=chunk_size,
                                compression=CompressionType.ZSTD)
        self._last_flush = time.monotonic()
        self._guard(self._mcap.start, 'ros2', 'gyro_platform')

    def _fail(self, err: BaseException) -> None:
        if not self.failed:
            super()._fail(err)
            # the messages of the chunk being built never reached the file
            self.dropped += self.written - self.on_disk
            self.written = self.on_disk

    def _reached(self, before: int) -> None:
        """Note a chunk that went out (a write completed): every message so far is on disk."""
        if getattr(self._stream, 'completed', before) != before:
            self.on_disk = self.written

    def _register(self, topic, msg_type, definition, metadata) -> int:
        if msg_type not in self._schemas:
            self._schemas[msg_type] = 0
            if not self.failed:
                try:
                    self._schemas[msg_type] = self._mcap.register_schema(
                        msg_type, 'ros2msg', definition.encode())
                except (OSError, ValueError) as err:
                    self._fail(err)
        if self.failed:
            return -1
        try:
            return self._mcap.register_channel(topic, 'cdr', self._schemas[msg_type], metadata)
        except (OSError, ValueError) as err:
            self._fail(err)
            return -1

    def write(self, topic: str, msg: Any, log_time_ns: int,
              publish_time_ns: int | None = None) -> bool:
        """
        Store one message; returns True if stored, False if dropped (see ``error``).

        ``msg`` is an rclpy message or its CDR bytes; ``log_time_ns`` the receive time (ns) on
        the node's clock.  Never raises for I/O errors.

        Raises
        ------
        KeyError
            If ``topic`` was not added (a programming error, not an I/O one).

        """
        entry = self._topics[topic]
        if self.failed or self._closed:
            self.dropped += 1
            return False
        if not isinstance(msg, (bytes, bytearray, memoryview)):
            from rclpy.serialization import serialize_message   # rclpy only for objects
            msg = serialize_message(msg)
        log_time_ns = int(log_time_ns)
        before = getattr(self._stream, 'completed', 0)
        try:
            self._mcap.add_message(entry.channel_id, log_time_ns, msg,
                                   log_time_ns if publish_time_ns is None
                                   else int(publish_time_ns))
        except (OSError, ValueError) as err:
            self.written += 1      # this one is in the chunk that was being written out
            self._reached(before)  # the chunk itself got out; its index did not
            stored = self.on_disk == self.written
            if stored:
                entry.count += 1
            self._fail(err)
            return stored
        entry.count += 1
        self.written += 1
        self._reached(before)
        self._span(log_time_ns, log_time_ns)
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()
        return not self.failed

    def flush(self) -> None:
        """Write out the chunk in progress and flush the file (no fsync); never raises."""
        if self._closed or self.failed:
            return
        self._last_flush = time.monotonic()
        if self._guard(self._mcap.flush):
            self.on_disk = self.written

    def _finish(self) -> None:
        if self.failed:
            return
        self._guard(self._mcap.add_metadata, 'rosbag2',
                    {'serialized_metadata': yaml.safe_dump(self.metadata(), sort_keys=False)})
        if self._guard(self._mcap.finish):
            self.on_disk = self.written
        self._guard(self._stream.flush)

    def __del__(self):  # a forgotten close() still leaves a readable bag
        try:
            if not getattr(self, '_closed', True):
                self.close()
        except Exception:  # noqa: BLE001 - never raise from a finaliser
            pass


class ChunkWriter(BagFile):
    """
    Write a bag from prebuilt chunks (the replay), the file laid out as ``mcap.Writer``'s.

    Magic, Header, the Schema and Channel records, zstd Chunks each followed by its
    MessageIndex records, the ``rosbag2`` Metadata record, DataEnd, the summary (Schema,
    Channel, Statistics, ChunkIndex, MetadataIndex groups with their SummaryOffsets),
    Footer, magic.  Chunk compression runs in a worker thread (zstandard releases the GIL),
    overlapping the next chunk's computation.  Topics must be added before the first chunk.
    """

    def __init__(self, bag_dir: str, *, name: str | None = None):
        super().__init__(bag_dir, name=name, buffering=1 << 20)
        self._schema_records: dict[str, Schema] = {}
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._started = False
        self._offset = 0               # bytes written so far (tell() would flush the buffer)
        self._pool = ThreadPoolExecutor(max_workers=1)
        self._pending = None           # the chunk being compressed: (future, framing)

    def _register(self, topic, msg_type, definition, metadata) -> int:
        if self._started:
            raise ValueError('ChunkWriter: add every topic before the first chunk')
        if msg_type not in self._schema_records:
            self._schema_records[msg_type] = Schema(
                id=len(self._schema_records) + 1, name=msg_type, encoding='ros2msg',
                data=definition.encode())
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding='cdr',
                          schema_id=self._schema_records[msg_type].id, metadata=metadata)
        self._channels.append(channel)
        return channel.id

    def _write(self, data) -> None:
        if self.failed:
            return
        try:
            self._stream.write(data)
            self._offset += len(data)
        except (OSError, ValueError) as err:
            self._fail(err)

    def _start(self) -> None:
        self._started = True
        builder = RecordBuilder()
        Header(profile='ros2', library='gyro_platform').write(builder)
        for schema in self._schema_records.values():
            schema.write(builder)
        for channel in self._channels:
            channel.write(builder)
        self._write(MAGIC + builder.end())

    def write_chunk(self, records: np.ndarray, indexes: np.ndarray, index_offsets: np.ndarray,
                    counts: np.ndarray, start_ns: int, end_ns: int) -> None:
        """
        One chunk: its uncompressed records and MessageIndex bytes (build_chunk's).

        ``index_offsets[c]`` is channel c's MessageIndex offset in ``indexes`` (-1: none);
        ``counts[c]`` its message count in the chunk; start/end: log-time range (ns).
        """
        if not self._started:
            self._start()
        n = int(counts.sum())
        if n == 0:
            return
        if self.failed:
            self.dropped += n
            return
        data = records.tobytes()
        future = self._pool.submit(_compress, data)
        self._flush_pending()
        framing = (len(data), start_ns, end_ns, indexes.tobytes(),
                   {int(c): int(o) for c, o in enumerate(index_offsets) if o >= 0})
        self._pending = (future, framing)
        by_id = {t.channel_id: t for t in self._topics.values()}
        for c in np.flatnonzero(counts):
            by_id[int(c)].count += int(counts[c])
        self.written += n
        self._span(start_ns, end_ns)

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

    def _finish(self) -> None:
        try:
            if not self._started:
                self._start()
            self._flush_pending()
        finally:
            self._pool.shutdown(wait=True)
        if self.failed:
            return
        builder = RecordBuilder()
        meta_offset = self._offset
        Metadata(name='rosbag2', metadata={
            'serialized_metadata': yaml.safe_dump(self.metadata(), sort_keys=False)}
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
        counts = {t.channel_id: t.count for t in self._topics.values()}
        group(Opcode.SCHEMA, self._schema_records.values())
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [Statistics(
            message_count=self.written, schema_count=len(self._schema_records),
            channel_count=len(self._channels), attachment_count=0, metadata_count=1,
            chunk_count=len(self._chunk_indexes), message_start_time=self._start_ns or 0,
            message_end_time=self._end_ns, channel_message_counts=counts)])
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
        if not self.failed:
            self._guard(self._stream.flush)


_COMPRESSOR = threading.local()


def _compress(data: bytes) -> tuple[bytes, int]:
    """(zstd frame, CRC32) of a chunk's records; runs in the writer's worker thread."""
    compressor = getattr(_COMPRESSOR, 'zstd', None)
    if compressor is None:
        compressor = _COMPRESSOR.zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
    return compressor.compress(data), zlib.crc32(data)
