"""
The reference simulator: the numpy matrix form of C(4.10) and the first-order form, a test oracle.

This is the package's first implementation (numpy, per-step RK4 of a right-hand side built
from the quaternion matrices M_ω, M_w, M_g, E3), kept unchanged in what it computes so that
the parity tests compare the production kernels with an independent implementation:

* ``form='second_order'``: C(4.10) with χ from C(4.6) (``dynamics.SecondOrderDynamics``);
* ``form='first_order'``: C(1.1) + C(1.6) + C(1.7) (``dynamics.FirstOrderDynamics``);
* the gyrohorizoncompass always in its first-order form C(2.1)-(2.2).

The interface is the production ``Simulator``'s (``step``, ``state_vector``, ``reset``) and
``simulate``'s; states are ``gyro_platform.core.simulator.PlatformState``.
"""
from __future__ import annotations

import math
from typing import Sequence

from gyro_platform.core.parameters import LATITUDE_LIMIT_DEG, validate_params
from gyro_platform.core.simulator import PlatformState, SimulationResult
from gyro_platform.core.systems import build_system
import numpy as np
from reference import quaternion as quat
from reference.base_motion import derivative_at_last, HermiteInterval
from reference.dynamics import make_dynamics, SampleMotion
from reference.earth import Earth
from reference.integrate import rk4_step, substeps

POLAR_LIMIT_DEG = LATITUDE_LIMIT_DEG
# Velocity samples kept for differentiating when no acceleration is given (cubic through 4).
_HISTORY = 4


class Simulator:
    """
    The reference streaming simulator (numpy, per-step RK4).

    ``form`` is 'second_order' (C(4.10)) or 'first_order' (C(1.1) + C(1.6) + C(1.7)); the
    gyrohorizoncompass always uses its own first-order form C(2.1)-(2.2).
    """

    def __init__(self, params: dict | None = None, *, form: str = 'second_order'):
        if form not in ('second_order', 'first_order'):
            raise ValueError(f"form must be 'second_order' or 'first_order', got {form!r}")
        self.params = validate_params(params)
        p = self.params
        self.earth = Earth(p['earth_radius'], p['gravity'], p['earth_rate'])
        self.system = build_system(p)
        self.dynamics = make_dynamics(self.system, self.earth, p['reference_trihedron'], form,
                                      p['disturbance_torque'], p['drift_rate'])
        self.max_step = p['max_step']
        self.reset()

    def reset(self) -> None:
        """Forget the motion: the next :meth:`step` starts again from the initial conditions."""
        self._times: list[float] = []
        self._velocities: list[np.ndarray] = []
        self._accel_prev: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self._lat = math.radians(self.params['initial_latitude'])
        self._lon = math.radians(self.params['initial_longitude'])
        self.sample_count = 0

    @property
    def state_vector(self) -> np.ndarray | None:
        """
        Return a copy of the integrated state, or None before the first interval.

        C(4.10) [Λ (4), Λ' (4), ψ_free, φ, L]; gyrohorizoncompass [Λ (4), λ4, ψ_free, φ, L];
        first-order form [Λ (4), p, q, ψ_free, φ, L].
        """
        return None if self._y is None else self._y.copy()

    def step(self, t: float, velocity_enu: Sequence[float],
             acceleration_enu: Sequence[float] | None = None,
             position: Sequence[float] | None = None) -> PlatformState:
        """Advance to sample time ``t`` and return the platform state there."""
        t, v, a = _checked_sample(t, velocity_enu, acceleration_enu, position,
                                  self._times[-1] if self._times else None)
        if not self._times:
            return self._first(t, v, a, position)
        return self._advance(t, v, a, position)

    def _first(self, t, v, a, position) -> PlatformState:
        lat, lon = self._lat, self._lon
        if position is not None:
            lat, lon = math.radians(position[0]), math.radians(position[1])
        motion = SampleMotion(v, np.zeros(2) if a is None else a)
        y = np.zeros(self.dynamics.size)
        y[-2:] = lat, lon
        kin, _ = self.dynamics.kinematics(t, y, motion)
        err = self.params
        y0 = self.dynamics.initial_state(t, lat, lon, motion, np.array(err['initial_error']),
                                         np.array(err['initial_error_rate']), check=False)
        y[:] = y0
        state = self._state(t, y, motion, 0.0, 0, 0.0)
        # Record the sample only once it went through: a failure leaves the simulator fresh.
        self._lat, self._lon = lat, lon
        self._times, self._velocities = [t], [v]
        self._accel_prev, self._accel_prev_given = a, a is not None
        self.sample_count = 1
        return state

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
        state = self._state(t, y, motion, norm_error, n, h)
        # Commit only after the whole interval succeeded: a failure leaves the state as it was.
        self._y = y
        self._times, self._velocities = times, velocities
        self._accel_prev = a
        self.sample_count += 1
        return state

    def _state(self, t, y, motion, norm_error, n, h) -> PlatformState:
        kin, _ = self.dynamics.kinematics(t, y, motion)
        orientation, error = self.dynamics.outputs(y, kin)
        omega, force = self.dynamics.sensed(y, kin)
        return PlatformState(
            t=t, orientation=orientation, error=error, tilt=quat.tilt_angle(orientation),
            error_angles=np.array(quat.swing_twist(error)),
            latitude=math.degrees(y[-2]), longitude=_wrap_deg(math.degrees(y[-1])),
            norm_error=norm_error, substeps=n, step=h, angular_velocity=omega,
            specific_force=force)


