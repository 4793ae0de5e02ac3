"""
The papers' exact and particular solutions as oracles (docs/physics.md §5.2-5.3).

Each dynamics case runs at two step sizes.  Where the oracle is exactly representable (λ ≡ 1) both
runs must hit it to round-off; where the run has truncation error, the error ratio shows order 4.
"""
import math

from gyro_platform import simulate, Simulator
import numpy as np
from paths import (darboux_rate, derivatives, enu_basis, enu_inputs, lat_lon_deg,
                   rotation_vector_between, smooth_manoeuvre)
import pytest
from reference import quaternion as quat
from scipy.integrate import solve_ivp
from scipy.special import ellipj, ellipk

R, G = 6_371_000.0, 9.81
NU = math.sqrt(G / R)
T_SCHULER = 2 * math.pi / NU


def angle_to_identity(q: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) of each quaternion row (w, x, y, z) away from identity."""
    return 2 * np.arctan2(np.linalg.norm(q[:, 1:], axis=1), np.abs(q[:, 0]))


# ---------------------------------------------------------------------------- §9 rows 1 and 3, 4
@pytest.mark.parametrize('system', ['schuler_pendulum', 'ins_platform'])
@pytest.mark.parametrize('max_step', [2.0, 0.5])
def test_schuler_tuned_platform_stays_on_azimuth_free_trihedron(system, max_step):
    """
    §9 row 1: λ ≡ 1 in the azimuth-free trihedron under arbitrary smooth manoeuvres.

    On a rotating Earth; tolerance 1e-10 rad on the error angle, at both step sizes.
    """
    t, vel, acc = smooth_manoeuvre(3 * 3600, 1.0, seed=1, speed=250.0, turn=0.02)
    params = {'system': system, 'reference_trihedron': 'azimuth_free',
              'initial_latitude': 52.0, 'initial_longitude': 13.0, 'max_step': max_step}
    res = simulate(params, t, vel, acc)
    assert angle_to_identity(res.error).max() < 1e-10
    assert res.tilt.max() < 1e-10
    # It moved: the platform turned a lot relative to ENU (the azimuth-free wander angle).
    assert angle_to_identity(res.orientation).max() > 0.05


def _iv_and_ghc_errors(trihedron, max_step):
    t, vel, acc = smooth_manoeuvre(3600, 1.0, seed=2, speed=200.0, turn=0.01)
    base = {'reference_trihedron': trihedron, 'initial_latitude': -33.0, 'max_step': max_step,
            'pendulosity': 2.0}
    iv = simulate({**base, 'system': 'instrument_vertical'}, t, vel, acc)
    sim = Simulator({**base, 'system': 'gyrohorizoncompass', 'angular_momentum': 1e6})
    worst_angle = worst_lam4 = 0.0
    for i in range(len(t)):
        state = sim.step(t[i], vel[i], acc[i])
        worst_angle = max(worst_angle, angle_to_identity(state.error[None])[0])
        if sim.state_vector is not None:
            # v = |V|, the absolute speed: Earth-relative velocity plus U×P.
            lat = math.radians(state.latitude)
            speed = math.hypot(vel[i, 0] + 7.292115e-5 * R * math.cos(lat), vel[i, 1])
            worst_lam4 = max(worst_lam4, abs(sim.state_vector[4] / (2.0 * speed) - 1.0))
    return angle_to_identity(iv.error).max(), np.abs(iv.error_angles[:, :2]).max(), \
        worst_angle, worst_lam4


@pytest.mark.parametrize('trihedron', ['darboux', 'azimuth_free', 'geographic'])
def test_instrument_vertical_and_gyrocompass_particular_solutions(trihedron):
    """
    §9 rows 3, 4: the instrument vertical and the gyrohorizoncompass follow the Darboux trihedron.

    λ = 1 there, and λ4 = lm·v, under a smooth manoeuvre on the rotating Earth.

    Integrated in the Darboux trihedron the instrument vertical is exact: error ≤ 1e-14 rad at
    both steps.  In the other trihedra it must turn with the Darboux azimuth, and the
    gyrocompass integrates λ4, both with RK4's 4th-order truncation error: ≤ 1e-10 rad at
    max_step 0.5 s and 0.25 s, ratio 12..20; the tilt stays ≤ 1e-12 rad.  λ4 relative error
    ≤ 1e-10.
    """
    coarse = _iv_and_ghc_errors(trihedron, 0.5)
    fine = _iv_and_ghc_errors(trihedron, 0.25)
    for iv_err, iv_tilt, ghc_err, lam4_err in (coarse, fine):
        assert iv_err < 1e-10 and ghc_err < 1e-10
        assert iv_tilt < 1e-12
        assert lam4_err < 1e-10
    # The gyrocompass integrates λ4' = M_y, so it has truncation error in every trihedron.
    assert 12 < coarse[2] / fine[2] < 20
    if trihedron == 'darboux':
        assert max(coarse[0], fine[0]) < 1e-14
    else:
        assert 12 < coarse[0] / fine[0] < 20


# ---------------------------------------------------------------------------- §9 row 2
def _heading_circle(duration, rate, speed=120.0, heading_rate=0.004):
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    psi = 0.3 + heading_rate * t
    vel = np.stack([speed * np.cos(psi), speed * np.sin(psi), 0 * t], 1)
    acc = np.stack([-speed * heading_rate * np.sin(psi), speed * heading_rate * np.cos(psi),
                    0 * t], 1)
    return t, vel, acc


@pytest.mark.parametrize('max_step', [1.0, 0.5])
def test_darboux_relative_equilibrium_kappa_rate_is_plus_r0(max_step):
    """
    §9 row 2: the Schuler pendulum relative to the Darboux trihedron, with κ' = +r0.

    There it is λ = (cos κ/2, 0, 0, -sin κ/2) with κ' = +r0.  The paper prints κ' = -r0 (C§6, C§7);
    that is wrong (docs/physics.md §7), and this test shows it: -r0 misses by O(1).

    Oracle: κ(t) = ∫ r0 dt with r0 = Ω + v_e tan φ / R (heading rate plus the geographic
    rate, non-rotating sphere) integrated by scipy's DOP853 at rtol 1e-12, independently of the
    simulator.  Tolerance on λ: 1e-9.
    """
    speed, rate_h = 120.0, 0.004
    t, vel, acc = _heading_circle(3000.0, 1.0, speed, rate_h)
    lat0 = 20.0
    sim = Simulator({'system': 'schuler_pendulum', 'reference_trihedron': 'darboux',
                     'earth_rate': 0.0, 'initial_latitude': lat0, 'max_step': max_step})
    lams = []
    for i in range(len(t)):
        sim.step(t[i], vel[i], acc[i])
        if i:
            lams.append(sim.state_vector[:4])
    lams = np.array(lams)

    def rhs(s, y):  # y = (φ, κ)
        psi = 0.3 + rate_h * s
        ve, vn = speed * math.cos(psi), speed * math.sin(psi)
        return [vn / R, rate_h + ve * math.tan(y[0]) / R]

    # κ(0) = 0.3: the azimuth-free ideal starts along east, the Darboux x0 along the velocity.
    sol = solve_ivp(rhs, (0, t[-1]), [math.radians(lat0), 0.3], t_eval=t[1:], method='DOP853',
                    rtol=1e-12, atol=1e-14)
    kappa = sol.y[1]
    plus = np.stack([np.cos(kappa / 2), 0 * kappa, 0 * kappa, -np.sin(kappa / 2)], 1)
    minus = np.stack([np.cos(-kappa / 2), 0 * kappa, 0 * kappa, -np.sin(-kappa / 2)], 1)
    assert np.abs(lams - plus).max() < 1e-9
    assert kappa[-1] > 10.0  # several turns: a real test of the sign
    assert np.abs(lams - minus).max() > 0.5


# ---------------------------------------------------------------------------- §9 row 5
def _pendulum_at_rest(theta0, duration, max_step):
    n = int(round(duration / max_step))
    t = np.linspace(0.0, duration, n + 1)
    zeros = np.zeros((len(t), 3))
    params = {'system': 'schuler_pendulum', 'earth_rate': 0.0, 'max_step': max_step,
              'initial_error': [theta0, 0.0, 0.0]}
    res = simulate(params, t, zeros, zeros)
    return t, res.error_angles[:, 0]


def _upward_crossings(t, x):
    """Return times where x crosses zero upward, by cubic interpolation through 4 samples."""
    out = []
    for i in np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]:
        j = slice(max(i - 1, 0), i + 3)
        poly = np.polynomial.Polynomial.fit(t[j], x[j], 3)
        roots = [r.real for r in poly.roots() if abs(r.imag) < 1e-9 and t[i] <= r.real <= t[i + 1]]
        out.append(roots[0])
    return np.array(out)


@pytest.mark.parametrize('max_step', [20.0, 10.0])
def test_small_tilt_oscillates_with_schuler_period(max_step):
    """
    §9 row 5, small tilt: period 2π√(R/g) = 5063.48 s = 84.39 min, within 1e-6 relative.

    θ0 = 1e-5 rad, so the amplitude correction to the period (θ0²/16 = 6e-12) is far below the
    tolerance; the period is measured over three oscillations from interpolated zero crossings.
    """
    assert T_SCHULER / 60 == pytest.approx(84.3913, abs=1e-4)
    t, theta = _pendulum_at_rest(1e-5, 3.3 * T_SCHULER, max_step)
    crossings = _upward_crossings(t, theta)
    assert len(crossings) == 3
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert abs(period / T_SCHULER - 1) < 1e-6


def test_large_tilt_follows_exact_pendulum_solution_with_order_four():
    """
    §9 row 5, large tilt θ0 = 1 rad: θ = 2 arcsin(k cd(νt | k²)), k = sin(θ0/2).

    Period 4K(k²)/ν.  Error at the sample times ≤ 1e-8 rad at max_step 10 s, and halving the step
    cuts it by 2⁴ (ratio between 12 and 20): the integrator is 4th order.
    """
    theta0 = 1.0
    k = math.sin(theta0 / 2)
    period = 4 * ellipk(k * k) / NU
    assert period / T_SCHULER > 1.06  # the finite amplitude really lengthens it
    errors = []
    for max_step in (20.0, 10.0):
        t, theta = _pendulum_at_rest(theta0, 2 * period, max_step)
        sn, cn, dn, _ = ellipj(NU * t, k * k)
        exact = 2 * np.arcsin(k * cn / dn)
        errors.append(np.abs(theta - exact).max())
    assert errors[1] < 1e-8
    assert 12 < errors[0] / errors[1] < 20
    crossings = _upward_crossings(t, theta)
    assert abs((crossings[1] - crossings[0]) / period - 1) < 1e-9


# ---------------------------------------------------------------------------- §9 row 9
@pytest.mark.parametrize('max_step', [2.0, 1.0])
def test_untuned_pendulum_matches_error_theory(max_step):
    """
    §9 row 9: an untuned pendulum (L = I1/lm = R/2) accelerated along the equator.

    Oracle: the exact scalar equation β'' = [w1 cos β - (g + w3) sin β]/L - q0', with
    w1 = v', w3 = -v²/R, q0' = w1/R, integrated by DOP853 at rtol 1e-12.  Tolerance 1e-11 rad
    (β itself is ~1e-5 rad).  The linear theory β'' + (g/L)β = (1/L - 1/R) w1 agrees to within
    the dropped terms: 1e-3 relative.
    """
    length = R / 2
    amp, omega = 2.0, 2 * math.pi / 600
    duration = 2 * T_SCHULER
    t = np.arange(0.0, duration + 0.5, 1.0)
    v = 20 + amp * np.sin(omega * t)
    dv = amp * omega * np.cos(omega * t)
    vel = np.stack([v, 0 * t, 0 * t], 1)
    acc = np.stack([dv, 0 * t, 0 * t], 1)
    params = {'system': 'physical_pendulum', 'earth_rate': 0.0, 'max_step': max_step,
              'pendulosity': 1.0, 'equatorial_inertia': length, 'polar_inertia': length}
    res = simulate(params, t, vel, acc)
    beta_sim = res.error_angles[:, 1]

    def exact(s, y):
        w1 = amp * omega * math.cos(omega * s)
        vv = 20 + amp * math.sin(omega * s)
        return [y[1], (w1 * math.cos(y[0]) - (G - vv * vv / R) * math.sin(y[0])) / length
                - w1 / R]

    sol = solve_ivp(exact, (0, t[-1]), [0.0, 0.0], t_eval=t, method='DOP853', rtol=1e-12,
                    atol=1e-16)
    assert np.abs(res.error_angles[:, 0]).max() < 1e-14  # no cross-track tilt
    assert np.abs(beta_sim - sol.y[0]).max() < 1e-11
    linear = solve_ivp(lambda s, y: [y[1], -G / length * y[0] + (1 / length - 1 / R) * amp
                                     * omega * math.cos(omega * s)],
                       (0, t[-1]), [0.0, 0.0], t_eval=t, method='DOP853', rtol=1e-12,
                       atol=1e-16)
    scale = np.abs(linear.y[0]).max()
    assert scale > 1e-6
    assert np.abs(beta_sim - linear.y[0]).max() < 1e-3 * scale


# ---------------------------------------------------------------------------- §9 row 7 (Z§2)
def _zhbanov_n0_path(a_len, b_len, beta_amp, beta_freq):
    """
    Return the base path n1 = μ + l/2 of Z(2.4)-(2.6).

    l(t) = A cos νt e1 + B sin νt e2 (an ellipse in a fixed plane, Z(2.4)), μ ⊥ l, μ² + (|l|/2)² =
    1, turned about l by β(t) = β_amp sin(β_freq t): Z(2.5)-(2.6).  The frame (e1, e2, e3) is
    tilted so that the track crosses mid latitudes.
    """
    rot = np.array(quat.to_matrix(quat.from_rotation_vector([0.4, -0.7, 0.2])))
    e1, e2, e3 = rot[:, 0], rot[:, 1], rot[:, 2]

    def ell(t):
        return a_len * math.cos(NU * t) * e1 + b_len * math.sin(NU * t) * e2

    def n1(t):
        lv = ell(t)
        lhat = lv / np.linalg.norm(lv)
        perp = np.cross(e3, lhat)           # in-plane, ⊥ l
        beta = beta_amp * math.sin(beta_freq * t)
        mu_dir = math.cos(beta) * e3 + math.sin(beta) * perp
        return math.sqrt(1 - lv @ lv / 4) * mu_dir + lv / 2

    return n1, ell


@pytest.mark.parametrize('system', ['schuler_pendulum', 'instrument_vertical'])
def test_zhbanov_n0_class_is_exact(system):
    """
    Z§2 (docs/physics.md §5.3, row 7): for the base motion n1 = μ + l/2, exactly n = n1 - l.

    n is the instrument vertical, whatever the turning of n1 about l.  Non-rotating sphere, |l|
    from 0.012 to 0.020, two Schuler periods, samples every 2 s.  Tolerance 1e-10 on |n_sim -
    n_exact|.
    """
    n1_fn, ell = _zhbanov_n0_path(0.020, 0.012, 0.05, 5e-4)
    t = np.arange(0.0, 2 * T_SCHULER, 2.0)
    vel, acc = enu_inputs(n1_fn, t, R, h=2.0)
    n1_0, dn1_0, _ = derivatives(n1_fn, 0.0, 2.0)
    l0, dl0, _ = derivatives(ell, 0.0, 2.0)
    n0, dn0 = n1_0 - l0, dn1_0 - dl0
    basis = enu_basis(n1_0)        # ideal (azimuth-free) axes = ENU at t0
    up = np.array([0, 0, 1.0])
    n0_enu = basis @ n0
    omega_actual = np.cross(n0, dn0)               # r = 0 about n for the pendulum's vertical
    omega_ideal = np.cross(n1_0, dn1_0)
    if system == 'instrument_vertical':            # ideal is Darboux: x0 along the velocity
        heading = math.atan2(vel[0, 1], vel[0, 0])
        basis = quat.to_matrix(quat.about_z(heading)).T @ basis
        n0_enu = basis @ n0
        omega_ideal = omega_ideal + darboux_rate(n1_fn, 0.0, 0.0, 2.0) * n1_0
    lat0, lon0 = lat_lon_deg(n1_0)
    params = {'system': system, 'earth_rate': 0.0, 'max_step': 2.0,
              'initial_latitude': lat0, 'initial_longitude': lon0,
              'initial_error': list(rotation_vector_between(up, n0_enu)),
              'initial_error_rate': list(basis @ (omega_actual - omega_ideal))}
    res = simulate(params, t, vel, acc)
    worst = 0.0
    for i in range(0, len(t), 25):
        n1 = n1_fn(t[i])
        z_enu = quat.rotate(res.orientation[i], up)
        n_sim = enu_basis(n1).T @ z_enu
        worst = max(worst, np.linalg.norm(n_sim - (n1 - ell(t[i]))))
        lat, lon = lat_lon_deg(n1)
        assert res.latitude[i] == pytest.approx(lat, abs=1e-8)
    assert worst < 1e-10
    assert res.tilt.max() > 0.01  # the vertical is far from the normal: not a trivial case


# ---------------------------------------------------------------------------- §9 row 8 (Z§5)
@pytest.mark.parametrize('system', ['instrument_vertical', 'gyrohorizoncompass'])
@pytest.mark.parametrize('trihedron', ['darboux', 'azimuth_free'])
def test_zhbanov_schuler_circulation_mirror_image(system, trihedron):
    """
    Z§5 (docs/physics.md §5.3): the instrument vertical is the mirror image of the normal.

    The base circulates about a point of the equator with the Schuler period on the rotating Earth;
    the instrument vertical is the mirror image of the normal in the equatorial plane, n = (ρ cos
    q, -ρ sin q, √(1-ρ²)) in Zhbanov's ξηζ axes.  ρ = 0.05, two Schuler periods, samples every 2 s,
    integrated at max_step 1 s and 0.5 s.  Tolerance 1e-10 on |n_sim - n_mirror| at 0.5 s; where
    the coarse run shows truncation error (the Darboux trihedron turns fast where the absolute
    speed dips to 69 m/s), halving the step divides it by 12..20.  For the gyrohorizoncompass also
    λ4 = lm v (Z(5.10)) to 1e-9.
    """
    coarse = _circulation_errors(system, trihedron, 1.0)
    fine = _circulation_errors(system, trihedron, 0.5)
    assert fine[0] < 1e-10
    assert fine[1] < 1e-9 and coarse[1] < 1e-9
    if coarse[0] > 1e-11:
        assert 12 < coarse[0] / fine[0] < 20
    assert fine[2] > 2 * 0.05 * 0.9  # the mirror is far from the normal: not a trivial case


def _circulation_errors(system, trihedron, max_step):
    rho, q0, U = 0.05, 0.3, 7.292115e-5

    def n1_xi(t):   # Zhbanov's (ξ, η, ζ): η polar, ζ through the centre on the equator
        q = NU * t + q0
        return np.array([rho * math.cos(q), rho * math.sin(q), math.sqrt(1 - rho * rho)])

    def to_ecef(v):  # ECEF x = ζ, y = ξ, z = η
        return np.array([v[2], v[0], v[1]])

    def mirror(v):
        return np.array([v[0], v[1], -v[2]])

    def path(t):
        return to_ecef(n1_xi(t))

    t = np.arange(0.0, 2 * T_SCHULER, 2.0)
    vel, acc = enu_inputs(path, t, R, h=2.0)
    n1_0, dn1_0, _ = derivatives(path, 0.0, 2.0)
    omega_earth = np.array([0, 0, U])
    dn1_inertial = dn1_0 + np.cross(omega_earth, n1_0)
    n0 = mirror(n1_0)
    dn0 = mirror(dn1_0) + np.cross(omega_earth, n0)   # Z(5.2): the Earth-fixed rate mirrored
    # Ideal axes at t0: the Darboux trihedron, x0 along the absolute velocity.
    basis = enu_basis(n1_0)
    v_abs = basis @ (R * dn1_inertial)
    basis = quat.to_matrix(quat.about_z(math.atan2(v_abs[1], v_abs[0]))).T @ basis
    up = np.array([0, 0, 1.0])
    # Actual frame at t0: z = n0, x ∥ n0' (the gyrocompass condition p = 0, Z(5.4)).
    x_act = dn0 / np.linalg.norm(dn0)
    actual = np.stack([x_act, np.cross(n0, x_act), n0], 1)        # columns in ECEF
    ideal = basis.T                                                # columns in ECEF
    from scipy.spatial.transform import Rotation
    rel = Rotation.from_matrix(ideal.T @ actual)                   # actual rel. ideal
    omega_actual = np.cross(n0, dn0)
    omega_ideal = np.cross(n1_0, dn1_inertial) + darboux_rate(path, 0.0, U, 2.0) * n1_0
    lat0, lon0 = lat_lon_deg(n1_0)
    params = {'system': system, 'reference_trihedron': trihedron, 'earth_rate': U,
              'max_step': max_step, 'pendulosity': 1.5, 'initial_latitude': lat0,
              'initial_longitude': lon0, 'initial_error': list(rel.as_rotvec()),
              'initial_error_rate': list(basis @ (omega_actual - omega_ideal))}
    if system == 'instrument_vertical':
        params['initial_error'] = list(rotation_vector_between(up, basis @ n0))
    sim = Simulator(params)
    worst = worst_lam4 = 0.0
    for i in range(len(t)):
        state = sim.step(t[i], vel[i], acc[i])
        if i % 25:
            continue
        n1 = path(t[i])
        n_sim = enu_basis(n1).T @ quat.rotate(state.orientation, up)
        worst = max(worst, np.linalg.norm(n_sim - mirror(n1)))
        if system == 'gyrohorizoncompass' and sim.state_vector is not None:
            speed = R * np.linalg.norm(derivatives(path, t[i], 2.0)[1]
                                       + np.cross(omega_earth, n1))
            worst_lam4 = max(worst_lam4, abs(sim.state_vector[4] / (1.5 * speed) - 1))
    separation = max(np.linalg.norm(mirror(path(s)) - path(s)) for s in t[::100])
    return worst, worst_lam4, separation
