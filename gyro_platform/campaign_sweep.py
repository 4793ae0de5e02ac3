"""
What ``gyro-platform sweep`` simulates: the members of a Monte Carlo or a parameter sweep.

The options without a row in the parameter table get rows of their own (checked as the
table's are, one line naming the option); :func:`sweep_members` turns them into the
:class:`~gyro_platform.campaign_runner.Members` of a campaign, the x value of each and its
label; :func:`summary_table` and :func:`write_swept` give the outcome per member.  The
campaign itself is :func:`gyro_platform.campaign_runner.run_campaign`.
"""
from __future__ import annotations

import math
import os

from gyro_platform.campaign_runner import DEFAULT_BATCH_SIZE, DEFAULT_ENVELOPE_POINTS, Members
from gyro_platform.core.parameters import CORE_BY_NAME, CORE_PARAMETERS, ParameterError, ParamSpec
from gyro_platform.motion_arguments import check_memory, motion_samples, option_spec
from gyro_platform.units import tilt_unit
import numpy as np

TUNING_RATIO = 'tuning_ratio'
TABLE_ROWS = 50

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


def sweep_members(args, params) -> tuple[Members, np.ndarray, str]:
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


def check_sizes(args, members_count: int) -> None:
    """Refuse a run whose base motion and batches would not fit in memory (before both)."""
    batch = min(args.batch_size, members_count)
    workers = max(1, args.workers)
    motion_samples(args, TILT_BYTES * batch * workers,
                   f'for {workers} x a batch of {batch} members',
                   f', or a smaller --batch-size (now {args.batch_size})')


def write_swept(output: str, name: str, x: np.ndarray, summary: dict) -> str:
    """Write ``swept.csv``: each member's swept value under the name swept, and its outcome."""
    path = os.path.join(output, 'swept.csv')
    table = np.column_stack([np.arange(len(x)), x, summary['max_tilt'],
                             summary['max_tilt_time'], summary['final_tilt']])
    np.savetxt(path, table, fmt=['%d'] + ['%.17g'] * 4, delimiter=',', comments='',
               header=f'member,{name},max_tilt_rad,max_tilt_time_s,final_tilt_rad')
    return path


def summary_table(x, x_label, summary) -> str:
    """Return the outcome per member (up to TABLE_ROWS of them) and the spread of the max tilt."""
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
