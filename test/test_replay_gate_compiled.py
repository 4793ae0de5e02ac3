"""
The compiled gate + simulator (core/gate_compiled.py) equals SimulationPipeline exactly.

Random event streams with every anomaly the gate knows (non-finite values, speeds and
accelerations above the limits, also exactly at them, duplicates, small steps back, loops
that reset, gaps, missing, early, late and repeated accelerations, fixes valid, invalid and
polar) go message by message through the Python pipeline and in random batches through the
compiled one: identical counters, identical released samples (same stamps, in order), and
states within 1e-12.
"""
from gyro_platform.core import compiled
from gyro_platform.core.gate_compiled import (ACCELERATION, CompiledPipeline, FIX, OTHER,
                                              VELOCITY)
from gyro_platform.core.input_gate import GateLimits
from gyro_platform.core.pipeline import SimulationPipeline
from gyro_platform.core.simulator import Simulator
import numpy as np
import pytest

LIMITS = GateLimits(max_speed=60.0, max_acceleration=5.0, max_gap=0.05, reset_threshold=0.5)
TOL = 1e-12      # states: same kernel, same inputs -> expected bit-equal; 1e-12 allowed


def random_stream(rng, n=1500):
    """(kind, ns, vals) lists: a 100 Hz turning base with anomalies everywhere."""
    kinds, stamps, vals = [], [], []

    def add(kind, ns, v):
        kinds.append(kind)
        stamps.append(int(ns))
        vals.append([float(x) for x in v])

    ns = 1_000_000_000
    step = 10_000_000
    pairing_from = int(rng.integers(0, n // 3))
    for i in range(n):
        tt = ns / 1e9
        v = [20.0 * np.cos(0.2 * tt) + 3.0, 20.0 * np.sin(0.2 * tt), 0.1]
        a = [-4.0 * np.sin(0.2 * tt), 4.0 * np.cos(0.2 * tt), 0.0]
        r = rng.random()
        if r < 0.03:
            v[int(rng.integers(3))] = float(rng.choice([np.nan, np.inf, -np.inf]))
        elif r < 0.05:
            v = [70.0, 0.0, 0.0]                                   # above max_speed
        elif r < 0.06:
            v = [36.0, 48.0, 0.0]                                  # |v| == 60 exactly
        elif r < 0.065:
            v = [0.0, 0.0, 0.0]                                    # Darboux: no trihedron
        with_acc = i >= pairing_from and rng.random() > 0.15
        acc_first = rng.random() < 0.3
        if rng.random() < 0.03:
            a = [6.0, 0.0, 0.0]                                    # above max_acceleration
        elif rng.random() < 0.02:
            a = [3.0, 4.0, 0.0]                                    # |a| == 5 exactly
        elif rng.random() < 0.02:
            a = [np.nan, 0.0, 0.0]
        if with_acc and acc_first:
            add(ACCELERATION, ns, a)
        add(VELOCITY, ns, v)
        if rng.random() < 0.02:                                    # duplicate stamp
            add(VELOCITY, ns, v)
        if with_acc and not acc_first:
            add(ACCELERATION, ns, a)
            if rng.random() < 0.02:                                # the same one again
                add(ACCELERATION, ns, a)
        if rng.random() < 0.02:                                    # late acceleration
            add(ACCELERATION, ns - 3 * step, a)
        if rng.random() < 0.02:                                    # early acceleration
            add(ACCELERATION, ns + 2 * step, a)
        r = rng.random()
        if r < 0.03:
            add(FIX, ns, [10.0 + tt * 1e-4, 20.0, 0.0])
        elif r < 0.035:
            add(FIX, ns, [float(rng.choice([95.0, np.nan])), 0.0, 0.0])   # rejected_fix
        elif r < 0.037:
            add(FIX, ns, [89.95, 0.0, 0.0])                        # polar: kinematics
        if rng.random() < 0.01:
            add(OTHER, ns, [0.0, 0.0, 0.0])
        r = rng.random()
        if r < 0.02:
            add(VELOCITY, ns - int(rng.integers(1, 40)) * step, v)   # back <= 0.5 s
        elif r < 0.025:
            ns -= int(rng.integers(60, 300)) * step                # loop: reset
        elif r < 0.04:
            ns += int(rng.integers(6, 200)) * step                 # gap
        ns += step
    return kinds, stamps, vals


def run_python(params, kinds, stamps, vals):
    """Run SimulationPipeline message by message; output stamps as the node keeps them."""
    pipe = SimulationPipeline(params, LIMITS)
    feed = {VELOCITY: pipe.velocity, ACCELERATION: pipe.acceleration}
    node_stamps = {}
    states = []
    for kind, ns, v in zip(kinds, stamps, vals):
        t = ns / 1_000_000_000
        if kind == OTHER:
            continue
        if kind == FIX:
            out = pipe.fix(t, v[0], v[1])
        else:
            if kind == VELOCITY:
                node_stamps[t] = ns
            out = feed[kind](t, v)
        states += [(node_stamps.pop(s.t), s) for s in out]
    states += [(node_stamps.pop(s.t), s) for s in pipe.flush()]
    return pipe.counters, states


def run_compiled(params, kinds, stamps, vals, rng):
    pipe = CompiledPipeline(Simulator(params), LIMITS)
    kind = np.array(kinds, dtype=np.int8)
    ns = np.array(stamps, dtype=np.int64)
    t = np.array([s / 1_000_000_000 for s in stamps])
    vals = np.array(vals)
    cuts = np.sort(rng.choice(np.arange(1, len(kind)), size=4, replace=False))
    rows = []
    for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(kind)]):
        n, _, st_ns, st_out = pipe.feed(kind[lo:hi], ns[lo:hi], t[lo:hi], vals[lo:hi],
                                        final=hi == len(kind))
        rows += list(zip(st_ns.tolist(), st_out.copy()))
    return pipe.counters, rows


