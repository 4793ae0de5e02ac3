"""``gyro-platform bag repair``: rebuild a readable bag from a truncated or damaged one."""
from __future__ import annotations

import os

from gyro_platform.bag.repair import repair_bag


def add_parser(subparsers) -> None:
    """Add the ``bag`` group and ``bag repair``."""
    p = subparsers.add_parser('bag', help='bag maintenance (repair)',
                              description='Bag maintenance commands.')
    bag_sub = p.add_subparsers(dest='bag_command', metavar='BAG_COMMAND')
    bag_sub.required = True
    r = bag_sub.add_parser(
        'repair', help='rebuild a readable bag from a truncated recording',
        description='Rebuild a finished .mcap and metadata.yaml from a truncated recording '
                    '(e.g. after SIGKILL). The original file is kept as <name>.mcap.truncated; '
                    'an existing metadata.yaml is kept as metadata.yaml.orig.')
    r.add_argument('bag', metavar='BAG', help='bag folder or .mcap file')
    r.set_defaults(func=run_repair)


def run_repair(args) -> int:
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
