"""Cross-checks between forms and trihedra, the norm constraint, and parameter validation."""
import math

from gyro_platform import KinematicsError, ParameterError, simulate, Simulator
from gyro_platform.core import simulator as core_simulator
from gyro_platform.core.kernel.layout import C_DRIFT, C_ERRORS
from gyro_platform.core.kernel_status import NonFiniteStateError
import numpy as np
from paths import smooth_manoeuvre
import pytest
from reference import quaternion as quat
from reference import simulator as reference

R = 6_371_000.0

PERTURBED = {
    'physical_pendulum': {'pendulosity': 2.0, 'equatorial_inertia': 1.5 * 2.0 * R,
                          'polar_inertia': 1.0 * 2.0 * R, 'spin_rate': 0.01},
    'gyroframe': {'pendulosity': 3.0, 'polar_inertia': 0.4 * 3.0 * R, 'spin_rate': 0.02},
    'instrument_vertical': {'pendulosity': 1.0},
    'general': {'pendulosity': 1.0, 'equatorial_inertia': 0.8 * R,
                'gyroscopic_coefficient': 0.3, 'spin_law': 'darboux'},
    'schuler_pendulum': {'pendulosity': 1.0},
}


@pytest.mark.parametrize('system', sorted(PERTURBED))
@pytest.mark.parametrize('trihedron', ['azimuth_free', 'darboux', 'geographic'])
def test_second_order_form_agrees_with_first_order_form(system, trihedron):
    """
    C(4.10) and the independent first-order form C(1.1) + C(1.6) + C(1.7) agree.

    They give the same platform, to 1e-9 rad, on a random manoeuvre with an initial tilt and tilt
    rate, at max_step 0.5 s and 0.25 s.
    """
    t, vel, acc = smooth_manoeuvre(1800, 1.0, seed=7, speed=180.0, turn=0.015)
    params = {'system': system, 'reference_trihedron': trihedron, 'initial_latitude': 41.0,
              'initial_error': [2e-3, -1e-3, 0.01], 'initial_error_rate': [1e-5, 2e-5, 0.0],
              **PERTURBED[system]}
    for max_step in (0.5, 0.25):
        second = simulate({**params, 'max_step': max_step}, t, vel, acc)
        first = reference.simulate({**params, 'max_step': max_step}, t, vel, acc,
                                   form='first_order')
        diff = [quat.tilt_angle(quat.multiply(quat.conjugate(a), b)) +
                abs(quat.swing_twist(quat.multiply(quat.conjugate(a), b))[2])
                for a, b in zip(second.orientation, first.orientation)]
        assert max(diff) < 1e-9
    assert second.tilt.max() > 1e-3  # the platform really moves off its ideal


@pytest.mark.parametrize('system', ['physical_pendulum', 'gyrohorizoncompass', 'general'])
def test_reference_trihedron_changes_no_physical_output(system):
    """
    The same perturbed platform integrated in the three trihedra agrees.

    Orientation and error agree to 1e-9 rad (each differs from the others only by truncation
    error).
    """
    t, vel, acc = smooth_manoeuvre(1800, 1.0, seed=11, speed=220.0, turn=0.01)
    params = {'system': system, 'initial_latitude': -12.0, 'max_step': 0.25,
              'initial_error': [1e-3, 2e-3, -0.02], **PERTURBED.get(system, {})}
    if system == 'gyrohorizoncompass':
        params['initial_error_rate'] = [0.0, 1e-5, 0.0]
    runs = [simulate({**params, 'reference_trihedron': tri}, t, vel, acc)
            for tri in ('azimuth_free', 'darboux', 'geographic')]
    for other in runs[1:]:
        for a, b in ((runs[0].orientation, other.orientation), (runs[0].error, other.error)):
            rel = [2 * math.asin(min(1.0, np.linalg.norm(quat.multiply(quat.conjugate(x), y)[1:])))
                   for x, y in zip(a, b)]
            assert max(rel) < 1e-9


