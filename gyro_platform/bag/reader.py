"""
Read rosbag2 MCAP bags (a bag folder or a single ``.mcap``) message by message.

Streaming: one chunk is held in memory at a time, whatever the bag's length.  Messages come in
file order, which is log-time order for bags recorded live or written by a replay.  Accepts
this project's bags and those of ``rosbags.rosbag2.Writer`` (file ``<bag>.mcap``, no type
hash).  Every problem with the input is a :class:`BagReadError` whose ``str`` is one line.
"""
from __future__ import annotations

import os
import struct
from typing import Iterable, Iterator, NamedTuple

from gyro_platform.bag.schemas import message_class, SchemaError
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema, Statistics
from mcap.stream_reader import StreamReader
import yaml

MAGIC = b'\x89MCAP0\r\n'
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4    # opcode, length, summary_start, summary_offset_start, crc
_READ_ERRORS = (McapError, OSError, EOFError, ValueError, struct.error, KeyError,
                IndexError, UnicodeDecodeError, MemoryError)


class BagReadError(ValueError):
    """The input is missing, not a bag, corrupt or truncated; ``str`` is one line."""


class TopicInfo(NamedTuple):
    """One topic of a bag: type, message count and the offered QoS YAML (may be empty)."""

    name: str
    type: str  # noqa: A003 -- a NamedTuple field (the ROS message type), not a shadowed builtin
    count: int
    offered_qos: str


class BagInfo(NamedTuple):
    """What ``gyro-platform info`` prints: files, topics, counts and time range (ns)."""

    path: str
    files: list
    topics: dict
    message_count: int
    start_ns: int
    end_ns: int
    complete: bool


