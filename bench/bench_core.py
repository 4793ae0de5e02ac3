"""
Core benchmark: the kernels' simulate() against the numpy reference and solve_ivp(DOP853).

Prints, from one run on this machine: steps/s of the numpy reference Simulator (per-step
RK4, test/reference), of the compiled simulate() (best and median of repeats), of the same
kernels run as plain Python (numba hidden, a subprocess) and of scipy's solve_ivp(DOP853) at
matched accuracy, the ratios, the streaming Simulator's µs per sample, the ensemble's
platform-steps/s on 1 and 2 threads and the cold compile cost (a subprocess with an empty
NUMBA_CACHE_DIR).  Nothing here is a test.

Cases: schuler_pendulum, azimuth-free trihedron, second-order form C(4.10) (8 attitude states
+ 3 track states), 45° N on the rotating Earth, a 25 m/s circle of 800 m radius sampled at
100 Hz with its acceleration, max_step 0.01 s (one RK4 step per sample), initial tilt 1 mrad;
and the same circle with white noise on the samples (0.05 m/s, 0.05 m/s²), as measured motion
arrives.

DOP853 is what a user would write with scipy: solve_ivp(method='DOP853') of the numpy
reference right-hand side (test/reference SecondOrderDynamics.rhs) with the same
piecewise-Hermite base motion through the same 100 Hz samples, t_eval at the samples, from the
same initial state.  Its tolerance is tightened until its error in λ (the attitude relative to
the reference trihedron) against a fine reference (the same samples, 40 RK4 steps per sample)
is no larger than ours.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'test'))   # the numpy reference: test/reference
RATE = 100.0
PARAMS = {'system': 'schuler_pendulum', 'reference_trihedron': 'azimuth_free',
          'initial_latitude': 45.0, 'initial_error': [1e-3, 0.0, 0.0], 'max_step': 0.01}
SPEED, RADIUS = 25.0, 800.0
FINE = 40  # RK4 steps per sample of the fine reference
NOISE_V, NOISE_A = 0.05, 0.05  # m/s, m/s²: white noise on the samples of the noisy case


def circle(n: int, rate: float = RATE):
    """Return t (s), velocity (m/s) and acceleration (m/s²) of the circle, ENU."""
    t = np.arange(n) / rate
    w = SPEED / RADIUS
    vel = np.stack([SPEED * np.cos(w * t), SPEED * np.sin(w * t), 0 * t], 1)
    acc = np.stack([-SPEED * w * np.sin(w * t), SPEED * w * np.cos(w * t), 0 * t], 1)
    return t, vel, acc


def timings(fn, repeat: int) -> list[float]:
    """Wall times (s) of ``repeat`` calls of fn."""
    out = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        out.append(time.perf_counter() - start)
    return out


class PiecewiseHermite:
    """
    The simulator's base motion over all samples.

    On each interval the cubic Hermite through (v, a) at its ends (base_motion.HermiteInterval),
    found by bisection.
    """

    def __init__(self, t, vel, acc):
        from reference.base_motion import HermiteInterval
        self.t = t
        self.pieces = [HermiteInterval(t[k], t[k + 1], vel[k, :2], acc[k, :2], vel[k + 1, :2],
                                       acc[k + 1, :2]) for k in range(len(t) - 1)]

    def evaluate(self, tt: float):
        k = min(max(int(np.searchsorted(self.t, tt, side='right')) - 1, 0), len(self.pieces) - 1)
        return self.pieces[k].evaluate(tt)


def attitudes(params: dict, t, vel, acc, which: str) -> np.ndarray:
    """
    λ (N, 4) at the samples (instrument relative to the reference trihedron), streamed.

    The accuracy measure is λ itself: the platform's tilt hardly moves in a minute here (its
    errors are round-off for every method), while λ turns with the trihedron and the spin.
    """
    from gyro_platform.core.simulator import Simulator
    from reference import simulator as reference
    sim = Simulator(params) if which == 'kernel' else reference.Simulator(params)
    lam = np.zeros((len(t), 4))
    for i in range(len(t)):
        sim.step(t[i], vel[i], acc[i])
        lam[i] = sim.state_vector[:4] if i else np.nan
    return lam


def lambda_error(lam: np.ndarray, ref: np.ndarray) -> float:
    """Return max |λ/|λ| - λ_ref| over the samples after the first (quaternion units ~ rad/2)."""
    unit = lam[1:] / np.linalg.norm(lam[1:], axis=1, keepdims=True)
    return float(np.max(np.abs(unit - ref[1:])))


def dop853(t, vel, acc, rtol: float, atol: float):
    """
    Run solve_ivp(DOP853) of SecondOrderDynamics.rhs over the samples.

    Returns (λ (N, 4), s, f-evals).
    """
    from scipy.integrate import solve_ivp
    from reference import simulator as reference
    sim = reference.Simulator(PARAMS)
    dyn = sim.dynamics
    motion = PiecewiseHermite(t, vel, acc)
    start = time.perf_counter()
    y0 = dyn.initial_state(t[0], math.radians(PARAMS['initial_latitude']), 0.0,
                           motion.pieces[0], np.array(PARAMS['initial_error']), np.zeros(3))
    sol = solve_ivp(lambda tt, y: dyn.rhs(tt, y, motion), (t[0], t[-1]), y0, method='DOP853',
                    rtol=rtol, atol=atol, t_eval=t)
    elapsed = time.perf_counter() - start
    if not sol.success:
        raise RuntimeError(f'solve_ivp failed: {sol.message}')
    return sol.y[:4].T, elapsed, sol.nfev


def accuracy(name: str, t, vel, acc) -> dict:
    """
    Return the errors in λ of ours, the numpy path and DOP853 against the fine reference.

    DOP853's tolerance is tightened until it matches ours.  Also returns the speeds of the numpy
    path and DOP853.
    """
    from reference import simulator as reference
    print(f'{name}: {t[-1]:g} s of motion', flush=True)
    fine = attitudes(dict(PARAMS, max_step=0.01 / FINE), t, vel, acc, 'kernel')
    ours = attitudes(PARAMS, t, vel, acc, 'kernel')
    our_err = lambda_error(ours, fine)
    n_np = min(len(t), 2001)  # the numpy path's speed and error from its first 20 s
    numpy_s = timings(lambda: reference.simulate(PARAMS, t[:n_np], vel[:n_np], acc[:n_np]),
                      1)[0]
    numpy_lam = attitudes(PARAMS, t[:n_np], vel[:n_np], acc[:n_np], 'reference')
    tried = []
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13):
        atol = rtol * 1e-3  # λ' components are ~1e-3 of λ's: the same relative demand
        lam, elapsed, nfev = dop853(t, vel, acc, rtol, atol)
        err = lambda_error(lam, fine)
        tried.append((rtol, atol, err, elapsed, nfev))
        print(f'  DOP853 rtol={rtol:g} atol={atol:g}: λ error {err:.2e}, {nfev} f-evals, '
              f'{elapsed:.2f} s', flush=True)
        if err <= our_err:
            break
    rtol, atol, ivp_err, ivp_s, nfev = tried[-1]
    return {'name': name, 'duration': t[-1], 'our_err': our_err,
            'numpy_rate': (n_np - 1) / numpy_s,
            'numpy_err': lambda_error(numpy_lam, fine[:n_np]),
            'numpy_agree': float(np.nanmax(np.abs(numpy_lam - ours[:n_np]))), 'rtol': rtol,
            'atol': atol, 'ivp_err': ivp_err, 'ivp_rate': (len(t) - 1) / ivp_s, 'nfev': nfev,
            'matched': ivp_err <= our_err}


def plain_python_rate(samples: int = 2001) -> float:
    """Steps/s of simulate() with numba hidden: the kernels as plain Python (a subprocess)."""
    code = ('import sys; sys.modules["numba"] = None\n'
            'import time, warnings; warnings.simplefilter("ignore")\n'
            'sys.path.insert(0, %r)\n'
            'from bench_core import circle, PARAMS\n'
            'from gyro_platform import simulate\n'
            't, v, a = circle(%d); s = time.perf_counter(); simulate(PARAMS, t, v, a)\n'
            'print((len(t) - 1) / (time.perf_counter() - s))' % (HERE, samples))
    return float(subprocess.run([sys.executable, '-c', code], check=True, capture_output=True,
                                text=True).stdout)


def cold_compile() -> tuple[float, float]:
    """(cold, warm) wall time of a process that compiles or loads every kernel (warm())."""
    code = ('import time; s = time.perf_counter(); '
            'from gyro_platform.warm import warm; warm(); '
            'print(time.perf_counter() - s)')
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        runs = [float(subprocess.run([sys.executable, '-c', code], env=env, check=True,
                                     capture_output=True, text=True).stdout)
                for _ in range(2)]
    return runs[0], runs[1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='bench_core', description=__doc__.split('\n')[0])
    parser.add_argument('--samples', type=int, default=1_000_000,
                        help='samples of the compiled simulate() run (default 1e6)')
    parser.add_argument('--repeat', type=int, default=5, help='repeats of each timing')
    parser.add_argument('--duration', type=float, default=60.0,
                        help='s of motion of the accuracy and DOP853 comparison (default 60)')
    parser.add_argument('--noisy-duration', type=float, default=10.0,
                        help='s of motion of the noisy case (default 10)')
    parser.add_argument('--no-cold', action='store_true', help='skip the cold compile')
    args = parser.parse_args(argv if argv is not None else sys.argv[1:])

    import numba
    from gyro_platform.core.ensemble import simulate_ensemble
    from gyro_platform.core.simulator import simulate, Simulator
    cores = os.cpu_count()
    usable = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else cores
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    print(f'machine: {cores} cores ({usable} usable), load average {load:.2f} at start, '
          f'python {sys.version.split()[0]}, numba {numba.__version__}')
    print(__doc__.split('\n\n')[2].replace('\n', ' '))
    simulate(PARAMS, *circle(10))  # load the kernels

    rows = [accuracy('smooth circle', *circle(int(args.duration * RATE) + 1))]
    t, vel, acc = circle(int(args.noisy_duration * RATE) + 1)
    noise = np.random.default_rng(1)
    vel[:, :2] += noise.normal(0.0, NOISE_V, (len(t), 2))
    acc[:, :2] += noise.normal(0.0, NOISE_A, (len(t), 2))
    rows.append(accuracy('noisy circle', t, vel, acc))

    # compiled simulate() speed
    t, vel, acc = circle(args.samples)
    fast = timings(lambda: simulate(PARAMS, t, vel, acc), args.repeat)
    fast_best, fast_median = (args.samples - 1) / min(fast), \
        (args.samples - 1) / statistics.median(fast)

    # streaming step
    n_stream = 20001
    sim = Simulator(PARAMS)

    def stream():
        sim.reset()
        for i in range(n_stream):
            sim.step(t[i], vel[i], acc[i])
    stream_us = min(timings(stream, args.repeat)) / n_stream * 1e6

    # ensemble
    members, n_ens = 2000, 20000
    t, vel, acc = circle(n_ens)
    errs = np.random.default_rng(0).normal(0.0, 1e-3, (members, 3))
    simulate_ensemble(PARAMS, t[:10], vel[:10], acc[:10], initial_error=errs[:2])
    ens = {}
    threads_max = numba.config.NUMBA_NUM_THREADS
    for threads in sorted({1, min(2, threads_max)}):
        numba.set_num_threads(threads)
        ens[threads] = timings(lambda: simulate_ensemble(PARAMS, t, vel, acc,
                                                         initial_error=errs), 3)
    numba.set_num_threads(threads_max)
    steps = members * (n_ens - 1)
    plain = plain_python_rate()
    cold = cold_compile() if not args.no_cold else None

    print(f"\n{'compiled simulate() (best of %d)' % args.repeat:<50}{fast_best:>14,.0f} steps/s")
    print(f"{'compiled simulate() (median)':<50}{fast_median:>14,.0f} steps/s")
    for r in rows:
        print(f"\n{r['name']} ({r['duration']:g} s){'steps/s':>{62 - len(r['name'])}}"
              f"{'max λ error':>16}")
        print(f"{'  numpy reference Simulator (per-step RK4)':<50}{r['numpy_rate']:>14,.0f}"
              f"{r['numpy_err']:>16.2e}")
        print(f"{'  compiled simulate()':<50}{fast_best:>14,.0f}{r['our_err']:>16.2e}")
        print(f"{'  solve_ivp DOP853 rtol=%g atol=%g' % (r['rtol'], r['atol']):<50}"
              f"{r['ivp_rate']:>14,.0f}{r['ivp_err']:>16.2e}")
        print(f"  ({r['nfev']} f-evals; errors against {FINE} RK4 steps per sample, the numpy "
              f"path's over its first 20 s; compiled vs numpy: max |Δλ| "
              f"{r['numpy_agree']:.1e})")
        if not r['matched']:
            print('  DOP853 did not reach our accuracy even at rtol 1e-13')
        print(f"  compiled / numpy reference: {fast_best / r['numpy_rate']:8.0f}x;  compiled / "
              f"solve_ivp(DOP853): {fast_best / r['ivp_rate']:8.1f}x at matched accuracy")
    print(f'the same kernels as plain Python (no numba): {plain:10,.0f} steps/s '
          f'(compiled: {fast_best / plain:,.0f}x faster)')
    print(f'streaming Simulator.step:        {stream_us:10.2f} µs per input sample')
    for threads, times in ens.items():
        print(f'ensemble {members} members, {threads} thread(s): '
              f'{steps / min(times) / 1e6:8.1f} M platform-steps/s '
              f'(median {steps / statistics.median(times) / 1e6:.1f})')
    if cold is not None:
        print(f'cold compile (empty NUMBA_CACHE_DIR, every kernel): {cold[0]:6.1f} s; warm '
              f'start of the same: {cold[1]:5.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
