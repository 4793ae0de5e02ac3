"""
Track tables in: a CSV of times, positions and speeds -> an input bag for ``replay``.

``gyro-platform import FILE.csv -o BAG`` (:mod:`gyro_platform.commands.import_track`) runs
:func:`import_track`.  The table is read whole with the standard library ``csv`` module,
checked row by row, and only then written, so a table that cannot be imported leaves no bag.

Columns (names matched case-insensitively, then the header names of AIS, OpenSky and GNSS
exports, :data:`ALIASES`; ``--column NAME=HEADER`` maps others):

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

* a fix or a velocity implying more than :data:`MAX_SPEED` or :data:`MAX_ACCELERATION` from
  the last kept one is flagged by row (``position jump``, ``implausible acceleration``), kept
  or, with ``reject_implausible``, left out.

A table whose id column (:data:`TRACK_ID_COLUMNS`) holds several ids is several tracks: one is
chosen (``track``) or each written apart (``split``).  Defaults taken (the speed unit) and
hints (knots read as m/s) are said in the summary and kept in the bag's custom_data; dropped
vertical motion is said.  Every problem with the input as a whole raises :class:`TrackError`
(one line); Ctrl-C leaves no bag that looks complete (:func:`write_track`).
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
import stat

NS_PER_S = 1_000_000_000
MAX_NS = (2 ** 31 - 1) * NS_PER_S + NS_PER_S - 1   # builtin_interfaces/Time.sec is int32
VELOCITY_TOPIC = '/base/velocity'
FIX_TOPIC = '/base/fix'
FRAME_ID = 'enu'
# a speed in the unit times num / den is m/s (1 kn = 1852 m/h): (num, den), exact integers
SPEED_UNITS = {'m/s': (1, 1), 'kn': (1852, 3600), 'km/h': (1000, 3600)}
COLUMNS = ('time', 'latitude', 'longitude', 'velocity_east', 'velocity_north', 'ground_speed',
           'track')
# the header names of common exports, per column, in the order they are tried (lower case):
# AIS (``Timestamp;Lat;Lon;SOG;COG;MMSI``, MarineCadastre ``BaseDateTime,LAT,LON,SOG,COG``),
# OpenSky state vectors (``time,icao24,lat,lon,velocity,heading,vertrate,...``: heading is the
# track over ground) and GNSS/NMEA exports (``utc``, ``speed_over_ground``, ``course``).
# A column's own name comes first; COG before heading (a ship's heading is not its track).
ALIASES = {
    'time': ('time', 'timestamp', '# timestamp', 'basedatetime', 'datetime', 'date_time',
             'utc', 'utc_time', 'time_utc', 'utctime'),
    'latitude': ('latitude', 'lat'),
    'longitude': ('longitude', 'lon', 'lng', 'long'),
    'velocity_east': ('velocity_east', 'vel_east', 'v_east'),
    'velocity_north': ('velocity_north', 'vel_north', 'v_north'),
    'ground_speed': ('ground_speed', 'groundspeed', 'sog', 'speed_over_ground', 'velocity',
                     'speed', 'gspeed'),
    'track': ('track', 'cog', 'course_over_ground', 'course', 'true_track', 'heading'),
}
# speeds whose header says the unit: AIS and NMEA give SOG in knots, OpenSky velocity in m/s
HEADER_UNITS = {'sog': ('kn', 'AIS and NMEA give SOG in knots'),
                'speed_over_ground': ('kn', 'NMEA gives the speed over ground in knots'),
                'velocity': ('m/s', "OpenSky's velocity is in m/s")}
# columns naming the vehicle a row belongs to (several in one file: several tracks)
TRACK_ID_COLUMNS = ('track_id', 'mmsi', 'icao24')
# vertical motion the import drops (the platform rides the sphere's surface): reported
VERTICAL_COLUMNS = ('velocity_up', 'vertrate', 'vertical_rate', 'baroaltitude', 'geoaltitude',
                    'altitude', 'alt', 'height')
# numeric times: seconds unless --time-unit says otherwise (ns per unit)
TIME_UNITS = {'s': NS_PER_S, 'ms': 1_000_000, 'us': 1_000, 'ns': 1}
# plausibility limits (documented in the README): a position step implying more than
# MAX_SPEED, or a velocity step more than MAX_ACCELERATION, is flagged by row
MAX_SPEED = 600.0           # m/s between consecutive fixes (above any airliner's)
MAX_ACCELERATION = 100.0    # m/s^2 between consecutive velocity samples (10 g: no crewed craft)
EARTH_RADIUS = 6_371_000.0  # m, the mean radius: distances for the plausibility check only
MAX_CELL = 64               # characters of a number cell: longer ones are bad values
# cells read as "no value" (besides an empty one): what CSV writers put for NaN/None
MISSING = frozenset(('nan', 'null', 'none', 'na', 'n/a'))
# reasons a row is left out, and the two that keep part of it, in the order they are reported
LEFT_OUT = ('missing time', 'bad time', 'bad value', 'no data', 'duplicate', 'repeated time',
            'out of order')
PARTIAL = ('no velocity', 'no position')
# implausible steps (kept and reported, or left out with reject_implausible)
FLAGGED = ('position jump', 'implausible acceleration')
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
    kept: bool = False     # a FLAGGED row: kept (reported), or left out (reject_implausible)

    def text(self) -> str:
        """Return the warning line (without the program prefix)."""
        kept = {'no velocity': 'fix only', 'no position': 'velocity only'}.get(self.reason)
        what = f'kept as {kept}' if kept else 'kept' if self.kept else 'left out'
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
    track: str | None = None     # 'column = value' of the track read from a table of several
    other_rows: int = 0          # rows of other tracks, or without an id, not read
    notes: list = field(default_factory=list)      # defaults taken, hints: said, and stored
    dropped: list = field(default_factory=list)    # vertical motion left out, per column

    def count(self, reason: str) -> int:
        """Return how many rows were reported for ``reason``."""
        return sum(1 for p in self.problems if p.reason == reason)

    @property
    def left_out(self) -> int:
        """Rows of which nothing was written."""
        return len({p.row for p in self.problems     # a row flagged twice counts once
                    if p.reason in LEFT_OUT or (p.reason in FLAGGED and not p.kept)})

    @property
    def written(self) -> int:
        """Rows written, wholly or in part (a merged row counts once, with its first row)."""
        return self.rows - self.left_out - self.merged

    def text(self) -> str:
        """Return the summary printed at the end of ``gyro-platform import``."""
        span = (self.end_ns - self.start_ns) / NS_PER_S
        lines = [f'imported {self.input} -> {self.output}']
        if self.track:
            lines.append(f'  track {self.track}' + (
                f' ({self.other_rows} rows of other tracks or without an id not read)'
                if self.other_rows else ''))
        lines += [f'  velocity from {self.velocity_from}',
                  f'  rows: {self.rows} read, {self.written} written, {self.left_out} left out'
                  + (f', {self.merged} merged into a row of the same time' if self.merged
                     else ''),
                  f'  {VELOCITY_TOPIC}: {self.velocity_samples} samples; {FIX_TOPIC}: '
                  f'{self.fixes} fixes',
                  f'  time: {_iso(self.start_ns)} .. {_iso(self.end_ns)} ({span:.3f} s)']
        out = [f'{self.count(r)} {r}' for r in LEFT_OUT if self.count(r)]
        out += [f'{n} {r}' for r in FLAGGED
                if (n := sum(1 for p in self.problems if p.reason == r and not p.kept))]
        if out:
            lines.append('  left out: ' + ', '.join(out))
        part = [f'{self.count(r)} {r}' for r in PARTIAL if self.count(r)]
        if part:
            lines.append('  kept in part: ' + ', '.join(part))
        flagged = [f'{n} {r}' for r in FLAGGED
                   if (n := sum(1 for p in self.problems if p.reason == r and p.kept))]
        if flagged:
            lines.append('  implausible, kept: ' + ', '.join(flagged) + ' (beyond '
                         f'{MAX_SPEED:g} m/s between fixes or {MAX_ACCELERATION:g} m/s^2; '
                         '--reject-implausible leaves them out)')
        if self.velocity_samples > 1:
            lines.append(f'  longest step between velocity samples: '
                         f'{self.longest_interval_s:.3f} s (after row '
                         f'{self.longest_interval_after_row})')
        if self.dropped:
            lines.append('  vertical motion dropped (the platform rides the surface): '
                         + ', '.join(self.dropped))
        lines += [f'  note: {n}' for n in self.notes]
        return '\n'.join(lines)


def _iso(ns: int) -> str:
    """Return a stamp (ns since the epoch) as ISO 8601 UTC, fractional digits as needed."""
    t = datetime.datetime.fromtimestamp(ns // NS_PER_S, datetime.timezone.utc)
    fraction = f'{ns % NS_PER_S:09d}'.rstrip('0')
    return t.strftime('%Y-%m-%dT%H:%M:%S') + (f'.{fraction}' if fraction else '') + 'Z'


def parse_time(text: str, unit: str = 's') -> int:
    """
    Return a table time as int64 nanoseconds since the Unix epoch (UTC).

    ``text`` is a decimal number in ``unit`` (:data:`TIME_UNITS`, rounded to the nanosecond)
    or ISO 8601 date and time, ``T`` or a space between them, optional fractional seconds
    (``.`` or ``,``) and an optional zone (``Z``, ``UTC``, ``+HH:MM``, ``+HHMM``, ``+HH``); no
    zone means UTC.  A number out of range in seconds that would be in range in another unit
    says so (``use --time-unit ms``).  Bounded time whatever the text (no huge exponents).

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
        per_unit = TIME_UNITS[unit]
        try:
            # float first: a huge exponent is inf at once, where Decimal arithmetic on it
            # takes seconds (or overflows); only a number of plausible size goes on exactly
            rough = float(text) if len(text) <= MAX_CELL else math.nan
            value = decimal.Decimal(text)
        except (ValueError, decimal.InvalidOperation):
            raise ValueError(f'neither a number nor ISO 8601: {text!r}'
                             if len(text) <= MAX_CELL else
                             f'a {len(text)}-character time is not a time') from None
        if not (value.is_finite() and math.isfinite(rough)):
            raise ValueError(f'not a finite number of {unit}: {text!r}')
        if not -1.0 <= rough * per_unit <= MAX_NS + 1.0:
            raise ValueError(_time_range_text(text, rough, value, unit))
        ns = int((value * per_unit).to_integral_value(decimal.ROUND_HALF_EVEN))
    if not 0 <= ns <= MAX_NS:
        raise ValueError(f'{text!r} is outside 1970-01-01 .. 2038-01-19 (ROS stamps)')
    return ns


