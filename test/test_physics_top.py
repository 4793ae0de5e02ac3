"""The heavy symmetric (Lagrange) top, C§5 (docs/physics.md §4.6, §5.3 row 6)."""
import math

from gyro_platform import Simulator
import numpy as np
from reference import simulator as reference
from reference.equations import absolute_rate
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

I1, I3, LM, G, SPIN = 1.0, 0.5, 0.4, 9.81, 3.0
A = (I1 - I3) / I1
C = LM * G / I1
PARAMS = {'system': 'lagrange_top', 'equatorial_inertia': I1, 'polar_inertia': I3,
          'pendulosity': LM, 'spin_rate': SPIN, 'gravity': G,
          'initial_error': [0.6, 0.0, 0.0], 'initial_error_rate': [0.2, -0.5, 0.0]}


def run_top(max_step, duration):
    """(t, λ (N, 4), λ' (N, 4), the simulator) sampled every max_step."""
    sim = Simulator({**PARAMS, 'max_step': max_step})
    t = np.arange(int(round(duration / max_step)) + 1) * max_step  # one RK4 step per sample
    lam, dlam = [], []
    zero = np.zeros(3)
    for s in t:
        sim.step(s, zero, zero)
        y = sim.state_vector  # [Λ, Λ', ψ, φ, L]
        if y is not None:
            lam.append(y[:4])
            dlam.append(y[4:8])
    return t[1:], np.array(lam), np.array(dlam), sim


def first_integral(lam, dlam):
    """Return h = Σλ'² + c(λ1² + λ2²) (C§5), rad²/s²."""
    return np.sum(dlam * dlam, 1) + C * (lam[:, 1] ** 2 + lam[:, 2] ** 2)


def nutation_period():
    """Period of u = cos θ from u'² = (1-u²)(e0 + βu) - (b - a'u)² (docs/physics.md §5.3 row 6)."""
    sim = reference.Simulator({**PARAMS, 'max_step': 0.01})
    y0 = initial_state(sim)
    lam, dlam = y0[:4], y0[4:8]
    p, q, r = absolute_rate(lam, dlam, sim.dynamics.kinematics(0.0, y0, _Rest())[0])
    u0 = 1 - 2 * (lam[1] ** 2 + lam[2] ** 2)
    beta, a_prime = 2 * LM * G / I1, I3 * r / I1
    e0 = p * p + q * q - beta * u0          # 2E'/I1 with E' = ½I1(p² + q²) - lm g u
    z_body_up = np.array([2 * (lam[1] * lam[3] - lam[0] * lam[2]),    # A's third column:
                          2 * (lam[2] * lam[3] + lam[0] * lam[1]), u0])  # up in body axes
    b = (I1 * p * z_body_up[0] + I1 * q * z_body_up[1] + I3 * r * z_body_up[2]) / I1

    def f(u):
        return (1 - u * u) * (e0 + beta * u) - (b - a_prime * u) ** 2

    grid = np.linspace(-1, 1, 20001)
    roots = [brentq(f, grid[i], grid[i + 1]) for i in range(len(grid) - 1)
             if f(grid[i]) * f(grid[i + 1]) < 0]
    lo = max(x for x in roots if x <= u0 + 1e-12)
    hi = min(x for x in roots if x >= u0 - 1e-12)
    # Substituting u = lo + (hi - lo) sin²φ removes the inverse-square-root end singularities.
    integrand = lambda phi: 2 * (hi - lo) * math.sin(phi) * math.cos(phi) / math.sqrt(  # noqa
        max(f(lo + (hi - lo) * math.sin(phi) ** 2), 1e-300))
    return 2 * quad(integrand, 0, math.pi / 2, epsabs=0, epsrel=1e-11, limit=200)[0], lo, hi


def initial_state(sim):
    """Return the state [Λ, Λ', ...] the parameters start from at t = 0 (the reference's)."""
    p = sim.params
    ref = reference.Simulator(p)
    return ref.dynamics.initial_state(0.0, 0.0, 0.0, _Rest(), np.array(p['initial_error']),
                                      np.array(p['initial_error_rate']))


class _Rest:
    def evaluate(self, t):
        return np.zeros(2), np.zeros(2), np.zeros(2)