@pytest.mark.parametrize('trihedron', ['azimuth_free', 'darboux', 'geographic'])
def test_norm_error_stays_below_1e_12_over_24_hours(trihedron):
    """
    docs/physics.md §6.3: with the projection, ||λ| - 1| ≤ 1e-12 over 24 h.

    Unstabilised, C(4.10)'s norm error grows like exp(√(2χ) t) in the Darboux trihedron.  With the
    projection after each step, ||λ| - 1| ≤ 1e-12 over 24 h of an aircraft-like manoeuvre (samples
    at 1 Hz, max_step 1 s), in every trihedron.

    ``norm_error`` is the drift of one RK4 step before the projection removes it: ≤ 1e-12 where
    the trihedron turns slowly; in the Darboux trihedron, which turns with the track (here up to
    0.023 rad/s), it is RK4's truncation (r0 h)⁵-sized, ≤ 1e-9, and does not accumulate.
    """
    # 250 m/s keeps the absolute speed well above 0: a westward 465 m/s at the equator is
    # nearly at rest in inertial space, where the Darboux trihedron spins arbitrarily fast.
    t, vel, acc = smooth_manoeuvre(24 * 3600, 1.0, seed=5, speed=250.0, turn=0.02)
    res = simulate({'system': 'physical_pendulum', 'reference_trihedron': trihedron,
                    'pendulosity': 1.0, 'equatorial_inertia': 1.01 * R, 'polar_inertia': R,
                    'initial_error': [1e-4, 0, 0], 'max_step': 1.0}, t, vel, acc)
    norms = np.linalg.norm(res.orientation, axis=1)
    assert np.abs(norms - 1).max() <= 1e-12
    assert res.norm_error.max() <= (1e-9 if trihedron == 'darboux' else 1e-12)
    assert res.tilt.max() > 1e-5


def test_unstabilised_second_order_form_drifts_in_darboux_trihedron():
    """
    The finding of docs/physics.md §6.3, reproduced.

    Without the projection the norm error of C(4.10) grows in the Darboux trihedron (χ = r0²/4 > 0)
    far beyond the stabilised one.
    """
    from reference import dynamics as dyn
    t, vel, acc = smooth_manoeuvre(6 * 3600, 1.0, seed=5, speed=250.0, turn=0.03)
    params = {'system': 'schuler_pendulum', 'reference_trihedron': 'darboux', 'max_step': 1.0,
              'initial_error': [1e-6, 0, 0]}
    sim = reference.Simulator(params)
    sim.dynamics.project = lambda s, y, motion: 0.0   # switch the stabilisation off
    drift = []
    for i in range(len(t)):
        sim.step(t[i], vel[i], acc[i])
        if sim._y is not None:
            drift.append(abs(np.linalg.norm(sim._y[:4]) - 1))
            if not drift[-1] < 1e-3:
                break
    # It leaves the unit sphere: past 1e-3 (or to overflow) within 6 h.
    unstable = drift[-1]
    assert not unstable < 1e-3
    stable = simulate(params, t, vel, acc)
    assert np.abs(np.linalg.norm(stable.orientation, axis=1) - 1).max() <= 1e-12
    assert isinstance(sim.dynamics, dyn.SecondOrderDynamics)


# ------------------------------------------------------------------------------ parameters
@pytest.mark.parametrize('params, name', [
    ({'sytem': 'schuler_pendulum'}, 'sytem'),
    ({'system': 'foucault'}, 'system'),
    ({'reference_trihedron': 'ned'}, 'reference_trihedron'),
    ({'earth_radius': -1.0}, 'earth_radius'),
    ({'earth_radius': 0.0}, 'earth_radius'),
    ({'gravity': 0.0}, 'gravity'),
    ({'gravity': float('nan')}, 'gravity'),
    ({'max_step': float('inf')}, 'max_step'),
    ({'initial_latitude': 95.0}, 'initial_latitude'),
    ({'initial_error': [0.1, 0.2]}, 'initial_error'),
    ({'initial_error': [0.1, float('nan'), 0]}, 'initial_error'),
    ({'system': 'physical_pendulum', 'equatorial_inertia': 1.0, 'polar_inertia': 3.0},
     'polar_inertia'),
    ({'system': 'lagrange_top', 'polar_inertia': 1.0}, 'equatorial_inertia'),
    ({'system': 'physical_pendulum', 'equatorial_inertia': -2.0, 'polar_inertia': 1.0},
     'equatorial_inertia'),
    ({'system': 'schuler_pendulum', 'pendulosity': -1.0}, 'pendulosity'),
    ({'system': 'schuler_pendulum', 'equatorial_inertia': 5.0}, 'equatorial_inertia'),
    ({'system': 'lagrange_top', 'equatorial_inertia': 1.0, 'polar_inertia': 2.5}, 'polar_inertia'),
    ({'system': 'gyroframe', 'pendulosity': 0.0}, 'pendulosity'),
    ({'system': 'general', 'spin_law': 'wobble'}, 'spin_law'),
    ({'max_step': 'fast'}, 'max_step'),
    ({'pendulosity': True}, 'pendulosity'),
    # physical ranges (a drift of 1000 rad/s is no gyro), and integers of any size
    ({'system': 'ins_platform', 'drift_rate': [1000.0, 0.0, 0.0]}, 'drift_rate'),
    ({'system': 'ins_platform', 'drift_rate': [10**400, 0, 0]}, 'drift_rate'),
    ({'system': 'ins_platform', 'drift_bias_sigma': 0.5}, 'drift_bias_sigma'),
    ({'initial_error': [4.0, 0.0, 0.0]}, 'initial_error'),
    ({'max_step': 3600.0}, 'max_step'),
    ({'gravity': 10**400}, 'gravity'),
    ({'noise_seed': 10**400}, 'noise_seed'),
    ({'noise_seed': -10**400}, 'noise_seed'),
    ({'initial_error_rate': [0.0, -10**400, 0.0]}, 'initial_error_rate'),
])
def test_bad_parameters_raise_one_clear_error(params, name):
    with pytest.raises(ParameterError) as info:
        Simulator(params)
    message = str(info.value)
    assert info.value.name == name
    assert message.startswith(f"parameter '{name}'")
    assert '\n' not in message
    assert 'allowed' in message or 'needs' in message or 'known' in message


