"""
The simulator: a streaming :class:`Simulator` (one sample in, one state out) and :func:`simulate`.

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
import warnings

from gyro_platform.core import quaternion as quat
from gyro_platform.core.base_motion import derivative_at_last, HermiteInterval
from gyro_platform.core.dynamics import make_dynamics, SampleMotion
from gyro_platform.core.earth import Earth, POLAR_LIMIT_DEG
from gyro_platform.core.integrate import rk4_step, substeps
from gyro_platform.core.parameters import validate_params
from gyro_platform.core.systems import build_system
import numpy as np

# Velocity samples kept for differentiating when no acceleration is given (cubic through 4).
_HISTORY = 4
BACKENDS = ('auto', 'compiled', 'numpy')
_NO_NUMBA_WARNED = False


def _compiled_module():
    """``gyro_platform.core.compiled``, or None (with one warning per process) without numba."""
    global _NO_NUMBA_WARNED
    try:
        from gyro_platform.core import compiled
    except ImportError as exc:
        if not _NO_NUMBA_WARNED:
            _NO_NUMBA_WARNED = True
            warnings.warn(f'numba is not importable ({exc}); the simulator falls back to the '
                          'numpy reference path (about 100x slower)', RuntimeWarning,
                          stacklevel=3)
        return None
    return compiled


def _resolve_backend(backend: str, form: str, system) -> str:
    """'compiled' or 'numpy' for the requested backend (see :class:`Simulator`)."""
    if backend not in BACKENDS:
        raise ValueError(f'backend must be one of {", ".join(map(repr, BACKENDS))}, '
                         f'got {backend!r}')
    if backend == 'numpy':
        return 'numpy'
    first_order_only = form == 'first_order' and system.spin_law != 'gyrocompass'
    if first_order_only:
        if backend == 'compiled':
            raise ValueError("backend='compiled' integrates the second-order form only; use "
                             "backend='numpy' (or 'auto') for form='first_order'")
        return 'numpy'
    if backend == 'compiled':
        from gyro_platform.core import compiled  # noqa: F401  (ImportError names numba)
        return 'compiled'
    return 'compiled' if _compiled_module() is not None else 'numpy'


@dataclass
class PlatformState:
    """
    The platform at one sample time ``t`` (s).  Quaternions are (w, x, y, z).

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
    """
    Streaming gyro-platform simulator over samples of base motion.

    Parameters
    ----------
    params : dict
        Parameters by the names of :data:`gyro_platform.core.parameters.CORE_PARAMETERS`
        (the node's and the config files' names).  Missing ones take their defaults.
    form : {'second_order', 'first_order'}
        'second_order' integrates C(4.10) (production); 'first_order' integrates
        C(1.1) + C(1.6) + C(1.7), an independent cross-check.  The gyrohorizoncompass always
        uses its own first-order form C(2.1)-(2.2).
    backend : {'auto', 'compiled', 'numpy'}
        'numpy' is the reference path; 'compiled' runs the same equations as numba kernels
        (:mod:`gyro_platform.core.compiled`, agreeing to round-off, about 100x faster);
        'auto' is 'compiled' when numba imports (else 'numpy', with one warning) and 'numpy'
        for form='first_order'.  ``self.backend`` is the one in use.

    Raises
    ------
    ParameterError
        For an unknown parameter or an invalid value (the message names it).

    """

    def __init__(self, params: dict | None = None, *, form: str = 'second_order',
                 backend: str = 'auto'):
        if form not in ('second_order', 'first_order'):
            raise ValueError(f"form must be 'second_order' or 'first_order', got {form!r}")
        self.params = validate_params(params)
        p = self.params
        self.earth = Earth(p['earth_radius'], p['gravity'], p['earth_rate'])
        self.system = build_system(p, self.earth)
        self.dynamics = make_dynamics(self.system, self.earth, p['reference_trihedron'], form)
        self.max_step = p['max_step']
        self.backend = _resolve_backend(backend, form, self.system)
        self._kernel = None
        if self.backend == 'compiled':
            from gyro_platform.core import compiled
            self._compiled = compiled
            self._cfg = compiled.make_config(self.dynamics, p)
            self._out = np.zeros(compiled.OUT_SIZE)
            self._work = np.zeros((compiled.WORK_ROWS, compiled.WORK_WIDTH))
            self._kernel = compiled.sample_step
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
        if self._kernel is not None:
            self._mem = self._compiled.new_memory(self.params)
            self._y = np.zeros(self._compiled.STATE_SIZE)
            self._t_last: float | None = None

    @property
    def state_vector(self) -> np.ndarray | None:
        """
        Return a copy of the integrated state, or None before the first interval.

        Layout (the reference's): C(4.10) [Λ (4), Λ' (4), ψ_free, φ, L]; gyrohorizoncompass
        [Λ (4), λ4, ψ_free, φ, L]; first-order form [Λ (4), p, q, ψ_free, φ, L].  Λ is the
        instrument trihedron relative to the reference trihedron (scalar first); ψ_free, φ, L in
        rad.
        """
        if self._kernel is None:
            return None if self._y is None else self._y.copy()
        if self._mem[self._compiled.M_Y_VALID] == 0.0:
            return None
        if self.dynamics.size == 8:  # the kernel keeps the tail in slots 8..10
            return np.concatenate([self._y[:5], self._y[8:11]])
        return self._y[:self.dynamics.size].copy()

    # ------------------------------------------------------------------ the streaming step
    def step(self, t: float, velocity_enu: Sequence[float],
             acceleration_enu: Sequence[float] | None = None,
             position: Sequence[float] | None = None) -> PlatformState:
        """
        Advance to sample time ``t`` and return the platform state there.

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
        if self._kernel is not None:
            return self._step_compiled(t, velocity_enu, acceleration_enu, position)
        t, v, a = _checked_sample(t, velocity_enu, acceleration_enu, position,
                                  self._times[-1] if self._times else None)
        if not self._times:
            return self._first(t, v, a, position)
        return self._advance(t, v, a, position)

    def _step_compiled(self, t, velocity_enu, acceleration_enu, position) -> PlatformState:
        """:meth:`step` on the compiled kernel: one call per sample, same semantics."""
        sample = _fast_sample(t, velocity_enu, acceleration_enu, position, self._t_last)
        if sample is None:  # unusual input types, or bad input: the reference checks decide
            t, v, a = _checked_sample(t, velocity_enu, acceleration_enu, position,
                                      self._t_last)
            has_a = a is not None
            sample = (t, v[0], v[1], has_a, a[0] if has_a else 0.0, a[1] if has_a else 0.0,
                      position is not None, *((float(position[0]), float(position[1]))
                                              if position is not None else (0.0, 0.0)))
        t, ve, vn, has_a, ae, an, has_pos, lat, lon = sample
        status = self._kernel(self._cfg, self._mem, self._y, t, ve, vn, has_a, ae, an,
                              has_pos, lat, lon, self._out, self._work)
        compiled = self._compiled
        if status:  # nothing was committed, as in the reference
            raise compiled.status_error(status, self._mem[compiled.M_ERRVAL], self._cfg)
        self._t_last = t
        self.sample_count += 1
        o = self._out
        return PlatformState(
            t=t, orientation=o[1:5].copy(), error=o[5:9].copy(), tilt=float(o[9]),
            error_angles=o[10:13].copy(), latitude=float(o[13]), longitude=float(o[14]),
            norm_error=float(o[15]), substeps=int(o[16]), step=float(o[17]))

    def _first(self, t, v, a, position) -> PlatformState:
        lat, lon = self._lat, self._lon
        if position is not None:
            lat, lon = math.radians(position[0]), math.radians(position[1])
        motion = SampleMotion(v, np.zeros(2) if a is None else a)
        y = np.zeros(self.dynamics.size)
        y[-2:] = lat, lon
        kin, _ = self.dynamics.kinematics(t, y, motion)
        err = self.params
        lam, _ = self.dynamics.initial_attitude(y, kin, np.array(err['initial_error']),
                                                np.array(err['initial_error_rate']))
        y[:4] = lam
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
             *, form: str = 'second_order', backend: str = 'auto') -> SimulationResult:
    """
    Simulate the platform over sampled base motion.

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
    backend : {'auto', 'compiled', 'numpy'}
        See :class:`Simulator`; the compiled batch runs every sample in one kernel call.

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
    sim = Simulator(params, form=form, backend=backend)
    if sim.backend == 'compiled':
        return _simulate_compiled(sim, t, vel, acc, pos)
    states = []
    for i in range(n):
        fix = None if pos is None or np.isnan(pos[i, 0]) else pos[i]
        states.append(sim.step(t[i], vel[i], None if acc is None else acc[i], fix))
    return _collect(states)


