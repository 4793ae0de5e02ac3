"""
Offline replay: base motion from a bag -> the live node's gate and simulator -> an output bag.

A chunk at a time: each chunk of the input is decoded in compiled code, its messages go
through :class:`~gyro_platform.core.gate.Gate` (the node's gate, so the same counters and
states), and the output chunk holds every input message (log time and publish time = its log
time) followed by the platform messages of each state it released, built by the same CDR
encoder the node publishes with (log time = the sample's stamp).  The output is therefore
byte for byte what the node would have recorded of its outputs.  Memory is bounded by the
chunk size.

The output is written into ``<output>.partial`` and renamed to ``<output>`` when complete.
A failed replay removes its partial output; an interrupted one (Ctrl-C, SIGTERM) finishes it
as ``<output>.incomplete``, marked so in its metadata (``gyro-platform info`` says so).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import os
import shutil
import signal
import sys
import threading
import time

from gyro_platform.bag.cdr import heading_rotation, input_frames, message_size, platform_frames
from gyro_platform.bag.chunks import (ACCELERATION, build_chunk, ChunkDecoder, Events, FIX,
                                      INDEX_HEAD, MESSAGE_HEAD, message_indexes, OTHER,
                                      VELOCITY)
from gyro_platform.bag.data_section import DataSection
from gyro_platform.bag.inputs import (accepted_types, canonical_type, foreign_decoder,
                                      input_layout, INPUT_NAMES, VELOCITY_INPUT_OF_TYPE)
from gyro_platform.bag.reader import BagInfo, BagReader, BagReadError
from gyro_platform.bag.schemas import full_definition, SchemaError
from gyro_platform.bag.writer import BagExistsError, ChunkWriter, INCOMPLETE_KEY, PARAMETERS_KEY
from gyro_platform.config import (core_params, gate_values, imu_covariances, input_frame_names,
                                  node_values)
from gyro_platform.core.gate import COUNTERS, Gate
from gyro_platform.topics import (absolute, ACCELERATION_TYPE, FIX_TYPE, OUTPUT_QOS,
                                  PLATFORM_TOPICS, PLATFORM_TYPES, TF_MSG_TEXT, TF_TOPIC,
                                  TF_TYPE)
import numpy as np
import yaml

OUTPUT_TOPICS = tuple(absolute(t) for t in PLATFORM_TOPICS) + (TF_TOPIC,)


class ReplayInterrupted(KeyboardInterrupt):
    """The replay was interrupted; ``path`` holds the partial output, marked incomplete."""

    def __init__(self, path: str, done: int, total: int):
        super().__init__(f'interrupted after {done} of {total} input messages; the partial '
                         f'output is {path} (marked incomplete)')
        self.path = path


@dataclass
class ReplaySummary:
    """What a replay did: counts, gate counters, what could not be read, wall time (s)."""

    input: str  # noqa: A003 -- a dataclass field (the input bag), not a shadowed builtin
    output: str
    messages: int = 0               # messages read
    input_samples: int = 0          # velocity + acceleration + fix messages given to the gate
    states: int = 0
    wall_s: float = 0.0
    counters: dict = field(default_factory=dict)
    undecodable: dict = field(default_factory=dict)   # topic -> gate inputs that did not decode
    unknown_channel: int = 0        # messages of channels the file never declared (not copied)
    uncopied: dict = field(default_factory=dict)      # topic -> messages read, not copied
    uncopied_why: dict = field(default_factory=dict)  # topic -> why not (a type unknown)
    replaced: set = field(default_factory=set)     # input topics this replay's outputs replace
    tf_skipped: str | None = None                  # why /tf was not written, if it was not
    summary_count: int = 0          # messages the input's summaries count
    skipped: list = field(default_factory=list)   # records skipped for their opcode, a line

    def text(self) -> str:
        """Return a few human lines for the terminal."""
        rate = self.input_samples / self.wall_s if self.wall_s > 0 else 0.0
        lines = [f'replayed {self.input} -> {self.output}',
                 f'  {self.input_samples} input samples -> {self.states} platform states in '
                 f'{self.wall_s:.2f} s ({rate:,.0f} input samples/s)']
        bad = {k: v for k, v in self.counters.items() if v and k != 'accepted'}
        if bad:
            lines.append('  gate: ' + ', '.join(f'{k}={v}' for k, v in bad.items()))
        for topic, n in self.undecodable.items():
            lines.append(f'  {n} message(s) on {topic} could not be decoded: copied, not '
                         'simulated')
        if self.unknown_channel:
            lines.append(f'  {self.unknown_channel} message(s) of undeclared channels: not '
                         'copied')
        for topic, n in self.uncopied.items():
            why = ("replaced by this replay's" if topic in self.replaced else
                   self.uncopied_why.get(topic, "the input's summary does not list the "
                                                'topic (gyro-platform bag repair rebuilds it)'))
            lines.append(f'  {n} message(s) on {topic} not copied: {why}')
        lines += [f'  {line}' for line in self.skipped]
        if self.tf_skipped:
            lines.append(f'  {self.tf_skipped}')
        read = self.messages + self.unknown_channel
        if self.summary_count > read:
            lines.append(f"  the input's summary counts {self.summary_count} messages, its "
                         f'data section holds {read}: {self.summary_count - read} missing')
        return '\n'.join(lines)


def _offered_qos(text: str) -> list | None:
    """Read a channel's offered_qos_profiles YAML: a list, or None if empty or unreadable."""
    try:
        qos = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return None
    return qos if isinstance(qos, list) and qos else None


