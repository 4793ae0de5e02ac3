"""
What a kernel status means, in words: the one place where a status becomes a message.

The kernels return a status code and leave the offending value in the simulator's memory
(:func:`gyro_platform.core.kernel.face.failed_value` reads it); :func:`kernel_error` turns the
pair into the exception ``Simulator.step``, ``simulate()`` and the ensembles raise, and
:func:`kernel_message` into the sentence the input gate reports for a sample the simulator
refused.
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.face import (ERR_ACCELERATION, ERR_ANGULAR_MOMENTUM, ERR_FIX,
                                            ERR_NONFINITE, ERR_ORDER, ERR_POLE, ERR_SLOW,
                                            ERR_STEPS, ERR_TIME, ERR_VELOCITY,
                                            MAX_INTERVAL_STEPS)
from gyro_platform.core.parameters import LATITUDE_LIMIT_DEG, ParameterError


class KinematicsError(ValueError):
    """The reference trihedron is undefined for this base motion (pole, or v = 0 for Darboux)."""


class NonFiniteStateError(ValueError):
    """
    The integrated state became non-finite although every input was finite: the run stops.

    Raised by ``Simulator.step``, ``simulate()``, the ensembles and the input gate
    (``Gate.feed``/``push``/``flush``) instead of giving a NaN output.  ``str(err)`` is one
    line naming the sample (its time, and its stamp and event index from the gate); the CLI
    and the replay print it and exit 2, the node reports it as a /diagnostics ERROR.
    ``stamp_ns`` (int or None) and ``index`` (the sample or event index, or None) say where.
    """

    def __init__(self, message: str, stamp_ns: int | None = None, index: int | None = None):
        self.stamp_ns, self.index = stamp_ns, index
        super().__init__(message)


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
    if status == ERR_NONFINITE:
        return (f'the state became non-finite in the interval ending at t={float(value)!r} s: '
                'the parameters are outside where the model holds (docs/physics.md)')
    return f'kernel status {status}'


def kernel_error(status: int, value: float, index: int | None = None,
                 stamp_ns: int | None = None, **sample) -> Exception:
    """
    Make the exception of a refused sample: KinematicsError, ParameterError or ValueError.

    ``index`` (the sample's, or the event's in the gate) and ``stamp_ns`` name the sample in a
    NonFiniteStateError.
    """
    text = kernel_message(status, value, **sample)
    if status in (ERR_POLE, ERR_SLOW):
        return KinematicsError(text)
    if status == ERR_ANGULAR_MOMENTUM:
        return ParameterError('angular_momentum', text)
    if status == ERR_NONFINITE:
        where = '' if index is None else f'sample {index}: '
        where += '' if stamp_ns is None else f'stamp {stamp_ns / 1e9:.9f} s: '
        return NonFiniteStateError(where + text, stamp_ns, index)
    return ValueError(text)
