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
import math
import os
import sys
import time

from gyro_platform.campaign_runner import (CampaignMismatchError, DEFAULT_BATCH_SIZE,
                                           DEFAULT_ENVELOPE_POINTS, Members, run_campaign)
from gyro_platform.commands.motion import (add_motion_arguments, check_memory, motion_of,
                                           motion_samples, motion_title, option_spec)
from gyro_platform.core.campaign_batches import batch_bounds, PERCENTILE_ERROR
from gyro_platform.core.parameters import CORE_BY_NAME, CORE_PARAMETERS, ParameterError, ParamSpec
from gyro_platform.node_parameters import core_params, load_params_file
from gyro_platform.progress import progress_bar
from gyro_platform.units import tilt_unit
import numpy as np

TUNING_RATIO = 'tuning_ratio'
TABLE_ROWS = 50
BAGS = 'bags'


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


def fresh_directory(parent: str = BAGS, prefix: str = 'sweep') -> str:
    """Create and return ``parent/prefix_<YYYYmmdd-HHMMSS>`` (``_1``, ``_2``... if taken)."""
    base = os.path.join(parent, f'{prefix}_{time.strftime("%Y%m%d-%H%M%S")}')
    os.makedirs(parent, exist_ok=True)
    n, path = 0, base
    while True:
        try:
            os.mkdir(path)
            return path
        except FileExistsError:
            n += 1
            path = f'{base}_{n}'


# Options without a row in the parameter table: rows of their own, checked the same way
_P = ParamSpec
TILT_SIGMA = _P('--tilt-sigma', 'float', 1e-3, 'rad', 'Std. dev. of each initial tilt.',
                low=0.0, high=math.pi)
INITIAL_TILT = _P('--initial-tilt', 'float', 0.0, 'rad', 'Initial tilt about x.',
                  low=-math.pi, high=math.pi)
MEMBERS = _P('--monte-carlo', 'int', 0, '-', 'Members.', low=0, high=2**53)
BATCH_SIZE = _P('--batch-size', 'int', DEFAULT_BATCH_SIZE, '-', 'Members per batch.', low=1,
                high=2**31)
ENVELOPE_POINTS = _P('--envelope-points', 'int', DEFAULT_ENVELOPE_POINTS, '-',
                     'Envelope time points.', low=2, high=2**31)
WORKERS = _P('--workers', 'int', 0, '-', 'Local worker processes.', low=0, high=256)
TUNING = _P(TUNING_RATIO, 'float', 1.0, '-', 'I1/(lm R).', low=0.0, high=1e6, open_low=True)
# Bytes held per member (its inputs, its summary row, the tables written from them) and per
# sample and member of a batch (the tilt the envelope is made from), for the size checks
MEMBER_BYTES = 256
TILT_BYTES = 8


def check_options(args) -> None:
    """Check every numeric option by its row (ParameterError, one line naming the option)."""
    args.monte_carlo = MEMBERS.check(args.monte_carlo)
    args.tilt_sigma = TILT_SIGMA.check(args.tilt_sigma)
    args.seed = option_spec('--seed', CORE_BY_NAME['noise_seed']).check(args.seed)
    args.initial_tilt = INITIAL_TILT.check(args.initial_tilt)
    args.batch_size = BATCH_SIZE.check(args.batch_size)
    args.envelope_points = ENVELOPE_POINTS.check(args.envelope_points)
    args.workers = WORKERS.check(args.workers)


