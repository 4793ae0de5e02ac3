"""``gyro-platform replay``: simulate the platform over a recorded base motion."""
from __future__ import annotations

import sys

from gyro_platform.bag.read_errors import BagReadError
from gyro_platform.core.parameters import ParameterError
from gyro_platform.node_parameters import load_params_file


def add_parser(subparsers) -> None:
    """Add ``replay``."""
    p = subparsers.add_parser(
        'replay', help='simulate the platform over a recorded base motion',
        description='Read base motion from a bag, run the simulator through the same input '
                    'gate as the live node, and write an output bag with the input topics '
                    'plus /platform/orientation, /platform/error, /platform/tilt, '
                    '/platform/imu and /tf.  The type of each input topic is detected from the '
                    'bag; an odometry is rotated into ENU with odometry_heading of --params.')
    p.add_argument('input', metavar='INPUT', help='input bag folder or .mcap file')
    p.add_argument('-o', '--output', required=True, metavar='OUTPUT',
                   help='output bag folder to create (must not exist)')
    p.add_argument('--params', metavar='FILE',
                   help='ROS parameters file (<node>: {ros__parameters: {...}} or /**:)')
    p.add_argument('--velocity-topic', default='/base/velocity',
                   help='velocity input topic: TwistStamped, TwistWithCovarianceStamped or '
                        'nav_msgs/Odometry, the type read from the bag (default: %(default)s)')
    p.add_argument('--acceleration-topic', default=None,
                   help='AccelStamped input topic; one named must be in the bag (default: '
                        '/base/acceleration if there, else the simulator estimates it)')
    p.add_argument('--fix-topic', default=None,
                   help='NavSatFix input topic; one named must be in the bag (default: '
                        '/base/fix if there, else the track starts at initial_latitude, '
                        'initial_longitude)')
    p.add_argument('--no-tf', action='store_true',
                   help='do not write /tf (tf2_msgs/msg/TFMessage, frame_id -> '
                        "platform_frame_id); without it the input's /tf is copied as "
                        '/input/tf')
    p.add_argument('-q', '--quiet', action='store_true',
                   help='no progress bar and no summary')
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the simulator over a bag's base motion and write an output bag."""
    try:
        from gyro_platform.bag_replay import replay   # heavy (the kernels): only when it runs
    except KeyboardInterrupt:
        raise KeyboardInterrupt('interrupted before the replay began: no output written') \
            from None
    params = load_params_file(args.params) if args.params else {}
    try:
        summary = replay(args.input, args.output, params,
                         velocity_topic=args.velocity_topic,
                         acceleration_topic=args.acceleration_topic,
                         fix_topic=args.fix_topic, tf=not args.no_tf, progress=not args.quiet)
    except (BagReadError, ParameterError):
        raise                   # gyro-platform's one line
    except ValueError as err:   # e.g. a state the gate finds non-finite: one line, no output
        print(f'gyro-platform: error: {err}', file=sys.stderr)
        return 2
    if not args.quiet:
        print(summary.text())
    else:                # what was assumed or lost is said even then, once
        for line in summary.defaults + summary.losses:
            print(f'gyro-platform: note: {line}', file=sys.stderr)
    return 0
