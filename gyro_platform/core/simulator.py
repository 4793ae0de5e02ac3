"""
The simulator: a streaming :class:`Simulator` (one sample in, one state out) and :func:`simulate`.

Both run the kernels of :mod:`gyro_platform.core.kernel`, the same code the node, the replay
and the ensembles run.  Frames and senses (docs/physics.md, "Frames and conventions"):

* ``orientation`` (w, x, y, z): the platform (instrument trihedron xyz) relative to the local
  ENU frame; it rotates vector components from platform axes into ENU axes.
* ``error`` (w, x, y, z): the actual platform relative to its ideal one (the system's
  unperturbed particular solution); identity while the platform follows it.
* ``tilt`` (rad): the angle between the instrument vertical z and the geocentric vertical.
* ``error_angles`` (rad): swing-twist of ``error`` = (tilt about the ideal x axis, tilt about
  the ideal y axis, azimuth error about z).
"""
from __future__ import annotations

from dataclasses import dataclass

from gyro_platform.core.kernel.batch import run_samples
from gyro_platform.core.kernel.face import (failed_value, integrated_state, new_rows, new_state,
                                            output, restart, row_fields, started)
from gyro_platform.core.kernel.step import sample_step
from gyro_platform.core.kernel_status import kernel_error
import numpy as np


@dataclass
class PlatformState:
    """
    The platform at one sample time ``t`` (s).  Quaternions are (w, x, y, z).

    ``stamp_ns`` is the input message's stamp (int64 ns) when the state came through the
    input gate, else None.  ``norm_error`` is the largest ||λ| - 1| seen before the
    renormalisation in the last interval; ``substeps`` and ``step`` (s) are the integration
    steps used for it; ``latitude``, ``longitude`` in degrees.  ``angular_velocity`` (rad/s)
    and ``specific_force`` (m/s²) are what gyros and accelerometers on the platform read, in
    platform axes: its absolute angular velocity and the specific force at the pivot.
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
    stamp_ns: int | None = None
    angular_velocity: np.ndarray | None = None
    specific_force: np.ndarray | None = None

    @classmethod
    def from_row(cls, row: np.ndarray, t: float | None = None,
                 stamp_ns: int | None = None) -> 'PlatformState':
        """Make the state of one kernel output row (copied)."""
        f = row_fields(row)
        return cls(t=f['t'] if t is None else t, orientation=f['orientation'], error=f['error'],
                   tilt=f['tilt'], error_angles=f['error_angles'], latitude=f['latitude'],
                   longitude=f['longitude'], norm_error=f['norm_error'],
                   substeps=int(f['substeps']), step=f['step'], stamp_ns=stamp_ns,
                   angular_velocity=f['angular_velocity'], specific_force=f['specific_force'])


def _vector(value, size: int) -> tuple:
    """``size`` floats of an array-like, or ValueError's usual TypeError/ValueError."""
    out = tuple(float(v) for v in value)
    if len(out) != size:
        raise ValueError(f'{len(out)} numbers')
    return out


