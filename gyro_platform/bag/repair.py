"""
Rebuild a readable bag from a truncated or partly corrupt recording.

A recorder killed with SIGKILL leaves ``<bag>_0.mcap`` without its summary and footer and no
``metadata.yaml`` (rosbag2 writes it at close).  :func:`repair_bag` checks each file as every
reader does (the strict :class:`~gyro_platform.bag.data_section.DataSection` read of the data
section, then the summary: readable, and counting what the data section holds) and rebuilds
the files that fail: a salvaging read of the same data section (damaged chunks skipped, the
intact records of a chunk kept, the read ended at a truncation), a new finished MCAP under
the original name, the original kept beside it as ``<name>.mcap.truncated`` (no footer) or
``<name>.mcap.corrupt``, and ``metadata.yaml`` written from what was recovered.  So whatever
made a command say "try: gyro-platform bag repair" is repaired.  Nothing is ever deleted or
overwritten: an existing ``metadata.yaml`` is kept as ``metadata.yaml.orig``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import os
import re

from gyro_platform.bag.data_section import (DataSection, message_fields, OP_CHANNEL, OP_MESSAGE,
                                            OP_METADATA, OP_SCHEMA, parse_channel, parse_metadata,
                                            parse_schema)
from gyro_platform.bag.read_errors import BagReadError
from gyro_platform.bag.reader import check_complete, read_summary, regular_file, resolve_files
from gyro_platform.bag.writer import (bag_metadata, CHUNK_SIZE, free_name, REPAIRED_KEY,
                                      write_metadata_yaml)
from mcap.writer import CompressionType, Writer as McapWriter
import yaml


@dataclass
class FileRepair:
    """What happened to one ``.mcap`` file."""

    path: str
    repaired: bool                 # False: the file was already complete
    kept_as: str | None = None     # where the original went
    messages: int = 0
    skipped_chunks: int = 0
    stopped_at: str | None = None  # why reading ended before a footer
    problem: str | None = None     # what a reader would have said (None: the file was fine)
    damage: list = field(default_factory=list)     # what the salvaging read skipped
    unknown_channel: int = 0       # messages of channels never declared (not kept)
    unexpected: int = 0            # records skipped for their opcode
    start_ns: int = 0
    end_ns: int = 0
    topics: dict = field(default_factory=dict)   # name -> [type, count, qos list, hash]
    held: dict = field(default_factory=dict)     # name -> messages the damaged summary counts


def _parse_qos(text: str) -> list:
    try:
        value = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []


class _Tally:
    """A writer that writes nothing: :func:`_copy` only counting (a sound file's topics)."""

    def __init__(self):
        self.ids = 0

    def register_schema(self, *args) -> int:
        self.ids += 1
        return self.ids

    register_channel = register_schema

    def add_message(self, *args) -> None:
        pass

    add_metadata = add_message


def _salvage(src: str, dst: str, result: FileRepair) -> None:
    """Copy every intact record of ``src``'s data section into a new finished MCAP ``dst``."""
    with open(dst, 'xb') as fout:
        writer = McapWriter(fout, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start('ros2', 'gyro_platform bag repair')
        _copy(DataSection(src, salvage=True), writer, result)
        lost = _lost(result)
        if lost:   # in the file too: a single .mcap repaired has no metadata.yaml of its own
            writer.add_metadata(REPAIRED_KEY, {t: f'{k} {h}' for t, (k, h) in lost.items()})
        topics = [{'name': name, 'type': v[0], 'qos': v[2], 'type_hash': v[3],
                   'message_count': v[1]} for name, v in result.topics.items()]
        info = bag_metadata([{'path': os.path.basename(dst), 'start_ns': result.start_ns,
                              'end_ns': result.end_ns, 'message_count': result.messages}],
                            topics)
        writer.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(
            info, sort_keys=False)})
        writer.finish()
        fout.flush()
        os.fsync(fout.fileno())


