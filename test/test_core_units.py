"""Unit tests of the quaternion algebra (kernel and reference), the interpolant and the gate."""
import math

from gyro_platform.core.gate import ACCELERATION, FIX, Gate, VELOCITY
from gyro_platform.core.kernel import quaternion as kq
from gyro_platform.core.kernel.layout import O_T
import numpy as np
import pytest
from reference import quaternion as quat
from reference.base_motion import derivative_at_last, HermiteInterval
from scipy.spatial.transform import Rotation

RNG = np.random.default_rng(3)


def random_unit():
    q = RNG.normal(size=4)
    return q / np.linalg.norm(q)


def test_matrices_are_left_and_right_multiplication():
    """C(1.5) M, N and C(4.1) E3, M_ω against the Hamilton product (exact to 1e-15)."""
    for _ in range(20):
        a, b = random_unit(), random_unit()
        assert np.allclose(quat.left_matrix(a) @ b, quat.multiply(a, b), atol=1e-15)
        assert np.allclose(quat.right_matrix(a) @ b, quat.multiply(b, a), atol=1e-15)
        assert np.allclose(quat.E3 @ b, quat.multiply(b, [0, 0, 0, 1.0]), atol=1e-15)
        w = RNG.normal(size=3)
        assert np.allclose(quat.omega_matrix(w) @ b, quat.multiply(quat.pure(w), b),
                           atol=1e-15)
        # C(1.4): diag(1, A) = Mᵀ N.
        big = quat.left_matrix(a).T @ quat.right_matrix(a)
        assert np.allclose(big[1:, 1:], quat.direction_cosines(a), atol=1e-15)


def test_direction_cosines_match_scipy_convention():
    """docs/physics.md §2.2: A = Rotation.from_quat([l1, l2, l3, l0]).as_matrix().T."""
    for _ in range(10):
        q = random_unit()
        expected = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix().T
        assert np.allclose(quat.direction_cosines(q), expected, atol=1e-15)
        v = RNG.normal(size=3)
        assert np.allclose(quat.rotate(q, v), expected.T @ v, atol=1e-14)


def test_rotation_vector_and_swing_twist_round_trip():
    for _ in range(50):
        phi = RNG.normal(size=3) * 0.7
        q = quat.from_rotation_vector(phi)
        assert np.allclose(q, quat.canonical(Rotation.from_rotvec(phi).as_quat()[[3, 0, 1, 2]]),
                           atol=1e-15)
        tx, ty, psi = quat.swing_twist(q)
        rebuilt = quat.multiply(quat.from_rotation_vector([tx, ty, 0.0]), quat.about_z(psi))
        assert np.allclose(quat.canonical(rebuilt), quat.canonical(q), atol=1e-14)
        assert math.hypot(tx, ty) == pytest.approx(quat.tilt_angle(q), abs=1e-14)
    assert quat.from_rotation_vector([1e-12, 0, 0])[1] == pytest.approx(5e-13, rel=1e-15)


def test_hermite_interval_is_exact_for_cubics_and_lagrange_derivative_for_cubics():
    c = RNG.normal(size=(4, 2))

    def v(t):
        return c[0] + t * (c[1] + t * (c[2] + t * c[3]))

    def a(t):
        return c[1] + t * (2 * c[2] + 3 * t * c[3])

    seg = HermiteInterval(0.3, 1.1, v(0.3), a(0.3), v(1.1), a(1.1))
    for t in np.linspace(0.3, 1.1, 7):
        val, der, der2 = seg.evaluate(t)
        assert np.allclose(val, v(t), atol=1e-14)
        assert np.allclose(der, a(t), atol=1e-13)
        assert np.allclose(der2, 2 * c[2] + 6 * t * c[3], atol=1e-12)
    times = [0.0, 0.1, 0.25, 0.3]
    assert np.allclose(derivative_at_last(times, [v(s) for s in times]), a(0.3), atol=1e-11)


def test_kernel_quaternions_match_scipy():
    """The kernels' scalar algebra: product, rotation vector, A v, swing-twist (1e-15)."""
    for _ in range(50):
        a, b = random_unit(), random_unit()
        assert np.allclose(kq.multiply(*a, *b), quat.multiply(a, b), atol=1e-15)
        phi = RNG.normal(size=3) * 0.7
        assert np.allclose(kq.from_rotation_vector(*phi),
                           Rotation.from_rotvec(phi).as_quat()[[3, 0, 1, 2]] * np.sign(
                               math.cos(np.linalg.norm(phi) / 2)), atol=1e-15)
        v = RNG.normal(size=3)
        assert np.allclose(kq.rotate_to_instrument(*a, *v), quat.direction_cosines(a) @ v,
                           atol=1e-14)
        q = quat.canonical(a)
        tilt = quat.tilt_angle(q)
        assert np.allclose(kq.swing_twist(*q, tilt), quat.swing_twist(q), atol=1e-14)