def resolve_files(path: str) -> list[str]:
    """Return a bag folder's ``.mcap`` files (metadata order) or ``[path]`` for a single file."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BagReadError(f'no such bag: {path}')
    if os.path.isfile(path):
        return [path]
    meta = os.path.join(path, 'metadata.yaml')
    if os.path.isfile(meta):
        try:
            with open(meta, encoding='utf-8') as f:
                info = yaml.safe_load(f)['rosbag2_bagfile_information']
            files = [os.path.join(path, p) for p in info['relative_file_paths']]
            storage = info.get('storage_identifier', 'mcap')
        except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
            raise BagReadError(f'{meta}: not a rosbag2 metadata file ({err})') from None
        if storage != 'mcap':
            raise BagReadError(f"{path}: storage '{storage}' is not supported, only mcap")
        missing = [f for f in files if not os.path.isfile(f)]
        if missing:
            raise BagReadError(f'{path}: metadata.yaml lists a missing file {missing[0]}')
        return files
    files = sorted(os.path.join(path, f) for f in os.listdir(path) if f.endswith('.mcap'))
    if not files:
        raise BagReadError(f'{path}: no metadata.yaml and no .mcap file: not a bag')
    return files


def check_complete(file: str) -> None:
    """Raise :class:`BagReadError` unless ``file`` starts and ends like a finished MCAP."""
    try:
        size = os.path.getsize(file)
        with open(file, 'rb') as f:
            head = f.read(len(MAGIC))
            if head != MAGIC:
                raise BagReadError(f'{file}: not an MCAP file (bad magic at the start)')
            if size < 2 * len(MAGIC) + _FOOTER_LEN:
                raise BagReadError(f'{file}: truncated ({size} bytes, no footer); rebuild it '
                                   f'with: gyro-platform bag repair {file}')
            f.seek(size - len(MAGIC) - _FOOTER_LEN)
            tail = f.read()
    except OSError as err:
        raise BagReadError(f'{file}: cannot read: {err.strerror or err}') from None
    if tail[-len(MAGIC):] != MAGIC or tail[0] != 0x02:
        raise BagReadError(f'{file}: truncated or corrupt (no MCAP footer at the end), as '
                           f'after a killed recorder; rebuild it with: gyro-platform bag repair '
                           f'{os.path.dirname(file) or file}')


class BagReader:
    """
    Iterate the messages of a bag.

    Parameters
    ----------
    path
        A rosbag2 bag folder (``metadata.yaml`` + ``.mcap``) or a single ``.mcap`` file.

    """

    def __init__(self, path: str):
        self.path = os.fspath(path)
        self.files = resolve_files(self.path)
        for file in self.files:
            check_complete(file)

    def custom_data(self) -> dict[str, str]:
        """Return the bag's ``custom_data`` (metadata.yaml), or {} (a single file, or none)."""
        meta = os.path.join(self.path, 'metadata.yaml')
        if not os.path.isfile(meta):
            return {}
        try:
            with open(meta, encoding='utf-8') as f:
                data = yaml.safe_load(f)['rosbag2_bagfile_information'].get('custom_data')
        except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError, AttributeError):
            return {}
        return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}

    def raw_messages(self, topics: Iterable[str] | None = None
                     ) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield ``(topic, type, log_time_ns, cdr_bytes)`` in file order."""
        wanted = None if topics is None else set(topics)
        for file in self.files:
            yield from _iter_file(file, wanted)

    def messages(self, topics: Iterable[str] | None = None
                 ) -> Iterator[tuple[str, str, int, object]]:
        """Yield ``(topic, type, log_time_ns, rclpy message)`` in file order."""
        from rclpy.serialization import deserialize_message
        classes: dict[str, type] = {}
        for topic, msg_type, log_time, data in self.raw_messages(topics):
            cls = classes.get(msg_type)
            if cls is None:
                try:
                    cls = classes[msg_type] = message_class(msg_type)
                except SchemaError as err:
                    raise BagReadError(f'{self.path}: topic {topic}: {err}') from None
            try:
                msg = deserialize_message(data, cls)
            except Exception as err:  # noqa: BLE001 - rclpy raises bare RuntimeError-likes
                raise BagReadError(f'{self.path}: topic {topic} at {log_time} ns: cannot '
                                   f'deserialize {msg_type}: {err}') from None
            yield topic, msg_type, log_time, msg

    def info(self) -> BagInfo:
        """Topics, types, counts and time range, from the summaries (a scan if there is none)."""
        topics: dict[str, list] = {}
        start, end, total = None, None, 0
        for file in self.files:
            summary = _read_summary(file)
            counts = None
            if summary is not None and summary['statistics'] is not None:
                stats: Statistics = summary['statistics']
                counts = dict(stats.channel_message_counts)
                if stats.message_count:
                    start = stats.message_start_time if start is None else min(
                        start, stats.message_start_time)
                    end = stats.message_end_time if end is None else max(
                        end, stats.message_end_time)
                total += stats.message_count
                channels, schemas = summary['channels'], summary['schemas']
            else:
                channels, schemas, counts = {}, {}, {}
                for record in _records(file):
                    if isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Message):
                        counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                        t = record.log_time
                        start = t if start is None else min(start, t)
                        end = t if end is None else max(end, t)
                        total += 1
            for cid, channel in channels.items():
                schema = schemas.get(channel.schema_id)
                entry = topics.setdefault(channel.topic, [
                    schema.name if schema else '', 0,
                    channel.metadata.get('offered_qos_profiles', '')])
                entry[1] += counts.get(cid, 0)
        return BagInfo(self.path, self.files,
                       {k: TopicInfo(k, *v) for k, v in sorted(topics.items())},
                       total, start or 0, end or 0, True)


def _records(file: str):
    """All records of ``file`` in order; errors become one-line :class:`BagReadError`."""
    try:
        with open(file, 'rb', buffering=1 << 20) as f:
            reader = StreamReader(f, validate_crcs=True, record_size_limit=1 << 30)
            for record in reader.records:
                yield record
    except BagReadError:
        raise
    except Exception as err:  # noqa: BLE001 - zstd, lz4, struct, mcap: all mean corrupt
        raise BagReadError(f'{file}: corrupt MCAP data ({type(err).__name__}: {err}); try: '
                           f'gyro-platform bag repair {file}') from None


def _iter_file(file: str, wanted: set | None):
    channels: dict[int, tuple[str, str] | None] = {}
    schemas: dict[int, str] = {}
    for record in _records(file):
        if type(record) is Message:
            entry = channels.get(record.channel_id)
            if entry is not None:
                yield entry[0], entry[1], record.log_time, record.data
        elif isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            if wanted is not None and record.topic not in wanted:
                channels[record.id] = None
                continue
            if record.message_encoding != 'cdr':
                raise BagReadError(f'{file}: topic {record.topic} has message encoding '
                                   f"'{record.message_encoding}', only cdr is supported")
            channels[record.id] = (record.topic, schemas.get(record.schema_id, ''))


def _read_summary(file: str) -> dict | None:
    try:
        with open(file, 'rb') as f:
            summary = SeekingReader(f).get_summary()
    except _READ_ERRORS as err:
        raise BagReadError(f'{file}: corrupt MCAP summary ({type(err).__name__}: {err})') \
            from None
    if summary is None:
        return None
    return {'statistics': summary.statistics, 'channels': summary.channels,
            'schemas': summary.schemas}


def read_messages(path: str, topics: Iterable[str] | None = None):
    """Shorthand: ``BagReader(path).messages(topics)``."""
    return BagReader(path).messages(topics)


__all__ = ['BagInfo', 'BagReadError', 'BagReader', 'TopicInfo', 'check_complete',
           'read_messages', 'resolve_files']
