"""simulate_ensemble: every member equals a single simulate() run with its parameters."""
from gyro_platform.core.ensemble import simulate_ensemble
from gyro_platform.core.parameters import ParameterError
from gyro_platform.core.simulator import simulate
import numpy as np
import pytest

AGREE = 1e-12  # max |ensemble member - single run| (rad, quaternion units, deg)


def circle(n=400, dt=0.05, speed=25.0, radius=800.0):
    t = np.arange(n) * dt
    w = speed / radius
    vel = np.stack([speed * np.cos(w * t), speed * np.sin(w * t), 0 * t], 1)
    acc = np.stack([-speed * w * np.sin(w * t), speed * w * np.cos(w * t), 0 * t], 1)
    return t, vel, acc


@pytest.mark.parametrize('system,trihedron', [('schuler_pendulum', 'azimuth_free'),
                                              ('instrument_vertical', 'darboux'),
                                              ('gyrohorizoncompass', 'geographic')])
def test_members_equal_single_runs(system, trihedron):
    t, vel, acc = circle()
    params = {'system': system, 'reference_trihedron': trihedron, 'initial_latitude': 50.0,
              'max_step': 0.02}
    rng = np.random.default_rng(5)
    err = rng.normal(0, 0.02, (5, 3))
    rate = rng.normal(0, 1e-4, (5, 3))
    ens = simulate_ensemble(params, t, vel, None, initial_error=err, initial_error_rate=rate,
                            keep='all')
    for m in range(5):
        single = simulate(dict(params, initial_error=err[m].tolist(),
                               initial_error_rate=rate[m].tolist()), t, vel)
        for name in ('orientation', 'error', 'tilt', 'error_angles'):
            assert np.max(np.abs(getattr(ens, name)[m] - getattr(single, name))) <= AGREE
        assert abs(ens.max_tilt[m] - single.tilt.max()) <= AGREE
        assert ens.max_tilt_time[m] == t[np.argmax(single.tilt)]
        assert np.max(np.abs(ens.final_error[m] - single.error[-1])) <= AGREE
        assert abs(ens.final_tilt[m] - single.tilt[-1]) <= AGREE
        assert abs(ens.max_norm_error[m] - single.norm_error.max()) <= AGREE
    assert np.max(np.abs(ens.latitude - single.latitude)) <= AGREE
    assert np.max(np.abs(ens.longitude - single.longitude)) <= AGREE


def test_tuning_ratio_sweep_and_own_tracks():
    t, vel, acc = circle(n=300)
    lm, radius = 2.0, 6_371_000.0
    ratios = np.array([0.8, 1.0, 1.25])
    latitudes = np.array([10.0, 10.0, 60.0])  # the third member gets a track of its own
    params = {'system': 'physical_pendulum', 'pendulosity': lm, 'polar_inertia': lm * radius,
              'initial_error': [1e-3, 0.0, 0.0]}
    overrides = {'equatorial_inertia': ratios * lm * radius, 'initial_latitude': latitudes}
    summary = simulate_ensemble(params, t, vel, acc, overrides=overrides)
    tilt = simulate_ensemble(params, t, vel, acc, overrides=overrides, keep='tilt')
    assert summary.tilt is None and tilt.tilt.shape == (3, len(t))
    for m in range(3):
        single = simulate(dict(params, equatorial_inertia=float(ratios[m] * lm * radius),
                               initial_latitude=float(latitudes[m])), t, vel, acc)
        assert abs(summary.max_tilt[m] - single.tilt.max()) <= AGREE
        assert np.max(np.abs(tilt.tilt[m] - single.tilt)) <= AGREE
    assert len(set(summary.final_tilt.tolist())) == 3  # the override reached every member


def test_bad_input():
    t, vel, acc = circle(n=10)
    with pytest.raises(ValueError, match='differ in length'):
        simulate_ensemble({}, t, vel, initial_error=np.zeros((2, 3)),
                          overrides={'spin_rate': [0.0, 1.0, 2.0]})
    with pytest.raises(ParameterError, match='member 1'):
        simulate_ensemble({'system': 'physical_pendulum', 'polar_inertia': 1.0}, t, vel,
                          overrides={'equatorial_inertia': [1.0, -1.0]})
    with pytest.raises(ValueError, match='keep must be'):
        simulate_ensemble({}, t, vel, keep='everything')
    bad = vel.copy()
    bad[4, 0] = np.nan
    with pytest.raises(ValueError, match='velocity_enu must be 3 finite'):
        simulate_ensemble({}, t, bad)


def test_members_across_chunks_and_failure():
    """
    More members than one vectorised chunk (batch.MEMBER_CHUNK).

    The padding is dropped and the members past the first chunk are still single runs; a failing
    member is named.
    """
    from gyro_platform.core.kernel import batch
    t, vel, acc = circle(n=40)
    m_count = batch.MEMBER_CHUNK + 3
    err = np.random.default_rng(2).normal(0, 0.01, (m_count, 3))
    ens = simulate_ensemble({'max_step': 0.05}, t, vel, acc, initial_error=err, keep='tilt')
    assert ens.tilt.shape == (m_count, len(t)) and ens.max_tilt.shape == (m_count,)
    for m in (0, batch.MEMBER_CHUNK - 1, batch.MEMBER_CHUNK, m_count - 1):
        single = simulate({'max_step': 0.05, 'initial_error': err[m].tolist()}, t, vel, acc)
        assert np.max(np.abs(ens.tilt[m] - single.tilt)) <= AGREE
        assert abs(ens.final_tilt[m] - single.tilt[-1]) <= AGREE
    with pytest.raises(ParameterError, match='member 1: 2H'):
        simulate_ensemble({'system': 'gyrohorizoncompass'}, t, vel, acc,
                          overrides={'angular_momentum': [1e9, 1e-3]})


def test_a_member_whose_state_becomes_non_finite_is_named(monkeypatch):
    """
    A member whose state became non-finite stops the ensemble with NonFiniteStateError.

    Member 2's drift is forced past its range into its configuration (no valid parameter does
    this); the error names the member, never a NaN result.
    """
    from gyro_platform.core import ensemble
    from gyro_platform.core.kernel.layout import C_DRIFT, C_ERRORS
    from gyro_platform.core.kernel_status import NonFiniteStateError
    made = ensemble._config

    def broken(p, member):
        cfg = made(p, member)
        if member == 2:
            cfg[C_DRIFT], cfg[C_ERRORS] = 1e300, 1.0
        return cfg

    monkeypatch.setattr(ensemble, '_config', broken)
    t, vel, acc = circle(n=10)
    with pytest.raises(NonFiniteStateError, match='^member 2: the state became non-finite'):
        simulate_ensemble({'system': 'ins_platform'}, t, vel, acc,
                          initial_error=np.zeros((4, 3)))
