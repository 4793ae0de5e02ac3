"""
The node's recording: inputs and outputs into one rosbag2 (MCAP) bag, never fatal.

A thin wrapper over :class:`gyro_platform.bag.writer.BagWriter` for the live node:

* the bag folder is ``bag_path``, or ``bags/gyro_platform_<YYYYmmdd-HHMMSS>`` under the working
  directory when ``bag_path`` is '' (``_1``, ``_2``... appended if that name is taken);
* a failure (cannot create the folder, it already exists, disk full, EIO) is kept in
  :attr:`error`: the node refuses to start when the bag cannot be created, and shows a later
  failure as ERROR in /diagnostics, simulating and publishing on;
* :meth:`close` is idempotent and safe after a failure (it writes metadata.yaml).
"""
from __future__ import annotations

import os
import threading
import time

from gyro_platform.bag.writer import BagWriter, DEFAULTS_KEY
import yaml

# custom_data key: the defaults the node took that change the physics (name -> the line said)
ASSUMED_KEY = 'gyro_platform.assumed'


def default_bag_path(cwd: str | None = None, prefix: str = 'gyro_platform') -> str:
    """``<cwd>/bags/<prefix>_<YYYYmmdd-HHMMSS>`` (suffixed ``_1``, ``_2``... if taken)."""
    base = os.path.join(cwd or os.getcwd(), 'bags',
                        f"{prefix}_{time.strftime('%Y%m%d-%H%M%S')}")
    path, n = base, 0
    while os.path.lexists(path):
        n += 1
        path = f'{base}_{n}'
    return path


class NodeRecording:
    """
    Record messages of known topics; failures are kept, not raised.

    Parameters
    ----------
    bag_path : str
        Bag folder to create ('' = :func:`default_bag_path`).
    topics : list of (topic, type, qos) or (topic, type, qos, definition)
        Resolved topic name, e.g. ``/base/velocity``; type such as
        ``geometry_msgs/msg/TwistStamped``; the rclpy QoSProfile offered/used on it; the
        ros2msg definition of a type not installed here (``/tf``).

    """

    def __init__(self, bag_path: str, topics):
        self.path = os.path.abspath(bag_path or default_bag_path())
        self.writer = None
        self.open_error: str | None = None
        self._lock = threading.Lock()  # write/flush/close may come from a ticker thread
        try:
            self.writer = BagWriter(self.path, flush_period_s=1.0)
            for topic, msg_type, qos, *definition in topics:
                self.writer.add_topic(topic, msg_type, qos, *definition)
        except (OSError, ImportError, ValueError) as err:
            self.open_error = f'cannot record into {self.path}: {err}'

    @property
    def failed(self) -> bool:
        """Return True when nothing more can be recorded (open failed or the writer failed)."""
        return self.open_error is not None or (self.writer is not None and self.writer.failed)

    @property
    def error(self) -> str | None:
        """One line saying why recording failed, or None."""
        if self.open_error is not None:
            return self.open_error
        if self.writer is not None and self.writer.failed:
            return f'recording into {self.path} failed: {self.writer.error}'
        return None

    @property
    def written(self) -> int:
        """Messages stored so far."""
        return self.writer.written if self.writer is not None else 0

    @property
    def on_disk(self) -> int:
        """Messages whose chunk has reached the disk (what survives a SIGKILL)."""
        return self.writer.on_disk if self.writer is not None else 0

    @property
    def dropped(self) -> int:
        """Messages that could not be stored (after a failure)."""
        return self.writer.dropped if self.writer is not None else 0

    def note_assumptions(self, assumed: dict) -> None:
        """Keep the defaults the node took (name -> line) in metadata.yaml's custom_data."""
        if self.writer is not None:
            self.writer.custom_data[ASSUMED_KEY] = yaml.safe_dump(dict(assumed), sort_keys=True)
            # the same lines where a replay keeps its defaults, for report
            self.writer.custom_data[DEFAULTS_KEY] = '\n'.join(str(v) for v in assumed.values())

    def write(self, topic: str, msg, log_time_ns: int) -> None:
        """Record ``msg`` on ``topic`` at ``log_time_ns`` (node clock, ns)."""
        if self.writer is not None:
            with self._lock:
                self.writer.write(topic, msg, log_time_ns)

    def write_all(self, messages, log_time_ns: int) -> None:
        """Record each (topic, msg) of ``messages`` at ``log_time_ns`` (node clock, ns)."""
        if self.writer is not None:
            with self._lock:
                for topic, msg in messages:
                    self.writer.write(topic, msg, log_time_ns)

    def flush(self) -> None:
        """Push buffered data to the file (the node calls this every second)."""
        if self.writer is not None and not self.writer.failed:
            with self._lock:
                self.writer.flush()

    def close(self) -> None:
        """Finalise the bag (idempotent)."""
        if self.writer is not None:
            with self._lock:
                self.writer.close()