def _simulate_compiled(sim: Simulator, t, vel, acc, pos) -> SimulationResult:
    """
    simulate() on the compiled kernel: the same sample_step as Simulator.step, in one call.

    The result arrays are allocated once and filled by the kernel, which also runs the input
    checks; only a rejected sample comes back here, for the reference's message.
    """
    compiled = sim._compiled
    n = t.shape[0]
    res = SimulationResult(t=t.copy(), orientation=np.empty((n, 4)), error=np.empty((n, 4)),
                           tilt=np.empty(n), error_angles=np.empty((n, 3)),
                           latitude=np.empty(n), longitude=np.empty(n), norm_error=np.empty(n))
    vel_c = np.ascontiguousarray(vel)
    # unused inputs get a stand-in of the same type that is safe to index
    status, index = compiled.run_samples(
        sim._cfg, sim._mem, sim._y, res.t, vel_c,
        vel_c if acc is None else np.ascontiguousarray(acc), acc is not None,
        vel_c if pos is None else np.ascontiguousarray(pos), pos is not None, n,
        res.orientation, res.error, res.tilt, res.error_angles, res.latitude, res.longitude,
        res.norm_error)
    if status == compiled.ERR_INPUT:  # the reference raises its own message there
        fix = None if pos is None or np.isnan(pos[index, 0]) else pos[index]
        _checked_sample(t[index], vel[index], None if acc is None else acc[index], fix,
                        t[index - 1] if index else None)
        raise RuntimeError(f'compiled input check rejected sample {index} that the '
                           'reference accepts')
    if status:
        raise compiled.status_error(status, sim._mem[compiled.M_ERRVAL], sim._cfg)
    return res