def test_a_range_is_said_with_its_limit_and_a_huge_integer_briefly():
    """The one line names the key and the limit; a 400-digit integer is shown shortened."""
    with pytest.raises(ParameterError) as info:
        Simulator({'system': 'ins_platform', 'drift_rate': [1000.0, 0.0, 0.0]})
    assert str(info.value) == ("parameter 'drift_rate': got [1000.0, 0.0, 0.0], allowed: a "
                               'list of 3 finite numbers, each in [-0.01, 0.01]')
    with pytest.raises(ParameterError) as info:
        Simulator({'gravity': 10**400})
    assert len(str(info.value)) < 160 and 'in (0, 10000]' in str(info.value)


def test_a_state_that_becomes_non_finite_raises_naming_the_sample(monkeypatch):
    """
    simulate() and Simulator.step raise NonFiniteStateError, never return NaN.

    The drift is forced past its range into the configuration: no valid parameter does this.
    """
    t = np.arange(5) * 0.1
    v = np.tile([10.0, 0.0, 0.0], (5, 1))
    sim = Simulator({'system': 'ins_platform'})
    sim.config[C_DRIFT], sim.config[C_ERRORS] = 1e300, 1.0
    sim.step(0.0, v[0])
    with pytest.raises(NonFiniteStateError) as info:
        sim.step(0.1, v[1])
    assert str(info.value).startswith('sample 1: the state became non-finite in the interval '
                                      'ending at t=0.1 s')
    assert info.value.index == 1 and sim.sample_count == 1     # nothing committed

    class Broken(Simulator):
        def __init__(self, params):
            super().__init__(params)
            self.config[C_DRIFT], self.config[C_ERRORS] = 1e300, 1.0

    monkeypatch.setattr(core_simulator, 'Simulator', Broken)
    with pytest.raises(NonFiniteStateError, match='^sample 1: '):
        simulate({'system': 'ins_platform'}, t, v)


def test_upright_top_accepts_negative_pendulosity():
    sim = Simulator({'system': 'lagrange_top', 'equatorial_inertia': 1.0,
                     'polar_inertia': 1.5, 'pendulosity': -0.2, 'spin_rate': 30.0})
    assert sim.system.lm == -0.2


def test_gyrocompass_needs_enough_angular_momentum():
    sim = Simulator({'system': 'gyrohorizoncompass', 'pendulosity': 1.0,
                     'angular_momentum': 10.0})
    sim.step(0.0, [300.0, 0, 0], [0, 0, 0])
    with pytest.raises(ParameterError, match='angular_momentum'):
        sim.step(0.1, [300.0, 0, 0], [0, 0, 0])


def test_bad_samples_raise_and_leave_state_untouched():
    sim = Simulator({'system': 'schuler_pendulum'})
    sim.step(0.0, [10.0, 0, 0])
    good = sim.step(1.0, [10.0, 1.0, 0])
    for bad in ([float('nan'), 0, 0], [0, float('inf'), 0], [1, 2]):
        with pytest.raises(ValueError):
            sim.step(2.0, bad)
    with pytest.raises(ValueError):
        sim.step(1.0, [10.0, 0, 0])      # time does not increase
    again = sim.step(2.0, [10.0, 2.0, 0])
    reference = Simulator({'system': 'schuler_pendulum'})
    reference.step(0.0, [10.0, 0, 0])
    reference.step(1.0, [10.0, 1.0, 0])
    expected = reference.step(2.0, [10.0, 2.0, 0])
    assert np.array_equal(again.orientation, expected.orientation)
    assert good.t == 1.0


def test_darboux_trihedron_at_rest_is_a_clear_error():
    sim = Simulator({'system': 'schuler_pendulum', 'reference_trihedron': 'darboux',
                     'earth_rate': 0.0})
    with pytest.raises(KinematicsError, match='Darboux'):
        sim.step(0.0, [0.0, 0.0, 0.0])
