"""
Track tables in: a CSV of times, positions and speeds -> an input bag for ``replay``.

``gyro-platform import FILE.csv -o BAG`` (:mod:`gyro_platform.commands.import_track`) runs
:func:`import_track`.  The table is read whole with the standard library ``csv`` module,
checked row by row, and only then written, so a table that cannot be imported leaves no bag.

Columns (names matched case-insensitively; ``--column NAME=HEADER`` maps others):

``time``
    seconds (a decimal number, e.g. Unix time ``1714564800.25``), or ISO 8601
    (``2024-05-01T12:00:00.25Z``, ``2024-05-01 12:00:00``); ISO times without a zone are UTC,
    ones with an offset are converted to UTC; fractional seconds to the nanosecond.
``latitude``, ``longitude``
    degrees (WGS 84 as logged; the simulator puts them on its sphere).
``velocity_east``, ``velocity_north``, or ``ground_speed`` with ``track``
    the Earth-relative velocity: ENU components, or the speed with the track angle in degrees
    clockwise from north (east = s sin(track), north = s cos(track)).  Speeds are in
    ``speed_unit`` (m/s, kn, km/h).  With both pairs present, the ENU components are used.

Output: ``/base/velocity`` (geometry_msgs/msg/TwistStamped, ``twist.linear`` = (east, north,
0) m/s, frame ``enu``) and ``/base/fix`` (sensor_msgs/msg/NavSatFix, STATUS_FIX, altitude NaN =
unknown), stamps from the table, log time = stamp, reliable QoS.  No acceleration topic: the
simulator estimates the acceleration from the velocity samples (see the README).

Rows (row numbers are the file's line numbers, the header is row 1) are never reordered:

* a row earlier than the last kept one is left out (``out of order``);
* a row at the time of a kept row is merged into it when it only adds values the kept row
  lacks (a position row and a velocity row of one instant), else left out: ``duplicate``
  (the same values) or ``repeated time`` (different values; the first row wins);
* an empty time, or a value that does not parse, is not finite or is out of range, leaves the
  row out (``missing time``, ``bad time``, ``bad value``), and so does a row without velocity
  and position (``no data``);
* a row with a position but no velocity gives a fix only (``no velocity``), one with a
  velocity but no position a velocity sample only (``no position``); both are reported.

Every problem with the input as a whole raises :class:`TrackError` (one line).
"""
from __future__ import annotations

import calendar
import csv
from dataclasses import dataclass, field
import datetime
import decimal
import io
import math
import os
import re
import shutil

NS_PER_S = 1_000_000_000
MAX_NS = (2 ** 31 - 1) * NS_PER_S + NS_PER_S - 1   # builtin_interfaces/Time.sec is int32
VELOCITY_TOPIC = '/base/velocity'
FIX_TOPIC = '/base/fix'
FRAME_ID = 'enu'
# a speed in the unit times num / den is m/s (1 kn = 1852 m/h): (num, den), exact integers
SPEED_UNITS = {'m/s': (1, 1), 'kn': (1852, 3600), 'km/h': (1000, 3600)}
COLUMNS = ('time', 'latitude', 'longitude', 'velocity_east', 'velocity_north', 'ground_speed',
           'track')
# cells read as "no value" (besides an empty one): what CSV writers put for NaN/None
MISSING = frozenset(('nan', 'null', 'none', 'na', 'n/a'))
# reasons a row is left out, and the two that keep part of it, in the order they are reported
LEFT_OUT = ('missing time', 'bad time', 'bad value', 'no data', 'duplicate', 'repeated time',
            'out of order')
PARTIAL = ('no velocity', 'no position')
_ISO = re.compile(r'(\d{4})-(\d{2})-(\d{2})[T ](\d{2}):(\d{2}):(\d{2})(?:[.,](\d+))?'
                  r'\s*(Z|UTC|[+-]\d{2}(?::?\d{2})?)?', re.IGNORECASE)


class TrackError(ValueError):
    """The table cannot be imported; ``str`` is one line saying why."""


@dataclass
class Problem:
    """One row left out, or kept in part: its row number, the reason and what was found."""

    row: int
    reason: str
    detail: str

    def text(self) -> str:
        """Return the warning line (without the program prefix)."""
        kept = {'no velocity': 'fix only', 'no position': 'velocity only'}.get(self.reason)
        what = f'kept as {kept}' if kept else 'left out'
        return f'row {self.row}: {what} ({self.reason}): {self.detail}'


@dataclass
class _Sample:
    row: int
    ns: int
    lat: float | None
    lon: float | None
    east: float | None
    north: float | None

    def values(self) -> tuple:
        return self.lat, self.lon, self.east, self.north