def _first_bad_sample(t, vel, acc, pos) -> int:
    """Index of the first sample :meth:`Simulator.step` would reject as input (N if none)."""
    bad = ~np.isfinite(t) | ~np.all(np.isfinite(vel), axis=1)
    bad[1:] |= ~(t[1:] > t[:-1])
    if acc is not None:
        bad |= ~np.all(np.isfinite(acc), axis=1)
    if pos is not None:
        given = ~np.isnan(pos[:, 0])
        bad |= given & (~np.all(np.isfinite(pos), axis=1) | (np.abs(pos[:, 0]) > POLAR_LIMIT_DEG))
    hits = np.flatnonzero(bad)
    return int(hits[0]) if hits.size else t.shape[0]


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


def _fast_sample(t, velocity_enu, acceleration_enu, position, t_last):
    """
    Kernel arguments for plain, valid input; None sends the sample to the reference checks.

    Returns (t, ve, vn, has_a, ae, an, has_pos, lat, lon).
    """
    isfinite = math.isfinite
    try:
        if type(velocity_enu) is np.ndarray and velocity_enu.shape != (3,):
            return None
        ve, vn, vu = velocity_enu
        t, ve, vn, vu = float(t), float(ve), float(vn), float(vu)
        if not (isfinite(t) and isfinite(ve) and isfinite(vn) and isfinite(vu)):
            return None
        if t_last is not None and not t > t_last:
            return None
        ae = an = 0.0
        has_a = acceleration_enu is not None
        if has_a:
            if type(acceleration_enu) is np.ndarray and acceleration_enu.shape != (3,):
                return None
            ae, an, au = acceleration_enu
            ae, an, au = float(ae), float(an), float(au)
            if not (isfinite(ae) and isfinite(an) and isfinite(au)):
                return None
        lat = lon = 0.0
        has_pos = position is not None
        if has_pos:
            lat, lon = position
            lat, lon = float(lat), float(lon)
            if not (isfinite(lat) and isfinite(lon)) or abs(lat) > POLAR_LIMIT_DEG:
                return None
    except (TypeError, ValueError):
        return None
    return t, ve, vn, has_a, ae, an, has_pos, lat, lon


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
