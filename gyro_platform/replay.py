"""
Offline replay: base motion from a bag -> the live node's pipeline -> an output bag.

The messages go through :class:`~gyro_platform.core.pipeline.SimulationPipeline` (the
:class:`InputGate` feeding the :class:`Simulator`) in the bag's order, converted exactly as
``gyro_platform_node`` converts them (stamp -> float seconds in one rounding, NavSatFix with
status NO_FIX ignored), and the outputs are built by
:func:`gyro_platform.ros.messages.state_to_messages` with the sample's own stamp, so the output
bag holds what the node would have published.  Output log time = the sample's stamp.

Streaming: one message at a time in, one chunk at a time out; memory does not grow with the
bag.  Per-sample Python overhead is kept small: inputs are copied as raw CDR, the three
fixed-layout input types are decoded with :mod:`gyro_platform.bag.cdr` (rclpy fallback), and the
outputs are encoded the same way.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import sys
import time
from typing import Any

from gyro_platform.bag import cdr
from gyro_platform.bag.reader import BagReader, BagReadError
from gyro_platform.bag.writer import BagWriter
from gyro_platform.core.parameters import ParameterError
import yaml

OUTPUT_TOPICS = ('/platform/orientation', '/platform/error', '/platform/tilt')
OUTPUT_TYPES = ('geometry_msgs/msg/QuaternionStamped', 'geometry_msgs/msg/QuaternionStamped',
                'geometry_msgs/msg/Vector3Stamped')
# The node's output QoS (gyro_platform.ros.node.OUTPUT_QOS): reliable, volatile, depth 10.
OUTPUT_QOS = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
              'durability': 'volatile'}
NODE_NAMES = ('gyro_platform_node', '/gyro_platform_node')
VELOCITY_TYPE = 'geometry_msgs/msg/TwistStamped'
ACCELERATION_TYPE = 'geometry_msgs/msg/AccelStamped'
FIX_TYPE = 'sensor_msgs/msg/NavSatFix'
NS_PER_S = 1_000_000_000   # int / int: one correct rounding, as stamp_to_seconds does
STAMP_KEEP = 8             # as gyro_platform.ros.node._STAMP_KEEP: stamps kept for held samples
PROGRESS_EVERY = 2000      # messages between progress-bar updates (reference path)


def _ros_parameters(doc: Any, path: str) -> dict:
    """Merge the ``ros__parameters`` blocks that apply to the node: ``/**`` first, then it."""
    if not isinstance(doc, dict):
        raise ParameterError('params', f'{path}: not a ROS parameters file (top level is not a '
                                       'mapping)')
    blocks = []

    def walk(node: dict, names: tuple) -> None:
        for key, value in node.items():
            if key == 'ros__parameters' and isinstance(value, dict):
                blocks.append((names, value))
            elif isinstance(value, dict):
                walk(value, names + (str(key),))
    walk(doc, ())
    if not blocks:
        raise ParameterError('params', f'{path}: no ros__parameters block')
    wildcard = [b for n, b in blocks if n and n[-1] in ('/**', '**')]
    ours = [b for n, b in blocks if n and n[-1].strip('/') in ('gyro_platform_node',)]
    others = [b for n, b in blocks if b not in wildcard and b not in ours]
    merged: dict = {}
    for block in wildcard + (ours or (others if len(others) == 1 else [])):
        merged.update(block)
    return merged


def load_params_file(path: str) -> dict:
    """
    Node parameter values from a ROS params file (``config/*.yaml`` format), validated.

    Returns every row of ``gyro_platform.ros.params.NODE_PARAMETERS`` (defaults filled in).
    Unknown names are reported on stderr and ignored, as the node does.

    Raises
    ------
    ParameterError
        For an unreadable file or an invalid value (one line naming the parameter).

    """
    from gyro_platform.ros.params import BUILTIN_NAMES, NODE_BY_NAME, NODE_PARAMETERS
    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f)
    except OSError as err:
        raise ParameterError('params', f'cannot read {path}: {err.strerror or err}') from None
    except yaml.YAMLError as err:
        raise ParameterError('params', f'{path}: invalid YAML ({str(err).splitlines()[0]})') \
            from None
    given = _ros_parameters(doc, path)
    unknown = sorted(k for k in given if k not in NODE_BY_NAME and k not in BUILTIN_NAMES)
    if unknown:
        print(f'gyro-platform: warning: {path}: unknown parameters ignored: '
              f"{', '.join(unknown)}", file=sys.stderr)
    return {spec.name: spec.check(given[spec.name] if spec.name in given else spec.default)
            for spec in NODE_PARAMETERS}


def node_values(params: dict | None) -> dict:
    """All node parameter values: ``params`` (already validated or raw) over the defaults."""
    from gyro_platform.ros.params import NODE_PARAMETERS
    params = params or {}
    return {spec.name: spec.check(params[spec.name] if spec.name in params else spec.default)
            for spec in NODE_PARAMETERS}


@dataclass
class ReplaySummary:
    """What a replay did: counts, gate counters, wall time (s)."""

    input: str  # noqa: A003 -- a dataclass field (the input bag), not a shadowed builtin
    output: str
    messages: int = 0
    input_samples: int = 0          # velocity + acceleration + fix messages fed to the gate
    states: int = 0
    wall_s: float = 0.0
    counters: dict = field(default_factory=dict)
    writer_error: str | None = None
    path: str = 'reference'         # 'bulk' (compiled, chunk at a time) or 'reference'
    path_reason: str = ''           # why the reference path was used, when it was chosen

    def text(self) -> str:
        """Return a few human lines for the terminal."""
        rate = self.input_samples / self.wall_s if self.wall_s > 0 else 0.0
        bad = {k: v for k, v in self.counters.items() if v and k != 'accepted'}
        lines = [f'replayed {self.input} -> {self.output}',
                 f'  {self.input_samples} input samples -> {self.states} platform states in '
                 f'{self.wall_s:.2f} s ({rate:,.0f} input samples/s)',
                 '  path: ' + ('bulk (compiled gate + simulator, chunk at a time)'
                               if self.path == 'bulk' else 'reference (per message)'
                               + (f': {self.path_reason}' if self.path_reason else ''))]
        if bad:
            lines.append('  gate: ' + ', '.join(f'{k}={v}' for k, v in sorted(bad.items())))
        if self.writer_error:
            lines.append(f'  output: {self.writer_error}')
        return '\n'.join(lines)


def _decoder(msg_type: str, kind: str):
    """Return a function CDR bytes -> tuple, fast path with rclpy fallback."""
    from rclpy.serialization import deserialize_message
    from gyro_platform.bag.schemas import message_class
    cls = message_class(msg_type)
    if kind == 'fix':
        def decode(data: bytes):
            out = cdr.navsatfix(data)
            if out is None:
                m = deserialize_message(data, cls)
                s = m.header.stamp
                out = (s.sec * 1_000_000_000 + s.nanosec, m.status.status, m.latitude,
                       m.longitude)
            return out
        return decode
    field_name = 'twist' if kind == 'velocity' else 'accel'

    def decode(data: bytes):
        out = cdr.stamped_vector(data)
        if out is None:
            m = deserialize_message(data, cls)
            s, v = m.header.stamp, getattr(m, field_name).linear
            out = (s.sec * 1_000_000_000 + s.nanosec, v.x, v.y, v.z)
        return out
    return decode


def replay(input_path: str, output_path: str, params: dict | None = None, *,
           velocity_topic: str = '/base/velocity',
           acceleration_topic: str = '/base/acceleration', fix_topic: str = '/base/fix',
           progress: bool = True, simulator=None, bulk: bool | None = None) -> ReplaySummary:
    """
    Replay ``input_path`` through the node's pipeline into a new bag ``output_path``.

    Parameters
    ----------
    input_path, output_path
        The input bag and the new output bag.
    params
        Node parameter values (core names, ``max_speed``... gate limits, ``frame_id``), e.g.
        from :func:`load_params_file`; missing ones take the node's defaults.
    simulator
        A simulator object to use instead of ``Simulator(core params)`` (benchmarks); it
        implies the reference path.
    velocity_topic, acceleration_topic, fix_topic
        The base-motion topics of the input bag.
    progress
        Show a progress bar on stderr (only when it is a terminal).
    bulk
        None (default): the bulk path (:func:`_replay_bulk`: compiled gate and simulator, a
        chunk at a time) whenever it applies, else the per-message reference path; False:
        the reference path; True: the bulk path or ValueError saying why it cannot be used.
        Both give the same output messages (``test/test_replay_bulk.py``).

    Raises
    ------
    BagReadError
        Missing, truncated or corrupt input, or a base-motion topic of the wrong type.
    BagExistsError, BagWriteError
        The output exists or cannot be created.
    ParameterError
        An invalid parameter value.

    """
    from builtin_interfaces.msg import Time
    from gyro_platform.core.pipeline import SimulationPipeline
    from gyro_platform.ros.messages import fix_is_usable, state_to_messages
    from gyro_platform.ros.params import core_params, gate_limits

    values = node_values(params)
    reader = BagReader(input_path)
    info = reader.info()
    chosen = (velocity_topic, acceleration_topic, fix_topic)
    if len(set(chosen)) != 3:
        raise BagReadError(f'the velocity, acceleration and fix topics must differ, got '
                           f"{', '.join(chosen)}")
    kinds = {velocity_topic: ('velocity', VELOCITY_TYPE),
             acceleration_topic: ('acceleration', ACCELERATION_TYPE), fix_topic: ('fix', FIX_TYPE)}
    if velocity_topic not in info.topics:
        raise BagReadError(f"{input_path}: no velocity topic '{velocity_topic}' (topics: "
                           f"{', '.join(info.topics) or 'none'}); use --velocity-topic")
    for topic, (kind, expected) in kinds.items():
        if topic in info.topics and info.topics[topic].type != expected:
            raise BagReadError(f"{input_path}: {kind} topic '{topic}' has type "
                               f'{info.topics[topic].type}, expected {expected}')
    reason = 'disabled (--no-bulk)' if bulk is False else _bulk_unavailable(values, simulator)
    if bulk and reason:
        raise ValueError(f'the bulk replay cannot be used: {reason}')
    if not reason:
        return _replay_bulk(reader, info, values, kinds, output_path, progress)
    pipeline = SimulationPipeline(core_params(values), gate_limits(values), simulator=simulator)
    frame_id = values['frame_id']
    summary = ReplaySummary(str(input_path), str(output_path), path_reason=reason)

    writer = BagWriter(output_path)
    try:
        passthrough = [t for t in info.topics.values() if t.name not in OUTPUT_TOPICS]
        for t in passthrough:
            qos = yaml.safe_load(t.offered_qos) if t.offered_qos else None
            writer.add_topic(t.name, t.type, qos if isinstance(qos, list) and qos else None)
        for topic, msg_type in zip(OUTPUT_TOPICS, OUTPUT_TYPES):
            writer.add_topic(topic, msg_type, OUTPUT_QOS)
        decoders = {topic: (kind, _decoder(msg_type, kind))
                    for topic, (kind, msg_type) in kinds.items() if topic in info.topics}
        feed = {'velocity': pipeline.velocity, 'acceleration': pipeline.acceleration}
        stamps: dict = {}                # float t -> ns, the node's rule: latest message wins
        write = writer.write
        orientation_topic, error_topic, tilt_topic = OUTPUT_TOPICS
        encode_q, encode_v = cdr.quaternion_stamped, cdr.vector3_stamped
        states_count = 0

        def emit(states) -> None:
            nonlocal states_count
            for state in states:
                t = state.t
                ns = stamps.pop(t, None)
                if ns is None:
                    ns = round(t * 1e9)   # as seconds_to_stamp: only when the stamp was lost
                stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
                orientation, error, tilt = state_to_messages(state, frame_id, stamp)
                write(orientation_topic, encode_q(orientation), ns)
                write(error_topic, encode_q(error), ns)
                write(tilt_topic, encode_v(tilt), ns)
                states_count += 1
            if len(stamps) > STAMP_KEEP:  # rejected samples' stamps: keep the newest few
                for key in list(stamps)[:-STAMP_KEEP // 2]:
                    del stamps[key]

        bar = _progress_bar(info.message_count, progress)
        t0 = time.perf_counter()
        n = samples = 0
        for topic, _, log_time, data in reader.raw_messages():
            n += 1
            if topic in OUTPUT_TOPICS:
                continue
            write(topic, data, log_time)
            entry = decoders.get(topic)
            if entry is not None:
                kind, decode = entry
                samples += 1
                if kind == 'fix':
                    ns, status, lat, lon = decode(data)
                    if fix_is_usable(status):
                        emit(pipeline.fix(ns / NS_PER_S, lat, lon))
                else:
                    ns, x, y, z = decode(data)
                    t = ns / NS_PER_S
                    if kind == 'velocity':
                        stamps[t] = ns
                    emit(feed[kind](t, (x, y, z)))
            if bar is not None and not n % PROGRESS_EVERY:
                bar.update(PROGRESS_EVERY)
        emit(pipeline.flush())
        summary.wall_s = time.perf_counter() - t0
        if bar is not None:
            bar.update(n % PROGRESS_EVERY)
            bar.close()
    finally:
        writer.close()
    summary.messages, summary.input_samples, summary.states = n, samples, states_count
    summary.counters = dict(pipeline.counters)
    summary.writer_error = writer.error
    if writer.failed:
        raise OSError(f'output {output_path}: {writer.error}')
    return summary


def _progress_bar(total: int, enabled: bool):
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit='msg', unit_scale=True, file=sys.stderr, mininterval=0.5,
                desc='replay')


# =========================================================================== the bulk path
def _bulk_unavailable(values: dict, simulator) -> str:
    """Why the bulk path cannot run this replay ('' when it can)."""
    if simulator is not None:
        return 'a simulator object was given'
    try:
        from gyro_platform.core import gate_compiled  # noqa: F401  (numba)
        from gyro_platform.bag import bulk_cdr  # noqa: F401
    except ImportError as err:
        return f'numba is not importable ({err})'
    from gyro_platform.core.simulator import Simulator
    from gyro_platform.ros.params import core_params
    if Simulator(core_params(values)).backend != 'compiled':
        return 'the simulator has no compiled backend for these parameters'
    return ''


def _lazy_decoder(msg_type: str, kind: str):
    """:func:`_decoder`, made on first use (rclpy is imported only when a message needs it)."""
    made = []

    def decode(data: bytes):
        if not made:
            made.append(_decoder(msg_type, kind))
        return made[0](data)
    return decode


def _replay_bulk(reader: BagReader, info, values: dict, kinds: dict, output_path,
                 progress: bool) -> ReplaySummary:
    """
    Run the replay a chunk at a time: decode, gate + simulate, build and write in bulk.

    Same messages as the reference loop of :func:`replay`, in the same order: each input
    message copied (log time and publish time = its log time), then the three outputs of
    each state it released (log time = the sample's stamp).  One output chunk per input
    chunk; memory is bounded by the chunk size.
    """
    import numpy as np
    from gyro_platform.bag import bulk_cdr
    from gyro_platform.bag.bulk import ChunkDecoder, record_buffers
    from gyro_platform.bag.bulk_writer import BulkBagWriter
    from gyro_platform.core import gate_compiled
    from gyro_platform.core.gate_compiled import CompiledPipeline
    from gyro_platform.core.simulator import Simulator
    from gyro_platform.ros.params import core_params, gate_limits
    from gyro_platform.ros.messages import STATUS_NO_FIX

    codes = {'velocity': bulk_cdr.VELOCITY, 'acceleration': bulk_cdr.ACCELERATION,
             'fix': bulk_cdr.FIX}
    assert (gate_compiled.VELOCITY, gate_compiled.ACCELERATION, gate_compiled.FIX,
            gate_compiled.OTHER) == (bulk_cdr.VELOCITY, bulk_cdr.ACCELERATION, bulk_cdr.FIX,
                                     bulk_cdr.COPY)
    topic_kinds = {topic: codes[kind] for topic, (kind, _) in kinds.items()}
    fallback = {codes[kind]: _lazy_decoder(msg_type, kind) for kind, msg_type in
                (('velocity', VELOCITY_TYPE), ('acceleration', ACCELERATION_TYPE),
                 ('fix', FIX_TYPE))}
    pipe = CompiledPipeline(Simulator(core_params(values)), gate_limits(values))
    frame = np.frombuffer(values['frame_id'].encode(), dtype=np.uint8)
    summary = ReplaySummary(str(reader.path), str(output_path), path='bulk')
    writer = BulkBagWriter(output_path)
    out_ids: dict[str, int] = {}
    for t in info.topics.values():
        if t.name not in OUTPUT_TOPICS:
            qos = yaml.safe_load(t.offered_qos) if t.offered_qos else None
            out_ids[t.name] = writer.add_topic(t.name, t.type,
                                               qos if isinstance(qos, list) and qos else None)
    for topic, msg_type in zip(OUTPUT_TOPICS, OUTPUT_TYPES):
        out_ids[topic] = writer.add_topic(topic, msg_type, OUTPUT_QOS)
    n_channels = len(out_ids)
    out_channels = np.array([out_ids[t] for t in OUTPUT_TOPICS], dtype=np.int64)
    per_state = (3 * bulk_cdr.MESSAGE_HEAD + 2 * bulk_cdr.stamped_size(len(frame), 4)
                 + bulk_cdr.stamped_size(len(frame), 3))
    empty = np.frombuffer(bytes(8), dtype=np.uint8)
    none = np.zeros(0, dtype=np.int64)

    def write(ev, chan_out, n_states, st_event, st_ns, st_out) -> None:
        if ev is None:
            buf, off, length, rec, chan, log, n_ev = empty, none, none, none, none, none, 0
        else:
            buf, off, length, rec, chan, log, n_ev = (ev.buf, ev.off, ev.length, ev.rec,
                                                      ev.chan, ev.log, ev.count)
        copied = chan_out[chan[:n_ev]] >= 0
        copy_bytes = int((length[rec[:n_ev]][copied] + 9).sum())
        out = np.empty(copy_bytes + n_states * per_state, dtype=np.uint8)
        m_cap = int(copied.sum()) + 3 * n_states
        idx_chan = np.empty(m_cap, dtype=np.int64)
        idx_log = np.empty(m_cap, dtype=np.int64)
        idx_off = np.empty(m_cap, dtype=np.int64)
        size, m = bulk_cdr.build_chunk(buf, off, length, rec, chan, log, n_ev, chan_out,
                                       st_event, st_ns, st_out, n_states, out_channels, frame,
                                       out, idx_chan, idx_log, idx_off)
        if m == 0:
            return
        indexes = np.empty(15 * n_channels + 16 * m, dtype=np.uint8)
        offsets = np.full(n_channels + 1, -1, dtype=np.int64)
        n_index = bulk_cdr.message_indexes(idx_chan, idx_log, idx_off, m, n_channels, indexes,
                                           offsets)
        counts = np.bincount(idx_chan[:m], minlength=n_channels + 1)
        writer.write_chunk(out[:size], indexes[:n_index], offsets, counts,
                           int(idx_log[:m].min()), int(idx_log[:m].max()))

    bar = _progress_bar(info.message_count, progress)
    t0 = time.perf_counter()
    n = samples = states = 0
    try:
        for file in reader.files:
            decoder = ChunkDecoder(topic_kinds, fallback, file)
            chan_out = np.full(65536, -1, dtype=np.int64)
            for data in record_buffers(file):
                ev = decoder.decode(data)
                for cid, topic in decoder.topic_of.items():
                    chan_out[cid] = out_ids.get(topic, -1) if topic not in OUTPUT_TOPICS else -1
                kind = ev.kind[:ev.count]
                gate_input = kind != bulk_cdr.COPY
                samples += int(gate_input.sum())
                no_fix = (kind == bulk_cdr.FIX) & (ev.vals[:ev.count, 2] == STATUS_NO_FIX)
                kind[no_fix] = bulk_cdr.COPY      # NO_FIX: not given to the gate, as the node
                n_st, st_event, st_ns, st_out = pipe.feed(ev.kind, ev.ns, ev.t, ev.vals,
                                                          ev.count)
                write(ev, chan_out, n_st, st_event, st_ns, st_out)
                n += ev.count
                states += n_st
                if bar is not None:
                    bar.update(ev.count)
        zero = np.zeros(0)
        n_st, st_event, st_ns, st_out = pipe.feed(np.zeros(0, dtype=np.int8), none, zero,
                                                  np.zeros((0, 3)), 0, final=True)
        write(None, np.full(1, -1, dtype=np.int64), n_st, st_event, st_ns, st_out)
        states += n_st
        summary.wall_s = time.perf_counter() - t0
    finally:
        if bar is not None:
            bar.close()
        writer.close()
    summary.messages, summary.input_samples, summary.states = n, samples, states
    summary.counters = pipe.counters
    summary.writer_error = writer.error
    if writer.failed:
        raise OSError(f'output {output_path}: {writer.error}')
    return summary


def warm() -> None:
    """Compile (or load from the cache) the bulk replay's kernels (run after installing)."""
    from gyro_platform.bag import bulk_cdr
    from gyro_platform.core import gate_compiled
    gate_compiled.warm()
    bulk_cdr.warm()
