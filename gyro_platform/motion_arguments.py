"""
The base motion the commands that simulate many platforms at once name (sweep, budget).

A built-in scenario of :mod:`gyro_platform.core.scenarios` sampled at ``--rate`` for
``--duration``, or the base motion of a bag (``--bag``), read once as arrays
(:func:`gyro_platform.campaign_runner.bag_motion`); and the check, before a run allocates
anything, that it fits in the memory available (:func:`check_memory`).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os

from gyro_platform.campaign_runner import bag_motion, scenario_motion
from gyro_platform.core.campaign_batches import BaseMotion
from gyro_platform.core.parameters import ParameterError, ParamSpec
from gyro_platform.core.scenarios import SCENARIOS

# Bytes a scenario's base motion holds per sample while it is made (t, velocity, acceleration
# and the scenario's temporaries: 16 float64), the basis of the size checks before a run.
MOTION_BYTES_PER_SAMPLE = 128
# Share of the memory available now that a run may plan to use (the rest: the OS, the others)
MEMORY_SHARE = 0.5


def add_motion_arguments(p: argparse.ArgumentParser, duration: float, rate: float) -> None:
    """Add --scenario, --bag, --duration and --rate."""
    p.add_argument('--scenario', default='ship', choices=SCENARIOS,
                   help='base motion (default: %(default)s)')
    p.add_argument('--bag', metavar='BAG', default=None,
                   help='take the base motion from this bag instead (/base/velocity of any '
                        'velocity input type, /base/acceleration, /base/fix)')
    p.add_argument('--duration', type=float, default=duration,
                   help='scenario length, s (default: %(default)s)')
    p.add_argument('--rate', type=float, default=rate,
                   help='scenario sample rate, Hz (default: %(default)s)')


def option_spec(option: str, spec: ParamSpec) -> ParamSpec:
    """Return the table's row ``spec`` named as a command-line option (same rules, words)."""
    return dataclasses.replace(spec, name=option)


def available_memory() -> int:
    """Bytes of memory available now (MemAvailable), or the physical memory if unknown."""
    try:
        with open('/proc/meminfo', encoding='ascii') as f:
            for line in f:
                if line.startswith('MemAvailable:'):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES')
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def size_text(n_bytes: float) -> str:
    """``'728 TiB'``: bytes in the binary unit that suits them."""
    for unit in ('B', 'KiB', 'MiB', 'GiB', 'TiB', 'PiB'):
        if n_bytes < 1024 or unit == 'PiB':
            return f'{n_bytes:.3g} {unit}'
        n_bytes /= 1024
    return f'{n_bytes:.3g} EiB'


def check_memory(option: str, need_bytes: float, what: str, hint: str) -> None:
    """
    Refuse a run whose planned memory exceeds its share of the memory available now.

    Called before anything of that size is allocated; ParameterError (one line) naming the
    option, the size, the memory and what to change.
    """
    budget = MEMORY_SHARE * available_memory()
    if not need_bytes <= budget:
        raise ParameterError(option, f'{what} need about {size_text(need_bytes)} of memory, '
                                     f'more than the {size_text(budget)} this run may use '
                                     f'({MEMORY_SHARE:.0%} of the memory available); {hint}')


def scenario_samples(args) -> int:
    """
    Return the sample count of the scenario ``--duration`` at ``--rate``, both checked.

    The rows of base_motion's ``duration`` and ``rate`` decide what is allowed (the node
    refuses the same values with the same words), and a duration must be > 0 here.
    """
    from gyro_platform.ros.base_motion import BASE_MOTION_PARAMETERS   # heavy: only here
    rows = {spec.name: spec for spec in BASE_MOTION_PARAMETERS}
    duration = option_spec('--duration', rows['duration']).check(args.duration)
    rate = option_spec('--rate', rows['rate']).check(args.rate)
    if duration <= 0:
        raise ParameterError('--duration', f'got {args.duration!r}, allowed: a finite float in '
                                           f"(0, {rows['duration'].high:g}]")
    samples = int(round(duration * rate)) + 1
    if samples < 2:
        raise ParameterError('--duration', f'{duration:g} s at {rate:g} Hz is {samples} sample; '
                                           'a run needs at least 2')
    return samples


def motion_samples(args, bytes_per_sample: float, what: str, hint: str) -> int:
    """
    Check ``--duration``/``--rate`` and the memory of a scenario run; its sample count.

    ``bytes_per_sample``: what the command holds per sample besides the motion itself; for a
    bag's motion the samples are its ``/base/velocity`` messages.
    """
    if args.bag:
        # the bag's velocity messages bound its samples (read from the index, not the data)
        from gyro_platform.bag.reader import BagReader
        info = BagReader(args.bag).info()
        topic = next((t for t in info.topics.values() if t.name == '/base/velocity'), None)
        samples = topic.count if topic is not None else info.message_count
        check_memory('--bag', samples * (MOTION_BYTES_PER_SAMPLE + bytes_per_sample),
                     f'{samples} samples of {args.bag} {what}',
                     f'cut the bag into parts{hint}')
        return samples
    samples = scenario_samples(args)
    check_memory('--duration', samples * (MOTION_BYTES_PER_SAMPLE + bytes_per_sample),
                 f'{samples} samples ({args.duration:g} s at {args.rate:g} Hz) {what}',
                 f'shorten --duration or lower --rate{hint}')
    return samples


def motion_of(args, odometry_heading: float = 0.0) -> BaseMotion:
    """
    Return the base motion the arguments name.

    Raises
    ------
    ValueError
        For a non-positive duration or rate, a bag marked incomplete, or a bag without a
        usable base motion (one line).
    BagReadError
        A missing or damaged bag.

    """
    if args.bag:
        from gyro_platform.bag.reader import BagReader
        from gyro_platform.bag.writer import INCOMPLETE_KEY
        incomplete = BagReader(args.bag).custom_data().get(INCOMPLETE_KEY)
        if incomplete:   # an interrupted import or replay: its end is missing
            raise ValueError(f'{args.bag} is marked incomplete ({incomplete}): a partial bag, '
                             'its end is missing; import or replay it again')
        return bag_motion(args.bag, odometry_heading=odometry_heading)
    if not (args.duration > 0 and args.rate > 0 and math.isfinite(args.duration * args.rate)):
        raise ValueError('--duration and --rate must be positive')
    return scenario_motion(args.scenario, args.duration, args.rate)


def motion_title(args) -> str:
    """Return a few words on the base motion, for plot titles."""
    return (os.path.basename(os.path.normpath(args.bag)) if args.bag else
            f'{args.scenario}, {args.duration:g} s at {args.rate:g} Hz')
