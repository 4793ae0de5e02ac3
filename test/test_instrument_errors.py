"""
Instrument errors against closed forms: disturbance torques and gyro drifts, constant and random.

Small angles, the base at rest, ``earth_rate: 0`` (ν² = g/R) unless stated; each at two step
sizes.  The closed forms (docs/physics.md, "Instrument errors"):

* Schuler pendulum, constant torque L about x: θ_x = (L / (lm g)) (1 - cos νt);
* ins_platform, constant drift ε about x: θ_x = (ε / ν) sin νt;
* ins_platform, white drift of density N: Var θ_x = N² (t/2 + sin 2νt / (4ν));
* the Gauss-Markov bias: variance σ², autocorrelation e^(-|τ|/T);
* ins_platform on the rotating Earth: a linear error model integrated here with scipy.
"""
from __future__ import annotations

import math

from gyro_platform import simulate, Simulator
from gyro_platform.core.ensemble import simulate_ensemble
from gyro_platform.core.kernel.layout import M_NOISE
from gyro_platform.core.parameters import ParameterError
import numpy as np
import pytest
from reference.simulator import simulate as reference_simulate
from scipy.integrate import solve_ivp

R, G = 6_371_000.0, 9.81
NU = math.sqrt(G / R)
T_S = 2.0 * math.pi / NU
AT_REST = {'earth_rate': 0.0}


def rest(duration: float, dt: float):
    """Sample times and zero velocity/acceleration (the base at rest)."""
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    v = np.zeros((len(t), 3))
    return t, v, v.copy()


@pytest.mark.parametrize('max_step', [1.0, 0.25])
def test_constant_torque_on_a_schuler_pendulum(max_step):
    """θ_x = (L/(lm g))(1 - cos νt) over a Schuler period; 1e-9 of its peak (linear theory)."""
    lm, torque = 2.0, 1e-4
    t, v, a = rest(T_S, 5.0)
    r = simulate({**AT_REST, 'pendulosity': lm, 'disturbance_torque': [torque, 0.0, 0.0],
                  'max_step': max_step}, t, v, a)
    exact = torque / (lm * G) * (1.0 - np.cos(NU * t))
    assert np.max(np.abs(r.error_angles[:, 0] - exact)) <= 1e-9 * exact.max()
    assert np.max(np.abs(r.error_angles[:, 1:])) <= 1e-15
    # the first-order form (ω_d integrated, L in C(1.1)) agrees: an independent route
    ref = reference_simulate({**AT_REST, 'pendulosity': lm, 'max_step': 5.0,
                              'disturbance_torque': [torque, 0.0, 0.0]}, t[::20], v[::20],
                             a[::20], form='first_order')
    assert np.max(np.abs(ref.error_angles[:, 0] - exact[::20])) <= 1e-9 * exact.max()


@pytest.mark.parametrize('max_step', [1.0, 0.25])
def test_constant_drift_on_an_ins_platform(max_step):
    """
    θ_x = (ε/ν) sin νt, to 2 θ_max² of its peak; the gyros read ε at the start.

    The closed form is the linear theory: the exact motion differs from it by O(θ²) relative
    (θ_max = 8e-5 rad here, θ_max² = 6.5e-9), the same at both steps.
    """
    eps = 1e-7
    t, v, a = rest(T_S, 5.0)
    params = {**AT_REST, 'system': 'ins_platform', 'drift_rate': [eps, 0.0, 0.0],
              'max_step': max_step}
    r = simulate(params, t, v, a)
    exact = eps / NU * np.sin(NU * t)
    peak = np.max(np.abs(exact))
    assert np.max(np.abs(r.error_angles[:, 0] - exact)) <= 2 * peak ** 2 * peak
    assert r.angular_velocity[0] == pytest.approx([eps, 0.0, 0.0], abs=1e-20)
    ref = reference_simulate({**params, 'max_step': 5.0}, t[::20], v[::20], a[::20],
                             form='first_order')
    assert np.max(np.abs(ref.error_angles[:, 0] - exact[::20])) <= 2 * peak ** 2 * peak