def _time_range_text(text: str, rough: float, value: decimal.Decimal, unit: str) -> str:
    """Say that a numeric time is out of range, and which unit would put it in range."""
    what = f'{text!r} {unit} is outside 1970-01-01 .. 2038-01-19 (ROS stamps)'
    for other, per_unit in TIME_UNITS.items():
        if other != unit and 0.0 <= rough * per_unit <= MAX_NS:   # then exact, as a time
            ns = int((value * per_unit).to_integral_value(decimal.ROUND_HALF_EVEN))
            return f'{what}; as {other} since the epoch it is {_iso(ns)}: use --time-unit {other}'
    return what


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
    if len(text) > MAX_CELL:
        raise ValueError(f'a {len(text)}-character number')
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
    _regular_file(path)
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


def _regular_file(path: str) -> None:
    """Refuse what is not a regular file before opening it (a FIFO blocks, a device is endless)."""
    try:
        mode = os.stat(path).st_mode
    except OSError as err:
        raise TrackError(f'cannot read {path}: {err.strerror or err}') from None
    if stat.S_ISDIR(mode):
        raise TrackError(f'{path} is a folder, not a CSV file')
    if not stat.S_ISREG(mode):
        kind = ('a named pipe (FIFO)' if stat.S_ISFIFO(mode) else
                'a device' if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
                'a socket' if stat.S_ISSOCK(mode) else 'not a regular file')
        raise TrackError(f'{path} is {kind}, not a regular file: expected a CSV table')


