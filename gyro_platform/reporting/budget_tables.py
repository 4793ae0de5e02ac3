"""
An error budget as numbers to read: the table (one unit per quantity) and its csv (rad).

The budget itself is :func:`gyro_platform.core.error_budget.error_budget`; its plot is
:func:`gyro_platform.reporting.plots.plot_budget`, in the same :func:`units`.
"""
from __future__ import annotations

import csv

from gyro_platform.core.error_budget import Budget
from gyro_platform.units import tilt_unit
import numpy as np

STATISTICS = ('tilt_max', 'tilt_rms', 'azimuth_max', 'azimuth_rms')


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
