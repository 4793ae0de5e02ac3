"""
What is in a bag: topics, types, counts, rates and the time range (``gyro-platform info``).

Rates are those of the data, not of the recording: per topic, 1 / the median interval
between the ``header.stamp`` of consecutive messages (robust to gaps, resets and a bag
recorded faster or slower than real time); topics whose type has no header fall back to
their log times, and the table says which was used.  Times are printed as ISO 8601 (UTC)
and as seconds.  The bag is streamed a chunk at a time (the stamps are read from each
message's first 12 bytes of CDR); only one int64 per message is kept.
"""
from __future__ import annotations

import datetime
import os
import struct
from typing import Iterator

from gyro_platform.bag.data_section import (DataSection, MESSAGE_FIELDS, MESSAGE_HEAD, OP_CHANNEL,
                                            OP_MESSAGE, OP_SCHEMA, parse_channel, parse_schema)
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.writer import INCOMPLETE_KEY
from gyro_platform.reporting.analysis import gate_counters, no_input_spans
from gyro_platform.reporting.text import input_summary
from gyro_platform.wire.topics import DIAGNOSTICS_TOPIC
import numpy as np

HEADER_TYPES = ('std_msgs/Header', 'std_msgs/msg/Header', 'Header')


def iso(ns: int) -> str:
    """ISO 8601 UTC with milliseconds, e.g. ``2025-06-01T10:00:00.123Z``."""
    t = datetime.datetime.fromtimestamp(ns // 1_000_000_000, datetime.timezone.utc)
    t = t.replace(microsecond=(ns % 1_000_000_000) // 1000)
    return t.isoformat(timespec='milliseconds').replace('+00:00', 'Z')


def has_header(schema_encoding: str, definition: bytes) -> bool:
    """Whether a ``ros2msg`` definition starts with ``std_msgs/Header header``."""
    if schema_encoding != 'ros2msg':
        return False
    for line in definition.decode('utf-8', 'replace').splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            parts = line.split()
            return len(parts) >= 2 and parts[0] in HEADER_TYPES and parts[1] == 'header'
    return False


class TopicStamps:
    """The stamps (ns) of one topic, per chunk: a list of int64 arrays; its last message."""

    def __init__(self, header: bool):
        self.header = header
        self.stamps: list[np.ndarray] = []
        self.logs: list[np.ndarray] = []
        self.undecoded = 0
        self.last: bytes | None = None      # the CDR of the last message (/diagnostics only)

    def rate(self) -> tuple[float | None, str, np.ndarray]:
        """(rate Hz or None, which times it came from, those times)."""
        use_stamps = self.header and self.undecoded == 0
        chunks = self.stamps if use_stamps else self.logs
        times = np.concatenate(chunks) if chunks else np.zeros(0, dtype=np.int64)
        steps = np.diff(times)
        steps = steps[steps > 0]
        rate = 1e9 / float(np.median(steps)) if len(steps) else None
        return rate, 'stamps' if use_stamps else 'log time', times


def _field(head: np.ndarray, at: int, dtype: str) -> np.ndarray:
    """Return the 4-byte field at byte ``at`` of each row of ``head``, as int64."""
    return np.ascontiguousarray(head[:, at:at + 4]).view(dtype)[:, 0].astype(np.int64)


def scan_stamps(files: list[str], keep_last: tuple = (DIAGNOSTICS_TOPIC,)
                ) -> dict[str, TopicStamps]:
    """Topic -> its header stamps and log times (and, for ``keep_last``, its last message)."""
    topics: dict[str, TopicStamps] = {}
    for file in files:
        schemas: dict[int, bool] = {}
        channels: dict[int, TopicStamps] = {}
        keep: set[int] = set()
        for records in DataSection(file).buffers():
            data, buf = records.data, records.buf
            op, off, length = records.op, records.off, records.length
            for r in np.flatnonzero((op == OP_SCHEMA) | (op == OP_CHANNEL)):
                try:
                    if op[r] == OP_SCHEMA:
                        sid, _, encoding, text = parse_schema(data, int(off[r]), int(length[r]))
                        schemas[sid] = has_header(encoding, text)
                    else:
                        cid, sid, topic, _, _ = parse_channel(data, int(off[r]), int(length[r]))
                        channels[cid] = topics.setdefault(topic,
                                                          TopicStamps(schemas.get(sid, False)))
                        if topic in keep_last:
                            keep.add(cid)
                except (ValueError, UnicodeDecodeError, struct.error):
                    continue          # a damaged declaration: its messages count as undeclared
            msgs = np.flatnonzero((op == OP_MESSAGE) & (length >= MESSAGE_FIELDS))
            if not msgs.size:
                continue
            o = off[msgs]
            cids = buf[o + 9].astype(np.int64) | (buf[o + 10].astype(np.int64) << 8)
            logs = np.ascontiguousarray(buf[(o + 15)[:, None] + np.arange(8)]).view('<i8')[:, 0]
            data_len = length[msgs] - MESSAGE_FIELDS
            d = o + MESSAGE_HEAD
            ok = data_len >= 12
            head = buf[np.where(ok, d, 0)[:, None] + np.arange(12)]
            little = (head[:, 0] == 0) & (head[:, 1] == 1)
            big = (head[:, 0] == 0) & (head[:, 1] == 0)
            sec = np.where(little, _field(head, 4, '<i4'), _field(head, 4, '>i4'))
            nsec = np.where(little, _field(head, 8, '<u4'), _field(head, 8, '>u4'))
            stamps = sec * 1_000_000_000 + nsec
            decodable = ok & (little | big)
            for cid in np.unique(cids):
                entry = channels.get(int(cid))
                if entry is None:
                    continue
                mine = cids == cid
                entry.logs.append(logs[mine])
                if int(cid) in keep:
                    r = int(np.flatnonzero(mine)[-1])
                    entry.last = bytes(data[int(d[r]):int(d[r]) + int(data_len[r])])
                if entry.header:
                    entry.stamps.append(stamps[mine & decodable])
                    entry.undecoded += int(np.count_nonzero(mine & ~decodable))
    return topics


def info_lines(bag: str) -> Iterator[str]:
    """Yield the lines of ``gyro-platform info``: the bag, its topics' table, what was lost."""
    reader = BagReader(bag)
    info = reader.info()
    incomplete = reader.custom_data().get(INCOMPLETE_KEY)
    if incomplete:
        yield f'INCOMPLETE BAG: {incomplete} (a partial output: its last part is missing)'
    stamps = scan_stamps(info.files)
    duration = (info.end_ns - info.start_ns) / 1e9
    path = info.path.rstrip(os.sep)
    link = f' -> {os.readlink(path)}' if os.path.islink(path) else ''
    yield f'bag:       {info.path}{link}'
    yield f"files:     {', '.join(os.path.basename(f) for f in info.files)}"
    yield f'messages:  {info.message_count}'
    yield f'start:     {iso(info.start_ns)}  ({info.start_ns / 1e9:.3f} s)  log time'
    yield f'end:       {iso(info.end_ns)}  ({info.end_ns / 1e9:.3f} s)'
    yield f'duration:  {duration:.3f} s of log time'
    rows, notes, losses = [], [], []
    for topic in info.topics.values():
        entry = stamps.get(topic.name)
        rate, source, times = entry.rate() if entry else (None, '-', np.zeros(0))
        if entry is not None and entry.undecoded:
            notes.append(f'{topic.name}: {entry.undecoded} header stamps do not decode (not '
                         'little- or big-endian CDR): rate from the log times')
        first = times.min() / 1e9 if len(times) else 0.0
        span = (times.max() - times.min()) / 1e9 if len(times) else 0.0
        missing = None
        if source == 'stamps' and rate is not None:
            # at the median rate the span holds this many samples: the rest never arrived
            missing = max(0, int(round(span * rate)) + 1 - len(np.unique(times)))
            spans = no_input_spans(times)
            if missing and spans:
                longest = max(spans, key=lambda s: s[1] - s[0])
                losses.append(f'{topic.name}: {missing} of {missing + len(np.unique(times))} '
                              f'samples missing at {rate:.6g} Hz, {len(spans)} spans without '
                              f'input, the longest {(longest[1] - longest[0]) / 1e9:.3f} s '
                              f'from {longest[0] / 1e9:.3f} s')
        rows.append((topic.name, topic.count, rate, source, first, span, missing, topic.type))
    width = max([len(r[0]) for r in rows] + [5])
    yield (f"{'topic':<{width}}  {'count':>9}  {'rate/Hz':>10}  {'from':<8}  {'first/s':>15}  "
           f"{'span/s':>11}  {'missing':>8}  type")
    for name, count, rate, source, first, span, missing, msg_type in rows:
        shown = f'{rate:10.3f}' if rate is not None else f"{'n/a':>10}"
        lost = f'{missing:>8}' if missing is not None else f"{'-':>8}"
        yield (f'{name:<{width}}  {count:>9}  {shown}  {source:<8}  {first:>15.3f}  '
               f'{span:>11.3f}  {lost}  {msg_type}')
    yield ('rate/Hz = 1 / the median interval between consecutive header stamps (from: stamps),'
           '\nor between log times for types without a header (from: log time); first/s and '
           'span/s:\nthe first of those times and the span to the last, in seconds; missing: '
           'the samples the\nspan holds at that rate less those present (never recorded).')
    for note in notes:
        yield note
    diagnostics = stamps.get(DIAGNOSTICS_TOPIC)
    counters, source = gate_counters(reader.custom_data(),
                                     diagnostics.last if diagnostics else None)
    if counters is not None:
        yield f'input gate: {input_summary(counters, source)}'
    for line in losses:
        yield f'LOST: {line}'
