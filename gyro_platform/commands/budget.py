"""
``gyro-platform budget``: an error budget of the instrument errors in a parameters file.

Each error source the parameters switch on (disturbance torque, white torque, constant drift,
Gauss-Markov bias, angle random walk) runs alone, then all together, over the same base
motion (a built-in scenario or a bag), in one compiled ensemble
(:func:`gyro_platform.core.error_budget.error_budget`).  Prints a table of each source's
contribution to the tilt and to the azimuth error (max and RMS, in arcsec or arcmin), the
root-sum-square of the parts beside the all-sources run, and writes into a fresh
``bags/budget_<time>`` (or ``-o DIR``, which must not exist) ``budget.csv`` (the table in
rad) and ``budget.png``: stacked contributions over time, each band a source's share of the
root-sum-square (:mod:`gyro_platform.reporting.budget_tables`,
:func:`gyro_platform.reporting.plots.plot_budget`).
"""
from __future__ import annotations

import argparse
import os

from gyro_platform.bag.read_errors import BagReadError
from gyro_platform.bag.writer import BagExistsError
from gyro_platform.core.error_budget import budget_runs, error_budget
from gyro_platform.motion_arguments import add_motion_arguments, motion_of, motion_samples
from gyro_platform.node_parameters import core_params, load_params_file
from gyro_platform.output_paths import BAGS, fresh_directory
from gyro_platform.progress import ElapsedBar
from gyro_platform.reporting.budget_tables import table, write_csv
from gyro_platform.reporting.plots import plot_budget

# per sample and run the ensemble keeps orientation, error (4 each), error angles (3) and
# tilt (1), the budget each run's change (3) and its tilt and azimuth (2): 13 float64 + 5
BYTES_PER_SAMPLE_AND_RUN = 8 * (12 + 5) + 16


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``budget``."""
    p = subparsers.add_parser(
        'budget', help='error budget: each instrument error alone, then all together',
        description='Run each instrument error source of the parameters file alone and then '
                    "all together over one base motion; print each source's contribution to "
                    'the tilt and the azimuth error (max, RMS), their root-sum-square and the '
                    'all-sources run; write budget.csv and a stacked plot budget.png.')
    p.add_argument('--params', metavar='FILE', required=True,
                   help='ROS parameters file with the system and its error sources')
    add_motion_arguments(p, duration=3600.0, rate=10.0)
    p.add_argument('-o', '--output', metavar='DIR', default=None,
                   help=f'new folder for budget.csv and budget.png (default: a new '
                        f'{BAGS}/budget_<time>)')
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Run the budget of ``args``; print the table; write the csv and the plot."""
    values = load_params_file(args.params)
    params = core_params(values)
    runs = budget_runs(params)
    motion_samples(args, runs * BYTES_PER_SAMPLE_AND_RUN, f'for {runs} runs (each error '
                   'source alone, all together, none)', '')
    try:
        motion = motion_of(args, values['odometry_heading'])
    except ValueError as err:                   # a bad bag or scenario length: one line
        raise BagReadError(str(err)) from None
    if args.output is not None and os.path.lexists(args.output):
        raise BagExistsError(f'{args.output} already exists; outputs are never overwritten')
    with ElapsedBar(f'budget: {runs} runs x {len(motion.t)} samples'):
        budget = error_budget(params, motion)
    out = fresh_directory(BAGS, 'budget') if args.output is None else args.output
    os.makedirs(out, exist_ok=True)
    print(table(budget, params['system'], motion.t[-1] - motion.t[0]))
    csv_path = os.path.join(out, 'budget.csv')
    write_csv(budget, csv_path)
    png = os.path.join(out, 'budget.png')
    plot_budget(budget, png)
    print(f'table: {csv_path}\nplot:  {png}')
    return 0
