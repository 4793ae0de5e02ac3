"""
rosbag2-compatible MCAP recording: ``<bag>/metadata.yaml`` beside ``<bag>/<bag>_0.mcap``.

The layout is the one rosbag2_storage_mcap (Jazzy) writes, see ROS_ON_WHEELS.md §2.1: profile
``ros2``, ``ros2msg`` schemas with the complete definition text, ``cdr`` messages, channel
metadata ``offered_qos_profiles`` (v9 YAML) and ``topic_type_hash``, one ``rosbag2`` metadata
record, and ``metadata.yaml`` version 9 written at close.

Nothing recorded is lost silently:

* small chunks (64 KiB) and a flush at least every ``flush_period_s`` of wall time, so a
  SIGKILLed recorder loses about one flush period at most (``gyro-platform bag repair``
  rebuilds the file);
* an I/O error (disk full, EIO, unwritable path) never raises from :meth:`BagWriter.write` or
  :meth:`BagWriter.close`: the writer enters a failed state, keeps ``error`` and counts every
  message it could not store in ``dropped``;
* an existing bag is never overwritten (:class:`BagExistsError`).
"""
from __future__ import annotations

import os
import time
from typing import Any, BinaryIO

from gyro_platform.bag.qos import qos_profile_dict, qos_yaml
from gyro_platform.bag.schemas import full_definition, SchemaError, type_hash  # noqa: F401
from mcap.writer import CompressionType, Writer as McapWriter
import yaml

__all__ = ['BagExistsError', 'BagWriteError', 'BagWriter', 'qos_profile_dict', 'bag_metadata',
           'write_metadata_yaml', 'SchemaError']

ROSBAG2_VERSION = 9
CHUNK_SIZE = 64 * 1024


class BagExistsError(FileExistsError):
    """The bag folder already exists; bags are never overwritten."""


class BagWriteError(OSError):
    """The bag folder or file could not be created (the message says where and why)."""


