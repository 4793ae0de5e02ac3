"""
``gyro_platform_node``: base motion in, platform orientation and error out.

A thin rclpy front end over the core's :class:`~gyro_platform.core.gate.Gate` (the input gate
feeding the streaming simulator, exactly what the offline replay runs).  No physics here:
message bytes -> gate -> message bytes.  Inputs are taken raw and decoded by the same CDR
kernels the replay uses; outputs are published as the CDR bytes the replay writes, so a
recording of the node and a replay of its inputs hold the same bytes.

Subscriptions (relative names, sensor-data QoS: best effort, volatile, depth ``input_depth``)
    ``base/velocity`` TwistStamped, ``base/acceleration`` AccelStamped (optional),
    ``base/fix`` NavSatFix (optional; fixes with status NO_FIX are ignored, UNKNOWN used).
Publications (reliable, depth 10), one of each per accepted velocity sample, carrying that
sample's own stamp
    ``platform/orientation`` and ``platform/error`` QuaternionStamped, ``platform/tilt``
    Vector3Stamped (built only while someone subscribes or the node records); and
    ``/diagnostics`` DiagnosticArray every ``diagnostics_period`` s of steady (wall) time, so
    it keeps ticking under ``use_sim_time`` when /clock stops.
Recording (``record: true``)
    every input message as received and every output, log time = the node clock (sim time
    under ``use_sim_time``); flushed every second; a recording failure is an ERROR in
    /diagnostics but never stops the simulation.
"""
from __future__ import annotations

import argparse
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, QuaternionStamped, TwistStamped, Vector3Stamped
from gyro_platform.bag.cdr import (decode, DECODED, FOREIGN, NAVSATFIX, PlatformEncoder,
                                   STAMPED_VECTOR)
from gyro_platform.config import core_params, gate_values, NODE_BY_NAME, NODE_NAME
from gyro_platform.core.gate import ACCELERATION, FIX, Gate, VELOCITY
from gyro_platform.core.kernel.layout import O_H, O_N, O_NORM, OUT_SIZE
from gyro_platform.core.parameters import ParameterError
from gyro_platform.ros.diagnostics import DiagnosticsSnapshot, to_message
from gyro_platform.ros.messages import stamp_to_nanoseconds
from gyro_platform.ros.params import declare_node_parameters, unknown_overrides
from gyro_platform.ros.process import run_process, spin
from gyro_platform.ros.recording import NodeRecording
from gyro_platform.topics import (ACCELERATION_TOPIC, ACCELERATION_TYPE, DIAGNOSTICS_TOPIC,
                                  DIAGNOSTICS_TYPE, FIX_TOPIC, FIX_TYPE, OUTPUT_QOS,
                                  PLATFORM_TOPICS, PLATFORM_TYPES, VELOCITY_TOPIC,
                                  VELOCITY_TYPE)
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import NavSatFix

OUTPUT_QOS_PROFILE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=OUTPUT_QOS['depth'],
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
FLUSH_PERIOD_S = 1.0
LOG_THROTTLE_S = 2.0
_MESSAGE_CLASSES = {VELOCITY: TwistStamped, ACCELERATION: AccelStamped, FIX: NavSatFix}
_PLATFORM_CLASSES = (QuaternionStamped, QuaternionStamped, Vector3Stamped)


def input_qos(depth: int) -> QoSProfile:
    """Sensor-data QoS (best effort, volatile, keep last) with the given history depth."""
    p = qos_profile_sensor_data
    return QoSProfile(history=p.history, depth=int(depth), reliability=p.reliability,
                      durability=p.durability)


def _foreign(kind: int, data: bytes):
    """(stamp ns, x, y, z) of a message in another CDR encapsulation, via rclpy; or None."""
    try:
        m = deserialize_message(data, _MESSAGE_CLASSES[kind])
    except Exception:  # noqa: BLE001 - rclpy raises bare RuntimeError-likes
        return None
    ns = stamp_to_nanoseconds(m.header.stamp)
    if kind == FIX:
        return ns, m.latitude, m.longitude, float(m.status.status)
    v = (m.twist if kind == VELOCITY else m.accel).linear
    return ns, v.x, v.y, v.z


