"""
Base-motion scenarios (gyro_platform.core.scenarios) and the ``base_motion`` executable.

Offline, for every scenario:

* the acceleration is the time derivative of the velocity's ENU components: 4th-order central
  differences with h = 1 ms; truncation <= h^2 |v'''| ~ 1e-7 m/s^2 at the aircraft's turn
  entries (a kink in psi'''), round-off ~ 1e-10 m/s^2, so the tolerance is 1e-6 m/s^2;
* the positions (the fixes base_motion publishes) are the integral of the velocity on the
  sphere, phi' = v_n / R, L' = v_e / (R cos phi): compared with an independent DOP853
  integration (rtol 1e-12) over 20 min, to 1e-8 deg (about 1 mm);
* schuler_circulation is Zhbanov §5 (docs/physics.md §5.3): n1 = (rho cos q, rho sin q,
  sqrt(1 - rho^2)) in the axes xi eta zeta (eta polar, zeta through the centre on the
  equator, xi = eta x zeta), q = nu t + q0, nu = sqrt(g / R); position to 1e-12 (unit
  vector), velocity and acceleration against 8th-order differences of that n1(t) (test/paths.py,
  independent of the scenario's own formulas) to 1e-7 m/s and 1e-8 m/s^2 (the differences' own
  round-off is R eps sum|w| / h^k ~ 1e-9 m/s and 4e-9 m/s^2 with R = 6.4e6 m, h = 1 s).

Across processes: base_motion started with a duration publishes base/velocity,
base/acceleration, base/fix and /clock, one each per sample, stamped start_time + k / rate to
the nanosecond, with the scenario's values (to 1e-12: the same float operations), and exits by
itself with code 0; without start_time, sample 0 is stamped with the wall clock (the ROS
clock) when it goes out.
"""
import math
import time

from conftest import wait_for
from geometry_msgs.msg import AccelStamped, TwistStamped
from gyro_platform.core.parameters import EARTH_RADIUS, GRAVITY
from gyro_platform.core.scenarios import make_scenario, PositionSource, SCENARIOS
import numpy as np
from paths import derivatives, enu_inputs
import pytest
from rosgraph_msgs.msg import Clock
from scipy.integrate import solve_ivp
from sensor_msgs.msg import NavSatFix


DERIV_TOL = 1e-6     # m/s^2, finite-difference derivative vs acceleration()
POSITION_TOL = 1e-8  # deg, positions vs the integrated velocity
START_S = 120.0      # subprocess start-up + discovery
RUN_S = 60.0         # base_motion to finish its (short) run
TIMES = np.concatenate([np.linspace(0.3, 1200.0, 161), [119.9995, 120.0, 120.0005, 180.0]])
# Away from the Earth's poles; one per scenario so that every code path is covered.
OPTIONS = {'stationary': {'initial_latitude': 30.0, 'initial_longitude': 10.0},
           'circle': {'initial_latitude': 45.0, 'initial_longitude': -70.0},
           'schuler_circulation': {'center_longitude': 25.0, 'phase': 0.3},
           'ship': {'initial_latitude': -35.0, 'initial_longitude': 150.0},
           'aircraft': {'initial_latitude': 60.0, 'initial_longitude': 5.0}}


def central_derivative(fn, t: float, h: float = 1e-3) -> np.ndarray:
    """4th-order central difference of a vector function at t."""
    return (fn(t - 2 * h) - 8 * fn(t - h) + 8 * fn(t + h) - fn(t + 2 * h)) / (12 * h)


def test_every_scenario_is_covered():
    assert set(OPTIONS) == set(SCENARIOS)


@pytest.mark.parametrize('name', SCENARIOS)
def test_acceleration_is_the_derivative_of_the_velocity(name):
    scenario = make_scenario(name, **OPTIONS[name])
    worst = 0.0
    for t in TIMES:
        a = scenario.acceleration(t)
        numeric = central_derivative(scenario.velocity, t)
        worst = max(worst, float(np.max(np.abs(a - numeric))))
        assert scenario.velocity(t)[2] == 0.0 and a[2] == 0.0  # horizontal on the sphere
    assert worst < DERIV_TOL, f'{name}: |a - dv/dt| up to {worst:.3g} m/s^2'
    if name != 'stationary':  # the comparison is not vacuous
        assert max(np.linalg.norm(scenario.acceleration(t)) for t in TIMES) > 1e-3


