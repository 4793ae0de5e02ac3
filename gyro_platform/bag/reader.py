"""
Read rosbag2 MCAP bags (a bag folder or a single ``.mcap``) message by message.

Streaming: one chunk is held in memory at a time, whatever the bag's length.  Messages come in
file order, which is log-time order for bags recorded live or written by a replay.  Accepts
this project's bags and those of ``rosbags.rosbag2.Writer`` (file ``<bag>.mcap``, no type
hash).  Every problem with the input is a :class:`BagReadError` whose ``str`` is one line.
"""
from __future__ import annotations

import os
import stat
import struct
from typing import Iterable, Iterator, NamedTuple

from gyro_platform.bag.data_section import (DataSection, MAGIC, message_fields, OP_CHANNEL,
                                            OP_MESSAGE, OP_SCHEMA, parse_channel, parse_schema)
from gyro_platform.bag.read_errors import BagReadError, channel_redeclared
from gyro_platform.bag.schemas import message_class, SchemaError
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Statistics
import yaml

_FOOTER_LEN = 1 + 8 + 8 + 8 + 4    # opcode, length, summary_start, summary_offset_start, crc
_READ_ERRORS = (McapError, OSError, EOFError, ValueError, struct.error, KeyError,
                IndexError, UnicodeDecodeError, MemoryError)


class TopicInfo(NamedTuple):
    """One topic of a bag: type, message count and the offered QoS YAML (may be empty)."""

    name: str
    type: str  # noqa: A003 -- a NamedTuple field (the ROS message type), not a shadowed builtin
    count: int
    offered_qos: str
    definition: str = ''      # the schema's ros2msg text as the bag holds it
    type_hash: str = ''       # the channel's topic_type_hash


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
    if not os.path.isdir(path):
        regular_file(path)
        return [path]
    meta = os.path.join(path, 'metadata.yaml')
    if os.path.isfile(meta):
        try:
            with open(meta, encoding='utf-8') as f:
                info = yaml.safe_load(f)['rosbag2_bagfile_information']
            files = [os.path.join(path, p) for p in info['relative_file_paths']]
            storage = info.get('storage_identifier', 'mcap')
        except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError,
                AttributeError) as err:
            raise BagReadError(f'{meta}: not a rosbag2 metadata file ({one_line(err)})') \
                from None
        if storage != 'mcap':
            raise BagReadError(f"{path}: storage '{storage}' is not supported, only mcap")
        missing = [f for f in files if not os.path.exists(f)]
        if missing:
            raise BagReadError(f'{path}: metadata.yaml lists a missing file {missing[0]}')
        for file in files:
            regular_file(file)
        return files
    files = sorted(os.path.join(path, f) for f in os.listdir(path) if f.endswith('.mcap'))
    if not files:
        raise BagReadError(f'{path}: no metadata.yaml and no .mcap file: not a bag')
    return files


def regular_file(file: str) -> None:
    """
    Raise :class:`BagReadError` unless ``file`` is a regular file (after symlinks).

    Checked before a file is opened: a FIFO without a writer blocks the open, a device such
    as ``/dev/zero`` never ends.
    """
    try:
        mode = os.stat(file).st_mode
    except OSError as err:
        raise BagReadError(f'{file}: cannot read: {err.strerror or err}') from None
    if not stat.S_ISREG(mode):
        kind = 'a named pipe (FIFO)' if stat.S_ISFIFO(mode) else 'a device or socket'
        raise BagReadError(f'{file} is {kind}, not a regular file: not a bag file')


