"""
Base-motion scenarios: analytic Earth-relative velocity and its rate, in local ENU.

Plain numpy, no ROS: ``gyro_platform.ros.base_motion`` publishes these, tests and the demo use
them offline.

Conventions (what the node and ``Simulator.step`` expect):

* ``velocity(t)`` is the Earth-relative velocity of the pivot, ENU components (x east,
  y north, z up; REP 103), m/s.  On the sphere the up component is 0.
* ``acceleration(t)`` is the plain time derivative of those three ENU components, m/s^2 (not
  the Earth-frame derivative; docs/physics.md gives the transport term between the two).
* ``position(t)`` is (latitude, longitude) in degrees on the sphere of radius ``earth_radius``.
  Scenarios with ``analytic_position`` give it in closed form; the others are dead-reckoned
  (:mod:`gyro_platform.core.dead_reckoning`, the simulator's own track integration).
* Headings are ENU yaw: counter-clockwise from east, rad (REP 103), not compass bearings.

Scenarios: ``stationary``, ``circle``, ``schuler_circulation`` (Zhbanov §5, docs/physics.md),
``ship`` (smooth zigzag with speed changes), ``aircraft`` (level cruise with coordinated turns).
"""
from __future__ import annotations

import math
from typing import Callable

from gyro_platform.core.dead_reckoning import DeadReckoner
from gyro_platform.core.parameters import EARTH_RADIUS, GRAVITY
import numpy as np

SCENARIOS = ('stationary', 'circle', 'schuler_circulation', 'ship', 'aircraft')


class Scenario:
    """
    Base class: a pivot track on the sphere given by analytic ENU velocity and its rate.

    Parameters
    ----------
    earth_radius : float
        R, m.
    initial_latitude, initial_longitude : float
        Start of the track, deg (ignored by ``schuler_circulation``, whose track is fixed by
        its centre and phase).

    """

    name = 'base'
    analytic_position = False

    def __init__(self, earth_radius: float = EARTH_RADIUS, initial_latitude: float = 0.0,
                 initial_longitude: float = 0.0):
        self.earth_radius = float(earth_radius)
        self.initial_latitude = float(initial_latitude)
        self.initial_longitude = float(initial_longitude)

    def velocity(self, t: float) -> np.ndarray:
        """Earth-relative velocity, ENU components, m/s, at time t (s)."""
        raise NotImplementedError

    def acceleration(self, t: float) -> np.ndarray:
        """d/dt of the ENU velocity components, m/s^2, at time t (s)."""
        raise NotImplementedError

    def position(self, t: float) -> tuple[float, float]:
        """(latitude, longitude), deg; only for scenarios with ``analytic_position``."""
        raise NotImplementedError(f'{self.name}: position is dead-reckoned (PositionSource)')


class HeadingTrack(Scenario):
    """
    Horizontal track from a speed law s(t) and an ENU heading law psi(t).

    v = s (cos psi, sin psi, 0);  dv/dt = s' (cos psi, sin psi, 0) + s psi' (-sin psi, cos psi, 0).
    Subclasses implement :meth:`speed` -> (s, s') and :meth:`heading` -> (psi, psi').
    """

    def speed(self, t: float) -> tuple[float, float]:
        """(s m/s, ds/dt m/s^2)."""
        raise NotImplementedError

    def heading(self, t: float) -> tuple[float, float]:
        """(psi rad, dpsi/dt rad/s), ENU yaw."""
        raise NotImplementedError

    def velocity(self, t):
        s, _ = self.speed(t)
        psi, _ = self.heading(t)
        return np.array([s * math.cos(psi), s * math.sin(psi), 0.0])

    def acceleration(self, t):
        s, ds = self.speed(t)
        psi, dpsi = self.heading(t)
        c, sn = math.cos(psi), math.sin(psi)
        return np.array([ds * c - s * dpsi * sn, ds * sn + s * dpsi * c, 0.0])


class Stationary(Scenario):
    """The pivot at rest on the Earth at the initial position."""

    name = 'stationary'
    analytic_position = True

    def velocity(self, t):
        return np.zeros(3)

    def acceleration(self, t):
        return np.zeros(3)

    def position(self, t):
        return self.initial_latitude, self.initial_longitude


class Circle(HeadingTrack):
    """
    A turn at constant speed: psi = heading0 + (speed/radius) t.

    Parameters
    ----------
    speed : float
        m/s (default 20).
    radius : float
        Turn radius, m (default 500); positive turns left (counter-clockwise seen from above).
    heading : float
        Initial ENU yaw, rad (default 0 = east).

    """

    name = 'circle'

    def __init__(self, speed: float = 20.0, radius: float = 500.0, heading: float = 0.0,
                 **kwargs):
        super().__init__(**kwargs)
        self.s, self.rate, self.psi0 = float(speed), float(speed) / float(radius), float(heading)

    def speed(self, t):
        return self.s, 0.0

    def heading(self, t):
        return self.psi0 + self.rate * t, self.rate