def _columns(path: str, header: list[str], renames: dict[str, str]):
    """Map each column name to its index (own name, then :data:`ALIASES`); the velocity source."""
    names = [h.strip() for h in header]
    lower = [n.lower() for n in names]
    for i, n in enumerate(lower):
        if n and lower.index(n) != i:
            raise TrackError(f"{path}: header names the column '{names[i]}' twice")
    index: dict[str, int] = {}
    taken: set[int] = set()
    for name in COLUMNS:
        wanted = [renames[name].lower()] if name in renames else ALIASES[name]
        found = [lower.index(w) for w in wanted if w in lower and lower.index(w) not in taken]
        if found:
            index[name] = found[0]
            taken.add(found[0])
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
               unit: tuple[int, int], width: int, time_unit: str = 's'):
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
        ns = parse_time(raw_time, time_unit)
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


@dataclass
class Table:
    """A table read and its columns mapped (:func:`read_table`), before any row is checked."""

    path: str
    header: list
    rows: list                    # (row number, cells)
    index: dict                   # column name -> cell index
    source: str                   # 'enu' or 'speed_track'
    speed_header: str | None      # the header the ground speed was read from
    id_column: str | None         # the header of the track-id column, if there is one
    id_index: int | None

    def track_ids(self) -> dict[str, int]:
        """Return the non-empty track ids, in order of first appearance, with their rows."""
        ids: dict[str, int] = {}
        if self.id_index is None:
            return ids
        for _, cells in self.rows:
            value = cells[self.id_index].strip() if self.id_index < len(cells) else ''
            if value:
                ids[value] = ids.get(value, 0) + 1
        return ids

    def rows_of(self, track: str | None) -> list:
        """Return the rows of ``track`` (all rows for None)."""
        if track is None or self.id_index is None:
            return self.rows
        i = self.id_index
        return [(row, cells) for row, cells in self.rows
                if (cells[i].strip() if i < len(cells) else '') == track]


