"""
The ``gyro-platform`` command: its subcommands live in :mod:`gyro_platform.commands`.

Every error the user can cause (missing or damaged bag, bad parameter file, existing output)
is printed as one line ``gyro-platform: error: ...`` with exit status 2; nothing is overwritten.
A closed output pipe (``gyro-platform info BAG | head``) ends the command quietly with 141.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys

from gyro_platform.bag.reader import BagReadError
from gyro_platform.bag.writer import BagExistsError, BagWriteError
from gyro_platform.commands import bag, budget, import_track, info, replay, report, sweep
from gyro_platform.core.kernel_status import NonFiniteStateError
from gyro_platform.core.parameters import ParameterError
from gyro_platform.version import __version__

COMMANDS = (info, bag, import_track, replay, report, sweep, budget)


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``gyro-platform`` (all subcommands)."""
    parser = argparse.ArgumentParser(
        prog='gyro-platform',
        description='Gyro-platform simulator tools: bag info and repair, offline replay, '
                    'reports with plots, ensembles, error budgets.')
    parser.add_argument('--version', action='version', version=f'gyro-platform {__version__}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``gyro-platform`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (BagReadError, BagExistsError, BagWriteError, ParameterError,
            NonFiniteStateError) as err:
        parser.exit(2, f'gyro-platform: error: {err}\n')
    except KeyboardInterrupt as err:
        parser.exit(130, f'gyro-platform: {str(err) or "interrupted"}\n')
    except BrokenPipeError:
        # the reader went away (``| head``): stop quietly, as a shell tool does, with the
        # status of SIGPIPE; stdout goes to /dev/null so the exit's flush does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except OSError as err:
        parser.exit(2, f'gyro-platform: error: {err}\n')


if __name__ == '__main__':
    sys.exit(main())
