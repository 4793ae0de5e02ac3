"""``gyro-platform replay``: simulate the platform over a recorded base motion."""
from __future__ import annotations

from gyro_platform.config import load_params_file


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
    p.add_argument('--acceleration-topic', default='/base/acceleration',
                   help='AccelStamped input topic (default: %(default)s)')
    p.add_argument('--fix-topic', default='/base/fix',
                   help='NavSatFix input topic (default: %(default)s)')
    p.add_argument('--no-tf', action='store_true',
                   help='do not write /tf (tf2_msgs/msg/TFMessage, frame_id -> '
                        'platform_frame_id)')
    p.add_argument('-q', '--quiet', action='store_true',
                   help='no progress bar and no summary')
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the simulator over a bag's base motion and write an output bag."""
    from gyro_platform.replay import replay   # heavy (the kernels): only when it runs
    params = load_params_file(args.params) if args.params else {}
    summary = replay(args.input, args.output, params,
                     velocity_topic=args.velocity_topic,
                     acceleration_topic=args.acceleration_topic,
                     fix_topic=args.fix_topic, tf=not args.no_tf, progress=not args.quiet)
    if not args.quiet:
        print(summary.text())
    return 0
