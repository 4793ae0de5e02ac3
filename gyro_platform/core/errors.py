"""
What a kernel status means, in words: the one place where a status becomes a message.

The kernels return a status code and leave the offending value in the simulator's memory
(:mod:`gyro_platform.core.kernel.layout`); :func:`kernel_error` turns the pair into the
exception ``Simulator.step``, ``simulate()`` and the ensembles raise, and :func:`kernel_message`
into the sentence the input gate reports for a sample the simulator refused.
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.layout import (
    ERR_ACCELERATION, ERR_ANGULAR_MOMENTUM, ERR_FIX, ERR_ORDER, ERR_POLE, ERR_SLOW, ERR_STEPS,
    ERR_TIME, ERR_VELOCITY, LATITUDE_LIMIT_DEG, MAX_INTERVAL_STEPS,
)
from gyro_platform.core.parameters import ParameterError


class KinematicsError(ValueError):
    """The reference trihedron is undefined for this base motion (pole, or v = 0 for Darboux)."""


def _numbers(value) -> str:
    """Plain numbers for a message: ``[1.0, nan, 0.0]``, not ``array([...])`` or ``np.float64``."""
    try:
        return repr([float(v) for v in value])
    except TypeError:
        return repr(value)
    except ValueError:
        return repr(value)


def kernel_message(status: int, value: float, *, t=None, velocity=None, acceleration=None,
                   position=None, two_h: float = 0.0) -> str:
    """One line saying why the kernel refused a sample (``status`` != OK)."""
    if status == ERR_POLE:
        return (f'latitude {math.degrees(value):.4f} deg is beyond +/-{LATITUDE_LIMIT_DEG} deg: '
                'the east-north-up frame is singular at the poles')
    if status == ERR_SLOW:
        return (f'absolute speed {value:.3g} m/s: the Darboux trihedron needs the pivot to move '
                '(x0 is along its absolute velocity)')
    if status == ERR_ANGULAR_MOMENTUM:
        return (f'2H = {float(two_h)!r} kg*m^2/s is less than lm*v = {float(value)!r} at the '
                'first sample; allowed: angular_momentum >= lm*v/2 (or 0 for exactly lm*v/2)')
    if status == ERR_TIME:
        return f'sample time must be finite, got {float(t)!r}'
    if status == ERR_ORDER:
        return f'sample time {float(t)!r} s does not increase (previous {float(value)!r} s)'
    if status == ERR_VELOCITY:
        return f'velocity_enu must be 3 finite numbers, got {_numbers(velocity)}'
    if status == ERR_ACCELERATION:
        return f'acceleration_enu must be 3 finite numbers, got {_numbers(acceleration)}'
    if status == ERR_FIX:
        return (f'position must be finite (lat, lon) degrees with |lat| <= {LATITUDE_LIMIT_DEG}, '
                f'got {_numbers(position)}')
    if status == ERR_STEPS:
        return (f'the sample interval ending at t={float(t)!r} s needs {int(value):,} RK4 steps '
                f'of max_step, more than {MAX_INTERVAL_STEPS:,}: raise max_step or split the '
                'motion')
    return f'kernel status {status}'


def kernel_error(status: int, value: float, **sample) -> Exception:
    """Make the exception of a refused sample: KinematicsError, ParameterError or ValueError."""
    text = kernel_message(status, value, **sample)
    if status in (ERR_POLE, ERR_SLOW):
        return KinematicsError(text)
    if status == ERR_ANGULAR_MOMENTUM:
        return ParameterError('angular_momentum', text)
    return ValueError(text)