def read_table(path: str, columns: dict[str, str] | None = None,
               track_id: str | None = None) -> Table:
    """
    Read a table and map its columns (``--column`` renames, then :data:`ALIASES`).

    ``track_id`` names the column of the vehicle ids; without it the first of
    :data:`TRACK_ID_COLUMNS` the header has is taken.

    Raises
    ------
    TrackError
        Not a regular file, unreadable, not a table, a missing column, no rows.

    """
    path = os.fspath(path)
    header, rows = _read_rows(path)
    index, source = _columns(path, header[1], dict(columns or {}))
    if not rows:
        raise TrackError(f'{path}: a header but no rows')
    lower = [h.strip().lower() for h in header[1]]
    if track_id is not None:
        if track_id.strip().lower() not in lower:
            raise TrackError(f"{path}: no column '{track_id}' (given by --track-id); header: "
                             f"{', '.join(h.strip() for h in header[1])}")
        id_index = lower.index(track_id.strip().lower())
    else:
        id_index = next((lower.index(c) for c in TRACK_ID_COLUMNS if c in lower), None)
    speed_header = lower[index['ground_speed']] if source == 'speed_track' else None
    return Table(path, header[1], rows, index, source, speed_header,
                 None if id_index is None else header[1][id_index].strip(), id_index)


