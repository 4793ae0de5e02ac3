"""
The input gate (core/gate.py, a kernel over event arrays) equals the reference gate exactly.

Random event streams with every anomaly the gate knows (non-finite values, speeds and
accelerations above the limits, also exactly at them, duplicates, small steps back, loops
and forward jumps that restart, gaps, missing, early, late, repeated and unmatched
accelerations, fixes valid, invalid, NO_FIX and polar, stamps before 1970, odometry with an
unusable orientation) go message by message through the reference gate
(test/reference/input_gate.py, plain Python) feeding the streaming Simulator, and in random
batches through the production gate: identical counters, identical released samples (same
stamps, in order), and states within 1e-12.
"""
from dataclasses import asdict, replace

from gyro_platform.core.gate import (ACCELERATION, BAD_FRAME, BAD_ORIENTATION, FIX, Gate, OTHER,
                                     VELOCITY)
from gyro_platform.core.kernel import layout as o
import numpy as np
import pytest
from reference.input_gate import GateLimits
from reference.pipeline import SimulationPipeline

LIMITS = GateLimits(max_speed=60.0, max_acceleration=5.0, max_gap=0.05, reset_threshold=0.5,
                    max_bridge=3.0)
TOL = 1e-12      # states: same kernel, same inputs -> expected bit-equal; 1e-12 allowed


def random_stream(rng, n=1500, odometry=None):
    """
    (kind, ns, vals) lists: a 100 Hz turning base with anomalies everywhere.

    ``odometry``: a generator of its own for the odometry messages with an unusable
    orientation (so that the other events stay those of ``rng``).
    """
    odometry = odometry or np.random.default_rng(0)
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
            v = [0.0, 0.0, 0.0]                                    # at rest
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
            add(FIX, ns, [float(rng.choice([95.0, 89.95, np.nan])), 0.0, 0.0])  # rejected_fix
        elif r < 0.038:
            add(FIX, ns, [10.0, 20.0, -1.0])                       # NavSatStatus NO_FIX
        elif r < 0.040:
            add(FIX, ns, [89.89999, 0.0, 0.0])                     # next to the pole: the
            #                                                        track crosses the limit
        if rng.random() < 0.01:
            add(OTHER, ns, [0.0, 0.0, 0.0])
        if rng.random() < 0.006:                                   # before 1970
            add(int(rng.choice([VELOCITY, ACCELERATION, FIX])), -int(rng.integers(1, 10**10)),
                [1.0, 0.0, 0.0])
        r = odometry.random()
        if r < 0.01:                     # an odometry whose quaternion was refused: its norm
            add(BAD_ORIENTATION, ns + int(odometry.integers(-2, 3)) * step,
                [float(odometry.choice([0.0, 0.5, 1.002, np.nan])), 0.0, 0.0])
        elif r < 0.012:                  # ... and stamped before 1970
            add(BAD_ORIENTATION, -int(odometry.integers(1, 10**10)), [0.0, 0.0, 0.0])
        elif r < 0.02:                   # a velocity or acceleration in a frame not taken
            add(BAD_FRAME, ns + int(odometry.integers(-2, 3)) * step, [0.0, 0.0, 0.0])
        elif r < 0.021:
            add(BAD_FRAME, -int(odometry.integers(1, 10**10)), [0.0, 0.0, 0.0])
        if rng.random() < 0.003:                                   # accelerations that never
            for j in range(70):                                    # meet their velocity
                add(ACCELERATION, ns + 10**9 * 3600 + j, a)
        r = rng.random()
        if r < 0.02:
            add(VELOCITY, ns - int(rng.integers(1, 40)) * step, v)   # back <= 0.5 s
        elif r < 0.025:
            ns -= int(rng.integers(60, 300)) * step                # loop: restart
        elif r < 0.028:
            ns += int(rng.integers(400, 900)) * step               # beyond max_bridge: restart
        elif r < 0.04:
            ns += int(rng.integers(6, 200)) * step                 # gap
        ns += step
    return kinds, stamps, vals