@dataclass
class ImportSummary:
    """What :func:`import_track` did: counts by reason, the time span, the source columns."""

    input: str  # noqa: A003 -- a dataclass field (the table), not a shadowed builtin
    output: str
    velocity_from: str
    rows: int = 0
    velocity_samples: int = 0
    fixes: int = 0
    merged: int = 0
    start_ns: int = 0
    end_ns: int = 0
    longest_interval_s: float = 0.0
    longest_interval_after_row: int = 0
    problems: list = field(default_factory=list)

    def count(self, reason: str) -> int:
        """Return how many rows were reported for ``reason``."""
        return sum(1 for p in self.problems if p.reason == reason)

    @property
    def left_out(self) -> int:
        """Rows of which nothing was written."""
        return sum(1 for p in self.problems if p.reason in LEFT_OUT)

    @property
    def written(self) -> int:
        """Rows written, wholly or in part (a merged row counts once, with its first row)."""
        return self.rows - self.left_out - self.merged

    def text(self) -> str:
        """Return the summary printed at the end of ``gyro-platform import``."""
        span = (self.end_ns - self.start_ns) / NS_PER_S
        lines = [f'imported {self.input} -> {self.output}',
                 f'  velocity from {self.velocity_from}',
                 f'  rows: {self.rows} read, {self.written} written, {self.left_out} left out'
                 + (f', {self.merged} merged into a row of the same time' if self.merged
                    else ''),
                 f'  {VELOCITY_TOPIC}: {self.velocity_samples} samples; {FIX_TOPIC}: '
                 f'{self.fixes} fixes',
                 f'  time: {_iso(self.start_ns)} .. {_iso(self.end_ns)} ({span:.3f} s)']
        out = [f'{self.count(r)} {r}' for r in LEFT_OUT if self.count(r)]
        if out:
            lines.append('  left out: ' + ', '.join(out))
        part = [f'{self.count(r)} {r}' for r in PARTIAL if self.count(r)]
        if part:
            lines.append('  kept in part: ' + ', '.join(part))
        if self.velocity_samples > 1:
            lines.append(f'  longest step between velocity samples: '
                         f'{self.longest_interval_s:.3f} s (after row '
                         f'{self.longest_interval_after_row})')
        return '\n'.join(lines)


