"""``gyro-platform import``: a track table (CSV) -> an input bag for ``replay``."""
from __future__ import annotations

import sys

from gyro_platform.track_import import (import_track, MAX_ACCELERATION, MAX_SPEED, parse_columns,
                                        SPEED_UNITS, TIME_UNITS, TrackError)

MAX_WARNINGS = 10     # rows reported one by one; the rest are counted in the summary


def add_parser(subparsers) -> None:
    """Add ``import``."""
    p = subparsers.add_parser(
        'import', help='turn a track table (CSV) into an input bag',
        description='Read a CSV track table (columns time, latitude, longitude and either '
                    'velocity_east, velocity_north or ground_speed, track; the header names '
                    'of AIS, OpenSky ADS-B and GNSS exports are recognised) and write an input '
                    'bag with /base/velocity (TwistStamped, ENU) and /base/fix (NavSatFix), '
                    'stamped with the table times, for gyro-platform replay. Rows out of '
                    'order, duplicated or with missing values are reported with their row '
                    'numbers and left out; nothing is reordered.')
    p.add_argument('table', metavar='FILE', help='CSV file (header line, then one row a '
                   'sample; comma, semicolon or tab separated)')
    p.add_argument('-o', '--output', required=True, metavar='BAG',
                   help='bag folder to create (must not exist)')
    p.add_argument('--speed-unit', choices=tuple(SPEED_UNITS), default=None,
                   help='unit of ground_speed, velocity_east and velocity_north (default: '
                        'kn for an AIS/NMEA SOG column, else m/s; said in the summary)')
    p.add_argument('--time-unit', choices=tuple(TIME_UNITS), default='s',
                   help='unit of numeric times since the epoch (default: %(default)s)')
    p.add_argument('--column', action='append', default=[], metavar='NAME=HEADER',
                   help='read column NAME (time, latitude, longitude, velocity_east, '
                        'velocity_north, ground_speed, track) from the column HEADER of the '
                        'file, e.g. --column ground_speed=groundspeed; repeatable')
    p.add_argument('--track-id', metavar='COLUMN', default=None,
                   help='column naming the vehicle of each row (default: track_id, mmsi or '
                        'icao24 if present); a table of several ids needs --track or --split')
    p.add_argument('--track', metavar='ID', default=None,
                   help='import only the rows of this track id')
    p.add_argument('--split', action='store_true',
                   help='import every track id into a bag of its own, BAG_<id>')
    p.add_argument('--reject-implausible', action='store_true',
                   help=f'leave out rows implying more than {MAX_SPEED:g} m/s between fixes '
                        f'or {MAX_ACCELERATION:g} m/s^2 between velocities (default: kept '
                        'and reported)')
    p.add_argument('--max-warnings', type=int, default=MAX_WARNINGS, metavar='N',
                   help='report at most N rows one by one (default: %(default)s)')
    p.set_defaults(func=run)


def run(args) -> int:
    """Import the table; warnings on stderr, the summary on stdout; 2 for a bad table."""
    try:
        summaries = import_track(args.table, args.output, args.speed_unit,
                                 parse_columns(args.column), track=args.track,
                                 track_id=args.track_id, split=args.split,
                                 time_unit=args.time_unit,
                                 reject_implausible=args.reject_implausible)
    except TrackError as err:
        print(f'gyro-platform: error: {err}', file=sys.stderr)
        return 2
    for summary in summaries:
        shown = summary.problems[:max(args.max_warnings, 0)]
        for problem in shown:
            print(f'gyro-platform: warning: {args.table} {problem.text()}', file=sys.stderr)
        rest = len(summary.problems) - len(shown)
        if rest:
            print(f'gyro-platform: warning: {args.table}: {rest} more row(s) left out or kept '
                  'in part (counted in the summary)', file=sys.stderr)
        print(summary.text())
    return 0
