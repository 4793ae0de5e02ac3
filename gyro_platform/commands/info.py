"""``gyro-platform info``: topics, types, counts and the time range of a bag."""
from __future__ import annotations

import os

from gyro_platform.bag.reader import BagReader


def add_parser(subparsers) -> None:
    """Add ``info``."""
    p = subparsers.add_parser('info', help='topics, types, counts and time range of a bag',
                              description='Print the topics, types, message counts and time '
                                          'range of a rosbag2 MCAP bag (folder or .mcap file).')
    p.add_argument('bag', metavar='BAG', help='bag folder or .mcap file')
    p.set_defaults(func=run)


def run(args) -> int:
    """Print topics, types, counts and the time range of a bag."""
    info = BagReader(args.bag).info()
    duration = (info.end_ns - info.start_ns) / 1e9
    print(f'bag:       {info.path}')
    print(f"files:     {', '.join(os.path.basename(f) for f in info.files)}")
    print(f'messages:  {info.message_count}')
    print(f'start:     {info.start_ns / 1e9:.9f} s')
    print(f'end:       {info.end_ns / 1e9:.9f} s')
    print(f'duration:  {duration:.3f} s')
    width = max([len(t) for t in info.topics] + [5])
    print(f"{'topic':<{width}}  {'count':>9}  {'rate/Hz':>9}  type")
    for topic in info.topics.values():
        rate = (topic.count - 1) / duration if duration > 0 and topic.count > 1 else 0.0
        print(f'{topic.name:<{width}}  {topic.count:>9}  {rate:>9.2f}  {topic.type}')
    return 0
