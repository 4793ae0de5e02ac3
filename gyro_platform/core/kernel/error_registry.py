"""
The instrument-error sources, each declared once: its parameters, its configuration slots.

A source is a set of parameters (rows of ``gyro_platform.core.parameters.ERROR_PARAMETERS``)
that switch it on, the slots of the configuration vector its kernel term reads (they join the
configuration table of :mod:`.layout`), how they are filled from validated parameters and the
system, and its line in an error budget (``gyro_platform.core.error_sources.SOURCES``).  The
kernel term itself is in :mod:`.drift`.  A new source: its parameter rows, one declaration
here, its term in the kernel.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

from gyro_platform.core.kernel.slots import Slot
import numpy as np


class ErrorSource(NamedTuple):
    """
    One instrument-error source.

    ``parameters``: the parameters that switch it on (any non-zero); ``slots``: its
    configuration slots, ``fill(params, system)`` their values by slot name; ``settings``:
    slots among them that do not switch it on (a correlation time).
    """

    name: str
    description: str
    parameters: tuple[str, ...]
    slots: tuple[Slot, ...]
    fill: Callable[[dict, object], dict]
    settings: tuple[str, ...] = ()


# in the order of an error budget's runs (docs/physics.md, "Instrument errors")
ERROR_SOURCES = (
    ErrorSource('torque', 'constant disturbance torque', ('disturbance_torque',),
                (Slot('torque', 2, 'L_c/k (x, y), rad/s^2'),),
                lambda p, system: {'torque': (p['disturbance_torque'][0] / system.k,
                                              p['disturbance_torque'][1] / system.k)}),
    ErrorSource('torque_noise', 'white disturbance torque', ('torque_noise_density',),
                (Slot('torque_noise', 1, 'S/k, rad/s^1.5'),),
                lambda p, system: {'torque_noise': p['torque_noise_density'] / system.k}),
    ErrorSource('drift', 'constant gyro drift', ('drift_rate',),
                (Slot('drift', 3, 'ε_c, rad/s, instrument axes'),),
                lambda p, system: {'drift': p['drift_rate']}),
    ErrorSource('drift_bias', 'Gauss-Markov gyro bias', ('drift_bias_sigma',),
                (Slot('bias_sigma', 1, 'σ of the bias b, rad/s'),
                 Slot('bias_time', 1, 'T, the correlation time of b, s')),
                lambda p, system: {'bias_sigma': p['drift_bias_sigma'],
                                   'bias_time': p['drift_bias_time']},
                settings=('bias_time',)),
    ErrorSource('drift_noise', 'white gyro drift (angle random walk)', ('drift_noise_density',),
                (Slot('arw', 1, 'N, the angle random walk, rad/sqrt(s)'),),
                lambda p, system: {'arw': p['drift_noise_density']}),
)


def source_slots() -> tuple[Slot, ...]:
    """Return the configuration slots of every source, in declaration order."""
    return tuple(slot for source in ERROR_SOURCES for slot in source.slots)


def source_values(params: dict, system) -> tuple[dict, bool]:
    """Return the sources' slot values by name and whether any source is on."""
    values: dict = {}
    on = False
    for source in ERROR_SOURCES:
        filled = source.fill(params, system)
        values.update(filled)
        on = on or any(v != 0.0 for slot in source.slots if slot.name not in source.settings
                       for v in _numbers(filled[slot.name]))
    return values, on


def _numbers(value) -> tuple | list:
    """Return a slot value (a number, a sequence or an array of them) as a flat sequence."""
    if isinstance(value, np.ndarray):
        return value.ravel().tolist()
    return value if isinstance(value, (list, tuple)) else (value,)
