"""Core benchmark: compiled simulate() against the numpy reference and solve_ivp(DOP853).

Prints, from one run on this machine: steps/s of the numpy reference, of the compiled
simulate() and of scipy's DOP853 at matched accuracy (both errors against a fine reference),
the ratios, the streaming Simulator's µs per sample, the ensemble's platform-steps/s and the
cold compile cost (a subprocess with an empty NUMBA_CACHE_DIR).  Nothing here is a test.

Case: schuler_pendulum, azimuth-free trihedron, second-order form C(4.10) (8 attitude states
+ 3 track states), 45° N on the rotating Earth, a 25 m/s circle of 800 m radius sampled at
100 Hz with its acceleration, max_step 0.01 s (one RK4 step per sample), initial tilt 1 mrad.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

RATE = 100.0
PARAMS = dict(system='schuler_pendulum', reference_trihedron='azimuth_free',
              initial_latitude=45.0, initial_error=[1e-3, 0.0, 0.0], max_step=0.01)
SPEED, RADIUS = 25.0, 800.0


def circle(n: int, rate: float = RATE):
    """t (s), velocity (m/s) and acceleration (m/s²) of the circle, ENU."""
    t = np.arange(n) / rate
    w = SPEED / RADIUS
    vel = np.stack([SPEED * np.cos(w * t), SPEED * np.sin(w * t), 0 * t], 1)
    acc = np.stack([-SPEED * w * np.sin(w * t), SPEED * w * np.cos(w * t), 0 * t], 1)
    return t, vel, acc


def best_of(fn, repeat=3) -> float:
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def dop853(duration: float, rtol: float, t_eval: np.ndarray):
    """solve_ivp(DOP853) of the same C(4.10) + track, base motion analytic, compiled rhs."""
    from numba import njit
    from scipy.integrate import solve_ivp
    from gyro_platform.core import compiled as C
    from gyro_platform.core.base_motion import HermiteInterval
    from gyro_platform.core.simulator import Simulator
    sim = Simulator(PARAMS, backend='numpy')
    cf = tuple(float(x) for x in C.make_config(sim.dynamics, sim.params))
    t, vel, acc = circle(2)
    motion = HermiteInterval(t[0], t[1], vel[0, :2], acc[0, :2], vel[1, :2], acc[1, :2])
    y0 = sim.dynamics.initial_state(0.0, math.radians(45.0), 0.0, motion,
                                    np.array(PARAMS['initial_error']), np.zeros(3))
    w = SPEED / RADIUS

    @njit(cache=False)
    def rhs(tt, y):
        c, s = math.cos(w * tt), math.sin(w * tt)
        lat = y[9]
        kin = C.kinematics(cf, SPEED * c, SPEED * s, -SPEED * w * s, SPEED * w * c,
                           -SPEED * w * w * c, -SPEED * w * w * s, lat, math.sin(lat),
                           math.cos(lat), math.cos(y[8]), math.sin(y[8]))
        r, dr = cf[C.C_SPIN_RATE], 0.0
        a = C.accel_second_order(y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], kin[2],
                                 kin[3], kin[4], kin[5], kin[6], kin[7], kin[8], kin[9],
                                 kin[10], cf[C.C_A], cf[C.C_LMK], cf[C.C_G], r, dr)
        return np.array([y[4], y[5], y[6], y[7], a[0], a[1], a[2], a[3], kin[15], kin[16],
                         kin[17]])

    rhs(0.0, y0)
    start = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, duration), y0, method='DOP853', rtol=rtol, atol=rtol * 1e-3,
                    t_eval=t_eval)
    elapsed = time.perf_counter() - start
    lam = sol.y[:4].T
    tilt = 2.0 * np.arctan2(np.hypot(lam[:, 1], lam[:, 2]), np.hypot(lam[:, 0], lam[:, 3]))
    return tilt, elapsed, sol.nfev


def cold_compile() -> tuple[float, float]:
    """(cold, warm) wall time of a process that runs simulate, a stream and an ensemble."""
    code = ('import time; s = time.perf_counter(); '
            'from gyro_platform.core.compiled import warm; warm(); '
            'print(time.perf_counter() - s)')
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cold = float(subprocess.run([sys.executable, '-c', code], env=env, check=True,
                                    capture_output=True, text=True).stdout)
        warm = float(subprocess.run([sys.executable, '-c', code], env=env, check=True,
                                    capture_output=True, text=True).stdout)
    return cold, warm


def main() -> None:
    from gyro_platform.core.ensemble import simulate_ensemble
    from gyro_platform.core.simulator import simulate, Simulator
    cores = os.cpu_count()
    usable = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else cores
    print(f'machine: {cores} cores ({usable} usable), python {sys.version.split()[0]}')
    print(__doc__.split('\n\n')[2].replace('\n', ' '))
    simulate(PARAMS, *circle(10), backend='compiled')

    n_ref = 3000
    t, vel, acc = circle(n_ref)
    numpy_s = best_of(lambda: simulate(PARAMS, t, vel, acc, backend='numpy'), repeat=1)
    numpy_rate = (n_ref - 1) / numpy_s
    n_fast = 2_000_000
    t, vel, acc = circle(n_fast)
    fast_s = best_of(lambda: simulate(PARAMS, t, vel, acc, backend='compiled'))
    fast_rate = (n_fast - 1) / fast_s

    # accuracy over 600 s against a fine reference (the same samples, 40 steps per sample)
    duration = 600.0
    n_acc = int(duration * RATE) + 1
    t, vel, acc = circle(n_acc)
    fine = simulate(dict(PARAMS, max_step=0.01 / 40), t, vel, acc, backend='compiled').tilt
    ours = simulate(PARAMS, t, vel, acc, backend='compiled').tilt
    our_err = float(np.max(np.abs(ours - fine)))
    every = slice(0, None, 100)  # compare DOP853 at 1 Hz (dense output)
    chosen = None
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13):
        tilt, elapsed, nfev = dop853(duration, rtol, t[every])
        err = float(np.max(np.abs(tilt - fine[every])))
        chosen = (rtol, err, elapsed, nfev)
        if err <= our_err:
            break
    rtol, ivp_err, ivp_s, nfev = chosen
    ivp_rate = (n_acc - 1) / ivp_s

    sim = Simulator(PARAMS, backend='compiled')
    t, vel, acc = circle(20001)
    sim.step(t[0], vel[0], acc[0])
    stream_s = best_of(lambda: [sim.step(t[i], vel[i], acc[i]) for i in range(1, 20001)]
                       if sim.reset() is None and sim.step(t[0], vel[0], acc[0]) else None)
    stream_us = stream_s / 20000 * 1e6

    members, n_ens = 2000, 20000
    t, vel, acc = circle(n_ens)
    errs = np.random.default_rng(0).normal(0.0, 1e-3, (members, 3))
    simulate_ensemble(PARAMS, t[:10], vel[:10], acc[:10], initial_error=errs[:2])
    ens_s = best_of(lambda: simulate_ensemble(PARAMS, t, vel, acc, initial_error=errs))
    ens_rate = members * (n_ens - 1) / ens_s
    ens_tilt_s = best_of(lambda: simulate_ensemble(PARAMS, t, vel, acc, initial_error=errs,
                                                   keep='tilt'), repeat=1)
    cold, warm = cold_compile()

    print(f"{'path':<44}{'steps/s':>14}{'max tilt error/rad':>22}")
    print(f"{'numpy reference Simulator (per-step RK4)':<44}{numpy_rate:>14,.0f}{'(same)':>22}")
    print(f"{'compiled simulate()':<44}{fast_rate:>14,.0f}{our_err:>22.2e}")
    print(f"{f'solve_ivp DOP853 rtol={rtol:g} ({nfev} f-evals)':<44}{ivp_rate:>14,.0f}"
          f"{ivp_err:>22.2e}")
    print(f'compiled / numpy:                {fast_rate / numpy_rate:10.0f}x')
    print(f'compiled / solve_ivp(DOP853):    {fast_rate / ivp_rate:10.2f}x  (matched accuracy, '
          'errors against 40 steps per sample over 600 s)')
    print(f'streaming Simulator.step:        {stream_us:10.2f} µs per input sample')
    print(f'ensemble ({members} members, summary):{ens_rate / 1e6:9.1f} M platform-steps/s '
          f'on {usable} cores')
    print(f"ensemble (keep='tilt'):          {members * (n_ens - 1) / ens_tilt_s / 1e6:10.1f} M "
          'platform-steps/s')
    print(f'cold compile (empty NUMBA_CACHE_DIR): {cold:6.1f} s; warm start of the same: '
          f'{warm:5.2f} s')


if __name__ == '__main__':
    main()
