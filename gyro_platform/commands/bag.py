"""``gyro-platform bag repair``: rebuild a readable bag from a truncated or damaged one."""
from __future__ import annotations

import os

from gyro_platform.bag.read_errors import BagReadError
from gyro_platform.bag.repair import mcap_files, metadata_problem, repair_bag


def add_parser(subparsers) -> None:
    """Add the ``bag`` group and ``bag repair``."""
    p = subparsers.add_parser('bag', help='bag maintenance (repair)',
                              description='Bag maintenance commands.')
    bag_sub = p.add_subparsers(dest='bag_command', metavar='BAG_COMMAND')
    bag_sub.required = True
    r = bag_sub.add_parser(
        'repair', help='rebuild a readable bag from a truncated or damaged recording',
        description='Check each .mcap file as every command reads it and rebuild those that '
                    'fail (truncated after a SIGKILL, damaged chunks or records, a damaged '
                    'summary): what is intact is kept, what was skipped is listed. The original '
                    'file is kept as <name>.mcap.truncated or .corrupt; a metadata.yaml that is '
                    'rewritten is kept as metadata.yaml.orig.')
    r.add_argument('bag', metavar='BAG', help='bag folder or .mcap file')
    r.set_defaults(func=run_repair)


def run_repair(args) -> int:
    """Rebuild a readable bag from a truncated or damaged recording."""
    folder = os.path.isdir(args.bag)
    if not os.path.lexists(args.bag):
        raise BagReadError(f'no such bag: {args.bag}')
    meta_problem = metadata_problem(args.bag, mcap_files(args.bag)) if folder else None
    results = repair_bag(args.bag)
    for r in results:
        if not r.repaired:
            print(f'{r.path}: complete, {r.messages} messages; nothing to repair')
            continue
        print(f'{r.path}: {r.problem}')
        print(f'  recovered {r.messages} messages, {(r.end_ns - r.start_ns) / 1e9:.3f} s; '
              f'original kept as {r.kept_as}')
        for line in r.damage:
            print(f'  skipped: {line}')
        if r.unknown_channel:
            print(f'  skipped: {r.unknown_channel} message(s) of undeclared channels')
        if r.unexpected:
            print(f'  skipped: {r.unexpected} record(s) with an opcode that has no place in a '
                  'data section')
    if folder:
        meta = os.path.join(args.bag, 'metadata.yaml')
        if meta_problem is not None:
            print(f'{meta}: rewritten ({meta_problem})')
        elif any(r.repaired for r in results):
            print(f'{meta}: rewritten')
        else:
            print(f'{meta}: complete; nothing to repair')
    return 0
