"""
The instrument errors seen from Python: what a simulator applied, and the sources of a budget.

The errors themselves are parameters (``gyro_platform.core.parameters.ERROR_PARAMETERS``) and
act in the kernels (``gyro_platform.core.kernel.drift``).  Here:

* :func:`applied` reads the ground truth a simulator's memory keeps since its start: the drift
  angle ∫ε dt, the torque impulse ∫L dt, the time integrated and the current Gauss-Markov
  bias; :func:`mean_applied` turns two readings into the mean drift rate and torque between
  them (the node's /diagnostics);
* :data:`SOURCES` are the error sources of an error budget, each a set of parameters that is
  switched on alone.
"""
from __future__ import annotations

from dataclasses import dataclass

from gyro_platform.core.kernel.layout import M_DRIFT_ANGLE, M_ERROR_TIME, M_IMPULSE, M_NOISE
import numpy as np

# source name -> (its parameters, what it is)
SOURCES = {
    'torque': (('disturbance_torque',), 'constant disturbance torque'),
    'torque_noise': (('torque_noise_density',), 'white disturbance torque'),
    'drift': (('drift_rate',), 'constant gyro drift'),
    'drift_bias': (('drift_bias_sigma',), 'Gauss-Markov gyro bias'),
    'drift_noise': (('drift_noise_density',), 'white gyro drift (angle random walk)'),
}
ZERO = {'disturbance_torque': [0.0, 0.0, 0.0], 'drift_rate': [0.0, 0.0, 0.0],
        'drift_noise_density': 0.0, 'drift_bias_sigma': 0.0, 'torque_noise_density': 0.0}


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
    return Applied(drift_angle=memory[M_DRIFT_ANGLE:M_DRIFT_ANGLE + 3].copy(),
                   torque_impulse=memory[M_IMPULSE:M_IMPULSE + 2].copy(),
                   time=float(memory[M_ERROR_TIME]),
                   drift_bias=memory[M_NOISE + 4:M_NOISE + 7].copy())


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