def check_complete(file: str) -> None:
    """Raise :class:`BagReadError` unless ``file`` starts and ends like a finished MCAP."""
    regular_file(file)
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
            summary = read_summary(file)
            if summary is not None and summary['statistics'] is not None:
                stats: Statistics = summary['statistics']
                counts = dict(stats.channel_message_counts)
                if stats.message_count:
                    start = stats.message_start_time if start is None else min(
                        start, stats.message_start_time)
                    end = stats.message_end_time if end is None else max(
                        end, stats.message_end_time)
                total += stats.message_count
                channels = {cid: (c.topic, c.schema_id, c.metadata)
                            for cid, c in summary['channels'].items()}
                schemas = {sid: (s.name, s.data) for sid, s in summary['schemas'].items()}
            else:                     # no summary: a scan of the data section
                channels, schemas, counts = {}, {}, {}
                for kind, a, b, c in _scan_file(file):
                    if kind == OP_MESSAGE:
                        counts[a] = counts.get(a, 0) + 1
                        start = b if start is None else min(start, b)
                        end = b if end is None else max(end, b)
                        total += 1
                    elif kind == OP_SCHEMA:
                        schemas[a] = (b, c)
                    else:
                        channels[a] = c
            for cid, (topic, sid, metadata) in channels.items():
                name, text = schemas.get(sid, ('', b''))
                entry = topics.setdefault(topic, [
                    name, 0, metadata.get('offered_qos_profiles', ''),
                    text.decode(errors='replace'), metadata.get('topic_type_hash', '')])
                entry[1] += counts.get(cid, 0)
        return BagInfo(self.path, self.files,
                       {k: TopicInfo(k, *v) for k, v in sorted(topics.items())},
                       total, start or 0, end or 0, True)


def one_line(err: BaseException) -> str:
    """Return an exception's text on one line (YAML errors span several)."""
    return ' '.join(str(err).split())


def _scan_file(file: str):
    """
    Yield the records of one file's data section (a strict :class:`DataSection` read).

    (OP_SCHEMA, id, name, data), (OP_CHANNEL, id, None, (topic, schema id, metadata)) and
    (OP_MESSAGE, channel id, log time, data).  Channels must be cdr; a channel id declared
    twice for different topics is corrupt.
    """
    topics: dict[int, str] = {}
    for records in DataSection(file).buffers():
        for r in range(records.count):
            op = records.op[r]
            if op == OP_MESSAGE:
                yield (OP_MESSAGE, *message_fields(records, r))
                continue
            try:
                if op == OP_SCHEMA:
                    sid, name, _, text = parse_schema(records.data, int(records.off[r]),
                                                      int(records.length[r]))
                    yield OP_SCHEMA, sid, name, text
                    continue
                if op != OP_CHANNEL:
                    continue
                cid, sid, topic, encoding, metadata = parse_channel(
                    records.data, int(records.off[r]), int(records.length[r]))
            except (ValueError, UnicodeDecodeError) as err:
                raise BagReadError(f'{file}: corrupt MCAP data ({err}); try: gyro-platform '
                                   f'bag repair {file}') from None
            if topics.get(cid, topic) != topic:
                raise channel_redeclared(file, cid, topics[cid], topic)
            if encoding != 'cdr':
                raise BagReadError(f'{file}: topic {topic} has message encoding '
                                   f"'{encoding}', only cdr is supported")
            topics[cid] = topic
            yield OP_CHANNEL, cid, None, (topic, sid, metadata)


def _iter_file(file: str, wanted: set | None):
    channels: dict[int, tuple[str, str] | None] = {}
    schemas: dict[int, str] = {}
    for kind, a, b, c in _scan_file(file):
        if kind == OP_MESSAGE:
            entry = channels.get(a)
            if entry is not None:
                yield entry[0], entry[1], b, c
        elif kind == OP_SCHEMA:
            schemas[a] = b
        else:
            topic, sid, _ = c
            channels[a] = None if wanted is not None and topic not in wanted else (
                topic, schemas.get(sid, ''))


def file_metadata(file: str, name: str) -> list[dict]:
    """Return the MCAP Metadata records ``name`` of a finished file (indexed), [] if none."""
    try:
        with open(file, 'rb') as f:
            return [dict(m.metadata) for m in SeekingReader(f).iter_metadata()
                    if m.name == name]
    except _READ_ERRORS as err:
        raise BagReadError(f'{file}: corrupt MCAP metadata ({type(err).__name__}: '
                           f'{one_line(err)}); try: gyro-platform bag repair {file}') from None


def read_summary(file: str) -> dict | None:
    try:
        with open(file, 'rb') as f:
            summary = SeekingReader(f).get_summary()
    except _READ_ERRORS as err:
        raise BagReadError(f'{file}: corrupt MCAP summary ({type(err).__name__}: '
                           f'{one_line(err)}); try: gyro-platform bag repair {file}') from None
    if summary is None:
        return None
    return {'statistics': summary.statistics, 'channels': summary.channels,
            'schemas': summary.schemas}


__all__ = ['BagInfo', 'BagReadError', 'BagReader', 'TopicInfo', 'check_complete',
           'file_metadata', 'regular_file', 'resolve_files']