@pytest.mark.parametrize('name', SCENARIOS)
def test_fixes_are_the_dead_reckoned_velocity(name):
    """
    The published fixes follow the velocity: φ' = v_n/R, L' = v_e/(R cos φ) (DOP853 oracle).

    Sampled at 5 Hz (base_motion publishes at ``rate``, 200 Hz by default): the dead reckoner
    integrates the samples' Hermite interpolant, 4th-order accurate in the sample interval.
    """
    scenario = make_scenario(name, **OPTIONS[name])
    where = PositionSource(scenario)
    times = np.arange(0.3, 1200.0, 0.2)
    fixes = np.array([where(t) for t in times])
    r = scenario.earth_radius

    def rate(t, y):
        v = scenario.velocity(t)
        return [v[1] / r, v[0] / (r * math.cos(y[0]))]
    start = np.radians(fixes[0])
    sol = solve_ivp(rate, (times[0], times[-1]), start, method='DOP853', rtol=1e-12,
                    atol=1e-15, t_eval=times, max_step=1.0)
    integrated = np.degrees(sol.y.T)
    np.testing.assert_allclose(fixes, integrated, rtol=0, atol=POSITION_TOL)
    if name != 'stationary':
        assert np.max(np.abs(fixes - fixes[0])) > 1e-3  # the base did move (> 100 m)


def zhbanov_n1_ecef(t: float, rho: float, nu: float, q0: float, center_lon_deg: float):
    """
    Z(5.1) n1 in ECEF (x: latitude 0 / longitude 0, z: polar axis).

    xi eta zeta -> ECEF: zeta = the centre's radius, xi = eta x zeta = east at the centre,
    eta = the polar axis.
    """
    q = nu * t + q0
    in_centre_axes = np.array([math.sqrt(1 - rho ** 2), rho * math.cos(q), rho * math.sin(q)])
    c, s = math.cos(math.radians(center_lon_deg)), math.sin(math.radians(center_lon_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ in_centre_axes


@pytest.mark.parametrize('rho, gravity', [(0.0157, GRAVITY), (0.3, 9.7)])
def test_schuler_circulation_is_zhbanov_section_5(rho, gravity):
    q0, centre = 0.3, 25.0
    scenario = make_scenario('schuler_circulation', rho=rho, gravity=gravity,
                             center_longitude=centre, phase=q0)
    nu = math.sqrt(gravity / EARTH_RADIUS)  # Z(5.3): q' = nu, the Schuler frequency

    def path(t):
        return zhbanov_n1_ecef(t, rho, nu, q0, centre)
    times = np.linspace(0.0, 2 * math.pi / nu, 41)  # one Schuler period
    for t in times:
        lat, lon = np.radians(scenario.position(t))
        n1 = np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon),
                       math.sin(lat)])
        np.testing.assert_allclose(n1, path(t), rtol=0, atol=1e-12)
        # a small circle of angular radius asin(rho) about the centre on the equator
        assert n1 @ zhbanov_n1_ecef(0.0, 0.0, nu, 0.0, centre) == pytest.approx(
            math.sqrt(1 - rho ** 2), abs=1e-12)
    velocity, acceleration = enu_inputs(path, times, EARTH_RADIUS, h=1.0)
    got_v = np.array([scenario.velocity(t) for t in times])
    got_a = np.array([scenario.acceleration(t) for t in times])
    np.testing.assert_allclose(got_v, velocity, rtol=0, atol=1e-7)
    np.testing.assert_allclose(got_a, acceleration, rtol=0, atol=1e-8)
    speed = EARTH_RADIUS * rho * nu  # |R n1'| = R rho q'
    np.testing.assert_allclose(np.linalg.norm(got_v, axis=1), speed, rtol=1e-12)
    # after one Schuler period the pivot is back where it started
    np.testing.assert_allclose(scenario.position(times[-1]), scenario.position(0.0), rtol=0,
                               atol=1e-9)
    _, dn1, _ = derivatives(path, 0.0, 1.0)
    assert np.linalg.norm(dn1) == pytest.approx(rho * nu, rel=1e-10)