class Ship(HeadingTrack):
    """
    A ship zigzagging with smooth changes of speed.

    s = speed + speed_amplitude sin(2 pi t / speed_period);
    psi = heading + zigzag_amplitude sin(2 pi t / zigzag_period).
    Defaults: 10 m/s +- 3 m/s over 600 s; +-20 deg every 240 s, mean heading north.
    """

    name = 'ship'

    def __init__(self, speed: float = 10.0, speed_amplitude: float = 3.0,
                 speed_period: float = 600.0, heading: float = math.pi / 2,
                 zigzag_amplitude: float = math.radians(20.0), zigzag_period: float = 240.0,
                 **kwargs):
        super().__init__(**kwargs)
        self.s0, self.ds = float(speed), float(speed_amplitude)
        self.ws = 2 * math.pi / speed_period
        self.psi0, self.dpsi = float(heading), float(zigzag_amplitude)
        self.wz = 2 * math.pi / zigzag_period

    def speed(self, t):
        return (self.s0 + self.ds * math.sin(self.ws * t),
                self.ds * self.ws * math.cos(self.ws * t))

    def heading(self, t):
        return (self.psi0 + self.dpsi * math.sin(self.wz * t),
                self.dpsi * self.wz * math.cos(self.wz * t))


class Aircraft(HeadingTrack):
    """
    Level cruise at constant speed flying a box: straight legs, then 90 deg left turns.

    Each cycle is ``leg`` s straight, then a ``turn`` s turn whose rate is a raised cosine
    (psi' = (pi/2)/turn * (1 - cos(2 pi u)), u in [0, 1]), so the bank angle starts and ends
    smoothly.  Defaults: 250 m/s, legs 120 s, turns 60 s (peak 3 deg/s, about 1.3 g lateral).
    """

    name = 'aircraft'

    def __init__(self, speed: float = 250.0, leg: float = 120.0, turn: float = 60.0,
                 heading: float = 0.0, **kwargs):
        super().__init__(**kwargs)
        self.s, self.leg, self.turn, self.psi0 = float(speed), float(leg), float(turn), heading

    def speed(self, t):
        return self.s, 0.0

    def heading(self, t):
        period = self.leg + self.turn
        n = math.floor(t / period)
        tau = t - n * period
        psi = self.psi0 + n * math.pi / 2
        if tau <= self.leg:
            return psi, 0.0
        u = (tau - self.leg) / self.turn
        psi += math.pi / 2 * (u - math.sin(2 * math.pi * u) / (2 * math.pi))
        return psi, math.pi / 2 / self.turn * (1 - math.cos(2 * math.pi * u))


