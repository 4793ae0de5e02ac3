"""
``gyro_platform_node``: base motion in, platform orientation and error out.

A thin rclpy shell over :class:`~gyro_platform.pipeline.PlatformPipeline` (decode, the core's
input gate feeding the streaming simulator, encode: exactly what the offline replay runs).
No physics and no message meaning here: it subscribes raw, hands each message's bytes to the
pipeline, and publishes and records the CDR bytes it returns, the bytes the replay writes, so
a recording of the node and a replay of its inputs hold the same bytes.  Its topics, types
and QoS are :data:`gyro_platform.wire.outputs.OUTPUTS`.

Subscriptions (relative names, volatile, keep last ``input_depth``, best effort or reliable as
``input_reliability`` says)
    ``base/velocity`` of the type ``velocity_input`` says: TwistStamped or
    TwistWithCovarianceStamped (ENU), or nav_msgs/Odometry (its twist rotated into ENU by
    the pose orientation and ``odometry_heading``; see :mod:`gyro_platform.wire.cdr`);
    ``base/acceleration`` AccelStamped (optional), ``base/fix`` NavSatFix (optional; fixes
    with status NO_FIX are ignored, UNKNOWN used).  A velocity or acceleration whose
    header.frame_id is neither empty nor ``frame_id`` (``odom_frame_id`` for an Odometry) is
    rejected (``rejected_frame``).
Publications (reliable, depth 10), one of each per accepted velocity sample, carrying that
sample's own stamp
    ``platform/orientation`` QuaternionStamped (platform relative to ``frame_id``, ENU),
    ``platform/error`` QuaternionStamped (the platform relative to its ideal: the rotation
    of the transform ``ideal_frame_id`` -> ``platform_frame_id``), ``platform/tilt``
    Vector3Stamped (error angles on the ideal axes, ``ideal_frame_id``),
    ``platform/tilt_enu`` Vector3Stamped (the tilt about east and north, ``frame_id``),
    ``platform/imu`` sensor_msgs/Imu (REP 145, in ``platform_frame_id``: what gyros and
    accelerometers on the platform read), each built only while someone subscribes or the
    node records, never with a non-finite number (a non-finite state is withheld, said once
    and kept ERROR in /diagnostics); and ``/diagnostics`` DiagnosticArray every
    ``diagnostics_period`` s of steady (wall) time, so it keeps ticking under
    ``use_sim_time`` when /clock stops.
Recording (``record: true``)
    every input message as received and every output, log time = the node clock (sim time
    under ``use_sim_time``), and with ``record_tf`` a ``/tf`` TFMessage per sample (which the
    node cannot publish: no tf2_msgs type support on these registries); flushed every
    second.  A bag path that cannot be created stops the node at start (one line, exit 2);
    a failure later (disk full) is an ERROR in /diagnostics that stays, the simulation goes
    on, and the node exits 1.
"""
from __future__ import annotations

import argparse
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from gyro_platform.bag.schemas import full_definition, message_class
from gyro_platform.core.error_sources import Applied, applied, mean_applied
from gyro_platform.core.gate import ACCELERATION, BAD_FRAME, FIX, VELOCITY
from gyro_platform.core.parameters import ParameterError
from gyro_platform.node_parameters import (core_params, gate_values, input_frame_names,
                                           NODE_BY_NAME, NODE_NAME, NODE_PARAMETERS)
from gyro_platform.pipeline import PlatformPipeline, step_figures, tilt_of
from gyro_platform.ros.console import (assumption_lines, start_lines, status_line, summary_lines,
                                       wrong_type_line)