def run_reference(params, kinds, stamps, vals, limits=LIMITS):
    """Run the reference gate and the streaming simulator, message by message."""
    pipe = SimulationPipeline(params, limits)
    states = []
    for kind, ns, v in zip(kinds, stamps, vals):
        if kind == VELOCITY:
            states += pipe.velocity(ns, v)
        elif kind == ACCELERATION:
            states += pipe.acceleration(ns, v)
        elif kind == FIX:
            states += pipe.fix(ns, v[0], v[1], v[2])
        elif kind == BAD_ORIENTATION:
            states += pipe.bad_orientation(ns)
        elif kind == BAD_FRAME:
            states += pipe.bad_frame(ns)
    states += pipe.flush()
    return pipe.counters, states


def run_gate(params, kinds, stamps, vals, rng, limits=LIMITS):
    """Run the production gate, fed in random batches."""
    gate = Gate(params, asdict(limits))
    kind = np.array(kinds, dtype=np.int8)
    ns = np.array(stamps, dtype=np.int64)
    vals = np.array(vals)
    cuts = np.sort(rng.choice(np.arange(1, len(kind)), size=4, replace=False))
    rows = []
    for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(kind)]):
        released = gate.feed(kind[lo:hi], ns[lo:hi], vals[lo:hi])
        rows += list(zip(released.ns.tolist(), released.rows.copy()))
    released = gate.flush()
    rows += list(zip(released.ns[:released.count].tolist(), released.rows[:released.count].copy()))
    return gate.counters, rows


def test_given_input_rate_counts_like_the_reference_gate():
    """
    With input_rate given, both gates count the same losses, from the rate given.

    At the stream's own rate (100 Hz) as many as estimated from the stamps; at 200 Hz each
    10 ms step also counts one sample missing.
    """
    rng = np.random.default_rng(4)
    stream = random_stream(rng)
    missing = {}
    for rate in (100.0, 200.0):
        limits = replace(LIMITS, input_rate=rate)
        py_counters, _ = run_reference({}, *stream, limits=limits)
        c_counters, _ = run_gate({}, *stream, rng, limits=limits)
        assert c_counters == py_counters
        missing[rate] = py_counters['missing_estimated']
    assert missing[100.0] == run_reference({}, *stream)[0]['missing_estimated'] > 0
    assert missing[200.0] > missing[100.0] + 500


@pytest.mark.parametrize('seed, params', [
    (1, {'initial_error': [1e-4, -2e-4, 3e-4], 'initial_latitude': 40.0}),
    (2, {'reference_trihedron': 'darboux', 'initial_latitude': 10.0}),
    (3, {'reference_trihedron': 'geographic', 'max_step': 0.004,
         'initial_error': [0.0, 1e-4, -1e-4]}),
])
def test_gate_equals_reference_gate(seed, params):
    rng = np.random.default_rng(seed)
    stream = random_stream(rng, odometry=np.random.default_rng([seed, 1]))
    py_counters, py_states = run_reference(params, *stream)
    c_counters, c_states = run_gate(params, *stream, rng)
    assert c_counters == py_counters
    # the stream really exercises the policy
    for key in ('rejected_nonfinite', 'rejected_speed', 'rejected_acceleration',
                'rejected_backwards', 'rejected_duplicate', 'rejected_fix', 'gaps', 'resets',
                'unpaired', 'late_acceleration', 'unmatched_acceleration', 'no_fix',
                'rejected_kinematics', 'missing_estimated', 'rejected_stamp',
                'rejected_orientation', 'rejected_frame'):
        assert py_counters[key] > 0, key
    assert len(c_states) == len(py_states) == py_counters['accepted']
    assert [ns for ns, _ in c_states] == [ns for ns, _ in py_states]
    ref = np.array([np.r_[s.t, s.orientation, s.error, s.tilt, s.error_angles, s.latitude,
                          s.longitude, s.norm_error, s.substeps, s.step] for _, s in py_states])
    got = np.array([row for _, row in c_states])
    cols = [o.O_T, *range(o.O_ORI, o.O_ORI + 4), *range(o.O_ERR, o.O_ERR + 4), o.O_TILT,
            *range(o.O_ANG, o.O_ANG + 3), o.O_LAT, o.O_LON, o.O_NORM, o.O_N, o.O_H]
    np.testing.assert_allclose(got[:, cols], ref, rtol=0, atol=TOL)
    assert np.abs(ref[:, 9]).max() > 1e-6      # the platform moved: not trivially equal