def read_track(path, speed_unit: str | None = None, columns: dict[str, str] | None = None, *,
               track: str | None = None, track_id: str | None = None, time_unit: str = 's',
               reject_implausible: bool = False, table: Table | None = None):
    """
    Read and check a track table; return ``(samples, summary)`` without writing anything.

    ``samples`` are the kept rows in time order; ``summary`` an :class:`ImportSummary` with
    every row left out, kept in part or flagged (``problems``, by row) and the defaults taken
    (``notes``).  ``speed_unit`` None: the unit the speed's header implies
    (:data:`HEADER_UNITS`), else m/s, said in ``notes``.  A table whose id column
    (``track_id``, or one of :data:`TRACK_ID_COLUMNS`) holds several ids needs ``track``.

    Raises
    ------
    TrackError
        Unreadable, empty or not a table, a missing column, an unknown unit, several tracks
        and none chosen, no usable rows.

    """
    if speed_unit is not None and speed_unit not in SPEED_UNITS:
        raise TrackError(f"unknown speed unit '{speed_unit}' (one of "
                         f"{', '.join(SPEED_UNITS)})")
    if time_unit not in TIME_UNITS:
        raise TrackError(f"unknown time unit '{time_unit}' (one of {', '.join(TIME_UNITS)})")
    table = table or read_table(path, columns, track_id)
    path = table.path
    ids = table.track_ids()
    if track is not None and table.id_index is None:
        raise TrackError(f'{path}: --track {track!r} but no track-id column (one of '
                         f"{', '.join(TRACK_ID_COLUMNS)}); name it with --track-id COLUMN")
    if track is None and len(ids) > 1:
        listed = ', '.join(f'{k} ({n} rows)' for k, n in list(ids.items())[:5])
        raise TrackError(f'{path}: {len(ids)} tracks in column {table.id_column} ({listed}'
                         f"{', ...' if len(ids) > 5 else ''}): choose one with --track ID or "
                         'import each with --split')
    if track is None and ids:
        track = next(iter(ids))
    if track is not None and track not in ids:
        raise TrackError(f"{path}: no row with {table.id_column} '{track}' (ids: "
                         f"{', '.join(list(ids)[:10]) or 'none'})")
    rows = table.rows_of(track)
    notes = []
    if speed_unit is None:
        speed_unit, why = HEADER_UNITS.get(table.speed_header, ('m/s', 'the default'))
        notes.append(f'speeds read as {speed_unit} ({why}; --speed-unit sets it)')
    velocity_from = (f'velocity_east, velocity_north [{speed_unit}]' if table.source == 'enu'
                     else f'ground_speed [{speed_unit}] and track [deg from north]')
    summary = ImportSummary(path, '', velocity_from, rows=len(rows), notes=notes,
                            track=None if track is None else f'{table.id_column} = {track}',
                            other_rows=len(table.rows) - len(rows))
    kept: list[_Sample] = []
    by_time: dict[int, _Sample] = {}
    for row, cells in rows:
        sample = _parse_row(row, cells, table.index, table.source, SPEED_UNITS[speed_unit],
                            len(table.header), time_unit)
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
    kept = _plausible(kept, summary, reject_implausible)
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
        hint = next((f'; row {p.row}: {p.detail}' for p in summary.problems
                     if '--time-unit' in p.detail), '')
        raise TrackError(f'{path}: no usable rows: none of the {len(rows)} rows has a valid '
                         f'time and velocity ({reasons}){hint}')
    summary.velocity_samples = len(velocity)
    summary.fixes = sum(1 for s in kept if s.lat is not None)
    summary.start_ns, summary.end_ns = kept[0].ns, kept[-1].ns
    for a, b in zip(velocity, velocity[1:]):
        step = (b.ns - a.ns) / NS_PER_S
        if step > summary.longest_interval_s:
            summary.longest_interval_s, summary.longest_interval_after_row = step, a.row
    hint = _speed_unit_hint(kept, speed_unit)
    if hint:
        summary.notes.append(hint)
    summary.dropped = _vertical(table, {s.row for s in kept}, rows)
    return kept, summary


def _distance(a: _Sample, b: _Sample) -> float:
    """Great-circle distance (m) between two fixes (haversine, mean Earth radius)."""
    p1, p2 = math.radians(a.lat), math.radians(b.lat)
    h = (math.sin((p2 - p1) / 2) ** 2
         + math.cos(p1) * math.cos(p2) * math.sin(math.radians(b.lon - a.lon) / 2) ** 2)
    return 2 * EARTH_RADIUS * math.asin(min(1.0, math.sqrt(h)))


def _plausible(kept: list, summary: ImportSummary, reject: bool) -> list:
    """
    Flag position jumps and accelerations beyond :data:`MAX_SPEED`, :data:`MAX_ACCELERATION`.

    Each sample is compared with the last fix and the last velocity kept before it; a
    flagged row is kept and reported, or left out with ``reject`` (then the next rows are
    compared with the last row kept, so a second vehicle's interleaved rows all go).
    """
    out, last_fix, last_vel = [], None, None
    for s in kept:
        flags = []
        if s.lat is not None and last_fix is not None:
            d, dt = _distance(last_fix, s), (s.ns - last_fix.ns) / NS_PER_S
            if d > MAX_SPEED * dt:
                flags.append(Problem(s.row, 'position jump', f'{d / 1000:.3f} km in {dt:.3f} s '
                                     f'from row {last_fix.row} (beyond {MAX_SPEED:g} m/s)'))
        if s.east is not None and last_vel is not None:
            dt = (s.ns - last_vel.ns) / NS_PER_S
            dv = math.hypot(s.east - last_vel.east, s.north - last_vel.north)
            if dv > MAX_ACCELERATION * dt:
                flags.append(Problem(s.row, 'implausible acceleration',
                                     f'{dv:.3f} m/s in {dt:.3f} s from row {last_vel.row} '
                                     f'(beyond {MAX_ACCELERATION:g} m/s^2)'))
        for p in flags:
            p.kept = not reject
            summary.problems.append(p)
        if flags and reject:
            continue
        out.append(s)
        last_fix = s if s.lat is not None else last_fix
        last_vel = s if s.east is not None else last_vel
    return out


