"""``gyro-platform report``: a summary table and PNG plots of a bag."""
from __future__ import annotations


def add_parser(subparsers) -> None:
    """Add ``report``."""
    p = subparsers.add_parser(
        'report', help='summary table and PNG plots of a bag',
        description='Print a summary (duration, samples, max, RMS and final tilt, the dominant '
                    'Schuler-band period beside 2π√(R/g), azimuth error, what the input gate '
                    'accepted, rejected, bridged and reset) and write PNG plots of the tilt '
                    'components, the error angles and the base track. Angles are shown in '
                    'arcsec, arcmin or deg by their size; round-off (< 1e-12 rad) as 0.')
    p.add_argument('bag', metavar='BAG', help='bag folder or .mcap file (e.g. a replay output)')
    p.add_argument('-o', '--output', metavar='DIR', default=None,
                   help='folder for the PNG plots (default: bags/<BAG name>_report); when it '
                        'is taken, _1, _2... is appended: nothing is overwritten')
    p.add_argument('--tilt-topic', default='/platform/tilt',
                   help='Vector3Stamped error-angle topic (default: %(default)s)')
    p.add_argument('--fix-topic', default='/base/fix', help='default: %(default)s')
    p.add_argument('--velocity-topic', default='/base/velocity', help='default: %(default)s')
    p.set_defaults(func=run)


def run(args) -> int:
    """Print the summary table of a bag and write its plots."""
    from gyro_platform.bag_report import report   # heavy (matplotlib): only when it runs
    result = report(args.bag, args.output, orientation_topic=args.tilt_topic,
                    fix_topic=args.fix_topic, velocity_topic=args.velocity_topic)
    print(result.table())
    for path in result.plots:
        print(f'plot: {path}')
    return 0