def _copy(section: DataSection, writer, result: FileRepair) -> None:
    """Every intact record of ``section`` to ``writer`` (mcap's or a _Tally); fill result."""
    schema_ids: dict[int, int] = {}
    schema_names: dict[int, str] = {}
    channels: dict[int, tuple] = {}         # input id -> (output id, topic, type, metadata)
    bad_records = 0
    for records in section.buffers():
        data = records.data
        for r in range(records.count):
            op, off, length = records.op[r], int(records.off[r]), int(records.length[r])
            if op == OP_MESSAGE:
                cid, log_time, payload = message_fields(records, r)
                channel = channels.get(cid)
                if channel is None:
                    result.unknown_channel += 1
                    continue
                writer.add_message(channel[0], log_time, payload, log_time, 0)
                entry = result.topics.setdefault(channel[1], [
                    channel[2], 0, _parse_qos(channel[3].get('offered_qos_profiles', '')),
                    channel[3].get('topic_type_hash', '')])
                entry[1] += 1
                if result.messages == 0 or log_time < result.start_ns:
                    result.start_ns = log_time
                result.end_ns = max(result.end_ns, log_time)
                result.messages += 1
                continue
            try:
                if op == OP_METADATA:
                    name, metadata = parse_metadata(data, off, length)
                    if name == REPAIRED_KEY:  # repaired before: what it held then counts
                        for topic, text in metadata.items():
                            held = int((str(text).split() or ['0'])[-1])
                            result.held[topic] = max(result.held.get(topic, 0), held)
                    elif name != 'rosbag2':   # regenerated from what survived
                        writer.add_metadata(name, metadata)
                elif op == OP_SCHEMA:
                    sid, name, encoding, text = parse_schema(data, off, length)
                    if sid not in schema_ids:
                        schema_names[sid] = name
                        schema_ids[sid] = writer.register_schema(name, encoding, text)
                elif op == OP_CHANNEL:
                    cid, sid, topic, encoding, metadata = parse_channel(data, off, length)
                    if cid not in channels:   # a redeclaration: the first one holds
                        channels[cid] = (writer.register_channel(
                            topic, encoding, schema_ids.get(sid, 0), metadata), topic,
                            schema_names.get(sid, ''), metadata)
            except (ValueError, UnicodeDecodeError):
                bad_records += 1
    result.skipped_chunks = section.skipped_chunks
    result.damage = section.damage + ([f'{bad_records} Schema, Channel or Metadata record(s) '
                                       'that do not parse'] if bad_records else [])
    result.unexpected = sum(section.unexpected.values())
    if section.truncated:
        result.stopped_at = section.damage[-1]


def file_problem(path: str) -> str | None:
    """
    Why a reader would fail on ``path``, in one line, or None if it reads cleanly.

    The checks of the readers: a footer, a strict read of the data section, a readable
    summary whose Statistics count the messages the data section holds.
    """
    try:
        check_complete(path)
        held = 0
        for records in DataSection(path).buffers():
            held += int((records.op == OP_MESSAGE).sum())
        summary = read_summary(path)
    except BagReadError as err:
        return str(err)
    stats = summary['statistics'] if summary else None
    if stats is not None and stats.message_count != held:
        return (f'{path}: its summary counts {stats.message_count} messages, its data section '
                f'holds {held}')
    return None


def repair_file(path: str) -> FileRepair:
    """
    Check one ``.mcap`` as the readers do (:func:`file_problem`); rebuild it if that fails.

    The rebuilt file takes the original name; the original is kept as ``<path>.truncated``
    (no footer) or ``<path>.corrupt`` (footer present but damaged records or summary).
    """
    result = FileRepair(path=path, repaired=False)
    result.problem = file_problem(path)
    if result.problem is None:    # the file is fine: leave it untouched, count its topics
        _copy(DataSection(path), _Tally(), result)
        return result
    try:
        check_complete(path)
        suffix = '.corrupt'
    except BagReadError:
        suffix = '.truncated'
    result.held = _summary_counts(path)
    tmp = free_name(path + '.repairing')
    try:
        _salvage(path, tmp, result)
    except BaseException:
        if os.path.exists(tmp):   # our own half-written output, not user data
            os.remove(tmp)
        raise
    kept = free_name(path + suffix)
    os.rename(path, kept)
    os.rename(tmp, path)
    result.kept_as, result.repaired = kept, True
    return result


def _lost(result: FileRepair) -> dict:
    """Topic -> (kept, held) of the topics a rebuilt file lost messages of."""
    lost = {}
    for name, held in result.held.items():   # empty unless the file was rebuilt
        kept = result.topics.get(name, [None, 0])[1]
        if held > kept:
            lost[name] = (kept, held)
    return lost