def input_types(info: BagInfo, path: str, topics: dict[int, str]) -> dict[int, str]:
    """
    Detect the message type of each base-motion topic of a bag; return gate kind -> type.

    Every type :data:`gyro_platform.bag.inputs.INPUT_LAYOUTS` takes is accepted (the velocity
    as TwistStamped, TwistWithCovarianceStamped or Odometry).  The velocity topic must be in
    the bag; an acceleration or fix topic its summary does not list gets the node's type
    (AccelStamped, NavSatFix), for messages its data section may still hold.

    Raises
    ------
    BagReadError
        The topics coincide, the velocity topic is missing, or a topic has a type its input
        does not take (one line naming the topic, its type and the accepted ones).

    """
    velocity, acceleration, fix = topics[VELOCITY], topics[ACCELERATION], topics[FIX]
    if len({velocity, acceleration, fix}) != 3:
        raise BagReadError(f'the velocity, acceleration and fix topics must differ, got '
                           f'{velocity}, {acceleration}, {fix}')
    if velocity not in info.topics:
        raise BagReadError(f"{path}: no velocity topic '{velocity}' (topics: "
                           f"{', '.join(info.topics) or 'none'}); use --velocity-topic")
    types = {ACCELERATION: ACCELERATION_TYPE, FIX: FIX_TYPE}
    for kind, topic in topics.items():
        if topic not in info.topics:
            continue
        msg_type = info.topics[topic].type
        if input_layout(kind, msg_type) is None:
            raise BagReadError(f"{path}: {INPUT_NAMES[kind]} topic '{topic}' has type "
                               f'{msg_type}, expected {accepted_types(kind)}')
        types[kind] = canonical_type(msg_type)
    return types


