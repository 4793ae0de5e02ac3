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

from gyro_platform import simulate
from gyro_platform.core.gate import (ACCELERATION, BAD_FRAME, BAD_ORIENTATION, FIX, Gate, OTHER,
                                     VELOCITY)
from gyro_platform.core.kernel import layout as o
from gyro_platform.core.kernel_status import NonFiniteStateError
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
        v = [20.0 * np.cos(0.2 * tt) + 3.0, 20.0 * np.sin(0.2 * tt), 0.8 if i % 97 == 0 else 0.1]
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
        ahead = ns + step // 2 if i % 3 else ns     # before the next sample, or after its own
        if r < 0.03:
            add(FIX, ahead, [10.0 + tt * 1e-4, 20.0, 0.0])
        elif r < 0.035:
            add(FIX, ns, [float(rng.choice([95.0, 89.95, np.nan])), 0.0, 0.0])  # rejected_fix
        elif r < 0.038:
            add(FIX, ns, [10.0, 20.0, -1.0])                       # NavSatStatus NO_FIX
        elif r < 0.040:
            add(FIX, ns + step // 2, [89.89999, 0.0, 0.0])         # next to the pole: the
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
                'rejected_orientation', 'stale_fix', 'implausible_acceleration',
                'implausible_fix', 'vertical_motion', 'rejected_frame'):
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


def both_gates(kinds, stamps, vals, limits=LIMITS, params=None, seed=0):
    """Counters (checked equal) and stamped states of both gates on one stream."""
    params = params or {}
    py_counters, py_states = run_reference(params, kinds, stamps, vals, limits=limits)
    c_counters, c_states = run_gate(params, kinds, stamps, vals, np.random.default_rng(seed),
                                    limits=limits)
    assert c_counters == py_counters
    assert [ns for ns, _ in c_states] == [ns for ns, _ in py_states]
    return c_counters, c_states


def test_auto_max_gap_equals_reference_gate():
    """max_gap = 0 (auto, the default): both gates count the same gaps on the random stream."""
    rng = np.random.default_rng(5)
    stream = random_stream(rng, odometry=np.random.default_rng([5, 1]))
    counters, _ = both_gates(*stream, limits=replace(LIMITS, max_gap=0.0), seed=5)
    assert 0 < counters['gaps'] < both_gates(*stream, seed=5)[0]['gaps']


def steady(n, step_ns, v=(30.0, 40.0, 0.0), t0=10**9):
    """(kinds, stamps, vals) of n velocity samples at a fixed rate."""
    return [VELOCITY] * n, [t0 + k * step_ns for k in range(n)], [list(v) for _ in range(n)]


FIX_AT = 20


@pytest.mark.parametrize('arrival', [0, 5, FIX_AT, FIX_AT + 1])
def test_fix_applies_to_the_sample_of_its_stamp_wherever_it_arrives(arrival):
    """
    A fix stamped like sample 20 sets the position of sample 20, not of the next to arrive.

    It arrives before sample 0, before 5 or just before 20: the states equal simulate() with
    the fix at sample 20, exactly.  Arriving after sample 20 went on (no pairing holds it),
    it is stale_fix and applies to nothing.
    """
    kinds, stamps, vals = steady(50, 50_000_000)
    kinds.insert(arrival, FIX)
    stamps.insert(arrival, stamps[FIX_AT])
    vals.insert(arrival, [10.0, 20.0, 0.0])
    params = {'system': 'ins_platform'}
    counters, states = both_gates(kinds, stamps, vals, limits=GateLimits(), params=params)
    t = (np.array([s for s, _ in states]) - stamps[0 if arrival else 1]) / 1e9
    pos = np.full((50, 2), np.nan)
    late = arrival > FIX_AT
    if not late:
        pos[FIX_AT] = (10.0, 20.0)
    expected = simulate(params, t, np.tile([30.0, 40.0, 0.0], (50, 1)), None, pos)
    got = np.array([row for _, row in states])
    np.testing.assert_array_equal(got[:, o.O_LAT], expected.latitude)
    np.testing.assert_array_equal(got[:, o.O_ORI:o.O_ORI + 4], expected.orientation)
    assert counters['stale_fix'] == int(late)
    assert counters['implausible_fix'] == int(not late)   # 10, 20 is far from 0, 0
    if late:                    # said by the fix's stamp
        gate = Gate(params, {})
        gate.feed(np.array(kinds, dtype=np.int8), np.array(stamps), np.array(vals))
        assert gate.last_notice.startswith(f'at t={stamps[arrival] / 1e9:.9f} s: fix applied '
                                           'to no sample: the first velocity at or after its '
                                           'stamp had gone on')