def _summary_counts(path: str) -> dict:
    """Messages per topic a damaged file's summary counts (what it held); {} if unreadable."""
    try:
        summary = read_summary(path)
    except BagReadError:
        return {}
    if not summary or summary['statistics'] is None:
        return {}
    held: dict[str, int] = {}
    for cid, n in summary['statistics'].channel_message_counts.items():
        channel = summary['channels'].get(cid)
        if channel is not None:
            held[channel.topic] = held.get(channel.topic, 0) + n
    return held


def _old_custom_data(bag_dir: str) -> dict:
    """Return the custom_data of the metadata.yaml being replaced (marks, parameters), or {}."""
    try:
        with open(os.path.join(bag_dir, 'metadata.yaml'), encoding='utf-8') as f:
            data = yaml.safe_load(f)['rosbag2_bagfile_information'].get('custom_data')
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return {}
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}


def metadata_problem(bag_dir: str, files: list[str]) -> str | None:
    """Why ``bag_dir``'s metadata.yaml would fail a reader or miss a file, or None."""
    try:
        listed = resolve_files(bag_dir)
    except BagReadError as err:
        return str(err)
    if not os.path.isfile(os.path.join(bag_dir, 'metadata.yaml')):
        return f'{bag_dir}: no metadata.yaml'
    if sorted(map(os.path.abspath, listed)) != sorted(map(os.path.abspath, files)):
        return f'{bag_dir}: metadata.yaml does not list the .mcap files there'
    return None


def mcap_files(path: str) -> list[str]:
    """
    ``[path]`` for a file; a folder's ``.mcap`` files in split order.

    Raises
    ------
    BagReadError
        None there, or one that is not a regular file (a FIFO blocks a read, a device such
        as ``/dev/zero`` never ends: refused before any is opened).

    """
    if os.path.isdir(path):
        files = sorted(os.path.join(path, f) for f in os.listdir(path) if f.endswith('.mcap'))
        if not files:
            raise BagReadError(f'{path}: no .mcap file to repair')
    else:
        files = [path]
    for file in files:
        try:
            regular_file(file)
        except BagReadError as err:
            raise BagReadError(f'{err}; nothing to repair (nothing was changed)') from None
    return sorted(files, key=_split_index)


def repair_bag(path: str) -> list[FileRepair]:
    """
    Repair a bag folder (every ``*.mcap``) or one ``.mcap`` file.

    ``metadata.yaml`` is rewritten when a file was rebuilt or when it is missing, unreadable
    or does not list the folder's files (:func:`metadata_problem`).

    Raises
    ------
    BagReadError
        If ``path`` does not exist or holds no ``.mcap`` file (one line).

    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BagReadError(f'no such bag: {path}')
    bag_dir = path if os.path.isdir(path) else None
    files = mcap_files(path)
    results = [repair_file(f) for f in files]
    if bag_dir is not None and (any(r.repaired for r in results)
                                or metadata_problem(bag_dir, files) is not None):
        meta = os.path.join(bag_dir, 'metadata.yaml')
        custom = _old_custom_data(bag_dir)      # an incomplete mark stays a mark
        if os.path.exists(meta):
            os.rename(meta, free_name(meta + '.orig'))
        merged: dict[str, list] = {}
        lost: dict[str, list] = {}
        for r in results:
            for name, (msg_type, count, qos, thash) in r.topics.items():
                entry = merged.setdefault(name, [msg_type, 0, qos, thash])
                entry[1] += count
            for name, (kept, held) in (_lost(r) if r.repaired else {}).items():
                entry = lost.setdefault(name, [0, 0])
                entry[0] += kept
                entry[1] += held
        if lost:
            custom[REPAIRED_KEY] = yaml.safe_dump(lost, sort_keys=True)
        info = bag_metadata(
            [{'path': os.path.basename(r.path), 'start_ns': r.start_ns, 'end_ns': r.end_ns,
              'message_count': r.messages} for r in results],
            [{'name': n, 'type': v[0], 'qos': v[2], 'type_hash': v[3], 'message_count': v[1]}
             for n, v in merged.items()], custom)
        write_metadata_yaml(bag_dir, info)
    return results


def _split_index(file: str) -> tuple:
    match = re.search(r'_(\d+)\.mcap$', file)
    return (int(match.group(1)) if match else -1, file)