class GyroPlatformNode(Node):
    """The simulator node; see the module docstring for topics, QoS and recording."""

    def __init__(self, events_executor: bool = False, **node_kwargs):
        super().__init__(NODE_NAME, automatically_declare_parameters_from_overrides=True,
                         **node_kwargs)
        for name in unknown_overrides(self):
            self.get_logger().warning(f"unknown parameter '{name}' ignored (typo?)")
        self.values = declare_node_parameters(self)
        self.uses_events_executor = bool(events_executor or self.values['use_events_executor'])
        self.gate = Gate(core_params(self.values), gate_values(self.values))
        _warm_up(core_params(self.values), gate_values(self.values))
        self.frame_id = self.values['frame_id']
        self.encoder = PlatformEncoder(self.frame_id)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        # Subscriber counts kept by the matched events: no middleware call per message.
        self._readers = [0] * len(PLATFORM_TOPICS)
        self.platform_publishers = [
            self.create_publisher(cls, topic, OUTPUT_QOS_PROFILE,
                                  event_callbacks=PublisherEventCallbacks(
                                      matched=self._on_matched(which)))
            for which, (cls, topic) in enumerate(zip(_PLATFORM_CLASSES, PLATFORM_TOPICS))]
        self._platform_names = [pub.topic_name for pub in self.platform_publishers]
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                     OUTPUT_QOS_PROFILE)
        in_qos = input_qos(self.values['input_depth'])
        self.sub_velocity = self.create_subscription(
            TwistStamped, VELOCITY_TOPIC, self._on_velocity, in_qos, raw=True)
        self.sub_acceleration = self.create_subscription(
            AccelStamped, ACCELERATION_TOPIC, self._on_acceleration, in_qos, raw=True)
        self.sub_fix = self.create_subscription(NavSatFix, FIX_TOPIC, self._on_fix, in_qos,
                                                raw=True)
        self._input_names = {VELOCITY: self.sub_velocity.topic_name,
                             ACCELERATION: self.sub_acceleration.topic_name,
                             FIX: self.sub_fix.topic_name}

        self.received = 0
        self.published = 0
        self.undecodable = 0
        self.step_errors = 0
        self.last_step_error: str | None = None
        self.last_row: np.ndarray | None = None
        self.last_stamp_ns: int | None = None
        self._events_seen = 0
        self._rejected_seen = 0
        self._resets_seen = 0
        self._gaps_seen = 0
        self._diag_prev = {'received': 0, 'counters': self.gate.counters,
                           'step_errors': 0, 'time': time.monotonic()}

        self.recording = self._open_recording(in_qos) if self.values['record'] else None
        # Timers on the steady clock tick under use_sim_time too.  Both executors fire them on
        # the executor's thread, so diagnostics and bag flushes never race the input callbacks.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.values['diagnostics_period'], self._publish_diagnostics,
                          clock=steady)
        if self.recording is not None:
            self.create_timer(FLUSH_PERIOD_S, self.recording.flush, clock=steady)
        self.get_logger().info(
            f"system {self.values['system']} in the {self.values['reference_trihedron']} "
            f'trihedron; listening on {self.sub_velocity.topic_name}')

    # ------------------------------------------------------------------ set-up helpers
    def _open_recording(self, in_qos: QoSProfile) -> NodeRecording:
        topics = [
            (self.sub_velocity.topic_name, VELOCITY_TYPE, in_qos),
            (self.sub_acceleration.topic_name, ACCELERATION_TYPE, in_qos),
            (self.sub_fix.topic_name, FIX_TYPE, in_qos),
            *((pub.topic_name, msg_type, OUTPUT_QOS_PROFILE)
              for pub, msg_type in zip(self.platform_publishers, PLATFORM_TYPES)),
            (self.pub_diagnostics.topic_name, DIAGNOSTICS_TYPE, OUTPUT_QOS_PROFILE),
        ]
        recording = NodeRecording(self.values['bag_path'], topics)
        if recording.error:
            self.get_logger().error(recording.error + '; simulating and publishing without it')
        else:
            self.get_logger().info(f'recording into {recording.path}')
        return recording

    def _on_matched(self, which: int):
        def matched(info) -> None:
            self._readers[which] = info.current_count
        return matched

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == 'frame_id':
                try:
                    NODE_BY_NAME['frame_id'].check(p.value)
                except ParameterError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        for p in params:
            if p.name == 'frame_id':
                self.frame_id = p.value
                self.encoder = PlatformEncoder(p.value)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _record(self, topic: str, data) -> None:
        self.recording.write(topic, data, self.get_clock().now().nanoseconds)

    def _on_velocity(self, data: bytes) -> None:
        self.received += 1
        self._take(VELOCITY, data, STAMPED_VECTOR)

    def _on_acceleration(self, data: bytes) -> None:
        self._take(ACCELERATION, data, STAMPED_VECTOR)

    def _on_fix(self, data: bytes) -> None:
        self._take(FIX, data, NAVSATFIX)

    def _take(self, kind: int, data: bytes, layout: int) -> None:
        if self.recording is not None:
            self._record(self._input_names[kind], data)
        status, ns, x, y, z = decode(np.frombuffer(data, dtype=np.uint8), layout)
        if status == FOREIGN:
            decoded = _foreign(kind, data)
            status = DECODED if decoded is not None else status
            if decoded is not None:
                ns, x, y, z = decoded
        if status != DECODED:
            self.undecodable += 1
            self.get_logger().warning(f'a message that does not decode ({len(data)} bytes) '
                                      f'ignored ({self.undecodable} so far)',
                                      throttle_duration_sec=LOG_THROTTLE_S)
            return
        try:
            released = self.gate.push(kind, ns, x, y, z)
        except Exception as err:  # a core bug must not kill a node inside a larger stack
            self.step_errors += 1
            self.last_step_error = f'{type(err).__name__}: {err}'
            self.get_logger().error(f'simulator failed: {self.last_step_error}',
                                    throttle_duration_sec=LOG_THROTTLE_S)
            return
        if self.gate.events != self._events_seen:
            self._events_seen = self.gate.events
            self._log_input_problems()
        for k in range(released.count):
            self._publish(int(released.ns[k]), released.rows[k])

    # ------------------------------------------------------------------ outputs
    def _publish(self, ns: int, row: np.ndarray) -> None:
        recording = self.recording is not None
        for which, pub in enumerate(self.platform_publishers):
            if recording or self._readers[which]:
                data = self.encoder.encode(which, ns, row)
                pub.publish(data)
                if recording:
                    self._record(self._platform_names[which], data)
        self.published += 1
        self.last_row, self.last_stamp_ns = row.copy(), ns

    def _log_input_problems(self) -> None:
        gate = self.gate
        rejected = gate.rejected
        if rejected != self._rejected_seen:
            self._rejected_seen = rejected
            self.get_logger().warning(f'rejected {gate.last_rejection} ({rejected} so far)',
                                      throttle_duration_sec=LOG_THROTTLE_S)
        c = gate.counters
        if c['resets'] != self._resets_seen:
            self._resets_seen = c['resets']
            self.get_logger().warning(gate.last_rejection or 'simulation restarted')
        if c['gaps'] != self._gaps_seen:
            self._gaps_seen = c['gaps']
            self.get_logger().warning(
                f"gap longer than max_gap {self.values['max_gap']:g} s in base/velocity; "
                f"bridged by interpolation ({c['gaps']} so far)",
                throttle_duration_sec=LOG_THROTTLE_S)

    # ------------------------------------------------------------------ diagnostics
    def snapshot(self) -> DiagnosticsSnapshot:
        """Take the current counters as a :class:`DiagnosticsSnapshot`; advance the period."""
        now = time.monotonic()
        prev = self._diag_prev
        row = self.last_row
        rec = self.recording
        counters = self.gate.counters
        snap = DiagnosticsSnapshot(
            node_name=self.get_fully_qualified_name(), system=self.values['system'],
            period_s=max(now - prev['time'], 1e-9),
            received_in_period=self.received - prev['received'], received_total=self.received,
            counters=counters, previous=prev['counters'], published=self.published,
            step_errors=self.step_errors, step_errors_previous=prev['step_errors'],
            last_step_error=self.last_step_error,
            integration_step_s=None if row is None else float(row[O_H]),
            substeps=None if row is None else int(row[O_N]),
            norm_error=None if row is None else float(row[O_NORM]),
            last_sample_time_s=None if row is None else self.last_stamp_ns / 1e9,
            last_rejection=self.gate.last_rejection,
            recording_path=None if rec is None else rec.path,
            recording_error=None if rec is None else rec.error,
            recorded=0 if rec is None else rec.written,
            record_dropped=0 if rec is None else rec.dropped,
            extra={'undecodable': self.undecodable,
                   'velocity_publishers': self.sub_velocity.get_publisher_count(),
                   'acceleration_publishers': self.sub_acceleration.get_publisher_count(),
                   'fix_publishers': self.sub_fix.get_publisher_count()})
        self._diag_prev = {'received': self.received, 'counters': counters,
                           'step_errors': self.step_errors, 'time': now}
        return snap

    def _publish_diagnostics(self) -> None:
        rec = self.recording
        was_failed = rec is not None and rec.writer is not None and rec.failed
        msg = to_message(self.snapshot(), self.get_clock().now().to_msg())
        self.pub_diagnostics.publish(msg)
        if rec is not None:
            self._record(self.pub_diagnostics.topic_name, msg)
        if rec is not None and rec.failed and not was_failed:
            self.get_logger().error(f'{rec.error}; still simulating and publishing')

    def close(self) -> None:
        """Finalise the recording (idempotent); called on every way out."""
        if self.recording is not None:
            self.recording.close()