class SchulerCirculation(Scenario):
    """
    Circulation with the Schuler period about a point of the equator (Zhbanov §5).

    Zhbanov's Earth-fixed axes xi eta zeta: eta = polar axis, zeta through the centre
    (latitude 0, longitude ``center_longitude``), xi = eta x zeta (east at the centre).  The
    pivot direction is n1 = (rho cos q, rho sin q, sqrt(1 - rho^2)), Z(5.1), with q = nu t + phase
    and nu = sqrt(g/R), Z(5.3): a small circle of angular radius asin(rho), run once per Schuler
    period relative to the Earth.  Hence

        latitude = asin(rho sin q),
        longitude = center_longitude + atan2(rho cos q, sqrt(1-rho^2)),
        V_E = R rho nu (-sin q, cos q, 0)_{xi eta zeta}  (Earth-relative; Earth's rotation adds
        U x P to the absolute velocity, which the simulator does itself).

    Parameters
    ----------
    rho : float
        Sine of the angular radius of the circle (default 0.0157, about 100 km; speed R rho nu).
    gravity : float
        g, m/s^2, for nu; use the simulator's value so that the circulation is exactly Schuler.
    center_longitude : float
        deg.  phase : float, rad, q at t = 0 (default 0: on the equator, heading north).

    """

    name = 'schuler_circulation'
    analytic_position = True

    def __init__(self, rho: float = 0.0157, gravity: float = GRAVITY,
                 center_longitude: float = 0.0, phase: float = 0.0, **kwargs):
        super().__init__(**kwargs)
        if not 0.0 < rho < 1.0:
            raise ValueError(f'schuler_circulation: rho must be in (0, 1), got {rho!r}')
        self.rho, self.phase = float(rho), float(phase)
        self.nu = math.sqrt(float(gravity) / self.earth_radius)
        self.center_longitude = float(center_longitude)
        self.cos_radius = math.sqrt(1.0 - self.rho ** 2)

    def _q(self, t):
        return self.nu * t + self.phase

    def _lat_lon_rad(self, t):
        q = self._q(t)
        lat = math.asin(self.rho * math.sin(q))
        dlon = math.atan2(self.rho * math.cos(q), self.cos_radius)
        return lat, dlon

    def _enu_axes(self, t):
        """ENU unit vectors at the pivot, in xi eta zeta components (rows: e, n, u)."""
        lat, dlon = self._lat_lon_rad(t)
        # Position in (zeta, xi, eta) = (x, y, z) of an ECEF frame turned to the centre meridian.
        sl, cl, sp, cp = math.sin(dlon), math.cos(dlon), math.sin(lat), math.cos(lat)
        east = np.array([-sl, cl, 0.0])
        north = np.array([-sp * cl, -sp * sl, cp])
        up = np.array([cp * cl, cp * sl, sp])
        return np.array([east, north, up]), lat

    def _earth_frame_kinematics(self, t):
        """V_E and its Earth-frame derivative A_E in the ECEF-like (zeta, xi, eta) axes."""
        q = self._q(t)
        r = self.earth_radius * self.rho
        v = r * self.nu * np.array([0.0, -math.sin(q), math.cos(q)])
        a = -r * self.nu ** 2 * np.array([0.0, math.cos(q), math.sin(q)])
        return v, a

    def velocity(self, t):
        axes, _ = self._enu_axes(t)
        v, _ = self._earth_frame_kinematics(t)
        out = axes @ v
        out[2] = 0.0  # exactly horizontal on the sphere; removes round-off
        return out

    def acceleration(self, t):
        axes, lat = self._enu_axes(t)
        v, a = self._earth_frame_kinematics(t)
        v_enu, a_enu = axes @ v, axes @ a
        v_enu[2] = 0.0
        r = self.earth_radius
        # d/dt of ENU components = Earth-frame derivative - transport rate x v (docs/physics.md).
        omega_en = np.array([-v_enu[1] / r, v_enu[0] / r, v_enu[0] * math.tan(lat) / r])
        out = a_enu - np.cross(omega_en, v_enu)
        out[2] = 0.0
        return out

    def position(self, t):
        lat, dlon = self._lat_lon_rad(t)
        return math.degrees(lat), self.center_longitude + math.degrees(dlon)


_FACTORIES: dict[str, Callable[..., Scenario]] = {
    'stationary': Stationary, 'circle': Circle, 'schuler_circulation': SchulerCirculation,
    'ship': Ship, 'aircraft': Aircraft,
}


def make_scenario(name: str, **options) -> Scenario:
    """
    Scenario by name; ``options`` go to its constructor (see each class).

    Raises
    ------
    ValueError
        One line naming the unknown scenario and the known ones.

    """
    if name not in _FACTORIES:
        raise ValueError(f"unknown scenario {name!r}; allowed: {', '.join(SCENARIOS)}")
    return _FACTORIES[name](**options)


class PositionSource:
    """
    ``position(t)`` for any scenario: analytic where available, else dead-reckoned.

    Dead reckoning (:class:`~gyro_platform.core.dead_reckoning.DeadReckoner`) takes the
    scenario's velocity and acceleration at the times it is called with, which must increase.
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self._reckoner = None if scenario.analytic_position else DeadReckoner(
            scenario.earth_radius, scenario.initial_latitude, scenario.initial_longitude)

    def __call__(self, t: float) -> tuple[float, float]:
        if self._reckoner is None:
            return self.scenario.position(t)
        return self._reckoner.advance(t, self.scenario.velocity(t),
                                      self.scenario.acceleration(t))


def sample_scenario(scenario: Scenario, t: np.ndarray) -> dict[str, np.ndarray]:
    """
    Return arrays for the batch ``simulate()``.

    t (N,), velocity (N,3), acceleration (N,3), latitude, longitude (N,) in deg.  ``t`` must be
    non-decreasing and start at >= 0.
    """
    t = np.asarray(t, dtype=float)
    vel = np.array([scenario.velocity(ti) for ti in t]).reshape(-1, 3)
    acc = np.array([scenario.acceleration(ti) for ti in t]).reshape(-1, 3)
    if scenario.analytic_position:
        pos = np.array([scenario.position(ti) for ti in t]).reshape(-1, 2)
        lat, lon = pos[:, 0], pos[:, 1]
    else:
        lat, lon = DeadReckoner(scenario.earth_radius, scenario.initial_latitude,
                                scenario.initial_longitude).track(t, vel, acc)
    return {'t': t, 'velocity': vel, 'acceleration': acc, 'latitude': lat, 'longitude': lon}
