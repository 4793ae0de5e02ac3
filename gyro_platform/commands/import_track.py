"""``gyro-platform import``: a track table (CSV) -> an input bag for ``replay``."""
from __future__ import annotations

import sys

from gyro_platform.track_import import import_track, parse_columns, SPEED_UNITS, TrackError

MAX_WARNINGS = 10     # rows reported one by one; the rest are counted in the summary


def add_parser(subparsers) -> None:
    """Add ``import``."""
    p = subparsers.add_parser(
        'import', help='turn a track table (CSV) into an input bag',
        description='Read a CSV track table (columns time, latitude, longitude and either '
                    'velocity_east, velocity_north or ground_speed, track) and write an input '
                    'bag with /base/velocity (TwistStamped, ENU) and /base/fix (NavSatFix), '
                    'stamped with the table times, for gyro-platform replay. Rows out of '
                    'order, duplicated or with missing values are reported with their row '
                    'numbers and left out; nothing is reordered.')
    p.add_argument('table', metavar='FILE', help='CSV file (header line, then one row a '
                   'sample; comma, semicolon or tab separated)')
    p.add_argument('-o', '--output', required=True, metavar='BAG',
                   help='bag folder to create (must not exist)')
    p.add_argument('--speed-unit', choices=tuple(SPEED_UNITS), default='m/s',
                   help='unit of ground_speed, velocity_east and velocity_north '
                        '(default: %(default)s)')
    p.add_argument('--column', action='append', default=[], metavar='NAME=HEADER',
                   help='read column NAME (time, latitude, longitude, velocity_east, '
                        'velocity_north, ground_speed, track) from the column HEADER of the '
                        'file, e.g. --column ground_speed=groundspeed; repeatable')
    p.add_argument('--max-warnings', type=int, default=MAX_WARNINGS, metavar='N',
                   help='report at most N rows one by one (default: %(default)s)')
    p.set_defaults(func=run)


def run(args) -> int:
    """Import the table; warnings on stderr, the summary on stdout; 2 for a bad table."""
    try:
        summary = import_track(args.table, args.output, args.speed_unit,
                               parse_columns(args.column))
    except TrackError as err:
        print(f'gyro-platform: error: {err}', file=sys.stderr)
        return 2
    shown = summary.problems[:max(args.max_warnings, 0)]
    for problem in shown:
        print(f'gyro-platform: warning: {args.table} {problem.text()}', file=sys.stderr)
    rest = len(summary.problems) - len(shown)
    if rest:
        print(f'gyro-platform: warning: {args.table}: {rest} more row(s) left out or kept in '
              'part (counted in the summary)', file=sys.stderr)
    print(summary.text())
    return 0
