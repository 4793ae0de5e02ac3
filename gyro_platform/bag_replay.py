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
A failed replay removes its partial output; an interrupted one (Ctrl-C, SIGTERM, checked
between chunks: :class:`~gyro_platform.bag.interrupt.StopSignals`) finishes it as
``<output>.incomplete``, marked so in its metadata (``gyro-platform info`` says so).

One log time base: when the input's log times and the velocity stamps disagree by more than
:data:`SAME_CLOCK_NS` at the first velocity sample (a sim-time bag, logged on the wall clock,
or a re-recording), the outputs are logged at stamp + that offset, on the input's log clock;
their header stamps stay the samples'.  The input's ``/tf`` (a robot's tree) is copied as
:data:`INPUT_TF_TOPIC`, apart from the platform's ``/tf`` (the ``/tf`` of a bag of ours, an
output or the node's recording, is replaced).  Every default taken because data are
missing (no fixes, no acceleration, the odometry heading) is said once and kept in the
output's custom_data (:data:`~gyro_platform.bag.writer.DEFAULTS_KEY`); so is every velocity
sample that gave no state, and why (:data:`LOSSES_KEY`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import os
import shutil
import sys
import time

from gyro_platform.bag.chunks import INDEX_HEAD, MAX_CHANNELS, message_indexes
from gyro_platform.bag.data_section import DataSection, MESSAGE_HEAD, RECORD_HEAD
from gyro_platform.bag.interrupt import finish_incomplete, StopSignals
from gyro_platform.bag.reader import BagInfo, BagReader, BagReadError, file_metadata
from gyro_platform.bag.schemas import full_definition, SchemaError
from gyro_platform.bag.writer import (BagExistsError, ChunkWriter, DEFAULTS_KEY, INCOMPLETE_KEY,
                                      LOG_OFFSET_KEY, LOSSES_KEY, PARAMETERS_KEY, REPAIRED_KEY)
from gyro_platform.core.gate import ACCELERATION, COUNTERS, FIX, Gate, OTHER, REJECTIONS, VELOCITY
from gyro_platform.node_parameters import (core_params, gate_values, imu_covariances,
                                           input_frame_names, node_values)
from gyro_platform.pipeline import input_decoders, output_frames
from gyro_platform.wire.cdr import heading_rotation, input_frames, message_size
from gyro_platform.wire.chunk_builder import build_chunk
from gyro_platform.wire.chunk_decoder import ChunkDecoder, Events
from gyro_platform.wire.inputs import (accepted_types, canonical_type, input_layout, INPUT_NAMES,
                                       VELOCITY_INPUT_OF_TYPE)
from gyro_platform.wire.outputs import OUTPUT_QOS, OUTPUTS, TF_TOPIC
from gyro_platform.wire.topics import ACCELERATION_TYPE, FIX_TYPE, ODOMETRY_TYPE
import numpy as np
import yaml

# the topics of a state's messages in the output, in the order of their encoder's messages
OUTPUT_TOPICS = tuple(out.bag_topic for out in OUTPUTS)
DEFAULT_TOPICS = {VELOCITY: '/base/velocity', ACCELERATION: '/base/acceleration',
                  FIX: '/base/fix'}
# the input's /tf, copied apart from the platform's (a robot's tree would mix with ours)
INPUT_TF_TOPIC = '/input/tf'
# log time - stamp of the first velocity sample beyond this: another clock (sim time)
SAME_CLOCK_NS = 60 * 1_000_000_000
# custom_data keys: the outputs' log time offset (ns, when shifted), the samples lost and why


class ReplayInterrupted(KeyboardInterrupt):
    """The replay was interrupted; ``path`` holds the partial output, marked incomplete."""

    def __init__(self, path: str | None, done: int, total: int):
        super().__init__(f'interrupted after {done} of {total} input messages; the partial '
                         f'output is {path} (marked incomplete)' if path else
                         'interrupted before the replay began: no output written')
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
    defaults: list = field(default_factory=list)  # defaults taken for missing data, a line
    losses: list = field(default_factory=list)    # velocity samples without a state, why
    velocity_declared: int = 0      # velocity messages the input's summary counts
    velocity_read: int = 0          # velocity messages the data section gave
    log_offset_ns: int = 0          # added to the outputs' stamps for their log times
    renamed: dict = field(default_factory=dict)   # input topic -> its name in the output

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
        lines += [f'  lost: {line}' for line in self.losses]
        lines += [f'  default: {line}' for line in self.defaults]
        return '\n'.join(lines)

    def account(self, velocity_topic: str, repaired: dict | None = None) -> None:
        """
        Say how many velocity samples gave no state, and why (:attr:`losses`).

        The samples expected are the most of: those the input's summary counts, those its
        data section gave, and those its file held before ``bag repair`` rebuilt it
        (``repaired``: topic -> (kept, held), from :data:`~gyro_platform.bag.writer.
        REPAIRED_KEY`).  Messages on channels the file never declares are said as well:
        their topic is unknown, so velocity samples among them cannot be counted.
        """
        kept, held = (repaired or {}).get(velocity_topic, (0, 0))
        expected = max(self.velocity_declared, self.velocity_read, held)
        if self.states < expected:
            why = []
            if held > kept:
                why.append(f'{held - kept} were lost when bag repair rebuilt the input')
            if self.velocity_declared > self.velocity_read:
                why.append(f'{self.velocity_declared - self.velocity_read} the summary counts '
                           'are not in the data section (damaged or zeroed records)')
            if self.undecodable.get(velocity_topic):
                why.append(f'{self.undecodable[velocity_topic]} do not decode')
            rejected = {k: self.counters.get(k, 0) for k in REJECTIONS if self.counters.get(k)}
            if rejected:
                why.append('the gate rejected '
                           + ', '.join(f'{k}={v}' for k, v in rejected.items()))
            self.losses.append(f'{expected - self.states} of {expected} velocity samples gave '
                               f"no platform state: {'; '.join(why) or 'held by the gate'}")
        if self.unknown_channel:
            self.losses.append(f'{self.unknown_channel} message(s) on channels the file never '
                               'declares were not read: velocity samples among them (their '
                               'topic is unknown) gave no state')


def _offered_qos(text: str) -> list | None:
    """Read a channel's offered_qos_profiles YAML: a list, or None if empty or unreadable."""
    try:
        qos = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return None
    return qos if isinstance(qos, list) and qos else None


def input_types(info: BagInfo, path: str, topics: dict[int, str],
                named: frozenset = frozenset((VELOCITY,))) -> dict[int, str]:
    """
    Detect the message type of each base-motion topic of a bag; return gate kind -> type.

    Every type :data:`gyro_platform.wire.inputs.INPUT_LAYOUTS` takes is accepted (the velocity
    as TwistStamped, TwistWithCovarianceStamped or Odometry).  The velocity topic, and every
    topic of ``named`` (the kinds the user named), must be in the bag; an acceleration or fix
    topic left at its default that the summary does not list gets the node's type
    (AccelStamped, NavSatFix), for messages its data section may still hold.

    Raises
    ------
    BagReadError
        The topics coincide, a named topic is missing (one line naming the topics there), or
        a topic has a type its input does not take (naming the topic, its type and the
        accepted ones).

    """
    velocity, acceleration, fix = topics[VELOCITY], topics[ACCELERATION], topics[FIX]
    if len({velocity, acceleration, fix}) != 3:
        raise BagReadError(f'the velocity, acceleration and fix topics must differ, got '
                           f'{velocity}, {acceleration}, {fix}')
    for kind in (VELOCITY, ACCELERATION, FIX):
        if (kind == VELOCITY or kind in named) and topics[kind] not in info.topics:
            raise BagReadError(f"{path}: no {INPUT_NAMES[kind]} topic '{topics[kind]}' "
                               f"(topics: {', '.join(info.topics) or 'none'}); use "
                               f'--{INPUT_NAMES[kind]}-topic')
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
           velocity_topic: str = DEFAULT_TOPICS[VELOCITY],
           acceleration_topic: str | None = None, fix_topic: str | None = None,
           tf: bool = True, progress=True) -> ReplaySummary:
    """
    Replay ``input_path`` through the node's gate and simulator into a new bag ``output_path``.

    Parameters
    ----------
    input_path, output_path
        The input bag (folder or .mcap) and the new output bag folder.
    params
        Node parameter values (``gyro_platform.node_parameters.NODE_PARAMETERS``: the
        simulator's, the gate's limits, ``frame_id``, ``odometry_heading``), e.g. from
        :func:`gyro_platform.node_parameters.load_params_file`; missing ones take the node's
        defaults
        (those that matter for the bag are said: :attr:`ReplaySummary.defaults`).
        ``velocity_input`` is not read: the type of the velocity topic in the bag says it
        (the output's stored parameters carry the detected one).
    velocity_topic, acceleration_topic, fix_topic
        The base-motion topics of the input bag; each one's message type is detected from
        the bag (:func:`input_types`).  A topic given (not None) must be in the bag; None
        takes ``/base/acceleration`` or ``/base/fix``, and their absence is said.
    tf
        Write ``/tf`` (tf2_msgs/msg/TFMessage, ``frame_id`` -> ``platform_frame_id``, one per
        state) beside ``/platform/*``; the input's ``/tf`` then goes to
        :data:`INPUT_TF_TOPIC`.
    progress
        True: a progress bar on stderr (only when it is a terminal); or a function called
        after each input chunk with (messages read, messages the summary counts).

    Raises
    ------
    BagReadError
        Missing, truncated or corrupt input, a named topic not in it, or a base-motion topic
        of a type not taken.
    BagExistsError, BagWriteError
        The output exists or cannot be created.
    ParameterError
        An invalid parameter value.
    ReplayInterrupted
        On Ctrl-C or SIGTERM: the partial output is kept as ``<output>.incomplete``.

    """
    given = dict(params or {})
    values = node_values(params)
    named = frozenset(k for k, t in ((ACCELERATION, acceleration_topic), (FIX, fix_topic))
                      if t is not None)
    topics = {VELOCITY: velocity_topic,
              ACCELERATION: acceleration_topic or DEFAULT_TOPICS[ACCELERATION],
              FIX: fix_topic or DEFAULT_TOPICS[FIX]}
    output = os.path.abspath(os.fspath(output_path)).rstrip(os.sep)
    with StopSignals() as stop:
        reader = BagReader(input_path)
        info = reader.info()
        types = input_types(info, str(input_path), topics, named)
        values['velocity_input'] = VELOCITY_INPUT_OF_TYPE[types[VELOCITY]]
        for taken in (output, output + '.partial'):
            if os.path.lexists(taken):
                raise BagExistsError(f'{taken} already exists; outputs are never overwritten')
        if stop.signal is not None:
            raise ReplayInterrupted(None, 0, info.message_count)
        gate = Gate(core_params(values), gate_values(values))
        summary = ReplaySummary(str(input_path), output)
        summary.defaults = _defaults(info, topics, types, values, given)
        incomplete = reader.custom_data().get(INCOMPLETE_KEY)
        if incomplete:
            summary.defaults.insert(0, f'the input is marked incomplete ({incomplete}): its '
                                       'end is missing')
        writer = ChunkWriter(output + '.partial', name=os.path.basename(output))
        writer.custom_data[PARAMETERS_KEY] = yaml.safe_dump(values, sort_keys=True)
        try:
            _run(reader, info, gate, writer, topics, types, values, tf, summary, progress,
                 stop)
        except _Stopped:
            _notes_into(writer, summary)
            kept = finish_incomplete(writer, output + '.partial', output,
                                     f'interrupted after {summary.messages} of '
                                     f'{info.message_count} input messages')
            raise ReplayInterrupted(kept, summary.messages, info.message_count) from None
        except BaseException:
            writer.close()
            shutil.rmtree(output + '.partial', ignore_errors=True)
            raise
        summary.account(velocity_topic, _repaired(reader))
        if summary.counters.get('vertical_motion'):
            summary.defaults.append(
                f"vertical motion dropped: {summary.counters['vertical_motion']} velocity "
                f'samples with |v_up| up to {gate.max_vertical_speed:.3g} m/s; the pivot moves '
                'on the sphere (the up component is not used)')
        _notes_into(writer, summary)
        writer.custom_data['gyro_platform.counters'] = yaml.safe_dump(summary.counters)
        writer.close()
        if writer.failed:
            shutil.rmtree(output + '.partial', ignore_errors=True)
            raise OSError(f'output {output}: {writer.error}')
        os.rename(output + '.partial', output)
    return summary


def _defaults(info: BagInfo, topics: dict, types: dict, values: dict, given: dict) -> list:
    """Return the defaults the replay takes because the bag lacks data, one line each."""
    def said(name):
        return (f'{name} {values[name]:g} deg '
                f"({'from the parameters' if name in given else 'the default'})")
    lines = []
    if not info.topics.get(topics[FIX], None) or not info.topics[topics[FIX]].count:
        lines.append(f'no fixes on {topics[FIX]}: the track starts at '
                     f"{said('initial_latitude')}, {said('initial_longitude')}")
    if not info.topics.get(topics[ACCELERATION], None) or \
            not info.topics[topics[ACCELERATION]].count:
        lines.append(f'no acceleration on {topics[ACCELERATION]}: the simulator estimates it '
                     'from the velocity samples')
    if types[VELOCITY] == ODOMETRY_TYPE and 'odometry_heading' not in given:
        lines.append(f'odometry on {topics[VELOCITY]}: its odom frame taken as ENU turned by '
                     f"{said('odometry_heading')}")
    return lines


def _repaired(reader: BagReader) -> dict:
    """
    Return topic -> (kept, held) of an input ``bag repair`` rebuilt, or {}.

    From the rebuilt files' own Metadata records (:data:`REPAIRED_KEY`: a single ``.mcap``
    repaired has no metadata.yaml of its own), else from metadata.yaml's custom_data.
    """
    lost: dict[str, tuple[int, int]] = {}
    try:
        for file in reader.files:
            for record in file_metadata(file, REPAIRED_KEY):
                for topic, text in record.items():
                    kept, held = (int(x) for x in str(text).split())
                    k0, h0 = lost.get(topic, (0, 0))
                    lost[topic] = (k0 + kept, h0 + held)
        if lost:
            return lost
        data = yaml.safe_load(reader.custom_data().get(REPAIRED_KEY, '')) or {}
        return {str(k): (int(v[0]), int(v[1])) for k, v in data.items()}
    except (BagReadError, yaml.YAMLError, AttributeError, TypeError, ValueError, IndexError,
            KeyError):
        return {}


def _notes_into(writer: ChunkWriter, summary: ReplaySummary) -> None:
    """Keep the defaults, the losses and the log time offset in the output's custom_data."""
    if summary.defaults:
        writer.custom_data[DEFAULTS_KEY] = '\n'.join(summary.defaults)
    if summary.losses:
        writer.custom_data[LOSSES_KEY] = '\n'.join(summary.losses)
    if summary.log_offset_ns:
        writer.custom_data[LOG_OFFSET_KEY] = str(summary.log_offset_ns)


class _Stopped(Exception):
    """SIGINT or SIGTERM during a replay (seen between chunks)."""


def _log_offset(ev, summary: ReplaySummary) -> int | None:
    """
    Return the outputs' log time - stamp: 0 on one clock, else the input's; None: no sample.

    The median of log time - stamp over the first chunk holding velocity samples (one bad
    stamp does not move it); within :data:`SAME_CLOCK_NS` the clocks are one (0).
    """
    velocity = np.flatnonzero(ev.kind[:ev.count] == VELOCITY)
    if not len(velocity):
        return None
    logs = ev.log[velocity].view(np.uint64).astype(object)   # exact: uint64 log times
    diffs = sorted(int(a) - int(b) for a, b in zip(logs, ev.ns[velocity]))
    offset = diffs[len(diffs) // 2]
    if abs(offset) <= SAME_CLOCK_NS:
        return 0
    summary.defaults.append(
        f"the input's log times are {offset / 1e9:.3f} s from its velocity stamps (sim time "
        "or a re-recording): the outputs are logged on the input's log clock, at stamp + "
        "that offset; their header stamps are the samples'")
    return offset


def _run(reader: BagReader, info: BagInfo, gate: Gate, writer: ChunkWriter, topics: dict,
         types: dict, values: dict, tf: bool, summary: ReplaySummary,
         progress, stop: StopSignals) -> None:
    rot = heading_rotation(values['odometry_heading'])
    frames = input_frames(*input_frame_names(values))      # as the node takes them
    decoders = input_decoders(types, rot, frames)      # as the node decodes them
    kinds = {topics[kind]: (kind, dec.layout) for kind, dec in decoders.items()}
    fallback = {kind: dec.foreign for kind, dec in decoders.items()}
    # what this replay writes replaces the input's: the platform topics, and /tf when the
    # input is a bag of ours (a replay's output, or the node's recording: it holds
    # /platform/*); a robot's /tf is copied apart, as INPUT_TF_TOPIC
    replaced = {out.bag_topic for out in OUTPUTS if out.published}
    of_ours = PARAMETERS_KEY in reader.custom_data() or any(t in info.topics for t in replaced)
    if TF_TOPIC in info.topics and of_ours:
        replaced.add(TF_TOPIC)
    summary.replaced = replaced
    summary.velocity_declared = info.topics[topics[VELOCITY]].count
    copy_ids: dict[str, int] = {}        # input topic -> its channel in the output
    for t in info.topics.values():
        if t.name in replaced:
            continue
        name = t.name
        if tf and name == TF_TOPIC:
            name = INPUT_TF_TOPIC
            n = 0
            while name in info.topics:
                n += 1
                name = f'{INPUT_TF_TOPIC}_{n}'
            summary.renamed[t.name] = name
        try:
            copy_ids[t.name] = writer.add_topic(name, t.type, _offered_qos(t.offered_qos),
                                                t.definition, t.type_hash)
        except SchemaError as err:       # no definition here nor in the bag
            summary.uncopied_why[t.name] = str(err)
    ours: dict[int, int] = {}            # output message -> its channel in the output
    for out in OUTPUTS:
        if out.published:
            ours[out.message] = writer.add_topic(out.bag_topic, out.msg_type, OUTPUT_QOS)
        elif tf:
            try:
                ours[out.message] = writer.add_topic(out.bag_topic, out.msg_type, OUTPUT_QOS,
                                                     full_definition(out.msg_type,
                                                                     out.definition))
            except ValueError as err:            # another /tf of another type in the output
                summary.tf_skipped = f'/tf not written: {err}'
    builder = _ChunkBuilder(writer, values, np.array([ours.get(out.message, -1)
                                                      for out in OUTPUTS]),
                            len(copy_ids) + len(ours))
    bar = _progress_bar(info.message_count, progress)
    t0 = time.perf_counter()
    try:
        summary.summary_count = info.message_count
        for file in reader.files:
            decoder = ChunkDecoder(kinds, fallback, file, rot, frames)
            chan_out = np.full(MAX_CHANNELS, -1, dtype=np.int64)
            velocity_chan = np.zeros(MAX_CHANNELS, dtype=bool)
            section = DataSection(file)
            for records in section.buffers():
                if stop.signal is not None:
                    raise _Stopped()
                ev = decoder.decode(records)
                for cid, topic in decoder.topic_of.items():
                    chan_out[cid] = -1 if topic in replaced else copy_ids.get(topic, -1)
                    velocity_chan[cid] = topic == topics[VELOCITY]
                chans = ev.chan[:ev.count]
                summary.velocity_read += int(np.count_nonzero(
                    velocity_chan[np.maximum(chans, 0)] & (chans >= 0)))
                summary.input_samples += int(np.count_nonzero(ev.kind[:ev.count] != OTHER))
                if builder.log_offset is None:
                    builder.log_offset = _log_offset(ev, summary)
                released = gate.feed(ev.kind, ev.ns, ev.vals, ev.count)
                builder.write(ev, chan_out, released)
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
                elif callable(progress):
                    progress(summary.messages, info.message_count)
            if section.unexpected:
                summary.skipped.append(section.unexpected_text())
            summary.unknown_channel += decoder.unknown_channel
            for topic, n in decoder.undecodable.items():
                summary.undecodable[topic] = summary.undecodable.get(topic, 0) + n
        if stop.signal is not None:
            raise _Stopped()
        released = gate.flush()
        builder.write(None, np.full(1, -1, dtype=np.int64), released)
        summary.states += released.count
    finally:
        summary.log_offset_ns = builder.log_offset or 0
        summary.wall_s = time.perf_counter() - t0
        summary.counters = gate.counters
        if bar is not None:
            bar.close()


class _ChunkBuilder:
    """One output chunk per input chunk: the copied inputs and the states' messages."""

    def __init__(self, writer: ChunkWriter, values: dict, out_channels: np.ndarray,
                 n_channels: int):
        self.writer = writer
        self.frames = output_frames(values)
        self.cov = np.array(imu_covariances(values))
        self.out_channels = out_channels.astype(np.int64)
        self.n_channels = n_channels
        self.log_offset: int | None = None    # outputs' log time - stamp (None: not yet known)
        lens = [len(f) for f in self.frames]
        self.per_state = sum(MESSAGE_HEAD + message_size(out.message, lens) for out in OUTPUTS)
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
        copy_bytes = int((ev.length[ev.rec[:n]][copied] + RECORD_HEAD).sum())
        out = np.empty(copy_bytes + released.count * self.per_state, dtype=np.uint8)
        m_cap = int(copied.sum()) + len(self.out_channels) * released.count
        idx_chan = np.empty(m_cap, dtype=np.int64)
        idx_log = np.empty(m_cap, dtype=np.int64)
        idx_off = np.empty(m_cap, dtype=np.int64)
        size, m = build_chunk(ev.buf, ev.off, ev.length, ev.rec, ev.chan, ev.log, n, chan_out,
                              released.event, released.ns, released.rows, released.count,
                              self.out_channels, self.frames, self.cov, out,
                              idx_chan, idx_log, idx_off, self.log_offset or 0)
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


def _progress_bar(total: int, enabled):
    if enabled is not True or not sys.stderr.isatty():
        return None
    from tqdm import tqdm   # optional: only for a terminal
    return tqdm(total=total, unit='msg', unit_scale=True, file=sys.stderr, mininterval=0.5,
                desc='replay')


__all__ = ['COUNTERS', 'ReplayInterrupted', 'ReplaySummary', 'replay']