def _warm_up(params: dict, limits: dict) -> None:
    """
    Run a throw-away gate over a few samples, so that the kernels are loaded before the input.

    On a fresh install they are compiled here; otherwise the first sample would block the
    executor for up to a second and the best-effort input queue would overflow.
    """
    gate = Gate(params, limits)
    for k in range(3):  # moving east at 1 m/s: every trihedron is defined
        gate.push(VELOCITY, k * 10_000_000, 1.0, 0.0, 0.0)
    decode(np.zeros(4, dtype=np.uint8), STAMPED_VECTOR)
    PlatformEncoder('enu').encode(0, 0, np.zeros(OUT_SIZE))


def parse_args(args: list[str]) -> argparse.Namespace:
    """Non-ROS command-line options (ROS ones go after ``--ros-args``); -h lists both."""
    from gyro_platform.config import NODE_PARAMETERS
    from gyro_platform.ros.usage import parser as usage_parser
    parser = usage_parser(
        NODE_NAME, 'Gyro platform simulator node: base motion in (base/velocity, '
        'base/acceleration, base/fix), platform orientation, error and tilt out, /diagnostics; '
        'optionally records everything into a bag. Settings are ROS parameters; a params file '
        'per system is in config/ (installed under share/gyro_platform/config).',
        NODE_PARAMETERS,
        'Example:\n  gyro_platform_node --ros-args --params-file config/ins_platform.yaml \\\n'
        '      -p initial_latitude:=45.0 -p record:=true')
    parser.add_argument('--events-executor', action='store_true',
                        help="spin with rclpy's EventsExecutor (experimental in rclpy; about half "
                        "to two thirds of the default executor's CPU; see the README)")
    return parser.parse_args(args)


def _body(args: list[str]) -> int:
    options = parse_args(args)
    node = GyroPlatformNode(events_executor=options.events_executor)
    try:
        spin(node, node.uses_events_executor)
    finally:
        node.close()
        node.destroy_node()
    return 0


def main(argv=None) -> int:
    """Console script ``gyro_platform_node``; ``--help`` prints it and exits before ROS starts."""
    import sys
    from gyro_platform.ros.usage import non_ros_args
    argv = sys.argv if argv is None else argv
    parse_args(non_ros_args(argv))
    return run_process(NODE_NAME, _body, argv)


if __name__ == '__main__':
    raise SystemExit(main())