def test_fix_after_its_velocity_applies_while_the_velocity_waits_for_its_acceleration():
    """Pairing holds sample 20 until its acceleration: a fix arriving meanwhile still applies."""
    kinds, stamps, vals = [], [], []
    for k in range(30):
        ns = 10**9 + k * 10_000_000
        kinds += [VELOCITY, ACCELERATION]
        stamps += [ns, ns]
        vals += [[30.0, 40.0, 0.0], [0.0, 0.0, 0.0]]
        if k == 20:             # after its velocity, before its acceleration
            kinds.insert(-1, FIX)
            stamps.insert(-1, ns - 3_000_000)      # 3 ms before the sample: still its fix
            vals.insert(-1, [0.001, 0.002, 0.0])
    counters, states = both_gates(kinds, stamps, vals, limits=GateLimits())
    lat = [row[o.O_LAT] for _, row in states]
    assert lat[20] == 0.001 and lat[19] != 0.001
    assert counters['stale_fix'] == 0 and counters['unpaired'] == 0


def test_missing_counts_only_samples_that_never_arrived():
    """
    10 samples refused for NaN (their stamps arrived) and 5 lost ones: missing_estimated = 5.

    Also a NaN sent again good at its stamp, an odometry refused for its orientation and a
    too fast sample: none of them is missing.
    """
    kinds, stamps, vals = steady(300, 10_000_000)
    lost = {50, 51, 120, 200, 201}
    nan = set(range(80, 90))
    rows = []
    for k, (kind, ns, v) in enumerate(zip(kinds, stamps, vals)):
        if k in lost:
            continue
        if k in nan:
            rows.append((VELOCITY, ns, [np.nan, 0.0, 0.0]))
            continue
        if k == 150:                              # refused, then the good one
            rows.append((VELOCITY, ns, [np.inf, 0.0, 0.0]))
        if k == 160:
            rows.append((BAD_ORIENTATION, ns, [0.5, 0.0, 0.0]))
            continue
        if k == 170:
            rows.append((VELOCITY, ns, [100.0, 0.0, 0.0]))    # above max_speed 60
            continue
        rows.append((kind, ns, v))
    counters, _ = both_gates(*map(list, zip(*rows)))
    assert counters['rejected_nonfinite'] == 11
    assert counters['rejected_orientation'] == counters['rejected_speed'] == 1
    assert counters['missing_estimated'] == 5
    assert counters['accepted'] == 300 - 5 - 10 - 2


def test_auto_max_gap_follows_the_input_rate():
    """
    max_gap 0 (auto): 1.5 nominal intervals, at least 1 s.

    A 5 s track (one 15 s step) has one gap, not one per step as with max_gap 1 s; a 100 Hz
    stream's 0.5 s hole is no gap (the 1 s floor), its 1.2 s hole is one.
    """
    kinds, stamps, vals = steady(40, 5 * 10**9, v=(5.0, 0.0, 0.0))
    stamps[30:] = [ns + 10 * 10**9 for ns in stamps[30:]]
    assert both_gates(kinds, stamps, vals, limits=GateLimits())[0]['gaps'] == 1
    assert both_gates(kinds, stamps, vals, limits=GateLimits(max_gap=1.0))[0]['gaps'] == 39
    gate = Gate({}, {})
    gate.feed(np.array(kinds, dtype=np.int8), np.array(stamps), np.array(vals))
    assert gate.gap_threshold == 7.5
    kinds, stamps, vals = steady(300, 10_000_000)
    stamps[100:] = [ns + 490_000_000 for ns in stamps[100:]]
    stamps[200:] = [ns + 1_190_000_000 for ns in stamps[200:]]
    assert both_gates(kinds, stamps, vals, limits=GateLimits())[0]['gaps'] == 1


