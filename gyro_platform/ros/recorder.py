"""
``recorder``: record the given topics into a rosbag2 MCAP bag.

Usage::

    recorder -t /base/velocity -t /platform/tilt -o bags/run1 [--ros-args -p use_sim_time:=true]

or with the ``topics`` (string array) and ``bag_path`` parameters.  Types and offered QoS are
discovered from the graph; a topic with no publisher yet is picked up as soon as one appears.
Messages are stored as received (CDR, no re-serialization) with the node clock as log time
(sim time when ``use_sim_time`` is on).  SIGINT and SIGTERM finalize the bag; after SIGKILL at
most about ``flush_period`` s is lost (``gyro-platform bag repair`` rebuilds the file).
"""
from __future__ import annotations

import math
import sys
import time

from gyro_platform.bag.schemas import message_class, SchemaError
from gyro_platform.bag.writer import BagExistsError, BagWriteError, BagWriter
from gyro_platform.ros.process import run_process, say, spin
from gyro_platform.ros.usage import HelpRow, non_ros_args, parser as usage_parser
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.validate_full_topic_name import validate_full_topic_name

FLUSH_PERIOD_RANGE = (0.01, 3600.0)     # s: rclpy timers take neither <= 0 nor huge periods


# What the recorder declares (Recorder.__init__), for --help and the README's table.
RECORDER_PARAMETERS = (
    HelpRow('topics', 'str[]', [], '-', 'a list of topic names',
            'Topics to record when no -t is given; relative names get a leading /.'),
    HelpRow('bag_path', 'str', '', '-', 'a string',
            "Bag folder to create (must not exist) when no -o is given; '' = "
            'bags/recording_<YYYYmmdd-HHMMSS> under the working directory.'),
    HelpRow('flush_period', 'float', 0.5, 's',
            f'a finite float in [{FLUSH_PERIOD_RANGE[0]:g}, {FLUSH_PERIOD_RANGE[1]:g}]',
            'Flush the bag this often (and look for topics that have no publisher yet): '
            'after a SIGKILL at most this much is lost.'),
)
DESCRIPTION = ('Record the given topics into a rosbag2 MCAP bag. Types and offered QoS are '
               'discovered from the graph; a topic with no publisher yet is picked up as soon '
               'as one appears. Messages are stored as received, with the node clock as log '
               'time (sim time under use_sim_time). Ctrl-C or SIGTERM finalises the bag; after '
               'a SIGKILL, gyro-platform bag repair rebuilds it.')
EXAMPLES = """\
Examples:
  recorder -t /base/velocity -t /platform/tilt -o bags/run1
  recorder --ros-args -p topics:="['/platform/tilt']" -p use_sim_time:=true"""


def subscription_qos(offered: list) -> QoSProfile:
    """Return a QoS that matches every offered profile: best effort if any publisher is, etc."""
    qos = QoSProfile(depth=1000)
    if any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered):
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if offered and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