def bag_metadata(bag_name: str, files: list[dict], topics: list[dict],
                 ros_distro: str = 'jazzy') -> dict:
    """
    Return the ``rosbag2_bagfile_information`` mapping (BagMetadata version 9).

    Parameters
    ----------
    bag_name
        Not used in the mapping; kept for callers' symmetry.
    files
        ``{'path', 'start_ns', 'end_ns', 'message_count'}`` per storage file.
    topics
        ``{'name', 'type', 'qos': [v9 profile dicts], 'type_hash', 'message_count'}``.
    ros_distro
        The mapping's ``ros_distro`` entry.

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
        'custom_data': None,
        'ros_distro': ros_distro,
    }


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


def create_bag_file(bag_dir: str, path: str, buffering: int = -1):
    """
    Create the bag folder and its .mcap file, refusing to overwrite anything.

    Raises
    ------
    BagExistsError
        If the folder (or the file) exists already: bags are never overwritten.
    BagWriteError
        If the folder or the file cannot be created.

    """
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


class BagWriter:
    """
    Write a rosbag2 (MCAP storage) bag.

    Parameters
    ----------
    bag_dir
        Folder to create; its last component names the bag (``<bag>_0.mcap``).
    flush_period_s
        Wall-time period (s) of the forced flush checked on every :meth:`write`; call
        :meth:`flush` from a timer too when messages may stop coming.
    chunk_size
        Uncompressed chunk size (bytes) at which a chunk is written out.
    stream
        Write the MCAP to this binary stream instead of ``<bag>/<bag>_0.mcap`` (tests, pipes).

    Raises
    ------
    BagExistsError
        If ``bag_dir`` exists.
    BagWriteError
        If the folder or the file cannot be created.

    """

    def __init__(self, bag_dir: str, *, flush_period_s: float = 1.0,
                 chunk_size: int = CHUNK_SIZE, stream: BinaryIO | None = None):
        self.bag_dir = os.path.abspath(os.fspath(bag_dir))
        self.name = os.path.basename(self.bag_dir.rstrip(os.sep))
        self.file_name = f'{self.name}_0.mcap'
        self.path = os.path.join(self.bag_dir, self.file_name)
        self.flush_period_s = float(flush_period_s)
        self.failed = False
        self.error: str | None = None
        self.dropped = 0
        self.written = 0
        self._pending = 0           # messages accepted since the last successful flush
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._closed = False
        self._stream = stream if stream is not None else create_bag_file(self.bag_dir, self.path)
        self._owns_stream = stream is None
        self._mcap = McapWriter(self._stream, chunk_size=chunk_size,
                                compression=CompressionType.ZSTD)
        self._last_flush = time.monotonic()
        self._guard(self._mcap.start, 'ros2', 'gyro_platform')

    # -- state ---------------------------------------------------------------------------
    def _fail(self, err: BaseException) -> None:
        if not self.failed:
            self.failed = True
            reason = getattr(err, 'strerror', None) or str(err) or type(err).__name__
            self.error = f'recording to {self.path} stopped: {reason}'
            # the messages of the chunk being built never reached the file
            self.written -= self._pending
            self.dropped += self._pending
            self._pending = 0

    def _guard(self, func, *args) -> bool:
        if self.failed:
            return False
        try:
            func(*args)
            return True
        except (OSError, ValueError) as err:   # ValueError: write to a closed stream
            self._fail(err)
            return False

    # -- API -----------------------------------------------------------------------------
    def add_topic(self, topic: str, msg_type: str, qos: Any = None) -> None:
        """
        Register ``topic`` with its type (``pkg/msg/Name``) and offered QoS.

        ``qos`` is an rclpy ``QoSProfile``, a v9 dict, a list of either (one per publisher,
        as a recorder sees them), or None (reliable, volatile, depth 10).  Adding a topic
        twice with the same type is a no-op.

        Raises
        ------
        ValueError
            If the topic exists with another type.
        SchemaError
            If the type's ``.msg`` definition is not installed.

        """
        if topic in self._topics:
            if self._topics[topic].type != msg_type:
                raise ValueError(f"topic '{topic}' already recorded as {self._topics[topic].type}"
                                 f', not {msg_type}')
            return
        profiles = qos if isinstance(qos, (list, tuple)) else [{} if qos is None else qos]
        profiles = [qos_profile_dict(p) for p in profiles]
        definition = full_definition(msg_type)
        thash = type_hash(msg_type)
        if msg_type not in self._schemas:
            self._schemas[msg_type] = 0
            if not self.failed:
                try:
                    self._schemas[msg_type] = self._mcap.register_schema(
                        msg_type, 'ros2msg', definition.encode())
                except (OSError, ValueError) as err:
                    self._fail(err)
        channel_id = -1
        metadata = {'offered_qos_profiles': qos_yaml(profiles), 'topic_type_hash': thash}
        if not self.failed:
            try:
                channel_id = self._mcap.register_channel(
                    topic, 'cdr', self._schemas[msg_type], metadata)
            except (OSError, ValueError) as err:
                self._fail(err)
        self._topics[topic] = _Topic(topic, msg_type, channel_id, profiles, thash)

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
            msg = _serialize(msg)
        log_time_ns = int(log_time_ns)
        try:
            self._mcap.add_message(entry.channel_id, log_time_ns, msg,
                                   log_time_ns if publish_time_ns is None
                                   else int(publish_time_ns))
        except (OSError, ValueError) as err:
            self._pending += 1
            self._fail(err)
            return False
        entry.count += 1
        self.written += 1
        self._pending += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if log_time_ns > self._end_ns:
            self._end_ns = log_time_ns
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()
        return not self.failed

    def flush(self) -> None:
        """Write out the chunk in progress and flush the file (no fsync); never raises."""
        if self._closed or self.failed:
            return
        self._last_flush = time.monotonic()
        if self._guard(self._mcap.flush):
            self._pending = 0

    @property
    def topics(self) -> dict[str, int]:
        """Messages stored so far per topic."""
        return {name: t.count for name, t in self._topics.items()}

    def metadata(self) -> dict:
        """Return the BagMetadata mapping for what has been stored so far."""
        start = self._start_ns or 0
        files = [{'path': self.file_name, 'start_ns': start,
                  'end_ns': max(self._end_ns, start), 'message_count': self.written}]
        topics = [{'name': t.name, 'type': t.type, 'qos': t.qos, 'type_hash': t.type_hash,
                   'message_count': t.count} for t in self._topics.values()]
        return bag_metadata(self.name, files, topics)

    def close(self) -> None:
        """
        Finish the MCAP (summary, index) and write ``metadata.yaml``; idempotent, never raises.

        After a failure the MCAP cannot be finished; what reached the disk can be rebuilt with
        ``gyro-platform bag repair``.
        """
        if self._closed:
            return
        self._closed = True
        if not self.failed:
            info = self.metadata()
            self._guard(self._mcap.add_metadata, 'rosbag2',
                        {'serialized_metadata': yaml.safe_dump(info, sort_keys=False)})
            if self._guard(self._mcap.finish):
                self._pending = 0
            self._guard(self._stream.flush)
        if self._owns_stream:
            try:
                self._stream.close()
            except (OSError, ValueError) as err:
                self._fail(err)
        if self.failed:
            if self.error and 'bag repair' not in self.error:
                self.error += f'; recover what reached the disk with: gyro-platform bag ' \
                              f'repair {self.bag_dir}'
            return
        try:
            write_metadata_yaml(self.bag_dir, self.metadata())
        except OSError as err:
            self._fail(err)

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # a forgotten close() still leaves a readable bag
        try:
            if not getattr(self, '_closed', True):
                self.close()
        except Exception:  # noqa: BLE001 - never raise from a finaliser
            pass


def _serialize(msg: Any) -> bytes:
    from rclpy.serialization import serialize_message   # only rclpy users need rclpy here
    return serialize_message(msg)
