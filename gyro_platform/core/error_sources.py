"""
The instrument errors seen from Python: what a simulator applied, and the sources of a budget.

Each source is declared once, in ``gyro_platform.core.kernel.error_registry`` (its parameters,
rows of ``gyro_platform.core.parameters.ERROR_PARAMETERS``, and its configuration slots); it
acts in the kernels (``gyro_platform.core.kernel.drift``).  Here:

* :func:`applied` reads the ground truth a simulator's memory keeps since its start: the drift
  angle ∫ε dt, the torque impulse ∫L dt, the time integrated and the current Gauss-Markov
  bias; :func:`mean_applied` turns two readings into the mean drift rate and torque between
  them (the node's /diagnostics);
* :data:`SOURCES` are the error sources of an error budget, each a set of parameters that is
  switched on alone (:data:`ZERO`: all of them off).
"""
from __future__ import annotations

from dataclasses import dataclass

from gyro_platform.core.kernel.error_registry import ERROR_SOURCES
from gyro_platform.core.kernel.face import drift_bias, memory_field
from gyro_platform.core.parameters import CORE_BY_NAME
import numpy as np

# source name -> (its parameters, what it is)
SOURCES = {source.name: (source.parameters, source.description) for source in ERROR_SOURCES}
# every source's parameters at zero: the ideal instrument
ZERO = {name: [0.0, 0.0, 0.0] if CORE_BY_NAME[name].kind == 'vector3' else 0.0
        for keys, _ in SOURCES.values() for name in keys}


def active_sources(params: dict) -> list[str]:
    """Return the sources of :data:`SOURCES` that ``params`` (validated) switch on, in order."""
    return [name for name, (keys, _) in SOURCES.items()
            if any(np.any(np.asarray(params[k]) != 0.0) for k in keys)]


def alone(params: dict, source: str) -> dict:
    """``params`` with every error source but ``source`` switched off."""
    out = {**params, **ZERO}
    for key in SOURCES[source][0]:
        out[key] = params[key]
    return out


@dataclass(frozen=True)
class Applied:
    """Ground truth since a simulator's start: ∫ε dt (rad), ∫L dt (N·m·s), time (s), b."""

    drift_angle: np.ndarray
    torque_impulse: np.ndarray
    time: float
    drift_bias: np.ndarray


def applied(memory: np.ndarray) -> Applied:
    """Read the ground truth from a simulator's memory vector."""
    return Applied(drift_angle=memory_field(memory, 'drift_angle').copy(),
                   torque_impulse=memory_field(memory, 'impulse').copy(),
                   time=float(memory_field(memory, 'error_time')),
                   drift_bias=drift_bias(memory).copy())


def mean_applied(now: Applied, before: Applied) -> tuple[np.ndarray, np.ndarray] | None:
    """
    Return the mean drift rate (rad/s, 3) and torque (N·m, x, y) applied between readings.

    None when no time was integrated between them.
    """
    dt = now.time - before.time
    if dt <= 0.0:
        return None
    return ((now.drift_angle - before.drift_angle) / dt,
            (now.torque_impulse - before.torque_impulse) / dt)