class Recorder(Node):
    """Subscribes raw to each requested topic once its type is known and writes the bag."""

    def __init__(self, topics: list[str] | None = None, bag_path: str | None = None):
        super().__init__('recorder')
        self.declare_parameter('topics', [''])
        self.declare_parameter('bag_path', '')
        self.declare_parameter('flush_period', 0.5)
        if not topics:
            topics = [t for t in self.get_parameter('topics').value if t]
        bag_path = bag_path or self.get_parameter('bag_path').value or \
            time.strftime('bags/recording_%Y%m%d-%H%M%S')
        if not topics:
            raise ValueError('no topics to record: give -t TOPIC or the topics parameter')
        self.wanted = [checked_topic(t) for t in topics]
        period = checked_flush_period(self.get_parameter('flush_period').value)
        self.writer = BagWriter(bag_path, flush_period_s=period)
        self._subs = {}
        self._reported_failure = False
        self.get_logger().info(f"recording {', '.join(self.wanted)} into {self.writer.bag_dir}")
        self._discover()
        self.create_timer(period, self._tick)

    def _discover(self) -> None:
        types = dict(self.get_topic_names_and_types())
        for topic in self.wanted:
            if topic in self._subs or topic not in types:
                continue
            msg_type = types[topic][0]
            try:
                cls = message_class(msg_type)
            except SchemaError as err:
                self.get_logger().error(f'{topic}: {err}')
                self._subs[topic] = None
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            self.writer.add_topic(topic, msg_type, offered or None)
            self._subs[topic] = self.create_subscription(
                cls, topic, self._callback(topic), subscription_qos(offered), raw=True)
            self.get_logger().info(f'recording {topic} ({msg_type})')

    def _callback(self, topic: str):
        writer, clock = self.writer, self.get_clock()

        def store(data: bytes) -> None:
            writer.write(topic, data, clock.now().nanoseconds)
        return store

    def _tick(self) -> None:
        self.writer.flush()
        if len(self._subs) < len(self.wanted):
            self._discover()
        if self.writer.failed and not self._reported_failure:
            self._reported_failure = True
            self.get_logger().error(f'{self.writer.error} ({self.writer.dropped} dropped)')

    def never_seen(self) -> list[str]:
        """Return the requested topics that never appeared in the graph (misspelt?)."""
        return [t for t in self.wanted if t not in self._subs]

    def close(self) -> None:
        """Finalize the bag and log what was stored, and what never appeared."""
        self.writer.close()
        missing = self.never_seen()
        if missing:
            say(self, 'warning', f"never appeared, nothing recorded: {', '.join(missing)} (no "
                'publisher was seen on it: misspelt, or in another namespace?)')
        if self.writer.failed:
            say(self, 'error', f'{self.writer.error}; {self.writer.dropped} messages dropped')
        else:
            say(self, 'info', f'bag closed: {self.writer.written} messages in '
                f'{self.writer.bag_dir}')


def checked_topic(name: str) -> str:
    """Return the absolute topic name; ValueError (one line) for an empty or invalid one."""
    if not name or not name.strip('/'):
        raise ValueError(f'invalid topic name {name!r}: empty')
    full = name if name.startswith('/') else '/' + name
    try:
        validate_full_topic_name(full)
    except InvalidTopicNameException as err:
        why = str(err).splitlines()[0].rstrip(':').replace('Invalid topic name: ', '')
        raise ValueError(f'invalid topic name {name!r}: {why}') from None
    return full


def checked_flush_period(value) -> float:
    """Return flush_period as a float; ValueError (one line) when outside its range."""
    low, high = FLUSH_PERIOD_RANGE
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value) and low <= value <= high
    if not ok:
        raise ValueError(f"invalid parameter 'flush_period': got {value!r}, allowed: a finite "
                         f'float in [{low:g}, {high:g}] (s)')
    return float(value)


def build_parser():
    """Return the argument parser of ``recorder`` (its help lists every parameter)."""
    parser = usage_parser('recorder', DESCRIPTION, RECORDER_PARAMETERS, EXAMPLES)
    parser.add_argument('-t', '--topic', action='append', default=[], help='topic to record '
                        '(repeat for several); default: the topics parameter')
    parser.add_argument('-o', '--output', default=None,
                        help='bag folder to create (default: bag_path parameter, else '
                             'bags/recording_<time>)')
    return parser


def _body(own_args: list[str]) -> int:
    args = build_parser().parse_args(own_args)
    try:
        node = Recorder(args.topic, args.output)
    except (BagExistsError, BagWriteError, ValueError) as err:
        print(f'recorder: error: {err}', file=sys.stderr)
        return 2
    try:
        spin(node)
    finally:
        node.close()
        node.destroy_node()
    return 0


def main(argv=None) -> int:
    """Console script ``recorder``; ``--help`` prints it and exits before ROS starts."""
    argv = sys.argv if argv is None else argv
    build_parser().parse_args(non_ros_args(argv))
    return run_process('recorder', _body, argv)


if __name__ == '__main__':
    sys.exit(main())
