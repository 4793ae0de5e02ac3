"""
``gyro-platform sweep``: a Monte Carlo of initial tilts, or a sweep of one parameter.

Runs a campaign (:func:`gyro_platform.campaign_runner.run_campaign`) over a built-in scenario of
:mod:`gyro_platform.core.scenarios` or the base motion of a bag: in this process, on
``--workers N`` local worker processes, or on the Dask scheduler at ``--scheduler ADDRESS``.
Everything goes into a campaign directory, by default a fresh ``bags/sweep_<YYYYmmdd-HHMMSS>``
(``_1``, ``_2`` appended if taken; nothing is overwritten): the campaign's files, and the
plots ``envelope.png`` (the members' tilt over time: median, 25-75 % and 5-95 % bands, max)
and, for a parameter sweep, ``max_tilt.png`` (the max tilt against the parameter), in the unit
that suits the magnitude (arcsec, arcmin or degrees).  A table of the outcome per member is
printed for up to :data:`TABLE_ROWS` members; all of them are in ``summary.csv``.
"""
from __future__ import annotations

import argparse
import os
import sys

from gyro_platform.campaign_runner import (CampaignMismatchError, DEFAULT_BATCH_SIZE,
                                           DEFAULT_ENVELOPE_POINTS, run_campaign)
from gyro_platform.campaign_sweep import (check_options, check_sizes, summary_table, sweep_members,
                                          swept_values, TUNING_RATIO, write_swept)
from gyro_platform.core.campaign_batches import batch_bounds
from gyro_platform.core.parameters import ParameterError
from gyro_platform.motion_arguments import add_motion_arguments, motion_of, motion_title
from gyro_platform.node_parameters import core_params, load_params_file
from gyro_platform.output_paths import fresh_directory, remove_if_empty
from gyro_platform.progress import progress_bar
from gyro_platform.reporting.plots import plot_envelope, plot_max_tilt


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to the ``gyro-platform`` parser."""
    p = subparsers.add_parser(
        'sweep', help='Monte Carlo of initial tilts or a parameter sweep (campaign, plots)',
        description='Simulate many platforms over one base motion (a built-in scenario or a '
                    'bag): a Monte Carlo of random initial tilts (--monte-carlo M), or a sweep '
                    'of one parameter (--parameter NAME --values START STOP COUNT; '
                    'tuning_ratio = I1/(lm R) of a physical pendulum). Runs in this process, '
                    'on --workers N local processes or on a Dask --scheduler, and writes a '
                    'campaign directory with its plots.')
    add_motion_arguments(p, duration=600.0, rate=100.0)
    p.add_argument('--system', default=None,
                   help='system (default: schuler_pendulum; physical_pendulum for tuning_ratio)')
    p.add_argument('--params', metavar='FILE', help='ROS parameters file for the base parameters')
    p.add_argument('--monte-carlo', type=int, metavar='M', default=0,
                   help='M members with random initial tilts')
    p.add_argument('--tilt-sigma', type=float, default=1e-3,
                   help='std. dev. of each initial tilt component, rad (default: %(default)s)')
    p.add_argument('--seed', type=int, default=0, help='random seed (default: %(default)s)')
    p.add_argument('--parameter', default=None,
                   help=f'parameter to sweep ({TUNING_RATIO} or a numeric core parameter)')
    p.add_argument('--values', type=float, nargs=3, metavar=('START', 'STOP', 'COUNT'),
                   help='linear sweep values')
    p.add_argument('--initial-tilt', type=float, default=0.0,
                   help='initial tilt about x for a sweep, rad (default: %(default)s: the '
                   'spread then shows what the base motion alone does to each member)')
    p.add_argument('--workers', type=int, metavar='N', default=0,
                   help='run on a local Dask cluster of N worker processes (127.0.0.1)')
    p.add_argument('--scheduler', metavar='ADDRESS', default=None,
                   help='run on the Dask scheduler at ADDRESS, e.g. tcp://10.0.0.5:8786')
    p.add_argument('--batch-size', type=int, default=DEFAULT_BATCH_SIZE,
                   help='members per batch (default: %(default)s)')
    p.add_argument('--envelope-points', type=int, default=DEFAULT_ENVELOPE_POINTS,
                   help='time points of the tilt envelope (default: %(default)s)')
    p.add_argument('-o', '--output', default=None, metavar='DIR',
                   help='campaign directory (default: a new bags/sweep_<time>); an unfinished '
                        'campaign of the same sweep there is finished')
    p.set_defaults(func=run)
    return p


def _fail(message: str) -> int:
    print(f'gyro-platform: error: {message}', file=sys.stderr)
    return 2


def run(args) -> int:
    """Run the sweep described by the parsed ``args``; returns the exit status."""
    if (args.monte_carlo != 0) == (args.parameter is not None):
        return _fail('give exactly one of --monte-carlo M or --parameter NAME --values ...')
    if args.parameter is not None and args.values is None:
        return _fail('--parameter needs --values START STOP COUNT')
    if args.workers and args.scheduler:
        return _fail('give --workers N (N > 0) or --scheduler ADDRESS, not both')
    try:
        check_options(args)
        if args.parameter is not None:
            args.values = [args.values[0], args.values[1], args.values[2]]
            swept_values(args)          # COUNT and the values, before the motion is made
        count = args.monte_carlo or int(args.values[2])
        check_sizes(args, count)
    except ParameterError as err:
        return _fail(str(err))
    params, heading = {}, 0.0
    if args.params:
        values = load_params_file(args.params)
        params, heading = core_params(values), values['odometry_heading']
    params['system'] = args.system or params.get('system') or (
        'physical_pendulum' if args.parameter == TUNING_RATIO else 'schuler_pendulum')
    try:
        members, x, x_label = sweep_members(args, params)
        motion = motion_of(args, heading)
    except (ParameterError, ValueError) as err:
        return _fail(str(err))
    output = args.output or fresh_directory()
    bar = progress_bar(len(batch_bounds(len(members), args.batch_size)), 'batches')
    try:
        result = run_campaign(params, motion, members, output, batch_size=args.batch_size,
                              envelope_points=args.envelope_points, workers=args.workers or None,
                              scheduler=args.scheduler, on_batch=bar.done)
    except (ParameterError, CampaignMismatchError, ValueError) as err:
        remove_if_empty(output, keep=args.output is not None)
        return _fail(str(err))
    finally:
        bar.close()
    print(summary_table(x, x_label, result.summary))
    where = (f'{args.workers} local workers' if args.workers else
             f'scheduler {args.scheduler}' if args.scheduler else 'this process')
    print(f'campaign: {output} ({result.batches_run} batches run on {where}, '
          f'{result.batches_skipped} already done, {result.wall_s:.1f} s)')
    if not args.monte_carlo:
        print(f'swept: {write_swept(output, args.parameter, x, result.summary)} '
              f"({args.parameter} per member; summary.csv has the kernel's "
              f"{', '.join(members.overrides)})")
    title = f'{motion_title(args)}, {len(members)} platforms'
    plots = [plot_envelope(os.path.join(output, 'envelope.png'), result.envelope, title)]
    if not args.monte_carlo:
        plots.append(plot_max_tilt(os.path.join(output, 'max_tilt.png'), x, x_label,
                                   result.summary['max_tilt'], title))
    print('plots: ' + ', '.join(plots))
    return 0
