"""The simulator: a streaming :class:`Simulator` (one sample in, one state out) and :func:`simulate`.

``simulate()`` steps a :class:`Simulator` over the samples, so the batch and the live node
compute the same numbers.  Frames and senses (see the README):

* ``orientation`` (w, x, y, z): the platform (instrument trihedron xyz) relative to the local ENU
  frame; it rotates vector components from platform axes into ENU axes.
* ``error`` (w, x, y, z): the actual platform relative to its ideal one (the system's unperturbed
  particular solution, EQUATIONS.md §9); identity while the platform follows it.
* ``tilt`` (rad): the angle between the instrument vertical z and the geocentric vertical.
* ``error_angles`` (rad): swing-twist of ``error`` = (tilt about the ideal x axis, tilt about the
  ideal y axis, azimuth error about z); see :func:`gyro_platform.core.quaternion.swing_twist`.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from gyro_platform.core import quaternion as quat
from gyro_platform.core.base_motion import derivative_at_last, HermiteInterval
from gyro_platform.core.dynamics import make_dynamics, SampleMotion
from gyro_platform.core.earth import Earth
from gyro_platform.core.integrate import rk4_step, substeps
from gyro_platform.core.parameters import validate_params
from gyro_platform.core.systems import build_system

# Velocity samples kept for differentiating when no acceleration is given (cubic through 4).
_HISTORY = 4


@dataclass
class PlatformState:
    """The platform at one sample time ``t`` (s).  Quaternions are (w, x, y, z).

    ``norm_error`` is the largest ||λ| - 1| seen before renormalisation in the last interval;
    ``substeps`` and ``step`` (s) are the integration steps used for it.
    """

    t: float
    orientation: np.ndarray
    error: np.ndarray
    tilt: float
    error_angles: np.ndarray
    latitude: float
    longitude: float
    norm_error: float
    substeps: int
    step: float


class Simulator:
    """Streaming gyro-platform simulator over samples of base motion.

    Parameters
    ----------
    params : dict
        Parameters by the names of :data:`gyro_platform.core.parameters.CORE_PARAMETERS`
        (the node's and the config files' names).  Missing ones take their defaults.
    form : {'second_order', 'first_order'}
        'second_order' integrates C(4.10) (production); 'first_order' integrates
        C(1.1) + C(1.6) + C(1.7), an independent cross-check.  The gyrohorizoncompass always
        uses its own first-order form C(2.1)-(2.2).

    Raises
    ------
    ParameterError
        For an unknown parameter or an invalid value (the message names it).
    """

    def __init__(self, params: dict | None = None, *, form: str = 'second_order'):
        if form not in ('second_order', 'first_order'):
            raise ValueError(f"form must be 'second_order' or 'first_order', got {form!r}")
        self.params = validate_params(params)
        p = self.params
        self.earth = Earth(p['earth_radius'], p['gravity'], p['earth_rate'])
        self.system = build_system(p, self.earth)
        self.dynamics = make_dynamics(self.system, self.earth, p['reference_trihedron'], form)
        self.max_step = p['max_step']
        self.reset()

    def reset(self) -> None:
        """Forget the motion: the next :meth:`step` starts again from the initial conditions."""
        self._times: list[float] = []
        self._velocities: list[np.ndarray] = []
        self._accel_prev: np.ndarray | None = None
        self._accel_prev_given = False
        self._y: np.ndarray | None = None
        self._lat = math.radians(self.params['initial_latitude'])
        self._lon = math.radians(self.params['initial_longitude'])
        self.sample_count = 0

    # ------------------------------------------------------------------ the streaming step
    def step(self, t: float, velocity_enu: Sequence[float],
             acceleration_enu: Sequence[float] | None = None,
             position: Sequence[float] | None = None) -> PlatformState:
        """Advance to sample time ``t`` and return the platform state there.

        Parameters
        ----------
        t : float
            Sample time, s; must increase strictly from sample to sample.
        velocity_enu : (3,) array_like
            Earth-relative velocity of the pivot, ENU components, m/s.  The up component is
            ignored: the pivot moves on the sphere.
        acceleration_enu : (3,) array_like, optional
            Time derivative of those ENU components, m/s².  When omitted it is the derivative
            of the cubic through the last four velocity samples.
        position : (2,) array_like, optional
            (latitude, longitude) of the pivot at ``t`` in degrees, from a fix.  It replaces the
            dead-reckoned position (at the first sample: the initial position).

        Raises
        ------
        ValueError
            For non-finite input or a time that does not increase; the state is unchanged.
        KinematicsError
            When the reference trihedron is undefined (a pole; v = 0 for Darboux).
        """
        t = float(t)
        v = _finite_vector('velocity_enu', velocity_enu)[:2]
        a = None if acceleration_enu is None else \
            _finite_vector('acceleration_enu', acceleration_enu)[:2]
        if position is not None:
            lat_deg, lon_deg = (float(x) for x in position)
            if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)) or abs(lat_deg) > 90.0:
                raise ValueError(f'position must be finite (lat, lon) degrees, got {position!r}')
        if not math.isfinite(t):
            raise ValueError(f'sample time must be finite, got {t!r}')
        if self._times and t <= self._times[-1]:
            raise ValueError(f'sample time {t!r} s does not increase (previous '
                             f'{self._times[-1]!r} s)')
        if not self._times:
            return self._first(t, v, a, position)
        return self._advance(t, v, a, position)

    def _first(self, t, v, a, position) -> PlatformState:
        if position is not None:
            self._lat, self._lon = math.radians(position[0]), math.radians(position[1])
        self._times, self._velocities = [t], [v]
        self._accel_prev, self._accel_prev_given = a, a is not None
        motion = SampleMotion(v, np.zeros(2) if a is None else a)
        y = np.zeros(self.dynamics.size)
        y[-2:] = self._lat, self._lon
        kin, _ = self.dynamics.kinematics(t, y, motion)
        err = self.params
        lam, _ = self.dynamics.initial_attitude(y, kin, np.array(err['initial_error']),
                                                np.array(err['initial_error_rate']))
        y[:4] = lam
        self.sample_count = 1
        return self._state(t, y, motion, 0.0, 0, 0.0)

    def _advance(self, t, v, a, position) -> PlatformState:
        t_prev, v_prev = self._times[-1], self._velocities[-1]
        times = (self._times + [t])[-_HISTORY:]
        velocities = (self._velocities + [v])[-_HISTORY:]
        if a is None:
            a = derivative_at_last(times, velocities)
        a_prev = self._accel_prev
        if a_prev is None:  # first interval without a given acceleration: the chord
            a_prev = (v - v_prev) / (t - t_prev)
        motion = HermiteInterval(t_prev, t, v_prev, a_prev, v, a)
        y = self._y
        if y is None:
            y = self.dynamics.initial_state(t_prev, self._lat, self._lon, motion,
                                            np.array(self.params['initial_error']),
                                            np.array(self.params['initial_error_rate']))
        n = substeps(t - t_prev, self.max_step)
        h = (t - t_prev) / n
        norm_error = 0.0
        f = self.dynamics.rhs
        project = self.dynamics.project
        for i in range(n):
            ti = t_prev + i * h
            y = rk4_step(lambda s, x: f(s, x, motion), ti, y, h)
            t_end = t if i == n - 1 else ti + h
            norm_error = max(norm_error, project(t_end, y, motion))
        if position is not None:
            y[-2], y[-1] = math.radians(position[0]), math.radians(position[1])
        # Commit only after the whole interval succeeded: a failure leaves the state as it was.
        self._y = y
        self._times, self._velocities = times, velocities
        self._accel_prev = a
        self.sample_count += 1
        return self._state(t, y, motion, norm_error, n, h)

    def _state(self, t, y, motion, norm_error, n, h) -> PlatformState:
        kin, _ = self.dynamics.kinematics(t, y, motion)
        orientation, error = self.dynamics.outputs(y, kin)
        return PlatformState(
            t=t, orientation=orientation, error=error, tilt=quat.tilt_angle(orientation),
            error_angles=np.array(quat.swing_twist(error)),
            latitude=math.degrees(y[-2]), longitude=_wrap_deg(math.degrees(y[-1])),
            norm_error=norm_error, substeps=n, step=h)


@dataclass
class SimulationResult:
    """Outputs of :func:`simulate` at the N sample times (see the module docstring)."""

    t: np.ndarray
    orientation: np.ndarray
    error: np.ndarray
    tilt: np.ndarray
    error_angles: np.ndarray
    latitude: np.ndarray
    longitude: np.ndarray
    norm_error: np.ndarray


def simulate(params: dict | None, t: np.ndarray, velocity_enu: np.ndarray,
             acceleration_enu: np.ndarray | None = None, position: np.ndarray | None = None,
             *, form: str = 'second_order') -> SimulationResult:
    """Simulate the platform over sampled base motion.

    Parameters
    ----------
    params : dict
        Simulator parameters (see :class:`Simulator`).
    t : (N,) array_like
        Sample times, s, strictly increasing.
    velocity_enu : (N, 3) array_like
        Earth-relative pivot velocity in ENU components, m/s (up ignored).
    acceleration_enu : (N, 3) array_like, optional
        Time derivatives of the ENU velocity components, m/s²; differentiated when omitted.
    position : (N, 2) array_like, optional
        Fixes (latitude, longitude) in degrees; rows of NaN mean "no fix at this sample".
    form : {'second_order', 'first_order'}
        The equations to integrate (see :class:`Simulator`).

    Returns
    -------
    SimulationResult
        ``t``, ``orientation`` (N, 4) w,x,y,z, ``error`` (N, 4), ``tilt`` (N,) rad,
        ``error_angles`` (N, 3) rad, ``latitude``/``longitude`` (N,) deg, ``norm_error`` (N,).
    """
    t = np.asarray(t, dtype=float)
    vel = np.asarray(velocity_enu, dtype=float)
    n = t.shape[0]
    if t.ndim != 1 or vel.shape != (n, 3):
        raise ValueError(f't must be (N,) and velocity_enu (N, 3); got {t.shape}, {vel.shape}')
    acc = None if acceleration_enu is None else np.asarray(acceleration_enu, dtype=float)
    if acc is not None and acc.shape != (n, 3):
        raise ValueError(f'acceleration_enu must be (N, 3), got {acc.shape}')
    pos = None if position is None else np.asarray(position, dtype=float)
    if pos is not None and pos.shape != (n, 2):
        raise ValueError(f'position must be (N, 2), got {pos.shape}')
    sim = Simulator(params, form=form)
    states = []
    for i in range(n):
        fix = None if pos is None or np.isnan(pos[i, 0]) else pos[i]
        states.append(sim.step(t[i], vel[i], None if acc is None else acc[i], fix))
    return _collect(states)


def _collect(states: list[PlatformState]) -> SimulationResult:
    return SimulationResult(
        t=np.array([s.t for s in states]),
        orientation=np.array([s.orientation for s in states]).reshape(-1, 4),
        error=np.array([s.error for s in states]).reshape(-1, 4),
        tilt=np.array([s.tilt for s in states]),
        error_angles=np.array([s.error_angles for s in states]).reshape(-1, 3),
        latitude=np.array([s.latitude for s in states]),
        longitude=np.array([s.longitude for s in states]),
        norm_error=np.array([s.norm_error for s in states]))


def _finite_vector(name: str, value) -> np.ndarray:
    vec = np.asarray(value, dtype=float).reshape(-1)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ValueError(f'{name} must be 3 finite numbers, got {value!r}')
    return vec


def _wrap_deg(angle: float) -> float:
    return -((-angle + 180.0) % 360.0 - 180.0)
