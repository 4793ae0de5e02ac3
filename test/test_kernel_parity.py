"""
The production kernels reproduce the numpy reference (test/reference) to round-off.

The reference is the package's first implementation: the matrix form of C(4.10) with numpy
per-step RK4.  The kernels (gyro_platform.core.kernel) are scalar, compiled by numba or run
as plain Python without it; both must agree with the reference to 1e-12 in every output.
"""
import json
import math
import os
import re
import subprocess
import sys
import zlib

from gyro_platform import KinematicsError, simulate, Simulator
import numpy as np
import pytest
from reference import simulator as reference

AGREE = 1e-12  # max |kernel - reference| over every output (rad, quaternion units, deg)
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
def test_kernel_matches_reference(system, extra, trihedron):
    seed = zlib.crc32(f'{system} {trihedron}'.encode()) % 1000   # the same in every run
    t, vel, acc = manoeuvre(seed)
    params = dict(system=system, reference_trihedron=trihedron, initial_latitude=35.0,
                  initial_longitude=170.0, initial_error=[0.02, -0.01, 0.03],
                  initial_error_rate=[1e-4, -2e-4, 0.0], max_step=0.02, **extra)
    for a in (acc, None):  # given, and differentiated from the velocity samples
        fast = simulate(params, t, vel, a)
        ref = reference.simulate(params, t, vel, a)
        assert_agree(fast, ref)
        assert np.max(fast.tilt) > 1e-3  # the case is not trivially at rest


def test_lagrange_top_matches_reference():
    t, vel, acc = manoeuvre(7, n=400, dt=0.01)
    params = {'system': 'lagrange_top', 'equatorial_inertia': 2.0, 'polar_inertia': 1.0,
              'pendulosity': -0.5, 'spin_rate': 30.0, 'initial_error': [0.3, 0.1, 0.0],
              'max_step': 0.005}
    assert_agree(simulate(params, t, vel, acc), reference.simulate(params, t, vel, acc))


def test_streaming_equals_batch_with_fixes():
    t, vel, acc = manoeuvre(3, n=120)
    pos = np.full((len(t), 2), np.nan)
    pos[40] = (35.001, 170.002)
    params = {'system': 'instrument_vertical', 'reference_trihedron': 'geographic',
              'initial_latitude': 35.0, 'initial_longitude': 170.0,
              'initial_error': [0.01, 0, 0]}
    batch = simulate(params, t, vel, acc, pos)
    ref = reference.simulate(params, t, vel, acc, pos)
    assert_agree(batch, ref)
    sim = Simulator(params)
    for i in range(len(t)):
        s = sim.step(t[i], vel[i].tolist(), acc[i], None if np.isnan(pos[i, 0]) else pos[i])
        assert np.array_equal(s.orientation, batch.orientation[i])
        assert s.tilt == batch.tilt[i] and s.latitude == batch.latitude[i]
    assert sim.sample_count == len(t)
    assert s.substeps == 5 and math.isclose(s.step, 0.01)  # 0.05 s / max_step 0.01


def test_errors_match_reference_and_keep_state():
    params = {'reference_trihedron': 'darboux', 'earth_rate': 0.0}
    sims = [Simulator(params), reference.Simulator(params)]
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
        for run in (simulate, reference.simulate):
            with pytest.raises(ValueError, match=message):
                run({}, *args)


_PLAIN_PYTHON = """
import json, sys, warnings
sys.modules['numba'] = None          # as if numba were not installed
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter('always')
    import numpy as np
    from gyro_platform import simulate, simulate_ensemble
    args = json.loads(sys.stdin.read())
    t, vel, acc = (np.array(args[k]) for k in ('t', 'vel', 'acc'))
    res = simulate(args['params'], t, vel, acc)
    ens = simulate_ensemble(args['params'], t, vel, acc,
                            initial_error=[[1e-3, 0, 0], [0, 2e-3, 0]])
print(json.dumps({'orientation': res.orientation.tolist(), 'tilt': res.tilt.tolist(),
                  'final_tilt': ens.final_tilt.tolist(),
                  'warnings': [str(w.message) for w in caught]}))
"""


@pytest.mark.parametrize('system,trihedron', [('schuler_pendulum', 'darboux'),
                                              ('gyrohorizoncompass', 'azimuth_free')])
def test_plain_python_kernels_without_numba(system, trihedron):
    """
    Without numba the same kernels run as plain Python, with one warning; the numbers agree.

    The child process hides numba; its simulate() and simulate_ensemble() agree with the
    compiled ones to 1e-12.
    """
    t, vel, acc = manoeuvre(11, n=30)
    params = {'system': system, 'reference_trihedron': trihedron, 'initial_latitude': 20.0,
              'initial_error': [0.01, 0.0, 0.0], 'max_step': 0.02}
    env = dict(os.environ, PYTHONWARNINGS='default')
    child = subprocess.run([sys.executable, '-c', _PLAIN_PYTHON], env=env, timeout=300,
                           input=json.dumps({'t': t.tolist(), 'vel': vel.tolist(),
                                             'acc': acc.tolist(), 'params': params}),
                           capture_output=True, text=True, check=True)
    got = json.loads(child.stdout)
    numba_warnings = [w for w in got['warnings'] if 'numba is not importable' in w]
    assert len(numba_warnings) == 1 and 'plain Python' in numba_warnings[0]
    fast = simulate(params, t, vel, acc)
    np.testing.assert_allclose(got['orientation'], fast.orientation, rtol=0, atol=AGREE)
    np.testing.assert_allclose(got['tilt'], fast.tilt, rtol=0, atol=AGREE)
    from gyro_platform import simulate_ensemble
    ens = simulate_ensemble(params, t, vel, acc, initial_error=[[1e-3, 0, 0], [0, 2e-3, 0]])
    np.testing.assert_allclose(got['final_tilt'], ens.final_tilt, rtol=0, atol=AGREE)
    assert fast.tilt.max() > 1e-3
