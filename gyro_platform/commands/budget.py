"""
``gyro-platform budget``: an error budget of the instrument errors in a parameters file.

Each error source the parameters switch on (disturbance torque, white torque, constant drift,
Gauss-Markov bias, angle random walk) runs alone, then all together, over the same base
motion (a built-in scenario or a bag), in one compiled ensemble
(:func:`gyro_platform.core.error_budget.error_budget`).  Prints a table of each source's
contribution
to the tilt and to the azimuth error (max and RMS, in arcsec or arcmin), the root-sum-square
of the parts beside the all-sources run, and writes into a fresh ``bags/budget_<time>`` (or
``-o DIR``, which must not exist) ``budget.csv`` (the table in rad) and ``budget.png``:
stacked contributions over time, each band a source's share of the root-sum-square.
"""
from __future__ import annotations

import argparse
import csv
import os

from gyro_platform.bag.read_errors import BagReadError
from gyro_platform.bag.writer import BagExistsError
from gyro_platform.commands.motion import add_motion_arguments, motion_of, motion_samples
from gyro_platform.commands.sweep import BAGS, fresh_directory
from gyro_platform.core.error_budget import Budget, budget_runs, error_budget
from gyro_platform.node_parameters import core_params, load_params_file
from gyro_platform.progress import ElapsedBar
from gyro_platform.units import tilt_unit
import numpy as np

STATISTICS = ('tilt_max', 'tilt_rms', 'azimuth_max', 'azimuth_rms')
PLOT_POINTS = 2000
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
    plot(budget, png)
    print(f'table: {csv_path}\nplot:  {png}')
    return 0


def _rows(budget: Budget):
    for part in budget.parts:
        yield part.source, part.description, [getattr(part, s) for s in STATISTICS]
    yield 'rss', 'root-sum-square of the parts', [
        budget.root_sum_square(s) for s in STATISTICS]
    yield budget.total.source, budget.total.description, [getattr(budget.total, s)
                                                          for s in STATISTICS]


def units(budget: Budget) -> dict[str, tuple[str, float]]:
    """
    Return the one unit of each quantity, ``'tilt'`` and ``'azimuth'``: (name, rad/unit).

    Chosen from the largest value the table or the plot shows of it, and used by both.
    """
    out = {}
    for which in ('tilt', 'azimuth'):
        stats = [v for _, _, row in _rows(budget) for s, v in zip(STATISTICS, row)
                 if s.startswith(which)]
        series = [float(np.max(budget.rss_over_time(which))),
                  float(np.max(np.abs(getattr(budget.total, which))))]
        out[which] = tilt_unit(max(stats + series + [1e-300]))
    return out


def table(budget: Budget, system: str, duration: float) -> str:
    """Return the budget as a text table: tilt in one unit, azimuth in one (as the plot)."""
    u = units(budget)
    (tilt_name, tilt_scale), (azim_name, azim_scale) = u['tilt'], u['azimuth']
    scales = [tilt_scale if s.startswith('tilt') else azim_scale for s in STATISTICS]
    lines = [f'error budget: {system}, {duration:.0f} s of base motion '
             f'(tilt in {tilt_name}, azimuth error in {azim_name}; ideal platform: max tilt '
             f'{budget.ideal_tilt_max / tilt_scale:.3g} {tilt_name})',
             f"{'source':<13} {'tilt max':>10} {'tilt RMS':>10} {'azim max':>10} "
             f"{'azim RMS':>10}  what",
             f"{'':<13} {f'[{tilt_name}]':>10} {f'[{tilt_name}]':>10} {f'[{azim_name}]':>10} "
             f"{f'[{azim_name}]':>10}"]
    for name, what, row in _rows(budget):
        if name == 'rss':
            lines.append('-' * 60)
        lines.append(f'{name:<13} ' + ' '.join(f'{v / k:>10.4g}' for v, k in zip(row, scales))
                     + f'  {what}')
    return '\n'.join(lines)


def write_csv(budget: Budget, path: str) -> None:
    """Write the budget table, in radians, full precision."""
    with open(path, 'x', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(['source', 'description'] + [f'{s}_rad' for s in STATISTICS])
        for name, what, row in _rows(budget):
            w.writerow([name, what] + [repr(v) for v in row])


def plot(budget: Budget, path: str) -> list[str]:
    """
    Stacked contributions over time: the top of the stack is the parts' root-sum-square.

    Each band is a source's share of it, part(t)² / rss(t); the all-sources run is drawn as a
    line on top for comparison.  Two panels: tilt and azimuth error, in the units of the
    table (:func:`units`); returns their axis labels.
    """
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    step = max(1, len(budget.t) // PLOT_POINTS)
    t = budget.t[::step] - budget.t[0]
    hours = t[-1] > 3 * 3600
    tx = t / 3600 if hours else t / 60
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    shown = units(budget)
    for ax, which, title in zip(axes, ('tilt', 'azimuth'), ('tilt', 'azimuth error')):
        rss = budget.rss_over_time(which)[::step]
        total = np.abs(getattr(budget.total, which)[::step])
        unit, scale = shown[which]
        safe = np.where(rss > 0, rss, 1.0)
        shares = [getattr(p, which)[::step] ** 2 / safe / scale for p in budget.parts]
        ax.stackplot(tx, shares, labels=[p.description for p in budget.parts], alpha=0.8)
        ax.plot(tx, total / scale, 'k', lw=1.0, label='all sources together')
        ax.set_ylabel(f'{title} [{unit}]')
        ax.grid(True, alpha=0.3)
    axes[0].set_title("Error budget: each source's share of the root-sum-square")
    axes[0].legend(loc='upper left', fontsize=8)
    axes[-1].set_xlabel('time [h]' if hours else 'time [min]')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    labels = [ax.get_ylabel() for ax in axes]
    plt.close(fig)
    return labels