def _speed_unit_hint(kept: list, unit: str) -> str | None:
    """
    Say when the speeds fit the fixes in another unit (a knots file read as m/s).

    The speed the positions imply (consecutive fixes at most 60 s apart, over 1 m/s) against
    the mean speed read at both ends: the median ratio, and the unit that turns it into 1
    within 10 %.
    """
    ratios, last = [], None
    for s in kept:
        if s.lat is None or s.east is None:
            continue
        if last is not None and 0 < s.ns - last.ns <= 60 * NS_PER_S:
            implied = _distance(last, s) / ((s.ns - last.ns) / NS_PER_S)
            read = (math.hypot(s.east, s.north) + math.hypot(last.east, last.north)) / 2
            if implied > 1.0 and read > 0.0:
                ratios.append(read / implied)
        last = s
    if len(ratios) < 5:
        return None
    ratio = sorted(ratios)[len(ratios) // 2]
    num, den = SPEED_UNITS[unit]
    for other, (n2, d2) in SPEED_UNITS.items():
        # read in `other`, the speeds would be ratio * (n2/d2) / (num/den) of the positions'
        if other != unit and abs(ratio * n2 * den / (d2 * num) - 1.0) < 0.1:
            return (f'the speeds read as {unit} are {ratio:.2f} times what the positions imply;'
                    f' they fit in {other}: --speed-unit {other}?')
    return None


def _vertical(table: Table, kept_rows: set, rows: list) -> list[str]:
    """Return what vertical motion the kept rows hold and the import drops, per column."""
    lower = [h.strip().lower() for h in table.header]
    out = []
    for name in VERTICAL_COLUMNS:
        if name not in lower:
            continue
        i, values = lower.index(name), []
        for row, cells in rows:
            if row in kept_rows and i < len(cells):
                try:
                    v = _number(cells[i])
                except ValueError:
                    continue
                if v is not None:
                    values.append(v)
        if not values:
            continue
        if name in ('velocity_up', 'vertrate', 'vertical_rate'):
            if any(values):
                out.append(f'{table.header[i].strip()} up to {max(map(abs, values)):g}')
        elif max(values) > min(values):
            out.append(f'{table.header[i].strip()} {min(values):g} .. {max(values):g}')
    return [f"{text} (the file's unit)" for text in out]


class ImportInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during an import; ``str`` says what is left (one line)."""


def write_track(samples, output: str, notes: list | None = None) -> tuple[int, int]:
    """
    Write the samples into a new bag ``output``; return (velocity samples, fixes) written.

    At each stamp the fix goes first (as ``base_motion`` publishes), then the velocity.  The
    bag is written as ``<output>.partial`` and renamed when complete; ``notes`` (defaults
    taken) go into its custom_data (:data:`~gyro_platform.bag.writer.DEFAULTS_KEY`).  On
    Ctrl-C or SIGTERM it is closed as ``<output>.incomplete``, marked so in its metadata
    (``INCOMPLETE_KEY``, which every reader honours), and :class:`ImportInterrupted` raised.

    Raises
    ------
    BagExistsError, BagWriteError
        If ``output`` exists or cannot be created.
    OSError
        If the bag could not be written completely (it is removed).

    """
    from gyro_platform.bag.interrupt import finish_incomplete, StopSignals
    from gyro_platform.bag.schemas import message_class
    from gyro_platform.bag.writer import BagExistsError, BagWriter, DEFAULTS_KEY
    output = os.path.abspath(os.fspath(output)).rstrip(os.sep)
    partial = output + '.partial'
    for taken in (output, partial):
        if os.path.lexists(taken):
            raise BagExistsError(f'{taken} already exists; bags are never overwritten')
    twist_cls = message_class('geometry_msgs/msg/TwistStamped')
    fix_cls = message_class('sensor_msgs/msg/NavSatFix')
    status_cls = message_class('sensor_msgs/msg/NavSatStatus')
    counts = [0, 0]
    with StopSignals() as stop:
        writer = BagWriter(partial, name=os.path.basename(output))
        if notes:
            writer.custom_data[DEFAULTS_KEY] = '\n'.join(notes)
        done = 0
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
                if stop.signal is not None:
                    break
                sec, nanosec = divmod(s.ns, NS_PER_S)
                if s.lat is not None:
                    fix.header.stamp.sec, fix.header.stamp.nanosec = sec, nanosec
                    fix.latitude, fix.longitude = s.lat, s.lon
                    counts[1] += writer.write(FIX_TOPIC, fix, s.ns)
                if s.east is not None:
                    twist.header.stamp.sec, twist.header.stamp.nanosec = sec, nanosec
                    twist.twist.linear.x, twist.twist.linear.y = s.east, s.north
                    counts[0] += writer.write(VELOCITY_TOPIC, twist, s.ns)
                done += 1
        except BaseException:
            writer.close()
            shutil.rmtree(partial, ignore_errors=True)
            raise
        if stop.signal is not None and not writer.failed:
            kept = finish_incomplete(writer, partial, output, f'import interrupted after '
                                     f'{done} of {len(samples)} samples')
            raise ImportInterrupted(f'interrupted: {done} of {len(samples)} samples written; '
                                    f'the partial bag is {kept} (marked incomplete)')
        writer.close()
    if writer.failed:
        shutil.rmtree(partial, ignore_errors=True)
        raise OSError(f'output {output}: {writer.error}')
    os.rename(partial, output)
    return counts[0], counts[1]


def split_name(output: str, track: str) -> str:
    """Return the bag of one track of ``--split``: ``<output>_<id>`` (id made path-safe)."""
    return f"{os.fspath(output).rstrip(os.sep)}_{re.sub(r'[^A-Za-z0-9._-]', '_', track)}"


def import_track(path: str, output: str, speed_unit: str | None = None,
                 columns: dict[str, str] | None = None, *, track: str | None = None,
                 track_id: str | None = None, split: bool = False, time_unit: str = 's',
                 reject_implausible: bool = False) -> list[ImportSummary]:
    """
    Turn the track table ``path`` into the input bag ``output``; return the summaries.

    One summary, or with ``split`` one per track id, each into :func:`split_name`.

    Raises
    ------
    TrackError
        See :func:`read_track`, and an existing ``output`` (checked before reading).
    ImportInterrupted
        Ctrl-C or SIGTERM: while reading, nothing is written; while writing, the bag is kept
        as ``<output>.incomplete`` (marked so).
    BagWriteError, OSError
        If the bag cannot be created or written.

    """
    output = os.fspath(output)
    try:
        if not split and os.path.lexists(output):
            raise TrackError(f'{output} already exists; bags are never overwritten')
        table = read_table(path, columns, track_id)
        if split:
            if track is not None:
                raise TrackError('--split imports every track; --track chooses one: give one')
            if table.id_index is None:
                raise TrackError(f'{table.path}: --split but no track-id column (one of '
                                 f"{', '.join(TRACK_ID_COLUMNS)}); name it with --track-id")
            tracks = list(table.track_ids())
            outputs = [split_name(output, t) for t in tracks]
        else:
            tracks, outputs = [track], [output]
        for out in outputs:
            if os.path.lexists(out):
                raise TrackError(f'{out} already exists; bags are never overwritten')
        work = [read_track(path, speed_unit, columns, track=t, time_unit=time_unit,
                           reject_implausible=reject_implausible, table=table)
                for t in tracks]
    except KeyboardInterrupt:
        raise ImportInterrupted('interrupted while reading the table: no bag written') \
            from None
    summaries = []
    for (samples, summary), out in zip(work, outputs):
        summary.output = out
        summary.velocity_samples, summary.fixes = write_track(
            samples, out, summary.notes + [f'vertical motion dropped: {d}'
                                           for d in summary.dropped])
        summaries.append(summary)
    return summaries


__all__ = ['ImportInterrupted', 'ImportSummary', 'Problem', 'SPEED_UNITS', 'Table',
           'TIME_UNITS', 'TrackError', 'import_track', 'parse_columns', 'parse_time',
           'read_table', 'read_track', 'split_name', 'write_track']