T0 = 20.0     # the stamps of test_gate_policy are T0 + its times: a loop back stays after 1970


def ns(seconds: float) -> int:
    return round((seconds + T0) * 1e9)


def stamps(released) -> list[float]:
    return [round(int(x) / 1e9 - T0, 9) for x in released.ns[:released.count]]


def test_gate_policy():
    """The gate's rules, one event at a time, with the counters and what each releases."""
    gate = Gate({}, {'max_speed': 100.0, 'max_acceleration': 10.0, 'max_gap': 1.0,
                     'reset_threshold': 5.0, 'max_bridge': 50.0})
    assert gate.push(VELOCITY, ns(0), 1, 0, 0).count == 1
    dup = gate.push(VELOCITY, ns(0), 1, 0, 0)
    assert dup.count == 0 and gate.counters['rejected_duplicate'] == 1
    assert 'duplicate' in gate.last_rejection
    assert gate.push(VELOCITY, ns(0.5), float('nan'), 0, 0).count == 0
    assert gate.push(VELOCITY, ns(0.5), 200, 0, 0).count == 0
    assert gate.counters['rejected_speed'] == 1 and 'above max_speed 100' in gate.last_rejection
    assert gate.push(VELOCITY, ns(0.5), 1, 0, 0).count == 1
    assert gate.push(VELOCITY, ns(0.2), 1, 0, 0).count == 0
    assert gate.counters['rejected_backwards'] == 1
    assert stamps(gate.push(VELOCITY, ns(3.0), 1, 0, 0)) == [3.0]
    assert gate.counters['gaps'] == 1
    # Once accelerations flow, a velocity waits for its partner.
    assert gate.push(ACCELERATION, ns(3.1), 0, 50, 0).count == 0     # over the limit
    assert gate.counters['rejected_acceleration'] == 1
    assert gate.push(ACCELERATION, ns(3.1), 0, 1, 0).count == 0      # arrives first, waits
    assert stamps(gate.push(VELOCITY, ns(3.1), 1, 0.1, 0)) == [3.1]   # paired at once
    assert gate.push(VELOCITY, ns(3.2), 1, 0.2, 0).count == 0        # held for its acceleration
    assert gate.push(FIX, ns(3.2), 10.0, 20.0, 0).count == 0          # applies to the next sample
    released = gate.push(ACCELERATION, ns(3.2), 0, 1, 0)
    assert stamps(released) == [3.2]
    assert gate.push(VELOCITY, ns(3.3), 1, 0.3, 0).count == 0
    assert stamps(gate.push(VELOCITY, ns(3.4), 1, 0.4, 0)) == [3.3]   # the newer one releases it
    assert gate.counters['unpaired'] == 1
    assert gate.push(ACCELERATION, ns(3.3), 0, 1, 0).count == 0      # too late for its velocity
    assert gate.counters['late_acceleration'] == 1
    looped = gate.push(VELOCITY, ns(-10.0), 1, 0, 0)                 # a bag that loops
    assert stamps(looped) == [3.4] and gate.counters['resets'] == 1
    assert 'jumped back' in gate.last_rejection
    last = gate.flush()                                              # end of input releases it
    assert stamps(last) == [-10.0] and last.rows[0, O_T] == 0.0     # a new time origin
    (state,) = last.states()
    assert state.stamp_ns == ns(-10.0) and state.t == T0 - 10.0
    assert gate.flush().count == 0
    jumped = gate.push(VELOCITY, ns(1e6), 1, 0, 0)                   # forward beyond max_bridge
    assert gate.counters['resets'] == 2 and 'jumped forward' in gate.last_rejection
    assert gate.flush().count == 1 and jumped.count == 0
    assert gate.push(FIX, 0, float('nan'), 0, 0).count == 0
    assert gate.push(FIX, 0, 89.95, 0, 0).count == 0                 # beyond the latitude limit
    assert gate.counters['rejected_fix'] == 2
    assert gate.push(FIX, 0, 10.0, 0, -1).count == 0                 # NavSatStatus NO_FIX
    assert gate.counters['no_fix'] == 1
    for kind in (VELOCITY, ACCELERATION, FIX):                       # before 1970
        assert gate.push(kind, -1, 1.0, 0, 0).count == 0
    assert gate.counters['rejected_stamp'] == 3 and 'before 1970' in gate.last_rejection
    # accepted: 0, 0.5, 3.0, 3.1, 3.2, 3.3, 3.4, -10, 1e6; rejected: duplicate, NaN, speed,
    # backwards, acceleration, two fixes, three stamps before 1970
    assert gate.counters['accepted'] == 9 and gate.rejected == 10


