"""
The base motion of the commands that simulate many platforms at once (sweep, budget).

A built-in scenario of :mod:`gyro_platform.core.scenarios` sampled at ``--rate`` for
``--duration``, or the base motion of a bag (``--bag``), read once as arrays
(:func:`gyro_platform.campaign.bag_motion`).
"""
from __future__ import annotations

import argparse
import math
import os

from gyro_platform.campaign import bag_motion, scenario_motion
from gyro_platform.core.campaign import BaseMotion
from gyro_platform.core.scenarios import SCENARIOS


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