from gyro_platform.ros.diagnostics import DiagnosticsSnapshot, to_message
from gyro_platform.ros.early_interrupt import still_starting
from gyro_platform.ros.params import declare_node_parameters, unknown_overrides
from gyro_platform.ros.process import EXIT_FAILURE, run_process, say, spin
from gyro_platform.ros.recording import NodeRecording
from gyro_platform.ros.usage import non_ros_args, parser as usage_parser
from gyro_platform.warm import warm_node
from gyro_platform.wire.cdr import frame_id_of, input_frames, PlatformEncoder
from gyro_platform.wire.outputs import OUTPUT_QOS, OUTPUTS, PUBLISHED, TF_TOPIC
from gyro_platform.wire.topics import (ACCELERATION_TOPIC, ACCELERATION_TYPE, DIAGNOSTICS_TOPIC,
                                       DIAGNOSTICS_TYPE, FIX_TOPIC, FIX_TYPE, VELOCITY_TOPIC)
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)

OUTPUT_QOS_PROFILE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=OUTPUT_QOS['depth'],
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
FLUSH_PERIOD_S = 1.0
LOG_THROTTLE_S = 2.0
_RELIABILITY = {'best_effort': ReliabilityPolicy.BEST_EFFORT,
                'reliable': ReliabilityPolicy.RELIABLE}
_FRAMES = ('frame_id', 'platform_frame_id', 'ideal_frame_id')


def input_qos(depth: int, reliability: str = 'best_effort') -> QoSProfile:
    """
    Sensor-data QoS (volatile, keep last) with the given history depth and reliability.

    'best_effort' (sensor data, the default) matches every publisher; 'reliable' loses
    nothing a reliable publisher sends, but does not match a best-effort publisher.
    """
    p = qos_profile_sensor_data
    return QoSProfile(history=p.history, depth=int(depth), reliability=_RELIABILITY[reliability],
                      durability=p.durability)