def replay(input_path: str, output_path: str, params: dict | None = None, *,
           velocity_topic: str = '/base/velocity',
           acceleration_topic: str = '/base/acceleration', fix_topic: str = '/base/fix',
           tf: bool = True, progress: bool = True) -> ReplaySummary:
    """
    Replay ``input_path`` through the node's gate and simulator into a new bag ``output_path``.

    Parameters
    ----------
    input_path, output_path
        The input bag (folder or .mcap) and the new output bag folder.
    params
        Node parameter values (``gyro_platform.config.NODE_PARAMETERS``: the simulator's, the
        gate's limits, ``frame_id``, ``odometry_heading``), e.g. from
        :func:`gyro_platform.config.load_params_file`; missing ones take the node's defaults.
        ``velocity_input`` is not read: the type of the velocity topic in the bag says it
        (the output's stored parameters carry the detected one).
    velocity_topic, acceleration_topic, fix_topic
        The base-motion topics of the input bag; each one's message type is detected from
        the bag (:func:`input_types`).
    tf
        Write ``/tf`` (tf2_msgs/msg/TFMessage, ``frame_id`` -> ``platform_frame_id``, one per
        state) beside ``/platform/*``.
    progress
        Show a progress bar on stderr (only when it is a terminal).

    Raises
    ------
    BagReadError
        Missing, truncated or corrupt input, or a base-motion topic of a type not taken.
    BagExistsError, BagWriteError
        The output exists or cannot be created.
    ParameterError
        An invalid parameter value.
    ReplayInterrupted
        On Ctrl-C or SIGTERM: the partial output is kept as ``<output>.incomplete``.

    """
    values = node_values(params)
    reader = BagReader(input_path)
    info = reader.info()
    topics = {VELOCITY: velocity_topic, ACCELERATION: acceleration_topic, FIX: fix_topic}
    types = input_types(info, str(input_path), topics)
    values['velocity_input'] = VELOCITY_INPUT_OF_TYPE[types[VELOCITY]]
    output = os.path.abspath(os.fspath(output_path)).rstrip(os.sep)
    for taken in (output, output + '.partial'):
        if os.path.lexists(taken):
            raise BagExistsError(f'{taken} already exists; outputs are never overwritten')
    gate = Gate(core_params(values), gate_values(values))
    writer = ChunkWriter(output + '.partial', name=os.path.basename(output))
    writer.custom_data[PARAMETERS_KEY] = yaml.safe_dump(values, sort_keys=True)
    summary = ReplaySummary(str(input_path), output)
    done = False
    try:
        _run(reader, info, gate, writer, topics, types, values, tf, summary, progress)
        done = True
    except (KeyboardInterrupt, _Terminated):
        writer.custom_data[INCOMPLETE_KEY] = (f'interrupted after {summary.messages} of '
                                              f'{info.message_count} input messages')
        writer.close()
        kept = _free_name(output + '.incomplete')
        os.rename(output + '.partial', kept)
        done = True
        raise ReplayInterrupted(kept, summary.messages, info.message_count) from None
    finally:
        if not done:
            writer.close()
            shutil.rmtree(output + '.partial', ignore_errors=True)
    writer.custom_data['gyro_platform.counters'] = yaml.safe_dump(summary.counters)  # report
    writer.close()
    if writer.failed:
        shutil.rmtree(output + '.partial', ignore_errors=True)
        raise OSError(f'output {output}: {writer.error}')
    os.rename(output + '.partial', output)
    return summary


def _free_name(path: str) -> str:
    n, name = 0, path
    while os.path.lexists(name):
        n += 1
        name = f'{path}.{n}'
    return name


