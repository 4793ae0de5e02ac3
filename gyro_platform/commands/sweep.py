"""
``gyro-platform sweep``: a Monte Carlo of initial tilts, or a sweep of one parameter.

Runs an ensemble (:func:`gyro_platform.core.ensemble.simulate_ensemble`) over a built-in
scenario of :mod:`gyro_platform.core.scenarios`, prints a table of the outcome per member
(max tilt, when, final tilt) and writes a PNG of the spread: the max tilt against the swept
parameter (for ``--parameter tuning_ratio`` the ratio I1/(lm R) of a physical pendulum), or
the distribution of the max tilt for a Monte Carlo.
"""
from __future__ import annotations

import argparse
import math
import os
import sys

from gyro_platform.config import core_params, load_params_file
from gyro_platform.core.ensemble import simulate_ensemble
from gyro_platform.core.parameters import ParameterError
from gyro_platform.core.scenarios import make_scenario, sample_scenario, SCENARIOS
import numpy as np

TUNING_RATIO = 'tuning_ratio'


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to the ``gyro-platform`` parser."""
    p = subparsers.add_parser(
        'sweep', help='Monte Carlo of initial tilts or a parameter sweep (ensemble, plot)',
        description='Simulate many platforms at once over a built-in scenario: a Monte Carlo '
                    'of random initial tilts (--monte-carlo M), or a sweep of one parameter '
                    '(--parameter NAME --values START STOP COUNT; tuning_ratio = I1/(lm R) of '
                    'a physical pendulum). Prints a table and writes a PNG of the spread.')
    p.add_argument('--scenario', default='ship', choices=SCENARIOS,
                   help='base motion (default: %(default)s)')
    p.add_argument('--duration', type=float, default=600.0, help='s (default: %(default)s)')
    p.add_argument('--rate', type=float, default=100.0,
                   help='sample rate, Hz (default: %(default)s)')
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
    p.add_argument('-o', '--output', default='sweep.png', help='PNG file (default: %(default)s)')
    p.set_defaults(func=run)
    return p


def _fail(message: str) -> int:
    print(f'gyro-platform: error: {message}', file=sys.stderr)
    return 2


def run(args) -> int:
    """Run the sweep described by the parsed ``args``; returns the exit status."""
    if (args.monte_carlo > 0) == (args.parameter is not None):
        return _fail('give exactly one of --monte-carlo M or --parameter NAME --values ...')
    if args.parameter is not None and args.values is None:
        return _fail('--parameter needs --values START STOP COUNT')
    if not (args.duration > 0 and args.rate > 0 and math.isfinite(args.duration * args.rate)):
        return _fail('--duration and --rate must be positive')
    if os.path.exists(args.output):
        return _fail(f'{args.output} exists; not overwritten')
    params = {}
    if args.params:
        params = core_params(load_params_file(args.params))
    params['system'] = args.system or params.get('system') or (
        'physical_pendulum' if args.parameter == TUNING_RATIO else 'schuler_pendulum')
    try:
        scenario = make_scenario(args.scenario)
    except ValueError as err:
        return _fail(str(err))
    t = np.arange(int(round(args.duration * args.rate)) + 1) / args.rate
    motion = sample_scenario(scenario, t)
    radius = params.get('earth_radius', 6_371_000.0)
    lm = params.get('pendulosity', 1.0)
    kwargs = {}
    if args.monte_carlo:
        rng = np.random.default_rng(args.seed)
        tilts = np.zeros((args.monte_carlo, 3))
        tilts[:, :2] = rng.normal(0.0, args.tilt_sigma, (args.monte_carlo, 2))
        kwargs['initial_error'] = tilts
        x, x_label = np.hypot(tilts[:, 0], tilts[:, 1]), 'initial tilt (rad)'
    else:
        start, stop, count = args.values
        if count < 1 or count != int(count):
            return _fail('--values COUNT must be a positive integer')
        x = np.linspace(start, stop, int(count))
        name, values = args.parameter, x
        if name == TUNING_RATIO:
            name, values = 'equatorial_inertia', x * lm * radius
            params.setdefault('polar_inertia', lm * radius)
        kwargs['overrides'] = {name: values}
        kwargs['initial_error'] = np.tile([args.initial_tilt, 0.0, 0.0], (len(x), 1))
        x_label = 'I1/(lm R)' if args.parameter == TUNING_RATIO else args.parameter
    try:
        result = simulate_ensemble(params, t, motion['velocity'], motion['acceleration'],
                                   keep='summary', **kwargs)
    except (ParameterError, ValueError) as err:
        return _fail(str(err))
    print(_table(x, x_label, result))
    _plot(args.output, x, x_label, result, args)
    print(f'plot: {args.output}')
    return 0


def _table(x, x_label, result) -> str:
    rows = [f"{x_label:>20}  {'max tilt/rad':>14}  {'at/s':>10}  {'final tilt/rad':>14}"]
    for i in np.argsort(x, kind='stable'):
        rows.append(f'{x[i]:>20.6g}  {result.max_tilt[i]:>14.6e}  '
                    f'{result.max_tilt_time[i]:>10.2f}  {result.final_tilt[i]:>14.6e}')
    rows.append(f'members: {len(x)}; max tilt: min {result.max_tilt.min():.6e}, '
                f'median {np.median(result.max_tilt):.6e}, max {result.max_tilt.max():.6e} rad')
    return '\n'.join(rows)


def _plot(path, x, x_label, result, args) -> None:
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(x, result.max_tilt, 'o' if args.monte_carlo else 'o-', ms=3)
    ax.set_xlabel(x_label)
    ax.set_ylabel('max tilt (rad)')
    ax.set_title(f'{args.scenario}, {args.duration:g} s at {args.rate:g} Hz, '
                 f'{len(x)} platforms')
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
