"""
``gyro_platform_node``: base motion in, platform orientation and error out.

A thin rclpy front end over the core's :class:`~gyro_platform.core.pipeline.SimulationPipeline`
(the :class:`InputGate` feeding the streaming :class:`Simulator`, exactly what the offline
replay runs).  No physics here: messages -> pipeline -> messages.

Subscriptions (relative names, sensor-data QoS: best effort, volatile, depth ``input_depth``)
    ``base/velocity`` TwistStamped, ``base/acceleration`` AccelStamped (optional),
    ``base/fix`` NavSatFix (optional; fixes with status NO_FIX are ignored, UNKNOWN used).
Publications (reliable, depth 10), one of each per accepted velocity sample, carrying that
sample's own stamp
    ``platform/orientation`` and ``platform/error`` QuaternionStamped, ``platform/tilt``
    Vector3Stamped; and ``/diagnostics`` DiagnosticArray every ``diagnostics_period`` s of
    steady (wall) time, so it keeps ticking under ``use_sim_time`` when /clock stops.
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
from gyro_platform.core.pipeline import SimulationPipeline
from gyro_platform.core.simulator import Simulator
from gyro_platform.ros.diagnostics import DiagnosticsSnapshot, to_message
from gyro_platform.ros.messages import fix_is_usable, stamp_to_seconds, state_to_messages
from gyro_platform.ros.params import (check_frame_id, core_params, declare_node_parameters,
                                      gate_limits, unknown_overrides)
from gyro_platform.ros.process import run_process, spin
from gyro_platform.ros.recording import NodeRecording
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from sensor_msgs.msg import NavSatFix

NODE_NAME = 'gyro_platform_node'
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
FLUSH_PERIOD_S = 1.0
LOG_THROTTLE_S = 2.0
# Stamps of velocity samples that may still be released (the gate holds at most one).
_STAMP_KEEP = 8


def input_qos(depth: int) -> QoSProfile:
    """Sensor-data QoS (best effort, volatile, keep last) with the given history depth."""
    p = qos_profile_sensor_data
    return QoSProfile(history=p.history, depth=int(depth), reliability=p.reliability,
                      durability=p.durability)


def warm_up(params: dict) -> None:
    """
    Step a throw-away Simulator so that the compiled kernels are loaded before the first input.

    On a fresh install they are compiled here; otherwise the first sample would block the
    executor for up to a second and the best-effort input queue would overflow.
    """
    sim = Simulator(params)
    try:
        for k in range(3):  # moving east at 1 m/s: every trihedron is defined
            sim.step(k * params['max_step'], (1.0, 0.0, 0.0))
    except Exception:  # noqa: BLE001  warm-up only; the real samples report their own errors
        pass


class GyroPlatformNode(Node):
    """The simulator node; see the module docstring for topics, QoS and recording."""

    def __init__(self, events_executor: bool = False, **node_kwargs):
        super().__init__(NODE_NAME, **node_kwargs)
        self.values = declare_node_parameters(self)
        self.uses_events_executor = bool(events_executor or self.values['use_events_executor'])
        for name in unknown_overrides(self):
            self.get_logger().warning(f"unknown parameter '{name}' ignored (typo?)")
        self.pipeline = SimulationPipeline(core_params(self.values), gate_limits(self.values))
        warm_up(core_params(self.values))
        self.frame_id = self.values['frame_id']
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.pub_orientation = self.create_publisher(QuaternionStamped, 'platform/orientation',
                                                     OUTPUT_QOS)
        self.pub_error = self.create_publisher(QuaternionStamped, 'platform/error', OUTPUT_QOS)
        self.pub_tilt = self.create_publisher(Vector3Stamped, 'platform/tilt', OUTPUT_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', OUTPUT_QOS)
        in_qos = input_qos(self.values['input_depth'])
        self.sub_velocity = self.create_subscription(TwistStamped, 'base/velocity',
                                                     self._on_velocity, in_qos)
        self.sub_acceleration = self.create_subscription(AccelStamped, 'base/acceleration',
                                                         self._on_acceleration, in_qos)
        self.sub_fix = self.create_subscription(NavSatFix, 'base/fix', self._on_fix, in_qos)

        self._stamps: dict[float, object] = {}
        self.received = 0
        self.published = 0
        self.step_errors = 0
        self.last_step_error: str | None = None
        self._rejected_seen = 0
        self._resets_seen = 0
        self._gaps_seen = 0
        self._diag_prev = {'received': 0, 'counters': dict(self.pipeline.counters),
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
            (self.sub_velocity.topic_name, 'geometry_msgs/msg/TwistStamped', in_qos),
            (self.sub_acceleration.topic_name, 'geometry_msgs/msg/AccelStamped', in_qos),
            (self.sub_fix.topic_name, 'sensor_msgs/msg/NavSatFix', in_qos),
            (self.pub_orientation.topic_name, 'geometry_msgs/msg/QuaternionStamped', OUTPUT_QOS),
            (self.pub_error.topic_name, 'geometry_msgs/msg/QuaternionStamped', OUTPUT_QOS),
            (self.pub_tilt.topic_name, 'geometry_msgs/msg/Vector3Stamped', OUTPUT_QOS),
            (self.pub_diagnostics.topic_name, 'diagnostic_msgs/msg/DiagnosticArray', OUTPUT_QOS),
        ]
        recording = NodeRecording(self.values['bag_path'], topics)
        if recording.error:
            self.get_logger().error(recording.error + '; simulating and publishing without it')
        else:
            self.get_logger().info(f'recording into {recording.path}')
        return recording

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == 'frame_id':
                reason = check_frame_id(p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        for p in params:
            if p.name == 'frame_id':
                self.frame_id = p.value
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _record(self, topic: str, msg) -> None:
        if self.recording is not None:
            self.recording.write(topic, msg, self.get_clock().now().nanoseconds)

    def _on_velocity(self, msg: TwistStamped) -> None:
        self.received += 1
        self._record(self.sub_velocity.topic_name, msg)
        t = stamp_to_seconds(msg.header.stamp)
        self._stamps[t] = msg.header.stamp
        v = msg.twist.linear
        self._run(self.pipeline.velocity, t, (v.x, v.y, v.z))

    def _on_acceleration(self, msg: AccelStamped) -> None:
        self._record(self.sub_acceleration.topic_name, msg)
        a = msg.accel.linear
        self._run(self.pipeline.acceleration, stamp_to_seconds(msg.header.stamp), (a.x, a.y, a.z))

    def _on_fix(self, msg: NavSatFix) -> None:
        self._record(self.sub_fix.topic_name, msg)
        if not fix_is_usable(msg.status.status):
            return
        self._run(self.pipeline.fix, stamp_to_seconds(msg.header.stamp), msg.latitude,
                  msg.longitude)

    # ------------------------------------------------------------------ pipeline -> outputs
    def _run(self, feed, *args) -> None:
        try:
            states = feed(*args)
        except Exception as err:  # a core bug must not kill a node inside a larger stack
            self.step_errors += 1
            self.last_step_error = f'{type(err).__name__}: {err}'
            self.get_logger().error(f'simulator failed: {self.last_step_error}',
                                    throttle_duration_sec=LOG_THROTTLE_S)
            return
        self._log_input_problems()
        for state in states:
            stamp = self._stamps.pop(state.t, None)
            outputs = state_to_messages(state, self.frame_id, stamp)
            for pub, msg in zip((self.pub_orientation, self.pub_error, self.pub_tilt), outputs):
                pub.publish(msg)
                self._record(pub.topic_name, msg)
            self.published += 1
        if len(self._stamps) > _STAMP_KEEP:  # rejected samples' stamps: keep the newest few
            for key in list(self._stamps)[:-_STAMP_KEEP // 2]:
                del self._stamps[key]

    def _log_input_problems(self) -> None:
        c = self.pipeline.counters
        gate = self.pipeline.gate
        rejected = sum(v for k, v in c.items() if k.startswith('rejected_'))
        if rejected != self._rejected_seen:
            self._rejected_seen = rejected
            self.get_logger().warning(f'rejected: {gate.last_rejection} ({rejected} so far)',
                                      throttle_duration_sec=LOG_THROTTLE_S)
        if c['resets'] != self._resets_seen:
            self._resets_seen = c['resets']
            self.get_logger().warning(gate.last_rejection or 'simulation reset')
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
        state = self.pipeline.last_state
        rec = self.recording
        snap = DiagnosticsSnapshot(
            node_name=self.get_name(), system=self.values['system'],
            period_s=max(now - prev['time'], 1e-9),
            received_in_period=self.received - prev['received'], received_total=self.received,
            counters=dict(self.pipeline.counters), previous=prev['counters'],
            published=self.published, step_errors=self.step_errors,
            step_errors_previous=prev['step_errors'], last_step_error=self.last_step_error,
            integration_step_s=None if state is None else float(state.step),
            substeps=None if state is None else int(state.substeps),
            norm_error=None if state is None else float(state.norm_error),
            last_sample_time_s=None if state is None else float(state.t),
            last_rejection=self.pipeline.gate.last_rejection,
            recording_path=None if rec is None else rec.path,
            recording_error=None if rec is None else rec.error,
            recorded=0 if rec is None else rec.written,
            record_dropped=0 if rec is None else rec.dropped,
            extra={'velocity_publishers': self.sub_velocity.get_publisher_count(),
                   'acceleration_publishers': self.sub_acceleration.get_publisher_count(),
                   'fix_publishers': self.sub_fix.get_publisher_count()})
        self._diag_prev = {'received': self.received, 'counters': snap.counters,
                           'step_errors': self.step_errors, 'time': now}
        return snap

    def _publish_diagnostics(self) -> None:
        rec = self.recording
        was_failed = rec is not None and rec.writer is not None and rec.failed
        msg = to_message(self.snapshot(), self.get_clock().now().to_msg())
        self.pub_diagnostics.publish(msg)
        self._record(self.pub_diagnostics.topic_name, msg)
        if rec is not None and rec.failed and not was_failed:
            self.get_logger().error(f'{rec.error}; still simulating and publishing')

    def close(self) -> None:
        """Finalise the recording (idempotent); called on every way out."""
        if self.recording is not None:
            self.recording.close()


def parse_args(args: list[str]) -> argparse.Namespace:
    """Non-ROS command-line options (ROS ones go after ``--ros-args``)."""
    parser = argparse.ArgumentParser(
        prog=NODE_NAME, description='Gyro platform simulator node. Parameters: --ros-args '
        '--params-file config/<system>.yaml -p name:=value (see the README).')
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
    """Console script ``gyro_platform_node``."""
    return run_process(NODE_NAME, _body, argv)


if __name__ == '__main__':
    raise SystemExit(main())