@pytest.mark.parametrize('system, torque, drift', [
    ('schuler_pendulum', [3e-4, -2e-4, 0.0], [0.0, 0.0, 0.0]),
    ('ins_platform', [1e-4, 2e-4, 0.0], [1e-7, -2e-7, 3e-7]),
    ('gyrohorizoncompass', [1e-4, -1e-4, 0.0], [0.0, 0.0, 0.0]),
])
def test_constant_errors_equal_the_reference_on_a_moving_base(system, torque, drift):
    """A turning ship-like motion: the kernels equal the first-order reference to 1e-9 rad."""
    t = np.arange(0.0, 600.0, 0.5)
    w = 2 * math.pi / 300.0
    v = np.stack([8.0 + 3.0 * np.cos(w * t), 3.0 * np.sin(w * t), 0 * t], axis=1)
    acc = np.stack([-3.0 * w * np.sin(w * t), 3.0 * w * np.cos(w * t), 0 * t], axis=1)
    params = {'system': system, 'disturbance_torque': torque, 'drift_rate': drift,
              'initial_latitude': 40.0, 'max_step': 0.25,
              'reference_trihedron': 'darboux' if system == 'gyrohorizoncompass' else
              'azimuth_free'}
    ours = simulate(params, t, v, acc)
    ref = reference_simulate(params, t, v, acc, form='first_order')
    assert np.max(np.abs(ours.error_angles - ref.error_angles)) <= 1e-9
    assert np.max(np.abs(ours.angular_velocity - ref.angular_velocity)) <= 1e-12
    assert np.max(np.abs(ours.specific_force - ref.specific_force)) <= 1e-9
    ideal = simulate({**params, 'disturbance_torque': [0.0] * 3, 'drift_rate': [0.0] * 3},
                     t, v, acc)
    assert np.max(np.abs(ours.error_angles - ideal.error_angles)) > 1e-6   # the errors act


@pytest.mark.parametrize('max_step, members', [(1.0, 4000), (0.25, 2000)])
def test_angle_random_walk_variance(max_step, members):
    """
    White drift of density N: Var θ_x(t) = N² (t/2 + sin 2νt / (4ν)) over the ensemble.

    The sample variance of M normal deviates has a relative standard deviation √(2/(M-1))
    (3.2 % for 2000, 2.2 % for 4000 members); the bound used is 4.5 of those at each of the
    sampled times (about 1e-5 for a false alarm at each).  The mean stays within 4.5 standard
    errors of 0, and y behaves as x.
    """
    density = 1e-5
    t, v, a = rest(T_S, 50.0)
    params = {**AT_REST, 'system': 'ins_platform', 'drift_noise_density': density,
              'max_step': max_step, 'noise_seed': 11}
    res = simulate_ensemble(params, t, v, a, initial_error=np.zeros((members, 3)), keep='all')
    theory = density ** 2 * (t / 2 + np.sin(2 * NU * t) / (4 * NU))
    bound = 4.5 * math.sqrt(2.0 / (members - 1))
    for axis in (0, 1):
        theta = res.error_angles[:, :, axis]
        var = theta.var(axis=0, ddof=1)
        check = slice(10, None, 10)                          # t >= 500 s, every 500 s
        assert np.all(np.abs(var[check] / theory[check] - 1.0) < bound), \
            np.max(np.abs(var[check] / theory[check] - 1.0))
        assert np.all(np.abs(theta.mean(axis=0)[check]) < 4.5 * np.sqrt(theory[check] / members))
    # the azimuth error is the random walk itself: Var ψ = N² t
    var_z = res.error_angles[:, -1, 2].var(ddof=1)
    assert abs(var_z / (density ** 2 * t[-1]) - 1.0) < bound


def test_a_member_does_not_depend_on_the_split():
    """Member k's noise comes from noise_seed and k: a sub-ensemble gives the same bits."""
    t, v, a = rest(2000.0, 10.0)
    params = {**AT_REST, 'system': 'ins_platform', 'drift_noise_density': 1e-5,
              'drift_bias_sigma': 1e-6, 'torque_noise_density': 1e-2, 'noise_seed': 3}
    whole = simulate_ensemble(params, t, v, a, initial_error=np.zeros((70, 3)), keep='all')
    part = simulate_ensemble(params, t, v, a, initial_error=np.zeros((5, 3)), keep='all',
                             member_index=np.arange(65, 70))
    assert np.array_equal(part.error_angles, whole.error_angles[65:70])
    one = simulate({**params, 'noise_seed': 3}, t, v, a)     # simulate() draws member 0's
    # the same numbers but for the vectorised loop's fused multiply-adds
    assert np.max(np.abs(one.error_angles - whole.error_angles[0])) <= 1e-12 * np.max(
        np.abs(one.error_angles))
    other = simulate({**params, 'noise_seed': 4}, t, v, a)
    assert not np.allclose(other.error_angles, one.error_angles)