def simulate(params: dict | None, t, velocity_enu, acceleration_enu=None, position=None, *,
             form: str = 'second_order') -> SimulationResult:
    """Run the reference :func:`gyro_platform.simulate` (numpy; ``form`` as :class:`Simulator`)."""
    t = np.asarray(t, dtype=float)
    vel = np.asarray(velocity_enu, dtype=float)
    acc = None if acceleration_enu is None else np.asarray(acceleration_enu, dtype=float)
    pos = None if position is None else np.asarray(position, dtype=float)
    sim = Simulator(params, form=form)
    states = []
    for i in range(len(t)):
        p = None if pos is None or np.isnan(pos[i, 0]) else pos[i]
        states.append(sim.step(t[i], vel[i], None if acc is None else acc[i], p))
    return _collect(states)


def _checked_sample(t, velocity_enu, acceleration_enu, position, t_last):
    """Run :meth:`Simulator.step`'s reference input checks; return (t, v (2,), a (2,) or None)."""
    t = float(t)
    v = _finite_vector('velocity_enu', velocity_enu)[:2]
    a = None if acceleration_enu is None else \
        _finite_vector('acceleration_enu', acceleration_enu)[:2]
    if position is not None:
        lat_deg, lon_deg = (float(x) for x in position)
        if (not (math.isfinite(lat_deg) and math.isfinite(lon_deg))
                or abs(lat_deg) > POLAR_LIMIT_DEG):
            raise ValueError(f'position must be finite (lat, lon) degrees with |lat| <= '
                             f'{POLAR_LIMIT_DEG}, got {position!r}')
    if not math.isfinite(t):
        raise ValueError(f'sample time must be finite, got {t!r}')
    if t_last is not None and t <= t_last:
        raise ValueError(f'sample time {t!r} s does not increase (previous {t_last!r} s)')
    return t, v, a


def _collect(states: list[PlatformState]) -> SimulationResult:
    return SimulationResult(
        t=np.array([s.t for s in states]),
        orientation=np.array([s.orientation for s in states]).reshape(-1, 4),
        error=np.array([s.error for s in states]).reshape(-1, 4),
        tilt=np.array([s.tilt for s in states]),
        error_angles=np.array([s.error_angles for s in states]).reshape(-1, 3),
        latitude=np.array([s.latitude for s in states]),
        longitude=np.array([s.longitude for s in states]),
        norm_error=np.array([s.norm_error for s in states]),
        angular_velocity=np.array([s.angular_velocity for s in states]).reshape(-1, 3),
        specific_force=np.array([s.specific_force for s in states]).reshape(-1, 3))


def _finite_vector(name: str, value) -> np.ndarray:
    vec = np.asarray(value, dtype=float).reshape(-1)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ValueError(f'{name} must be 3 finite numbers, got {value!r}')
    return vec


def _wrap_deg(angle: float) -> float:
    return -((-angle + 180.0) % 360.0 - 180.0)