def _iso(ns: int) -> str:
    """Return a stamp (ns since the epoch) as ISO 8601 UTC, fractional digits as needed."""
    t = datetime.datetime.fromtimestamp(ns // NS_PER_S, datetime.timezone.utc)
    fraction = f'{ns % NS_PER_S:09d}'.rstrip('0')
    return t.strftime('%Y-%m-%dT%H:%M:%S') + (f'.{fraction}' if fraction else '') + 'Z'


def parse_time(text: str) -> int:
    """
    Return a table time as int64 nanoseconds since the Unix epoch (UTC).

    ``text`` is seconds (a decimal number, rounded to the nanosecond) or ISO 8601 date and
    time, ``T`` or a space between them, optional fractional seconds (``.`` or ``,``) and an
    optional zone (``Z``, ``UTC``, ``+HH:MM``, ``+HHMM``, ``+HH``); no zone means UTC.

    Raises
    ------
    ValueError
        If it is neither, or not within 1970-01-01 .. 2038-01-19 (ROS stamps: uint32 ns,
        int32 s, and bag log times are unsigned).

    """
    text = text.strip()
    match = _ISO.fullmatch(text)
    if match:
        year, month, day, hour, minute, second = (int(g) for g in match.groups()[:6])
        fraction, zone = match.group(7) or '', match.group(8)
        try:
            seconds = calendar.timegm(datetime.datetime(year, month, day, hour, minute,
                                                        second).timetuple())
        except ValueError:
            raise ValueError(f'not a valid date and time: {text!r}') from None
        offset = 0
        if zone and zone.upper() not in ('Z', 'UTC'):
            digits = zone[1:].replace(':', '')
            offset = (int(digits[:2]) * 60 + int(digits[2:] or 0)) * 60
            offset = -offset if zone[0] == '-' else offset
        ns = (seconds - offset) * NS_PER_S + _fraction_ns(fraction)
    else:
        try:
            value = decimal.Decimal(text)
        except decimal.InvalidOperation:
            raise ValueError(f'neither seconds nor ISO 8601: {text!r}') from None
        if not value.is_finite():
            raise ValueError(f'not a finite number of seconds: {text!r}')
        ns = int((value * NS_PER_S).to_integral_value(decimal.ROUND_HALF_EVEN))
    if not 0 <= ns <= MAX_NS:
        raise ValueError(f'{text!r} is outside 1970-01-01 .. 2038-01-19 (ROS stamps)')
    return ns


def _fraction_ns(digits: str) -> int:
    """Return the nanoseconds of a fractional-seconds digit string, rounded half to even."""
    if not digits:
        return 0
    value = decimal.Decimal('0.' + digits) * NS_PER_S
    return int(value.to_integral_value(decimal.ROUND_HALF_EVEN))


def _number(text: str) -> float | None:
    """Return a cell as a float; None for an empty cell or a NaN/None marker."""
    text = text.strip()
    if not text or text.lower() in MISSING:
        return None
    value = float(text)                          # ValueError for what is not a number
    if not math.isfinite(value):
        raise ValueError(f'{text!r} is not finite')
    return value


def parse_columns(specs) -> dict[str, str]:
    """
    Return the column renames ``{name: header}`` of ``--column NAME=HEADER`` options.

    Raises
    ------
    TrackError
        For a spec without ``=``, an unknown NAME or a NAME given twice.

    """
    renames: dict[str, str] = {}
    for spec in specs or ():
        name, sep, header = spec.partition('=')
        name, header = name.strip(), header.strip()
        if not sep or not name or not header:
            raise TrackError(f'--column {spec!r}: expected NAME=HEADER, e.g. '
                             'ground_speed=groundspeed')
        if name not in COLUMNS:
            raise TrackError(f"--column {spec!r}: unknown column '{name}' (columns: "
                             f"{', '.join(COLUMNS)})")
        if name in renames:
            raise TrackError(f"--column: '{name}' given twice")
        renames[name] = header
    return renames


def _read_rows(path: str):
    """Return (header, [(row number, cells)]) of a CSV file; blank lines are skipped."""
    try:
        with open(path, encoding='utf-8-sig', newline='') as f:
            text = f.read()
    except IsADirectoryError:
        raise TrackError(f'{path} is a folder, not a CSV file') from None
    except UnicodeDecodeError:
        raise TrackError(f'{path}: not a text file (not UTF-8): expected a CSV table') \
            from None
    except OSError as err:
        raise TrackError(f'cannot read {path}: {err.strerror or err}') from None
    if '\0' in text:
        raise TrackError(f'{path}: not a text file (NUL bytes): expected a CSV table')
    if not text.strip():
        raise TrackError(f'{path} is empty: expected a header line (time, latitude, '
                         'longitude, ...) and rows')
    first_line = next(line for line in text.splitlines() if line.strip())
    # the delimiter the header uses most: comma (the default), semicolon or tab
    delimiter = max(',;\t', key=lambda d: (first_line.count(d), d == ','))
    reader = csv.reader(io.StringIO(text, newline=''), delimiter=delimiter)
    rows, header, line = [], None, 1
    try:
        for cells in reader:
            first, line = line, reader.line_num + 1   # the row's first line, the next one's
            if not any(c.strip() for c in cells):
                continue
            if header is None:
                header = (first, cells)
            else:
                rows.append((first, cells))
    except csv.Error as err:
        raise TrackError(f'{path}: not a CSV table (line {line}: {err})') from None
    return header, rows


def _columns(path: str, header: list[str], renames: dict[str, str]):
    """Map each column name to its index; decide the velocity source."""
    names = [h.strip() for h in header]
    lower = [n.lower() for n in names]
    for i, n in enumerate(lower):
        if n and lower.index(n) != i:
            raise TrackError(f"{path}: header names the column '{names[i]}' twice")
    index: dict[str, int] = {}
    for name in COLUMNS:
        wanted = renames.get(name, name).lower()
        if wanted in lower:
            index[name] = lower.index(wanted)
        elif name in renames:
            raise TrackError(f"{path}: no column '{renames[name]}' (given by --column "
                             f"{name}={renames[name]}); header: {', '.join(names)}")

    def need(*wanted):
        missing = [n for n in wanted if n not in index]
        if missing:
            raise TrackError(f"{path}: missing column{'s' if len(missing) > 1 else ''} "
                             f"{', '.join(missing)} (header: {', '.join(names)}); map other "
                             'names with --column NAME=HEADER')
    need('time', 'latitude', 'longitude')
    if 'velocity_east' in index or 'velocity_north' in index:
        need('velocity_east', 'velocity_north')
        return index, 'enu'
    if 'ground_speed' in index or 'track' in index:
        need('ground_speed', 'track')
        return index, 'speed_track'
    raise TrackError(f'{path}: no velocity columns: expected velocity_east and '
                     f"velocity_north, or ground_speed and track (header: {', '.join(names)})"
                     '; map other names with --column NAME=HEADER')


def _parse_row(row: int, cells: list[str], index: dict[str, int], source: str,
               unit: tuple[int, int], width: int):
    """Return a :class:`_Sample`, or the :class:`Problem` that leaves the row out."""
    def cell(name):
        i = index[name]
        return cells[i] if i < len(cells) else ''

    if len(cells) > width:
        return Problem(row, 'bad value', f'{len(cells)} fields, the header has {width}')
    raw_time = cell('time').strip()
    if not raw_time:
        return Problem(row, 'missing time', 'the time is empty')
    try:
        ns = parse_time(raw_time)
    except ValueError as err:
        return Problem(row, 'bad time', str(err))
    names = ('latitude', 'longitude') + (
        ('velocity_east', 'velocity_north') if source == 'enu' else ('ground_speed', 'track'))
    values = {}
    for name in names:
        try:
            values[name] = _number(cell(name))
        except ValueError:
            return Problem(row, 'bad value', f'{name} {cell(name).strip()!r} is not a finite '
                           'number')
    lat, lon = values['latitude'], values['longitude']
    if lat is not None and not -90.0 <= lat <= 90.0:
        return Problem(row, 'bad value', f'latitude {lat!r} is not within [-90, 90] deg')
    if lon is not None and not -180.0 <= lon <= 360.0:
        return Problem(row, 'bad value', f'longitude {lon!r} is not within [-180, 360] deg')
    if (lat is None) != (lon is None):
        lat = lon = None                         # half a position is no position
    num, den = unit
    east = north = None
    if source == 'enu':
        if values['velocity_east'] is not None and values['velocity_north'] is not None:
            east = values['velocity_east'] * num / den
            north = values['velocity_north'] * num / den
    else:
        speed, track = values['ground_speed'], values['track']
        if speed is not None and speed < 0.0:
            return Problem(row, 'bad value', f'ground_speed {speed!r} is negative')
        if speed is not None and track is not None:
            s, psi = speed * num / den, math.radians(track)
            east, north = s * math.sin(psi), s * math.cos(psi)
    if east is None and lat is None:
        return Problem(row, 'no data', 'neither a velocity nor a position')
    if lon is not None and lon > 180.0:         # 0..360 logs: to -180..180, exact otherwise
        lon -= 360.0
    return _Sample(row, ns, lat, lon, east, north)


def _merge(kept: _Sample, new: _Sample) -> str | None:
    """Merge ``new`` (same time) into ``kept`` if it only adds values; else why not."""
    pairs = list(zip(kept.values(), new.values()))
    if all(a == b for a, b in pairs):
        return 'duplicate'
    if any(a is not None and b is not None and a != b for a, b in pairs):
        return 'repeated time'
    if kept.lat is None and new.lat is not None:
        kept.lat, kept.lon = new.lat, new.lon
    if kept.east is None and new.east is not None:
        kept.east, kept.north = new.east, new.north
    return None


def read_track(path: str, speed_unit: str = 'm/s', columns: dict[str, str] | None = None):
    """
    Read and check a track table; return ``(samples, summary)`` without writing anything.

    ``samples`` are the kept rows in time order; ``summary`` an :class:`ImportSummary` with
    every row left out or kept in part (``problems``, by row).

    Raises
    ------
    TrackError
        Unreadable, empty or not a table, a missing column, an unknown unit, no usable rows.

    """
    if speed_unit not in SPEED_UNITS:
        raise TrackError(f"unknown speed unit '{speed_unit}' (one of "
                         f"{', '.join(SPEED_UNITS)})")
    path = os.fspath(path)
    header, rows = _read_rows(path)
    index, source = _columns(path, header[1], dict(columns or {}))
    velocity_from = (f'velocity_east, velocity_north [{speed_unit}]' if source == 'enu' else
                     f'ground_speed [{speed_unit}] and track [deg from north]')
    summary = ImportSummary(path, '', velocity_from, rows=len(rows))
    if not rows:
        raise TrackError(f'{path}: a header but no rows')
    kept: list[_Sample] = []
    by_time: dict[int, _Sample] = {}
    for row, cells in rows:
        sample = _parse_row(row, cells, index, source, SPEED_UNITS[speed_unit],
                            len(header[1]))
        if isinstance(sample, Problem):
            summary.problems.append(sample)
            continue
        earlier = by_time.get(sample.ns)
        if earlier is not None:
            why = _merge(earlier, sample)
            if why is None:
                summary.merged += 1
            else:
                summary.problems.append(Problem(row, why, f'time {_iso(sample.ns)} is that of '
                                                f'row {earlier.row}, kept'))
            continue
        if kept and sample.ns < kept[-1].ns:
            summary.problems.append(Problem(
                row, 'out of order', f'time {_iso(sample.ns)} is before that of row '
                f'{kept[-1].row} ({_iso(kept[-1].ns)}); rows are never reordered'))
            continue
        kept.append(sample)
        by_time[sample.ns] = sample
    for s in kept:
        if s.east is None:
            summary.problems.append(Problem(s.row, 'no velocity', 'a position but no velocity'))
        elif s.lat is None:
            summary.problems.append(Problem(s.row, 'no position', 'a velocity but no position'))
    summary.problems.sort(key=lambda p: p.row)
    velocity = [s for s in kept if s.east is not None]
    if not velocity:
        reasons = ', '.join(f'{summary.count(r)} {r}' for r in LEFT_OUT + PARTIAL
                            if summary.count(r))
        raise TrackError(f'{path}: no usable rows: none of the {len(rows)} rows has a valid '
                         f'time and velocity ({reasons})')
    summary.velocity_samples = len(velocity)
    summary.fixes = sum(1 for s in kept if s.lat is not None)
    summary.start_ns, summary.end_ns = kept[0].ns, kept[-1].ns
    for a, b in zip(velocity, velocity[1:]):
        step = (b.ns - a.ns) / NS_PER_S
        if step > summary.longest_interval_s:
            summary.longest_interval_s, summary.longest_interval_after_row = step, a.row
    return kept, summary


def write_track(samples, output: str) -> tuple[int, int]:
    """
    Write the samples into a new bag ``output``; return (velocity samples, fixes) written.

    At each stamp the fix goes first (as ``base_motion`` publishes), then the velocity.

    Raises
    ------
    BagExistsError, BagWriteError
        If ``output`` exists or cannot be created.
    OSError
        If the bag could not be written completely (it is removed).

    """
    from gyro_platform.bag.schemas import message_class
    from gyro_platform.bag.writer import BagWriter
    twist_cls = message_class('geometry_msgs/msg/TwistStamped')
    fix_cls = message_class('sensor_msgs/msg/NavSatFix')
    status_cls = message_class('sensor_msgs/msg/NavSatStatus')
    writer = BagWriter(output)
    counts = [0, 0]
    try:
        writer.add_topic(VELOCITY_TOPIC, 'geometry_msgs/msg/TwistStamped')
        writer.add_topic(FIX_TOPIC, 'sensor_msgs/msg/NavSatFix')
        twist, fix = twist_cls(), fix_cls()
        twist.header.frame_id = fix.header.frame_id = FRAME_ID
        fix.status.status = status_cls.STATUS_FIX
        fix.status.service = status_cls.SERVICE_GPS
        fix.altitude = math.nan                 # unknown (the NavSatFix convention)
        fix.position_covariance_type = fix_cls.COVARIANCE_TYPE_UNKNOWN
        for s in samples:
            sec, nanosec = divmod(s.ns, NS_PER_S)
            if s.lat is not None:
                fix.header.stamp.sec, fix.header.stamp.nanosec = sec, nanosec
                fix.latitude, fix.longitude = s.lat, s.lon
                counts[1] += writer.write(FIX_TOPIC, fix, s.ns)
            if s.east is not None:
                twist.header.stamp.sec, twist.header.stamp.nanosec = sec, nanosec
                twist.twist.linear.x, twist.twist.linear.y = s.east, s.north
                counts[0] += writer.write(VELOCITY_TOPIC, twist, s.ns)
    finally:
        writer.close()
    if writer.failed:
        shutil.rmtree(writer.bag_dir, ignore_errors=True)
        raise OSError(f'output {output}: {writer.error}')
    return counts[0], counts[1]


def import_track(path: str, output: str, speed_unit: str = 'm/s',
                 columns: dict[str, str] | None = None) -> ImportSummary:
    """
    Turn the track table ``path`` into the input bag ``output``; return the summary.

    Raises
    ------
    TrackError
        See :func:`read_track`, and an existing ``output`` (checked before reading).
    BagWriteError, OSError
        If the bag cannot be created or written.

    """
    output = os.fspath(output)
    if os.path.lexists(output):
        raise TrackError(f'{output} already exists; bags are never overwritten')
    samples, summary = read_track(path, speed_unit, columns)
    summary.output = output
    summary.velocity_samples, summary.fixes = write_track(samples, output)
    return summary


__all__ = ['ImportSummary', 'Problem', 'SPEED_UNITS', 'TrackError', 'import_track',
           'parse_columns', 'parse_time', 'read_track', 'write_track']