def swept_values(args) -> np.ndarray:
    """
    Return the values of a sweep, checked by the swept parameter's row (tuning_ratio > 0).

    COUNT must be a positive integer whose members fit in memory.
    """
    start, stop, count = args.values
    if not (math.isfinite(count) and count >= 1 and count == int(count)):
        raise ParameterError('--values', f'COUNT must be a positive integer, got {count!r}')
    name = args.parameter
    spec = TUNING if name == TUNING_RATIO else CORE_BY_NAME.get(name)
    if spec is None or spec.kind not in ('float', 'int'):
        numeric = ', '.join(s.name for s in CORE_PARAMETERS if s.kind in ('float', 'int'))
        raise ParameterError(str(name), f'not a numeric parameter to sweep: {TUNING_RATIO} or '
                                        f'one of {numeric}')
    for value in (start, stop):
        spec.check(int(value) if spec.kind == 'int' and value == int(value) else value)
    check_memory('--values', int(count) * MEMBER_BYTES, f'{int(count)} members',
                 'sweep fewer values per campaign')
    return np.linspace(start, stop, int(count))


def _members(args, params) -> tuple[Members, np.ndarray, str]:
    """Return the members, the x value of each and its label (the name the user swept)."""
    radius = params.get('earth_radius', 6_371_000.0)
    lm = params.get('pendulosity', 1.0)
    if args.monte_carlo:
        check_memory('--monte-carlo', args.monte_carlo * MEMBER_BYTES,
                     f'{args.monte_carlo} members', 'run fewer members per campaign (several '
                     'campaigns, each with its own --seed)')
        rng = np.random.default_rng(args.seed)
        tilts = np.zeros((args.monte_carlo, 3))
        tilts[:, :2] = rng.normal(0.0, args.tilt_sigma, (args.monte_carlo, 2))
        return Members(initial_error=tilts), np.hypot(tilts[:, 0], tilts[:, 1]), \
            'initial tilt (rad)'
    x = swept_values(args)
    name, values = args.parameter, x
    if name == TUNING_RATIO:
        # the kernel takes the inertia; the tables and plots say what the user swept
        name, values = 'equatorial_inertia', x * lm * radius
        params.setdefault('polar_inertia', lm * radius)
    label = f'{TUNING_RATIO} I1/(lm R)' if args.parameter == TUNING_RATIO else args.parameter
    return (Members(initial_error=np.tile([args.initial_tilt, 0.0, 0.0], (len(x), 1)),
                    overrides={name: values}), x, label)


def _check_sizes(args, members_count: int) -> None:
    """Refuse a run whose base motion and batches would not fit in memory (before both)."""
    batch = min(args.batch_size, members_count)
    workers = max(1, args.workers)
    motion_samples(args, TILT_BYTES * batch * workers,
                   f'for {workers} x a batch of {batch} members',
                   f', or a smaller --batch-size (now {args.batch_size})')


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
        _check_sizes(args, count)
    except ParameterError as err:
        return _fail(str(err))
    params, heading = {}, 0.0
    if args.params:
        values = load_params_file(args.params)
        params, heading = core_params(values), values['odometry_heading']
    params['system'] = args.system or params.get('system') or (
        'physical_pendulum' if args.parameter == TUNING_RATIO else 'schuler_pendulum')
    try:
        members, x, x_label = _members(args, params)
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
        _remove_if_empty(output, keep=args.output is not None)
        return _fail(str(err))
    finally:
        bar.close()
    print(_table(x, x_label, result.summary))
    where = (f'{args.workers} local workers' if args.workers else
             f'scheduler {args.scheduler}' if args.scheduler else 'this process')
    print(f'campaign: {output} ({result.batches_run} batches run on {where}, '
          f'{result.batches_skipped} already done, {result.wall_s:.1f} s)')
    if not args.monte_carlo:
        print(f'swept: {write_swept(output, args.parameter, x, result.summary)} '
              f"({args.parameter} per member; summary.csv has the kernel's "
              f"{', '.join(members.overrides)})")
    title = f'{motion_title(args)}, {len(members)} platforms'
    plots = [_plot_envelope(os.path.join(output, 'envelope.png'), result.envelope, title)]
    if not args.monte_carlo:
        plots.append(_plot_max_tilt(os.path.join(output, 'max_tilt.png'), x, x_label,
                                    result.summary['max_tilt'], title))
    print('plots: ' + ', '.join(plots))
    return 0