@pytest.mark.parametrize('seed, params', [
    (1, {'initial_error': [1e-4, -2e-4, 3e-4], 'initial_latitude': 40.0}),
    (2, {'reference_trihedron': 'darboux', 'initial_latitude': 10.0}),
    (3, {'reference_trihedron': 'geographic', 'max_step': 0.004,
         'initial_error': [0.0, 1e-4, -1e-4]}),
])
def test_compiled_pipeline_equals_python_pipeline(seed, params):
    rng = np.random.default_rng(seed)
    stream = random_stream(rng)
    py_counters, py_states = run_python(params, *stream)
    c_counters, c_states = run_compiled(params, *stream, rng)
    assert c_counters == py_counters
    # the stream really exercises the policy
    for key in ('rejected_nonfinite', 'rejected_speed', 'rejected_acceleration',
                'rejected_backwards', 'rejected_duplicate', 'rejected_fix', 'gaps', 'resets',
                'unpaired', 'late_acceleration', 'rejected_kinematics'):
        assert py_counters[key] > 0, key
    assert len(c_states) == len(py_states) == py_counters['accepted']
    assert [ns for ns, _ in c_states] == [ns for ns, _ in py_states]
    o = compiled
    ref = np.array([np.r_[s.t, s.orientation, s.error, s.tilt, s.error_angles, s.latitude,
                          s.longitude, s.norm_error, s.substeps, s.step] for _, s in py_states])
    got = np.array([row for _, row in c_states])
    cols = [o.O_T, *range(o.O_ORI, o.O_ORI + 4), *range(o.O_ERR, o.O_ERR + 4), o.O_TILT,
            *range(o.O_ANG, o.O_ANG + 3), o.O_LAT, o.O_LON, o.O_NORM, o.O_N, o.O_H]
    np.testing.assert_allclose(got[:, cols], ref, rtol=0, atol=TOL)
    assert np.abs(ref[:, 9]).max() > 1e-6      # the platform moved: not trivially equal