# ---------------------------------------------------------------------------- across processes
def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_base_motion_publishes_stamped_samples_and_exits(launch, ros):
    rate, duration, start = 50.0, 1.0, 1000.25
    topics = {'velocity': ros.collect(TwistStamped, 'base/velocity'),
              'acceleration': ros.collect(AccelStamped, 'base/acceleration'),
              'fix': ros.collect(NavSatFix, 'base/fix'),
              'clock': ros.collect(Clock, '/clock')}
    proc = launch('base_motion', '--ros-args', '-p', 'scenario:=ship', '-p', f'rate:={rate}',
                  '-p', f'duration:={duration}', '-p', f'start_time:={start}',
                  '-p', 'time_scale:=4.0', '-p', 'publish_clock:=true',
                  '-p', 'initial_latitude:=-35.0', '-p', 'initial_longitude:=150.0',
                  '-p', 'wait_for_subscribers:=1', '-p', 'settle_time:=1.0')
    assert proc.wait(timeout=START_S + RUN_S) == 0, proc.logs()
    n = int(duration * rate) + 1  # samples k = 0 .. duration * rate
    wait_for(lambda: all(len(m) >= n for m in topics.values()), 10.0,
             f'{n} samples on every topic ({ {k: len(v) for k, v in topics.items()} })')
    assert {k: len(v) for k, v in topics.items()} == {k: n for k in topics}
    for received in topics.values():
        ros.destroy(received.subscription)
    expected_ns = [round(start * 1e9) + round(k * 1e9 / rate) for k in range(n)]
    for name in ('velocity', 'acceleration', 'fix'):
        assert [stamp_ns(m.header.stamp) for m in topics[name]] == expected_ns, name
    assert [stamp_ns(m.clock) for m in topics['clock']] == expected_ns
    scenario = make_scenario('ship', initial_latitude=-35.0, initial_longitude=150.0)
    where = PositionSource(scenario)
    for k in range(n):
        tau = k / rate
        v, a, fix = (topics[name][k] for name in ('velocity', 'acceleration', 'fix'))
        got_v = [v.twist.linear.x, v.twist.linear.y, v.twist.linear.z]
        got_a = [a.accel.linear.x, a.accel.linear.y, a.accel.linear.z]
        np.testing.assert_allclose(got_v, scenario.velocity(tau), rtol=0, atol=1e-12)
        np.testing.assert_allclose(got_a, scenario.acceleration(tau), rtol=0, atol=1e-12)
        np.testing.assert_allclose([fix.latitude, fix.longitude], where(tau), rtol=0,
                                   atol=1e-12)
        assert fix.status.status >= NavSatFix().status.STATUS_FIX


def test_base_motion_stamps_from_the_ros_clock_by_default(launch, ros):
    """Without start_time, sample 0 carries the wall clock at publication, then k / rate."""
    rate, duration = 20.0, 0.5
    velocity = ros.collect(TwistStamped, 'base/velocity')
    before = time.time_ns()
    proc = launch('base_motion', '--ros-args', '-p', f'rate:={rate}', '-p',
                  f'duration:={duration}', '-p', 'wait_for_subscribers:=1',
                  '-p', 'settle_time:=0.2')
    assert proc.wait(timeout=START_S + RUN_S) == 0, proc.logs()
    after = time.time_ns()
    n = int(duration * rate) + 1
    wait_for(lambda: len(velocity) >= n, 10.0, f'{n} samples ({len(velocity)})')
    ros.destroy(velocity.subscription)
    stamps = [stamp_ns(m.header.stamp) for m in velocity]
    assert before < stamps[0] < after          # the wall clock, not 0
    assert [s - stamps[0] for s in stamps] == [round(k * 1e9 / rate) for k in range(n)]