class Simulator:
    """
    Streaming gyro-platform simulator over samples of base motion.

    Parameters
    ----------
    params : dict
        Parameters by the names of :data:`gyro_platform.core.parameters.CORE_PARAMETERS`
        (the node's and the config files' names).  Missing ones take their defaults.

    Raises
    ------
    ParameterError
        For an unknown parameter or an invalid value (the message names it).

    """

    def __init__(self, params: dict | None = None):
        state = new_state(params)
        self.params, self.system = state.params, state.system
        self.config, self.memory, self._out = state.config, state.memory, state.row
        self.sample_count = 0

    def reset(self) -> None:
        """
        Forget the motion: the next :meth:`step` starts again from the initial conditions.

        The instrument errors' random streams go on (a restart draws new noise, not the same
        again), as in the node and the replay when their input gate restarts.
        """
        restart(self.memory)
        self.sample_count = 0

    @property
    def state_vector(self) -> np.ndarray | None:
        """
        Return a copy of the integrated state, or None before the first interval.

        C(4.10): [Λ (4), Λ' (4), ψ_free, φ, L]; gyrohorizoncompass: [Λ (4), λ4, ψ_free, φ, L].
        Λ is the instrument trihedron relative to the reference trihedron (scalar first);
        ψ_free, φ, L in rad.
        """
        if not started(self.memory):
            return None
        return integrated_state(self.memory, self.system.spin_law == 'gyrocompass')

    def step(self, t: float, velocity_enu, acceleration_enu=None, position=None) -> PlatformState:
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
            (latitude, longitude) of the pivot at ``t`` in degrees, from a fix.  It replaces
            the dead-reckoned position (at the first sample: the initial position).

        Raises
        ------
        ValueError
            For non-finite input or a time that does not increase; the state is unchanged.
        KinematicsError
            When the reference trihedron is undefined (a pole; v = 0 for Darboux).
        NonFiniteStateError
            When the state became non-finite (the model broke down); nothing is committed.

        """
        try:
            ve, vn, vu = velocity_enu
            ve, vn, vu = float(ve), float(vn), float(vu)
            has_a = acceleration_enu is not None
            ae = an = au = 0.0
            if has_a:
                ae, an, au = acceleration_enu
                ae, an, au = float(ae), float(an), float(au)
            has_pos = position is not None
            lat = lon = 0.0
            if has_pos:
                lat, lon = position
                lat, lon = float(lat), float(lon)
            status = sample_step(self.config, self.memory, float(t), ve, vn, vu, has_a, ae,
                                 an, au, has_pos, lat, lon, self._out)
        except (TypeError, ValueError):
            raise ValueError(_shape_message(t, velocity_enu, acceleration_enu, position)) \
                from None
        if status:  # nothing was committed
            raise kernel_error(status, failed_value(self.memory), index=self.sample_count,
                               two_h=2 * self.system.angular_momentum, t=t,
                               velocity=velocity_enu, acceleration=acceleration_enu,
                               position=position)
        self.sample_count += 1
        return PlatformState.from_row(self._out)


def _shape_message(t, velocity, acceleration, position) -> str:
    """Say which argument of ``Simulator.step`` is not of the right shape or type."""
    for value, name, size in ((velocity, 'velocity_enu', 3),
                              (acceleration, 'acceleration_enu', 3), (position, 'position', 2)):
        if value is None:
            continue
        try:
            _vector(value, size)
        except (TypeError, ValueError):
            what = '3 finite numbers' if size == 3 else 'finite (lat, lon) degrees'
            return f'{name} must be {what}, got {value!r}'
    return f'sample time must be a number, got {t!r}'


@dataclass
class SimulationResult:
    """
    Outputs of :func:`simulate` at the N sample times (see the module docstring).

    ``angular_velocity`` (N, 3) rad/s and ``specific_force`` (N, 3) m/s², platform axes: what
    gyros and accelerometers on the platform read (see :class:`PlatformState`).
    """

    t: np.ndarray
    orientation: np.ndarray
    error: np.ndarray
    tilt: np.ndarray
    error_angles: np.ndarray
    latitude: np.ndarray
    longitude: np.ndarray
    norm_error: np.ndarray
    angular_velocity: np.ndarray | None = None
    specific_force: np.ndarray | None = None

    @classmethod
    def from_rows(cls, t: np.ndarray, rows: np.ndarray) -> 'SimulationResult':
        """Make the result of kernel output rows (N, ...) (views into ``rows``)."""
        return cls(t=t, orientation=output(rows, 'orientation'), error=output(rows, 'error'),
                   tilt=output(rows, 'tilt'), error_angles=output(rows, 'error_angles'),
                   latitude=output(rows, 'latitude'), longitude=output(rows, 'longitude'),
                   norm_error=output(rows, 'norm_error'),
                   angular_velocity=output(rows, 'angular_velocity'),
                   specific_force=output(rows, 'specific_force'))


def sample_arrays(t, velocity_enu, acceleration_enu=None, position=None, *, columns=3):
    """
    Return the batch inputs as contiguous float arrays.

    t (N,), velocity (N, 3), acceleration (N, 3) or None, position (N, 2) or None;
    ValueError for inconsistent shapes.
    """
    t = np.ascontiguousarray(t, dtype=float)
    vel = np.ascontiguousarray(velocity_enu, dtype=float)
    n = t.shape[0] if t.ndim == 1 else -1
    if t.ndim != 1 or vel.shape != (n, 3):
        raise ValueError(f't must be (N,) and velocity_enu (N, 3); got {t.shape}, {vel.shape}')
    acc = (None if acceleration_enu is None
           else np.ascontiguousarray(acceleration_enu, dtype=float))
    if acc is not None and acc.shape != (n, 3):
        raise ValueError(f'acceleration_enu must be (N, 3), got {acc.shape}')
    pos = None if position is None else np.ascontiguousarray(position, dtype=float)
    if pos is not None and pos.shape != (n, 2):
        raise ValueError(f'position must be (N, 2), got {pos.shape}')
    return t, vel, acc, pos


def simulate(params: dict | None, t, velocity_enu, acceleration_enu=None,
             position=None) -> SimulationResult:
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

    Raises
    ------
    ValueError, KinematicsError, ParameterError, NonFiniteStateError
        As :meth:`Simulator.step`, for the first sample that fails.

    """
    sim = Simulator(params)
    t, vel, acc, pos = sample_arrays(t, velocity_enu, acceleration_enu, position)
    n = t.shape[0]
    rows = new_rows(n)
    zeros = np.zeros((1, 3))
    status, i = run_samples(sim.config, sim.memory, t, vel, zeros if acc is None else acc,
                            acc is not None, np.zeros((1, 2)) if pos is None else pos,
                            pos is not None, n, rows)
    if status:
        raise kernel_error(status, failed_value(sim.memory), index=int(i),
                           two_h=2 * sim.system.angular_momentum, t=t[i], velocity=vel[i],
                           acceleration=None if acc is None else acc[i],
                           position=None if pos is None else pos[i])
    return SimulationResult.from_rows(t.copy(), rows)
