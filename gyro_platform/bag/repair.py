"""
Rebuild a readable bag from a truncated or partly corrupt recording.

A recorder killed with SIGKILL leaves ``<bag>_0.mcap`` without its summary and footer and no
``metadata.yaml`` (rosbag2 writes it at close).  :func:`repair_bag` reads every complete record
up to the damage (chunks that fail to decompress are skipped, not fatal), writes a new finished
MCAP under the original name, keeps the original beside it as ``<name>.mcap.truncated``, and
writes ``metadata.yaml`` from what was recovered.  Nothing is ever deleted or overwritten: an
existing ``metadata.yaml`` is kept as ``metadata.yaml.orig``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import os
import re
import struct

from gyro_platform.bag.reader import BagReadError, check_complete
from gyro_platform.bag.writer import bag_metadata, CHUNK_SIZE, write_metadata_yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk, StreamReader
from mcap.writer import CompressionType, Writer as McapWriter
import yaml

_ERRORS = (McapError, OSError, EOFError, ValueError, struct.error, KeyError, IndexError,
           UnicodeDecodeError, MemoryError)


@dataclass
class FileRepair:
    """What happened to one ``.mcap`` file."""

    path: str
    repaired: bool                 # False: the file was already complete
    kept_as: str | None = None     # where the original went
    messages: int = 0
    skipped_chunks: int = 0
    stopped_at: str | None = None  # why reading ended before a footer
    start_ns: int = 0
    end_ns: int = 0
    topics: dict = field(default_factory=dict)   # name -> [type, count, qos list, hash]


def _free_name(path: str) -> str:
    if not os.path.lexists(path):
        return path
    n = 1
    while os.path.lexists(f'{path}.{n}'):
        n += 1
    return f'{path}.{n}'


def _parse_qos(text: str) -> list:
    try:
        value = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []


def _salvage(src: str, dst: str, result: FileRepair) -> None:
    """Copy every intact record of ``src`` into a new finished MCAP ``dst``."""
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(src, 'rb', buffering=1 << 20) as fin, open(dst, 'xb') as fout:
        writer = McapWriter(fout, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start('ros2', 'gyro_platform bag repair')

        def add(record) -> None:
            if isinstance(record, Schema):
                if record.id not in schema_ids:
                    schemas[record.id] = record
                    schema_ids[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                if record.id not in channel_ids:
                    channels[record.id] = record
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding,
                        schema_ids.get(record.schema_id, 0), dict(record.metadata))
            elif isinstance(record, Message):
                cid = channel_ids.get(record.channel_id)
                if cid is None:
                    return
                writer.add_message(cid, record.log_time, record.data, record.publish_time,
                                   record.sequence)
                channel = channels[record.channel_id]
                entry = result.topics.get(channel.topic)
                if entry is None:
                    schema = schemas.get(channel.schema_id)
                    entry = result.topics[channel.topic] = [
                        schema.name if schema else '', 0,
                        _parse_qos(channel.metadata.get('offered_qos_profiles', '')),
                        channel.metadata.get('topic_type_hash', '')]
                entry[1] += 1
                if result.messages == 0 or record.log_time < result.start_ns:
                    result.start_ns = record.log_time
                result.end_ns = max(result.end_ns, record.log_time)
                result.messages += 1

        reader = StreamReader(fin, emit_chunks=True, record_size_limit=1 << 30)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except Exception:  # noqa: BLE001 - zstd/lz4/crc errors alike
                        result.skipped_chunks += 1   # framing intact, payload damaged
                        continue
                    for item in inner:
                        add(item)
                elif isinstance(record, Metadata):
                    if record.name != 'rosbag2':  # regenerated below from what survived
                        writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, (DataEnd, Footer)):
                    break
                else:
                    add(record)
        except _ERRORS as err:
            result.stopped_at = f'{type(err).__name__} after byte {fin.tell()}'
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


def repair_file(path: str) -> FileRepair:
    """
    Check one ``.mcap`` by reading all of it; rebuild it if it is truncated or damaged.

    The rebuilt file takes the original name; the original is kept as ``<path>.truncated``
    (no footer) or ``<path>.corrupt`` (footer present but damaged records).
    """
    result = FileRepair(path=path, repaired=False)
    try:
        check_complete(path)
        suffix = '.corrupt'
    except BagReadError:
        suffix = '.truncated'
    tmp = _free_name(path + '.repairing')
    try:
        _salvage(path, tmp, result)
    except BaseException:
        if os.path.exists(tmp):   # our own half-written output, not user data
            os.remove(tmp)
        raise
    if suffix == '.corrupt' and not result.skipped_chunks and result.stopped_at is None:
        os.remove(tmp)            # the file was fine: leave it untouched
        return result
    kept = _free_name(path + suffix)
    os.rename(path, kept)
    os.rename(tmp, path)
    result.kept_as, result.repaired = kept, True
    return result


def repair_bag(path: str) -> list[FileRepair]:
    """
    Repair a bag folder (every ``*.mcap``) or one ``.mcap`` file; rewrite ``metadata.yaml``.

    Raises
    ------
    BagReadError
        If ``path`` does not exist or holds no ``.mcap`` file (one line).

    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BagReadError(f'no such bag: {path}')
    if os.path.isfile(path):
        bag_dir, files = None, [path]
    else:
        bag_dir = path
        files = sorted(os.path.join(path, f) for f in os.listdir(path) if f.endswith('.mcap'))
        if not files:
            raise BagReadError(f'{path}: no .mcap file to repair')
        files.sort(key=_split_index)
    results = [repair_file(f) for f in files]
    if bag_dir is not None:
        meta = os.path.join(bag_dir, 'metadata.yaml')
        if os.path.exists(meta):
            os.rename(meta, _free_name(meta + '.orig'))
        merged: dict[str, list] = {}
        for r in results:
            for name, (msg_type, count, qos, thash) in r.topics.items():
                entry = merged.setdefault(name, [msg_type, 0, qos, thash])
                entry[1] += count
        info = bag_metadata(
            [{'path': os.path.basename(r.path), 'start_ns': r.start_ns, 'end_ns': r.end_ns,
              'message_count': r.messages} for r in results],
            [{'name': n, 'type': v[0], 'qos': v[2], 'type_hash': v[3], 'message_count': v[1]}
             for n, v in merged.items()])
        write_metadata_yaml(bag_dir, info)
    return results


def _split_index(file: str) -> tuple:
    match = re.search(r'_(\d+)\.mcap$', file)
    return (int(match.group(1)) if match else -1, file)