def test_gate_estimates_the_samples_lost_before_it():
    """A 100 Hz stream with 3 + 7 samples lost: the stamps' steps say so (missing_estimated)."""
    gate = Gate({}, {'max_gap': 1.0})
    lost = {20, 21, 22, 50, 51, 52, 53, 54, 55, 56}
    for k in range(100):
        if k not in lost:
            gate.push(VELOCITY, k * 10_000_000 + (k % 3) * 100_000, 5.0, 0.0, 0.0)  # jitter
    assert gate.counters['missing_estimated'] == len(lost)
    assert gate.counters['accepted'] == 100 - len(lost)
    assert gate.nominal_rate_hz == pytest.approx(100.0, rel=0.02)


def test_gate_follows_a_change_of_rate():
    """
    A change of rate: losses until the new rate holds the window, then none.

    100 Hz for 50 steps, then 50 Hz: the slower steps count as one loss each until fewer than
    three 10 ms steps remain among the last STEP_WINDOW (64) steps, at step 112; from then on
    the rate is 50 Hz and nothing more is missing: 112 - 50 = 62 losses, no more.
    """
    from gyro_platform.core.gate import STEP_WINDOW
    assert STEP_WINDOW == 64
    gate = Gate({}, {'max_gap': 1.0})
    ns = 0
    for k in range(51):
        gate.push(VELOCITY, ns, 5.0, 0.0, 0.0)
        ns += 10_000_000
    ns += 10_000_000
    for k in range(300):
        gate.push(VELOCITY, ns, 5.0, 0.0, 0.0)
        ns += 20_000_000
    assert gate.counters['missing_estimated'] == 62
    assert gate.nominal_rate_hz == pytest.approx(50.0)


def test_gate_is_not_fooled_by_an_overflowing_queue():
    """
    A queue that overflows while the node falls behind: steps of 10 to 13 intervals, no single.

    A 1 kHz stream (stamps exact), 300 samples in a row, then 200 steps of 10, 11, 12 or 13 ms
    (what a depth-100 queue let through at the end of a live burst), then one after a pause:
    every missing sample is counted.  Those loose steps cluster within 20 % but not within
    5 %, so they are not taken for a new, slower rate (the gate counted 710 of 2139 when
    it took them for one).
    """
    rng = np.random.default_rng(3)
    steps = [1] * 300 + rng.integers(10, 14, size=200).tolist() + [40]
    k = np.concatenate([[0], np.cumsum(steps)])
    gate = Gate({}, {'max_gap': 1.0})
    for j in k:
        gate.push(VELOCITY, int(j) * 1_000_000, 5.0, 0.0, 0.0)
    assert gate.counters['accepted'] == len(k)
    assert gate.missing_estimated == int(k[-1]) + 1 - len(k)
    assert gate.nominal_rate_hz == pytest.approx(1000.0, rel=1e-12)


def test_gate_takes_a_steady_decimation_for_a_rate_unless_the_rate_is_given():
    """
    Only every 20th sample of a 1 kHz stream, 300 times in a row (a node steadily behind).

    From the stamps alone that is a 50 Hz stream: the estimate counts the 19 lost per step
    only until the window fills with 20 ms steps (documented); with ``input_rate`` 1000 Hz
    every lost sample is counted.
    """
    steps = [1] * 100 + [20] * 300 + [1] * 10
    k = np.concatenate([[0], np.cumsum(steps)])
    lost = int(k[-1]) + 1 - len(k)
    counts = {}
    for rate in (0.0, 1000.0):
        gate = Gate({}, {'max_gap': 1.0, 'input_rate': rate})
        for j in k:
            gate.push(VELOCITY, int(j) * 1_000_000, 5.0, 0.0, 0.0)
        counts[rate] = gate.missing_estimated
    assert counts[1000.0] == lost
    assert counts[0.0] < lost / 2


@pytest.mark.parametrize('keep', [0.9, 0.4, 0.15])
def test_gate_estimates_sparse_losses(keep):
    """
    A 100 Hz stream of which a random fraction arrives, with bursts of loss: exact count.

    ``keep`` of the samples arrive (independently), and 5 bursts of 50 to 300 samples are
    lost whole; even at 15 % the single steps are frequent enough for the nominal interval.
    """
    rng = np.random.default_rng(7)
    n = 20_000
    arrive = rng.random(n) < keep
    for start in rng.integers(100, n - 400, size=5):
        arrive[start:start + rng.integers(50, 300)] = False
    arrive[0] = arrive[-1] = True
    gate = Gate({}, {'max_gap': 10.0})
    for k in np.flatnonzero(arrive):
        gate.push(VELOCITY, 10**9 + int(k) * 10_000_000, 5.0, 0.0, 0.0)
    assert gate.counters['accepted'] == arrive.sum()
    assert gate.missing_estimated == n - arrive.sum()
    assert gate.nominal_rate_hz == pytest.approx(100.0, rel=1e-12)
