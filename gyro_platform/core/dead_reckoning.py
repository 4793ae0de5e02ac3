"""
Dead reckoning on the sphere: latitude and longitude from the Earth-relative ENU velocity.

φ' = v_n / R, L' = v_e / (R cos φ), integrated exactly as the simulator integrates its own
track (the same base-motion interpolant and RK4 steps, :func:`gyro_platform.core.kernel.batch.
reckon`): the scenarios' positions, the reports' tracks and the simulator's dead-reckoned
pivot are one computation.
"""
from __future__ import annotations

from gyro_platform.core.kernel.batch import reckon
from gyro_platform.core.kernel.face import failed_value, new_state
from gyro_platform.core.kernel_status import kernel_error
from gyro_platform.core.parameters import EARTH_RADIUS
from gyro_platform.core.simulator import sample_arrays
import numpy as np


class DeadReckoner:
    """
    The pivot's position, sample by sample or over arrays of samples.

    Parameters
    ----------
    earth_radius : float
        R, m.
    initial_latitude, initial_longitude : float
        The position at the first sample, deg.
    max_step : float
        Largest RK4 step, s.

    """

    def __init__(self, earth_radius: float = EARTH_RADIUS, initial_latitude: float = 0.0,
                 initial_longitude: float = 0.0, max_step: float = 0.01):
        state = new_state({'earth_radius': earth_radius, 'earth_rate': 0.0,
                           'reference_trihedron': 'geographic', 'max_step': max_step,
                           'initial_latitude': initial_latitude,
                           'initial_longitude': initial_longitude})
        self.config, self.memory = state.config, state.memory

    def track(self, t, velocity_enu, acceleration_enu=None,
              position=None) -> tuple[np.ndarray, np.ndarray]:
        """
        Return (latitude, longitude) in degrees at the samples, continuing from the last call.

        ``t`` (N,) s strictly increasing, ``velocity_enu`` (N, 3) m/s, ``acceleration_enu``
        (N, 3) m/s² or None (then estimated as the simulator does), ``position`` (N, 2) fixes
        in degrees (rows of NaN: none) or None.
        """
        t, vel, acc, pos = sample_arrays(t, velocity_enu, acceleration_enu, position)
        lat, lon = np.empty(len(t)), np.empty(len(t))
        zeros = np.zeros((1, 3))
        status, i = reckon(self.config, self.memory, t, vel, zeros if acc is None else acc,
                           acc is not None, np.zeros((1, 2)) if pos is None else pos,
                           pos is not None, len(t), lat, lon)
        if status:
            raise kernel_error(status, failed_value(self.memory), t=t[i], velocity=vel[i],
                               acceleration=None if acc is None else acc[i],
                               position=None if pos is None else pos[i])
        return lat, lon

    def advance(self, t: float, velocity_enu, acceleration_enu=None) -> tuple[float, float]:
        """Return (latitude, longitude) in degrees at one more sample."""
        lat, lon = self.track([t], [velocity_enu],
                              None if acceleration_enu is None else [acceleration_enu])
        return float(lat[0]), float(lon[0])