def write_swept(output: str, name: str, x: np.ndarray, summary: dict) -> str:
    """Write ``swept.csv``: each member's swept value under the name swept, and its outcome."""
    path = os.path.join(output, 'swept.csv')
    table = np.column_stack([np.arange(len(x)), x, summary['max_tilt'],
                             summary['max_tilt_time'], summary['final_tilt']])
    np.savetxt(path, table, fmt=['%d'] + ['%.17g'] * 4, delimiter=',', comments='',
               header=f'member,{name},max_tilt_rad,max_tilt_time_s,final_tilt_rad')
    return path


def _remove_if_empty(path: str, keep: bool) -> None:
    """Remove a directory this command created for a campaign that never started."""
    if not keep and os.path.isdir(path) and not os.listdir(path):
        os.rmdir(path)


def _table(x, x_label, summary) -> str:
    max_tilt, at, final = summary['max_tilt'], summary['max_tilt_time'], summary['final_tilt']
    rows = []
    if len(x) <= TABLE_ROWS:
        rows.append(f"{x_label:>20}  {'max tilt/rad':>14}  {'at/s':>10}  "
                    f"{'final tilt/rad':>14}")
        for i in np.argsort(x, kind='stable'):
            rows.append(f'{x[i]:>20.6g}  {max_tilt[i]:>14.6e}  {at[i]:>10.2f}  '
                        f'{final[i]:>14.6e}')
    unit, scale = tilt_unit(float(max_tilt.max()))
    rows.append(f'members: {len(x)}; max tilt: min {max_tilt.min():.6e}, median '
                f'{np.median(max_tilt):.6e}, max {max_tilt.max():.6e} rad (median '
                f'{np.median(max_tilt) / scale:.4g} {unit})')
    return '\n'.join(rows)


def _time_axis(t: np.ndarray) -> tuple[np.ndarray, str]:
    t = t - t[0]   # a bag's stamps are epoch times
    if t[-1] > 3 * 3600:
        return t / 3600.0, 'time (h)'
    if t[-1] > 600:
        return t / 60.0, 'time (min)'
    return t, 'time (s)'


def _figure():
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    return plt, *plt.subplots(figsize=(7.5, 4.5))


def _plot_envelope(path, envelope, title) -> str:
    """Plot the tilt envelope over time: median, 25-75 % and 5-95 % bands, max."""
    plt, fig, ax = _figure()
    unit, scale = tilt_unit(float(envelope.maximum.max()))
    t, t_label = _time_axis(envelope.t)
    p = {q: envelope.percentile(q) / scale for q in (5, 25, 50, 75, 95)}
    ax.fill_between(t, p[5], p[95], color='tab:blue', alpha=0.18, lw=0, label='5-95 %')
    ax.fill_between(t, p[25], p[75], color='tab:blue', alpha=0.35, lw=0, label='25-75 %')
    ax.plot(t, p[50], color='tab:blue', lw=1.6, label='median')
    ax.plot(t, envelope.maximum / scale, color='tab:red', lw=0.8, ls='--', label='max')
    ax.set_xlabel(t_label)
    ax.set_ylabel(f'tilt ({unit})')
    ax.set_ylim(bottom=0.0)
    ax.set_title(f'{title}\npercentiles to {100 * PERCENTILE_ERROR:.1f} % (histogram bins)',
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_max_tilt(path, x, x_label, max_tilt, title) -> str:
    """Plot each member's max tilt against the swept parameter."""
    plt, fig, ax = _figure()
    unit, scale = tilt_unit(float(max_tilt.max()))
    order = np.argsort(x, kind='stable')
    ax.plot(x[order], max_tilt[order] / scale, 'o-', ms=3)
    ax.set_xlabel(x_label)
    ax.set_ylabel(f'max tilt ({unit})')
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