@pytest.mark.parametrize('step', [5.0, 10.0])
def test_gauss_markov_bias_statistics(step):
    """
    The bias has variance σ² and autocorrelation e^(-|τ|/T), at steps of T/2 and T.

    Exact discretisation b_(k+1) = b_k e^(-h/T) + σ √(1 - e^(-2h/T)) ξ: Euler's 1 - h/T would
    give 0.5 and 0 at one step, not e^(-1/2) = 0.607 and e^(-1) = 0.368.  Over 40 000
    correlation times (2 axes), the estimates' standard errors are below 0.01; bound 0.03.
    """
    sigma, corr = 2e-6, 10.0
    sim = Simulator({**AT_REST, 'system': 'ins_platform', 'drift_bias_sigma': sigma,
                     'drift_bias_time': corr, 'max_step': step, 'noise_seed': 9})
    n = int(40_000 * corr / step)
    b = np.empty((n, 3))
    zero = (0.0, 0.0, 0.0)
    for i in range(n):
        sim.step(i * step, zero, zero)
        b[i] = sim.memory[M_NOISE + 4:M_NOISE + 7]
    b = b[1:]                                   # the bias exists from the first interval on
    for axis in range(2):
        x = b[:, axis]
        assert x.var() / sigma ** 2 == pytest.approx(1.0, abs=0.03)
        for lag in (1, 2, 4):
            rho = np.mean(x[:-lag] * x[lag:]) / x.var()
            assert rho == pytest.approx(math.exp(-lag * step / corr), abs=0.03), lag


def test_drift_on_the_rotating_earth_against_a_linear_error_model():
    """
    A constant drift on an ins_platform at rest at 45° for 30 h, the Earth turning.

    The independent linear model, in the ideal (azimuth-free) frame's axes: error rotation
    φ, dynamic-rate error δω:  φ' = δω + ε + φ × Ω,  δω_x' = (φ_z f_x - φ_x f_z)/R,
    δω_y' = (φ_z f_y - φ_y f_z)/R, with Ω the frame's absolute rate (the horizontal Earth
    rate U cos φ, turning at U sin φ in these axes as the frame wanders at ψ' = -U sin φ) and
    f the specific force (gravity less the centripetal part).  It holds the Schuler (84 min),
    Foucault (U sin φ: these axes turn at -U sin φ from the geographic ones, so in east-north
    axes the Schuler swing's plane turns at U sin φ) and 24 h components (Ω itself, the
    azimuth error coupling the horizontal Earth rate into the tilt).  The simulator agrees to
    2e-3 of each component's
    size: the model's neglected terms are second order, relative size about max |φ| (5e-4
    with these drifts, the azimuth error growing to 5e-4 rad); and it differs from the
    non-rotating (ε/ν) sin νt by far more.
    """
    lat, U = math.radians(45.0), 7.292115e-5
    eps = np.radians([0.001, -0.0005, 0.001]) / 3600.0            # 0.001 deg/h etc.
    t, v, a = rest(30 * 3600.0, 60.0)
    r = simulate({'system': 'ins_platform', 'initial_latitude': 45.0, 'earth_rate': U,
                  'drift_rate': eps.tolist(), 'max_step': 10.0}, t, v, a)

    def model(time, y):
        phi, dw = y[:3], y[3:]
        psi = -U * math.sin(lat) * time                           # x0 from east, ccw
        c, s = math.cos(psi), math.sin(psi)
        n = U * math.cos(lat)                                     # Ω = north, horizontal
        omega = np.array([s * n, c * n, 0.0])
        fn = U * U * R * math.cos(lat) * math.sin(lat)            # f: north and up parts
        f = np.array([s * fn, c * fn, G - U * U * R * math.cos(lat) ** 2])
        dphi = np.array([dw[0], dw[1], 0.0]) + eps + np.cross(phi, omega)
        ddw = [(phi[2] * f[0] - phi[0] * f[2]) / R, (phi[2] * f[1] - phi[1] * f[2]) / R]
        return np.concatenate([dphi, ddw])

    lin = solve_ivp(model, (0.0, t[-1]), np.zeros(5), t_eval=t, rtol=1e-10, atol=1e-16,
                    method='DOP853').y[:3].T
    size = np.max(np.abs(lin), axis=0)
    assert np.all(np.max(np.abs(r.error_angles - lin), axis=0) <= 2e-3 * size)
    flat = np.stack([eps[0] / NU * np.sin(NU * t), eps[1] / NU * np.sin(NU * t), eps[2] * t],
                    axis=1)                                       # the non-rotating Earth
    miss = np.max(np.abs(r.error_angles - flat), axis=0) / size
    assert np.max(miss) > 25 * 2e-3, miss                        # 14 % here


def test_errors_only_where_they_mean_something():
    """A drift on a pendulum, or a torque about the prescribed spin axis: a clear error."""
    t, v, a = rest(10.0, 1.0)
    with pytest.raises(ParameterError, match='drift_rate.*ins_platform'):
        simulate({'drift_rate': [1e-7, 0, 0]}, t, v, a)
    with pytest.raises(ParameterError, match='drift_noise_density.*ins_platform'):
        simulate({'system': 'gyroframe', 'polar_inertia': 1.0, 'drift_noise_density': 1e-6},
                 t, v, a)
    with pytest.raises(ParameterError, match='disturbance_torque.*z'):
        simulate({'disturbance_torque': [0, 0, 1e-3]}, t, v, a)
    with pytest.raises(ParameterError, match='noise_seed'):
        simulate({'noise_seed': -1}, t, v, a)
