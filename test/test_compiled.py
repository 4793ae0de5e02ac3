"""The compiled backend reproduces the numpy reference path (gyro_platform.core.compiled)."""
import math
import re

from gyro_platform.core.earth import KinematicsError
from gyro_platform.core.simulator import simulate, Simulator
import numpy as np
import pytest

AGREE = 1e-12  # max |compiled - numpy| over every output (rad, quaternion units, deg)
FIELDS = ('orientation', 'error', 'tilt', 'error_angles', 'latitude', 'longitude',
          'norm_error')

CASES = [
    ('schuler_pendulum', {}),
    ('ins_platform', {}),
    ('gyroframe', {'polar_inertia': 2e6, 'spin_rate': 50.0}),
    ('physical_pendulum', {'equatorial_inertia': 6.0e6, 'polar_inertia': 3.0e6,
                           'spin_rate': 5.0}),
    ('instrument_vertical', {}),
    ('gyrohorizoncompass', {}),
    ('general', {'equatorial_inertia': 6.371e6, 'gyroscopic_coefficient': 0.3,
                 'spin_law': 'darboux'}),
]


def manoeuvre(seed, n=240, dt=0.05):
    """Random smooth motion: velocity = a sum of sinusoids (m/s) and its exact derivative."""
    rng = np.random.default_rng(seed)
    t = 3.0 + np.arange(n) * dt
    amp, freq, phase = rng.uniform(2, 15, (3, 2)), rng.uniform(0.05, 0.6, (3, 2)), \
        rng.uniform(0, 2 * np.pi, (3, 2))
    vel, acc = np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(3):
        arg = freq[k] * t[:, None] + phase[k]
        vel[:, :2] += amp[k] * np.sin(arg)
        acc[:, :2] += amp[k] * freq[k] * np.cos(arg)
    vel[:, :2] += rng.uniform(20, 30, 2)  # keep the Darboux trihedron defined
    return t, vel, acc


def assert_agree(a, b, tol=AGREE):
    for name in FIELDS:
        diff = np.max(np.abs(getattr(a, name) - getattr(b, name)))
        assert diff <= tol, f'{name} differs by {diff:.3e} > {tol:g}'


@pytest.mark.parametrize('trihedron', ['azimuth_free', 'darboux', 'geographic'])
@pytest.mark.parametrize('system,extra', CASES, ids=[c[0] for c in CASES])
def test_compiled_matches_numpy(system, extra, trihedron):
    seed = abs(hash((system, trihedron))) % 1000
    t, vel, acc = manoeuvre(seed)
    params = dict(system=system, reference_trihedron=trihedron, initial_latitude=35.0,
                  initial_longitude=170.0, initial_error=[0.02, -0.01, 0.03],
                  initial_error_rate=[1e-4, -2e-4, 0.0], max_step=0.02, **extra)
    for a in (acc, None):  # given, and differentiated from the velocity samples
        fast = simulate(params, t, vel, a, backend='compiled')
        ref = simulate(params, t, vel, a, backend='numpy')
        assert_agree(fast, ref)
        assert np.max(fast.tilt) > 1e-3  # the case is not trivially at rest


def test_lagrange_top_matches_numpy():
    t, vel, acc = manoeuvre(7, n=400, dt=0.01)
    params = {'system': 'lagrange_top', 'equatorial_inertia': 2.0, 'polar_inertia': 1.0,
              'pendulosity': -0.5, 'spin_rate': 30.0, 'initial_error': [0.3, 0.1, 0.0],
              'max_step': 0.005}
    assert_agree(simulate(params, t, vel, acc, backend='compiled'),
                 simulate(params, t, vel, acc, backend='numpy'))


def test_streaming_equals_batch_with_fixes():
    t, vel, acc = manoeuvre(3, n=120)
    pos = np.full((len(t), 2), np.nan)
    pos[40] = (35.001, 170.002)
    params = {'system': 'instrument_vertical', 'reference_trihedron': 'geographic',
              'initial_latitude': 35.0, 'initial_longitude': 170.0,
              'initial_error': [0.01, 0, 0]}
    batch = simulate(params, t, vel, acc, pos, backend='compiled')
    ref = simulate(params, t, vel, acc, pos, backend='numpy')
    assert_agree(batch, ref)
    sim = Simulator(params, backend='compiled')
    assert sim.backend == 'compiled'
    for i in range(len(t)):
        s = sim.step(t[i], vel[i].tolist(), acc[i], None if np.isnan(pos[i, 0]) else pos[i])
        assert np.array_equal(s.orientation, batch.orientation[i])
        assert s.tilt == batch.tilt[i] and s.latitude == batch.latitude[i]
    assert sim.sample_count == len(t)
    assert s.substeps == 5 and math.isclose(s.step, 0.01)  # 0.05 s / max_step 0.01


def test_errors_match_reference_and_keep_state():
    sims = [Simulator({'reference_trihedron': 'darboux', 'earth_rate': 0.0}, backend=b)
            for b in ('compiled', 'numpy')]
    for sim in sims:
        sim.step(0.0, [10.0, 0.0, 0.0])
        sim.step(0.1, [10.0, 0.0, 0.0])
    messages = []
    for sim in sims:
        with pytest.raises(KinematicsError) as info:
            sim.step(0.2, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])  # at rest: no Darboux x0
        messages.append(str(info.value))
        with pytest.raises(ValueError, match='does not increase'):
            sim.step(0.1, [10.0, 0.0, 0.0])
        with pytest.raises(ValueError, match='velocity_enu must be 3 finite'):
            sim.step(0.3, [float('nan'), 0.0, 0.0])
    # the same message; the speed in it is round-off (0 against ~1e-15 m/s)
    assert [re.sub(r'speed \S+ m/s', 'speed X m/s', m) for m in messages] == \
        ['absolute speed X m/s: the Darboux trihedron needs the pivot to move (x0 is along '
         'its absolute velocity)'] * 2
    after = [sim.step(0.2, [10.0, 0.0, 0.0]) for sim in sims]  # the failure changed nothing
    assert np.max(np.abs(after[0].orientation - after[1].orientation)) <= AGREE
    assert sims[0].sample_count == sims[1].sample_count == 3


def test_backend_choice():
    assert Simulator({}, backend='numpy').backend == 'numpy'
    assert Simulator({}, form='first_order').backend == 'numpy'
    with pytest.raises(ValueError, match='second-order form only'):
        Simulator({}, form='first_order', backend='compiled')
    with pytest.raises(ValueError, match='backend must be one of'):
        Simulator({}, backend='fortran')


def test_batch_rejects_bad_samples_with_reference_messages():
    t, vel, acc = manoeuvre(4, n=20)
    cases = []
    bad = vel.copy()
    bad[5, 2] = np.inf
    cases.append(((t, bad, acc, None), 'velocity_enu must be 3 finite'))
    bad = acc.copy()
    bad[7, 0] = np.nan
    cases.append(((t, vel, bad, None), 'acceleration_enu must be 3 finite'))
    bad = t.copy()
    bad[9] = bad[8]
    cases.append(((bad, vel, acc, None), 'does not increase'))
    pos = np.full((len(t), 2), np.nan)
    pos[3] = (90.5, 0.0)  # beyond the polar limit
    cases.append(((t, vel, acc, pos), 'position must be finite'))
    for args, message in cases:
        for backend in ('compiled', 'numpy'):
            with pytest.raises(ValueError, match=message):
                simulate({}, *args, backend=backend)