def test_first_integral_conserved_over_100_nutation_periods():
    """
    Check that h is constant to 1e-10 relative over 100 nutation periods (155 s).

    At max_step 0.003 s and 0.0015 s (516 and 1032 steps a period); the drift falls by more than 12
    when the step halves (measured: about 2⁵ until round-off, ~1e-12 here, takes over).
    """
    period, _, _ = nutation_period()
    assert 1.0 < period < 5.0
    drifts = []
    for max_step in (0.003, 0.0015):
        _, lam, dlam, _ = run_top(max_step, 100 * period)
        h = first_integral(lam, dlam)
        drifts.append(np.abs(h / h[0] - 1).max())
    assert drifts[0] < 1e-10 and drifts[1] < 1e-10
    assert drifts[0] / drifts[1] > 12


def test_nutation_period_matches_elliptic_oracle():
    """
    Check that u = cos θ oscillates between the roots of the cubic with the period 2∫du/√f(u).

    Measured from the turning points of the simulated tilt, to 1e-7 relative; the turning points
    match the roots to 1e-8.
    """
    period, lo, hi = nutation_period()
    t, lam, _, _ = run_top(0.005, 12 * period)
    u = 1 - 2 * (lam[:, 1] ** 2 + lam[:, 2] ** 2)
    minima, maxima = [], []
    for i in range(1, len(u) - 1):
        d = u[i - 1] - 2 * u[i] + u[i + 1]
        # Vertex of the parabola through three samples.
        vertex = (t[i] + 0.005 * 0.5 * (u[i - 1] - u[i + 1]) / d,
                  u[i] - (u[i + 1] - u[i - 1]) ** 2 / (8 * d))
        if u[i] < u[i - 1] and u[i] <= u[i + 1]:
            minima.append(vertex)
        elif u[i] > u[i - 1] and u[i] >= u[i + 1]:
            maxima.append(vertex)
    times = np.array([m[0] for m in minima])
    assert len(times) >= 10
    measured = (times[-1] - times[0]) / (len(times) - 1)
    assert abs(measured / period - 1) < 1e-7
    assert max(abs(m[1] - lo) for m in minima) < 1e-8
    assert max(abs(m[1] - hi) for m in maxima) < 1e-8


def test_motion_splits_into_two_subsystems():
    """
    C§5: (λ0, λ3) and (λ1, λ2) obey two independent systems.

    They have b1 = h - 2c - ½ar², b2 = h + c - ½ar², χ1 = -2c(λ0² + λ3²), χ2 = 2c(λ1² + λ2²).  Each
    is integrated on its own with DOP853 (rtol 1e-12) from the simulator's initial state; the full
    simulation matches them to 1e-8 over 30 s at max_step 0.005 s, and the difference falls by
    12..20 from max_step 0.01 s (it is the simulator's truncation).
    """
    errors = [_split_error(max_step) for max_step in (0.01, 0.005)]
    assert errors[1] < 1e-8
    assert 12 < errors[0] / errors[1] < 20


def _split_error(max_step):
    t, lam, dlam, sim = run_top(max_step, 30.0)
    y0 = initial_state(sim)
    h = first_integral(y0[None, :4], y0[None, 4:8])[0]
    ar = A * SPIN
    b1, b2 = h - 2 * C - 0.5 * ar * SPIN, h + C - 0.5 * ar * SPIN

    def sub1(s, y):  # y = (λ0, λ3, λ0', λ3')
        chi1 = -2 * C * (y[0] ** 2 + y[1] ** 2)
        return [y[2], y[3], -ar * y[3] - b1 * y[0] + chi1 * y[0],
                ar * y[2] - b1 * y[1] + chi1 * y[1]]

    def sub2(s, y):  # y = (λ1, λ2, λ1', λ2')
        chi2 = 2 * C * (y[0] ** 2 + y[1] ** 2)
        return [y[2], y[3], ar * y[3] - b2 * y[0] + chi2 * y[0],
                -ar * y[2] - b2 * y[1] + chi2 * y[1]]

    opts = {'t_eval': t, 'method': 'DOP853', 'rtol': 1e-12, 'atol': 1e-14}
    s1 = solve_ivp(sub1, (0, t[-1]), [y0[0], y0[3], y0[4], y0[7]], **opts)
    s2 = solve_ivp(sub2, (0, t[-1]), [y0[1], y0[2], y0[5], y0[6]], **opts)
    # The tilt nutates substantially: a real test.
    assert np.ptp(lam[:, 1] ** 2 + lam[:, 2] ** 2) > 0.01
    return max(np.abs(s1.y[0] - lam[:, 0]).max(), np.abs(s1.y[1] - lam[:, 3]).max(),
               np.abs(s2.y[0] - lam[:, 1]).max(), np.abs(s2.y[1] - lam[:, 2]).max())