def test_implausible_motion_and_vertical_motion_are_counted_and_taken():
    """
    A speed glitch implying 146 m/s^2 is counted and said by stamp; v_up is counted.

    100 Hz, 1.46 m/s in one step; 3 samples with v_up = 2 m/s count as vertical motion; every
    sample is taken.
    """
    kinds, stamps, vals = steady(100, 10_000_000, v=(10.0, 0.0, 0.0))
    vals[40] = [11.46, 0.0, 0.0]      # up 146 m/s^2, then down again: two implausible steps
    for k in (60, 61, 62):
        vals[k] = [10.0, 0.0, 2.0]
    counters, _ = both_gates(kinds, stamps, vals, limits=GateLimits())
    assert counters['implausible_acceleration'] == 2 + 2     # the glitch, v_up on and off
    assert counters['vertical_motion'] == 3
    assert counters['accepted'] == 100
    gate = Gate({}, {})
    gate.feed(np.array(kinds[:42], dtype=np.int8), np.array(stamps[:42]),
              np.array(vals[:42]))
    assert gate.last_notice == ('at t=1.410000000 s: velocity implies 146 m/s^2 from the '
                                'previous one, above max_implied_acceleration 50 (a glitch or '
                                'a quantised speed); taken')
    gate.feed(np.array(kinds[42:], dtype=np.int8), np.array(stamps[42:]), np.array(vals[42:]))
    assert gate.max_vertical_speed == 2.0
    assert gate.counters['accepted'] == 100 and gate.rejected == 0


def test_a_fix_jump_is_implausible():
    """A fix 1 km off the dead-reckoned track at 100 Hz implies 1e5 m/s: counted, applied."""
    kinds, stamps, vals = steady(50, 10_000_000, v=(10.0, 0.0, 0.0))
    kinds.insert(30, FIX)
    stamps.insert(30, stamps[30])
    vals.insert(30, [1000.0 / 6_371_000.0 * 180.0 / np.pi, 0.0, 0.0])
    counters, states = both_gates(kinds, stamps, vals, limits=GateLimits())
    assert counters['implausible_fix'] == 1 and counters['stale_fix'] == 0
    assert states[30][1][o.O_LAT] == vals[30][0]


def test_a_non_finite_state_stops_the_gate_with_the_sample_named():
    """
    A state that became non-finite stops the gate: NonFiniteStateError naming the stamp.

    A drift no gyro has, forced past the parameter check; never a NaN output; the gate stays
    stopped.
    """
    gate = Gate({'system': 'ins_platform'}, {})
    gate.config[o.C_DRIFT] = 1e300
    gate.config[o.C_ERRORS] = 1.0
    kinds, stamps, vals = steady(10, 10_000_000)
    with pytest.raises(NonFiniteStateError) as err:
        gate.feed(np.array(kinds, dtype=np.int8), np.array(stamps), np.array(vals))
    assert str(err.value).startswith('the state became non-finite at the sample stamped '
                                     '1.010000000 s (event 1 of its batch)')
    assert '\n' not in str(err.value) and err.value.stamp_ns == stamps[1]
    with pytest.raises(NonFiniteStateError):
        gate.push(VELOCITY, stamps[-1] + 10_000_000, 30.0, 40.0, 0.0)