class GyroPlatformNode(Node):
    """The simulator node; see the module docstring for topics, QoS and recording."""

    def __init__(self, events_executor: bool = False, **node_kwargs):
        super().__init__(NODE_NAME, automatically_declare_parameters_from_overrides=True,
                         **node_kwargs)
        for name in unknown_overrides(self):
            self.get_logger().warning(f"unknown parameter '{name}' ignored (typo?)")
        self.values = declare_node_parameters(self)
        self.uses_events_executor = bool(events_executor or self.values['use_events_executor'])
        # a Ctrl-C inside numba's cache loading prints llvmlite's ignored traceback instead
        with still_starting():
            self.pipeline = PlatformPipeline(self.values)
            warm_node(core_params(self.values), gate_values(self.values))
        self.gate = self.pipeline.gate
        self.rot = self.pipeline.rot
        for name in _FRAMES:
            setattr(self, name, self.values[name])
        self.record_tf = self.values['record_tf']
        # base/velocity: the type velocity_input names
        self.velocity_type = self.pipeline.types[VELOCITY]
        self._expected_types = {kind: (msg_type, 'velocity_input' if kind == VELOCITY else None)
                                for kind, msg_type in self.pipeline.types.items()}
        self.add_on_set_parameters_callback(self._on_set_parameters)

        # Subscriber counts kept by the matched events: no middleware call per message.
        self._readers = {out.message: 0 for out in PUBLISHED}
        self.platform_publishers = {
            out.message: self.create_publisher(
                message_class(out.msg_type), out.topic, OUTPUT_QOS_PROFILE,
                event_callbacks=PublisherEventCallbacks(matched=self._on_matched(out.message)))
            for out in PUBLISHED}
        # output message -> the topic it is recorded on (resolved names; /tf as it is)
        self._recorded_names = {out.message: pub.topic_name
                                for out, pub in zip(PUBLISHED, self.platform_publishers.values())}
        self._recorded_names.update({out.message: out.topic for out in OUTPUTS
                                     if not out.published})
        self._platform_names = [pub.topic_name for pub in self.platform_publishers.values()]
        # what a recording node builds of every state: the outputs, /tf with record_tf
        self._recorded_outputs = [out for out in OUTPUTS if out.published or self.record_tf]
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                     OUTPUT_QOS_PROFILE)
        in_qos = input_qos(self.values['input_depth'], self.values['input_reliability'])
        self.sub_velocity = self.create_subscription(
            message_class(self.velocity_type), VELOCITY_TOPIC, self._on_velocity, in_qos,
            raw=True)
        self.sub_acceleration = self.create_subscription(
            message_class(ACCELERATION_TYPE), ACCELERATION_TOPIC, self._on_acceleration, in_qos,
            raw=True)
        self.sub_fix = self.create_subscription(message_class(FIX_TYPE), FIX_TOPIC, self._on_fix,
                                                in_qos, raw=True)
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
        self.withheld = 0                        # states not published: not finite
        self.withheld_why: str | None = None
        self._wrong_frames: set = set()          # (topic, frame) pairs told
        self._wrong_types_told: set = set()
        self._fix_seen = False
        self._dead_reckoning_told = False
        self._events_seen = 0
        self._rejected_seen = 0
        self._resets_seen = 0
        self._gaps_seen = 0
        self._notices_seen = 0
        self._vertical_said = False
        self._diag_prev = {'received': 0, 'counters': self.gate.counters,
                           'step_errors': 0, 'time': time.monotonic(),
                           'applied': applied(self.gate.memory)}

        self.recording = self._open_recording(in_qos) if self.values['record'] else None
        self.assumed: dict[str, str] = {}        # defaults that changed the physics: said once
        if self.values['velocity_input'] == 'odometry':
            self._assume('odometry_heading', assumption_lines(self.values)['odometry_heading'])
        # Timers on the steady clock tick under use_sim_time too.  Both executors fire them on
        # the executor's thread, so diagnostics and bag flushes never race the input callbacks.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.values['diagnostics_period'], self._publish_diagnostics,
                          clock=steady)
        if self.recording is not None:
            self.create_timer(FLUSH_PERIOD_S, self.recording.flush, clock=steady)
        self._status_prev = (time.monotonic(), 0)
        if self.values['status_period'] > 0:
            self.create_timer(self.values['status_period'], self._log_status, clock=steady)
        self._closed = False
        velocity = self.velocity_type + (
            f", odometry_heading {self.values['odometry_heading']:g} deg"
            if self.values['velocity_input'] == 'odometry' else '')
        for line in start_lines(
                self.values['system'], self.values['reference_trihedron'],
                [(self.sub_velocity.topic_name, velocity),
                 (self.sub_acceleration.topic_name, ACCELERATION_TYPE + ', optional'),
                 (self.sub_fix.topic_name, FIX_TYPE + ', optional')],
                self._platform_names + [self.pub_diagnostics.topic_name]
                + ([TF_TOPIC + ' (in the bag)'] if self.recording and self.record_tf else []),
                None if self.recording is None else self.recording.path):
            self.get_logger().info(line)
        enu, odom = input_frame_names(self.values)
        self.get_logger().info(
            'input frames: ' + (f"velocity and acceleration in '{enu}' or unnamed"
                                if enu != '*' else 'any (input_frame_id *)')
            + (f", odometry in '{odom}' or unnamed" if self.values['velocity_input'] == 'odometry'
               else '')
            + f"; {self.values['input_reliability'].replace('_', ' ')} QoS")
        for line in self.assumed.values():
            self.get_logger().warning(line)

    # ------------------------------------------------------------------ set-up helpers
    def _open_recording(self, in_qos: QoSProfile) -> NodeRecording:
        topics = [
            (self.sub_velocity.topic_name, self.velocity_type, in_qos),
            (self.sub_acceleration.topic_name, ACCELERATION_TYPE, in_qos),
            (self.sub_fix.topic_name, FIX_TYPE, in_qos),
            *((self._recorded_names[out.message], out.msg_type, OUTPUT_QOS_PROFILE)
              for out in PUBLISHED),
            (self.pub_diagnostics.topic_name, DIAGNOSTICS_TYPE, OUTPUT_QOS_PROFILE),
        ]
        if self.record_tf:
            topics += [(self._recorded_names[out.message], out.msg_type, OUTPUT_QOS_PROFILE,
                        full_definition(out.msg_type, out.definition))
                       for out in OUTPUTS if not out.published]
        recording = NodeRecording(self.values['bag_path'], topics)
        if recording.error:     # the user asked for a recording: do not run without it
            raise ParameterError('bag_path', recording.error)
        self._recording_failure_told = False
        return recording

    def _assume(self, key: str, line: str) -> None:
        """Note a default that changes the physics: logged once, kept in the bag's metadata."""
        self.assumed[key] = line
        if self.recording is not None:
            self.recording.note_assumptions(self.assumed)

    def _on_matched(self, which: int):
        def matched(info) -> None:
            self._readers[which] = info.current_count
        return matched

    @property
    def encoder(self) -> PlatformEncoder:
        """Return the pipeline's encoder of the output messages (frames: the parameters)."""
        return self.pipeline.encoder

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name in _FRAMES:
                try:
                    NODE_BY_NAME[p.name].check(p.value)
                except ParameterError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        for p in params:
            if p.name in _FRAMES:
                setattr(self, p.name, p.value)
                self.pipeline.set_output_frames(self.frame_id, self.platform_frame_id,
                                                self.ideal_frame_id)
                if p.name == 'frame_id' and not self.values['input_frame_id']:  # inputs follow
                    self.pipeline.set_input_frames(
                        input_frames(p.value, self.values['odom_frame_id']))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _record(self, topic: str, data) -> None:
        self.recording.write(topic, data, self.get_clock().now().nanoseconds)

    def _on_velocity(self, data: bytes) -> None:
        self.received += 1
        self._take(VELOCITY, data)

    def _on_acceleration(self, data: bytes) -> None:
        self._take(ACCELERATION, data)

    def _on_fix(self, data: bytes) -> None:
        self._fix_seen = True
        self._take(FIX, data)

    def _take(self, kind: int, data: bytes) -> None:
        if self.recording is not None:
            self._record(self._input_names[kind], data)
        event = self.pipeline.event(kind, data)
        if event is None:
            self.undecodable += 1
            self.get_logger().warning(f'a message that does not decode ({len(data)} bytes) '
                                      f'ignored ({self.undecodable} so far)',
                                      throttle_duration_sec=LOG_THROTTLE_S)
            return
        if event[0] == BAD_FRAME:       # a frame the numbers cannot be in: said once
            self._tell_wrong_frame(kind, data)
        try:
            released = self.pipeline.push(event)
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
        if released.count and not self._fix_seen and not self._dead_reckoning_told:
            self._dead_reckoning_told = True
            line = assumption_lines(self.values)['position']
            self._assume('position', line)
            self.get_logger().warning(line)

    def _tell_wrong_frame(self, kind: int, data: bytes) -> None:
        """Say once per (topic, frame) which frame was refused and which the node takes."""
        topic = self._input_names[kind]
        frame = frame_id_of(data) if data[:4] == b'\x00\x01\x00\x00' else '?'
        if (topic, frame) in self._wrong_frames:
            return
        self._wrong_frames.add((topic, frame))
        odometry = kind == VELOCITY and self.values['velocity_input'] == 'odometry'
        name = 'odom_frame_id' if odometry else (
            'input_frame_id' if self.values['input_frame_id'] else 'frame_id')
        want = self.values['odom_frame_id'] if odometry else (
            self.values['input_frame_id'] or self.frame_id)
        fix = f'odom_frame_id:={frame}' if odometry else f'input_frame_id:={frame}'
        self.get_logger().error(
            f"{topic}: header.frame_id '{frame}' is not {name} '{want}' (nor empty): its "
            'numbers are in a frame the node does not take as '
            + ('the odom frame' if odometry else 'ENU')
            + f'; rejected (rejected_frame). Publish in {want}, or set {fix} if that frame '
            'is ' + ('it' if odometry else 'ENU-aligned (a GNSS antenna frame, say)'))

    # ------------------------------------------------------------------ outputs
    def _publish(self, ns: int, row: np.ndarray) -> None:
        if self.recording is not None:
            wanted = self._recorded_outputs
        else:
            wanted = [out for out in PUBLISHED if self._readers[out.message]]
        messages = self.pipeline.messages(ns, row, wanted)
        if messages is None:
            self._withhold(ns)
            return
        for out, data in messages:
            if out.published:
                self.platform_publishers[out.message].publish(data)
        if self.recording is not None:
            self.recording.write_all([(self._recorded_names[out.message], data)
                                      for out, data in messages],
                                     self.get_clock().now().nanoseconds)
        self.published += 1
        self.last_row, self.last_stamp_ns = row.copy(), ns

    def _withhold(self, ns: int) -> None:
        """Withhold a state with a non-finite number: published nowhere, ERROR in /diagnostics."""
        self.withheld += 1
        if self.withheld_why is None:
            self.withheld_why = (f'non-finite state at the sample stamped {ns / 1e9:.9f} s: '
                                 'outputs withheld from then on (check the instrument error '
                                 'parameters, e.g. drift_rate)')
            self.get_logger().error(self.withheld_why)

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
                f"gap longer than {gate.gap_threshold or self.values['max_gap']:g} s "
                '(max_gap) in base/velocity; '
                f"bridged by interpolation ({c['gaps']} so far)",
                throttle_duration_sec=LOG_THROTTLE_S)
        notices = c['stale_fix'] + c['implausible_acceleration'] + c['implausible_fix']
        if notices != self._notices_seen:
            self._notices_seen = notices
            self.get_logger().warning(f'{gate.last_notice} ({notices} so far)',
                                      throttle_duration_sec=LOG_THROTTLE_S)
        if c['vertical_motion'] and not self._vertical_said:
            self._vertical_said = True
            self.get_logger().warning(
                f'vertical motion dropped: |v_up| up to {gate.max_vertical_speed:.3g} m/s in '
                'base/velocity; the pivot moves on the sphere (the up component is not used)')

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
            integration_step_s=None if row is None else step_figures(row)[0],
            substeps=None if row is None else step_figures(row)[1],
            norm_error=None if row is None else step_figures(row)[2],
            last_sample_time_s=None if row is None else self.last_stamp_ns / 1e9,
            last_rejection=self.gate.last_rejection,
            recording_path=None if rec is None else rec.path,
            recording_error=None if rec is None else rec.error,
            recorded=0 if rec is None else rec.on_disk,
            record_dropped=0 if rec is None else rec.dropped,
            withheld=self.withheld, withheld_why=self.withheld_why,
            wrong_type=self._wrong_type_text(),
            extra={'undecodable': self.undecodable,
                   'velocity_publishers': self.sub_velocity.get_publisher_count(),
                   'acceleration_publishers': self.sub_acceleration.get_publisher_count(),
                   'fix_publishers': self.sub_fix.get_publisher_count()})
        now_applied = applied(self.gate.memory)
        if self.gate.instrument_errors:
            snap.extra.update(_ground_truth(now_applied, prev['applied']))
        self._diag_prev = {'received': self.received, 'counters': counters,
                           'step_errors': self.step_errors, 'time': now,
                           'applied': now_applied}
        return snap

    def _wrong_type_text(self) -> str | None:
        """Return a line naming an input's publisher of another type and the parameter to set."""
        if self.received:
            return None
        for kind, (msg_type, parameter) in self._expected_types.items():
            topic = self._input_names[kind]
            others = sorted({info.topic_type for info in self.get_publishers_info_by_topic(topic)
                             if info.topic_type != msg_type})
            if others:
                return wrong_type_line(topic, others, msg_type, parameter)
        return None

    def _publish_diagnostics(self) -> None:
        rec = self.recording
        snap = self.snapshot()
        if snap.wrong_type and snap.wrong_type not in self._wrong_types_told:
            self._wrong_types_told.add(snap.wrong_type)
            self.get_logger().error(snap.wrong_type)
        msg = to_message(snap, self.get_clock().now().to_msg())
        self.pub_diagnostics.publish(msg)
        if rec is not None:
            self._record(self.pub_diagnostics.topic_name, msg)
            if rec.failed and not self._recording_failure_told:   # once; then counted
                self._recording_failure_told = True
                self.get_logger().error(f'{rec.error}; still simulating and publishing '
                                        '(record_dropped counts what is lost)')

    def _log_status(self) -> None:
        now = time.monotonic()
        then, received = self._status_prev
        self._status_prev = (now, self.received)
        tilt = None if self.last_row is None else tilt_of(self.last_row)
        self.get_logger().info(status_line(
            max(now - then, 1e-9), self.received - received,
            self.sub_velocity.get_publisher_count(), self.gate.counters, tilt,
            self._wrong_type_text()))

    def close(self) -> int:
        """
        Finalise the recording and log the summary (idempotent); on every way out.

        Returns the exit status: EXIT_FAILURE when the recording failed (what was asked for
        is not all there), else 0.
        """
        rec = self.recording
        failed = rec is not None and rec.failed
        if self._closed:
            return EXIT_FAILURE if failed else 0
        self._closed = True
        if rec is not None:
            rec.close()
            failed = rec.failed
        lines = summary_lines(self.received, self.gate.counters,
                              None if rec is None else rec.path,
                              0 if rec is None else rec.on_disk,
                              0 if rec is None else rec.dropped)
        if self.withheld:
            lines.append(f'{self.withheld} state(s) withheld: {self.withheld_why}')
        if failed:
            lines.append(f'{rec.error}: the recording is incomplete (exit status 1)')
        for line in lines:
            say(self, 'error' if failed and line is lines[-1] else 'info', line)
        return EXIT_FAILURE if failed else 0