class _Terminated(Exception):
    """SIGTERM during a replay."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def _run(reader: BagReader, info: BagInfo, gate: Gate, writer: ChunkWriter, topics: dict,
         types: dict, values: dict, tf: bool, summary: ReplaySummary,
         progress: bool) -> None:
    rot = heading_rotation(values['odometry_heading'])
    frames = input_frames(*input_frame_names(values))      # as the node takes them
    kinds = {topics[kind]: (kind, input_layout(kind, msg_type))
             for kind, msg_type in types.items()}
    fallback = {kind: foreign_decoder(msg_type, input_layout(kind, msg_type), rot, frames)
                for kind, msg_type in types.items()}
    # what this replay writes replaces the input's: the platform topics, and /tf only when
    # the input is an output of ours (a robot's /tf is copied; ours joins it on that topic)
    replaced = set(OUTPUT_TOPICS[:-1])
    if TF_TOPIC in info.topics and PARAMETERS_KEY in reader.custom_data():
        replaced.add(TF_TOPIC)
    summary.replaced = replaced
    out_ids: dict[str, int] = {}
    for t in info.topics.values():
        if t.name not in replaced:
            try:
                out_ids[t.name] = writer.add_topic(t.name, t.type, _offered_qos(t.offered_qos),
                                                   t.definition, t.type_hash)
            except SchemaError as err:       # no definition here nor in the bag
                summary.uncopied_why[t.name] = str(err)
    for topic, msg_type in zip(OUTPUT_TOPICS, PLATFORM_TYPES):
        out_ids[topic] = writer.add_topic(topic, msg_type, OUTPUT_QOS)
    if tf:
        try:
            tf_id = writer.add_topic(TF_TOPIC, TF_TYPE, OUTPUT_QOS,
                                     full_definition(TF_TYPE, TF_MSG_TEXT))
        except ValueError as err:            # the input's /tf has another type
            summary.tf_skipped = f'/tf not written: {err}'
        else:
            out_ids[TF_TOPIC] = tf_id
    builder = _ChunkBuilder(writer, values, np.array([out_ids.get(t, -1)
                                                      for t in OUTPUT_TOPICS]), len(out_ids))
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if _main_thread() else None
    bar = _progress_bar(info.message_count, progress)
    t0 = time.perf_counter()
    try:
        summary.summary_count = info.message_count
        for file in reader.files:
            decoder = ChunkDecoder(kinds, fallback, file, rot, frames)
            chan_out = np.full(65536, -1, dtype=np.int64)
            section = DataSection(file)
            for records in section.buffers():
                ev = decoder.decode(records)
                for cid, topic in decoder.topic_of.items():
                    chan_out[cid] = -1 if topic in replaced else out_ids.get(topic, -1)
                summary.input_samples += int(np.count_nonzero(ev.kind[:ev.count] != OTHER))
                released = gate.feed(ev.kind, ev.ns, ev.vals, ev.count)
                builder.write(ev, chan_out, released)
                chans = ev.chan[:ev.count]
                lost = chans[chans >= 0]
                lost = lost[chan_out[lost] < 0]
                if len(lost):
                    ids, counts = np.unique(lost, return_counts=True)
                    for cid, n in zip(ids.tolist(), counts.tolist()):
                        topic = decoder.topic_of[cid]
                        summary.uncopied[topic] = summary.uncopied.get(topic, 0) + n
                summary.messages += ev.count
                summary.states += released.count
                if bar is not None:
                    bar.update(ev.count)
            if section.unexpected:
                summary.skipped.append(section.unexpected_text())
            summary.unknown_channel += decoder.unknown_channel
            for topic, n in decoder.undecodable.items():
                summary.undecodable[topic] = summary.undecodable.get(topic, 0) + n
        released = gate.flush()
        builder.write(None, np.full(1, -1, dtype=np.int64), released)
        summary.states += released.count
    finally:
        summary.wall_s = time.perf_counter() - t0
        summary.counters = gate.counters
        if bar is not None:
            bar.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _ChunkBuilder:
    """One output chunk per input chunk: the copied inputs and the states' messages."""

    def __init__(self, writer: ChunkWriter, values: dict, out_channels: np.ndarray,
                 n_channels: int):
        self.writer = writer
        self.frames = platform_frames(values['frame_id'], values['platform_frame_id'],
                                      values['ideal_frame_id'])
        self.cov = np.array(imu_covariances(values))
        self.out_channels = out_channels.astype(np.int64)
        self.n_channels = n_channels
        lens = [len(f) for f in self.frames]
        self.per_state = sum(MESSAGE_HEAD + message_size(w, lens)
                             for w in range(len(OUTPUT_TOPICS)))
        self._empty = Events()
        for name, dtype in (('off', np.int64), ('length', np.int64), ('rec', np.int64),
                            ('chan', np.int64), ('log', np.int64)):
            setattr(self._empty, name, np.zeros(0, dtype=dtype))
        self._empty.buf, self._empty.count = np.zeros(8, dtype=np.uint8), 0

    def write(self, ev: Events | None, chan_out: np.ndarray, released) -> None:
        ev = self._empty if ev is None else ev
        n = ev.count
        chans = ev.chan[:n]
        copied = (chans >= 0) & (chan_out[np.maximum(chans, 0)] >= 0)
        copy_bytes = int((ev.length[ev.rec[:n]][copied] + 9).sum())
        out = np.empty(copy_bytes + released.count * self.per_state, dtype=np.uint8)
        m_cap = int(copied.sum()) + len(self.out_channels) * released.count
        idx_chan = np.empty(m_cap, dtype=np.int64)
        idx_log = np.empty(m_cap, dtype=np.int64)
        idx_off = np.empty(m_cap, dtype=np.int64)
        size, m = build_chunk(ev.buf, ev.off, ev.length, ev.rec, ev.chan, ev.log, n, chan_out,
                              released.event, released.ns, released.rows, released.count,
                              self.out_channels, self.frames, self.cov, out,
                              idx_chan, idx_log, idx_off)
        if m == 0:
            return
        indexes = np.empty(INDEX_HEAD * (self.n_channels + 1) + 16 * m, dtype=np.uint8)
        offsets = np.full(self.n_channels + 1, -1, dtype=np.int64)
        n_index = message_indexes(idx_chan, idx_log, idx_off, m, self.n_channels, indexes,
                                  offsets)
        counts = np.bincount(idx_chan[:m], minlength=self.n_channels + 1)
        logs = idx_log[:m].view(np.uint64)      # MCAP log times are uint64 (2**64 - 1 occurs)
        self.writer.write_chunk(out[:size], indexes[:n_index], offsets, counts,
                                int(logs.min()), int(logs.max()))


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _progress_bar(total: int, enabled: bool):
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm   # optional: only for a terminal
    return tqdm(total=total, unit='msg', unit_scale=True, file=sys.stderr, mininterval=0.5,
                desc='replay')


__all__ = ['COUNTERS', 'ReplayInterrupted', 'ReplaySummary', 'replay']
