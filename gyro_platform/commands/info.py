"""``gyro-platform info``: topics, types, counts, rates and the time range of a bag."""
from __future__ import annotations

from gyro_platform.bag_info import info_lines


def add_parser(subparsers) -> None:
    """Add ``info``."""
    p = subparsers.add_parser(
        'info', help='topics, types, counts, rates and time range of a bag',
        description='Print the topics, types, message counts and rates of a rosbag2 MCAP bag '
                    '(folder or .mcap file), and its time range as ISO 8601 (UTC) and '
                    'seconds. Rates come from the header stamps (1 / median interval between '
                    'consecutive stamps), or from the log times for types without a header.')
    p.add_argument('bag', metavar='BAG', help='bag folder or .mcap file')
    p.set_defaults(func=run)


def run(args) -> int:
    """Print topics, types, counts, rates and the time range of a bag."""
    for line in info_lines(args.bag):
        print(line)
    return 0