def parse_args(args: list[str]) -> argparse.Namespace:
    """Non-ROS command-line options (ROS ones go after ``--ros-args``); -h lists both."""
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
    try:
        node = GyroPlatformNode(events_executor=options.events_executor)
    except KeyboardInterrupt:       # Ctrl-C while the kernels load: one line, no traceback
        print(f'{NODE_NAME}: interrupted while starting', file=sys.stderr)
        return 0
    try:
        spin(node, node.uses_events_executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass                        # Ctrl-C, SIGTERM: the normal end
    finally:
        status = node.close()       # 1 when the recording failed on the way
        node.destroy_node()
    return status


def _ground_truth(now: Applied, before: Applied) -> dict:
    """
    Return the instrument errors the simulator applied, as diagnostics keys.

    Their means since the last period, the drift in rad/s and the torque in N·m (platform
    axes), and the current bias.
    """
    means = mean_applied(now, before) or (None, None)
    keys = {}
    for name, axes, values in (('applied_drift_rate', 'xyz', means[0]),
                               ('applied_torque', 'xy', means[1]),
                               ('drift_bias', 'xyz', now.drift_bias)):
        for j, axis in enumerate(axes):
            keys[f'{name}_{axis}'] = None if values is None else float(values[j])
    return keys


def main(argv=None) -> int:
    """Console script ``gyro_platform_node``; ``--help`` prints it and exits before ROS starts."""
    argv = sys.argv if argv is None else argv
    parse_args(non_ros_args(argv))
    return run_process(NODE_NAME, _body, argv, node_name=NODE_NAME)


if __name__ == '__main__':
    raise SystemExit(main())
