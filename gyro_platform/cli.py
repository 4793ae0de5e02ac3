"""
The ``gyro-platform`` command: ``info``, ``bag repair``, ``replay``, ``report`` (and ``sweep``).

Every error the user can cause (missing or damaged bag, bad parameter file, existing output)
is printed as one line ``gyro-platform: error: ...`` with exit status 2; nothing is overwritten.
"""
from __future__ import annotations

import argparse
import os
import sys

from gyro_platform import sweep
from gyro_platform.bag.reader import BagReader, BagReadError
from gyro_platform.bag.repair import repair_bag
from gyro_platform.bag.writer import BagExistsError, BagWriteError
from gyro_platform.config import load_params_file
from gyro_platform.core.parameters import ParameterError


def _ns_to_s(ns: int) -> str:
    return f'{ns / 1e9:.9f}'


def cmd_info(args) -> int:
    """Print topics, types, counts and the time range of a bag."""
    info = BagReader(args.bag).info()
    duration = (info.end_ns - info.start_ns) / 1e9
    print(f'bag:       {info.path}')
    print(f"files:     {', '.join(os.path.basename(f) for f in info.files)}")
    print(f'messages:  {info.message_count}')
    print(f'start:     {_ns_to_s(info.start_ns)} s')
    print(f'end:       {_ns_to_s(info.end_ns)} s')
    print(f'duration:  {duration:.3f} s')
    width = max([len(t) for t in info.topics] + [5])
    print(f"{'topic':<{width}}  {'count':>9}  {'rate/Hz':>9}  type")
    for topic in info.topics.values():
        rate = (topic.count - 1) / duration if duration > 0 and topic.count > 1 else 0.0
        print(f'{topic.name:<{width}}  {topic.count:>9}  {rate:>9.2f}  {topic.type}')
    return 0


def cmd_repair(args) -> int:
    """Rebuild a readable bag from a truncated recording."""
    for r in repair_bag(args.bag):
        if not r.repaired:
            print(f'{r.path}: complete, {r.messages} messages; nothing to repair')
            continue
        note = f' ({r.skipped_chunks} damaged chunks skipped)' if r.skipped_chunks else ''
        print(f'{r.path}: recovered {r.messages} messages, '
              f'{(r.end_ns - r.start_ns) / 1e9:.3f} s{note}; original kept as {r.kept_as}')
    if os.path.isdir(args.bag):
        print(f"{os.path.join(args.bag, 'metadata.yaml')}: rewritten")
    return 0


def cmd_replay(args) -> int:
    """Run the simulator over a bag's base motion and write an output bag."""
    from gyro_platform.replay import replay   # heavy (the kernels): only when it runs
    params = load_params_file(args.params) if args.params else {}
    summary = replay(args.input, args.output, params,
                     velocity_topic=args.velocity_topic,
                     acceleration_topic=args.acceleration_topic,
                     fix_topic=args.fix_topic, progress=not args.quiet)
    if not args.quiet:
        print(summary.text())
    return 0


def cmd_report(args) -> int:
    """Summary table and PNG plots of a replayed or recorded bag."""
    from gyro_platform.report import report   # heavy (matplotlib): only when it runs
    result = report(args.bag, args.output, orientation_topic=args.tilt_topic,
                    fix_topic=args.fix_topic, velocity_topic=args.velocity_topic)
    print(result.table())
    for path in result.plots:
        print(f'plot: {path}')
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``gyro-platform`` (all subcommands)."""
    parser = argparse.ArgumentParser(
        prog='gyro-platform',
        description='Gyro-platform simulator tools: bag info and repair, offline replay, '
                    'reports with plots.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True

    p = sub.add_parser('info', help='topics, types, counts and time range of a bag',
                       description='Print the topics, types, message counts and time range '
                                   'of a rosbag2 MCAP bag (folder or .mcap file).')
    p.add_argument('bag', metavar='BAG', help='bag folder or .mcap file')
    p.set_defaults(func=cmd_info)

    p = sub.add_parser('bag', help='bag maintenance (repair)',
                       description='Bag maintenance commands.')
    bag_sub = p.add_subparsers(dest='bag_command', metavar='BAG_COMMAND')
    bag_sub.required = True
    r = bag_sub.add_parser(
        'repair', help='rebuild a readable bag from a truncated recording',
        description='Rebuild a finished .mcap and metadata.yaml from a truncated recording '
                    '(e.g. after SIGKILL). The original file is kept as <name>.mcap.truncated; '
                    'an existing metadata.yaml is kept as metadata.yaml.orig.')
    r.add_argument('bag', metavar='BAG', help='bag folder or .mcap file')
    r.set_defaults(func=cmd_repair)

    p = sub.add_parser(
        'replay', help='simulate the platform over a recorded base motion',
        description='Read base motion from a bag, run the simulator through the same input '
                    'gate as the live node, and write an output bag with the input topics '
                    'plus /platform/orientation, /platform/error and /platform/tilt.')
    p.add_argument('input', metavar='INPUT', help='input bag folder or .mcap file')
    p.add_argument('-o', '--output', required=True, metavar='OUTPUT',
                   help='output bag folder to create (must not exist)')
    p.add_argument('--params', metavar='FILE',
                   help='ROS parameters file (<node>: {ros__parameters: {...}} or /**:)')
    p.add_argument('--velocity-topic', default='/base/velocity',
                   help='TwistStamped input topic (default: %(default)s)')
    p.add_argument('--acceleration-topic', default='/base/acceleration',
                   help='AccelStamped input topic (default: %(default)s)')
    p.add_argument('--fix-topic', default='/base/fix',
                   help='NavSatFix input topic (default: %(default)s)')
    p.add_argument('-q', '--quiet', action='store_true',
                   help='no progress bar and no summary')
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser(
        'report', help='summary table and PNG plots of a bag',
        description='Print a summary (duration, samples, max and RMS tilt, dominant Schuler-'
                    'band period, azimuth error) and write PNG plots of the tilt components, '
                    'the error angles and the base track.')
    p.add_argument('bag', metavar='BAG', help='bag folder or .mcap file (e.g. a replay output)')
    p.add_argument('-o', '--output', metavar='DIR', default=None,
                   help='folder for the PNG plots (default: <BAG>_report)')
    p.add_argument('--tilt-topic', default='/platform/tilt',
                   help='Vector3Stamped error-angle topic (default: %(default)s)')
    p.add_argument('--fix-topic', default='/base/fix', help='default: %(default)s')
    p.add_argument('--velocity-topic', default='/base/velocity', help='default: %(default)s')
    p.set_defaults(func=cmd_report)

    sweep.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``gyro-platform`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (BagReadError, BagExistsError, BagWriteError, ParameterError) as err:
        parser.exit(2, f'gyro-platform: error: {err}\n')
    except KeyboardInterrupt as err:
        parser.exit(130, f'gyro-platform: {err or "interrupted"}\n')
    except OSError as err:
        parser.exit(2, f'gyro-platform: error: {err}\n')


if __name__ == '__main__':
    sys.exit(main())
