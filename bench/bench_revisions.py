"""
The kernel figures of two revisions, measured side by side in one run: ``REV`` and this tree.

``python bench/bench_revisions.py 323f872`` checks ``REV`` out into a temporary git worktree,
then runs the same measurements in a fresh process for each (``REV`` imported from its
worktree, this tree from the installed package), alternating them ``--repeat`` times so that
both see the same machine load:

* ``simulate()`` steps/s: the bench_core case (schuler_pendulum, azimuth-free trihedron,
  C(4.10), a 25 m/s circle sampled at 100 Hz with its acceleration, one RK4 step per sample),
  ``--samples`` samples;
* the streaming ``Simulator.step``: µs per sample over 20 000 samples;
* ``simulate_ensemble``: 2000 members over 20 000 samples, platform-steps/s.

Each process first runs the measured calls once to compile or load the kernels (not timed).
Nothing is asserted.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)

CHILD = r"""
import json, sys, time
import numpy as np
from gyro_platform import simulate, Simulator, simulate_ensemble
params = {'system': 'schuler_pendulum', 'reference_trihedron': 'azimuth_free',
          'initial_latitude': 45.0, 'initial_error': [1e-3, 0.0, 0.0], 'max_step': 0.01}
def circle(n):
    t = np.arange(n) / 100.0
    w = 25.0 / 800.0
    vel = np.stack([25.0 * np.cos(w * t), 25.0 * np.sin(w * t), 0 * t], 1)
    acc = np.stack([-25.0 * w * np.sin(w * t), 25.0 * w * np.cos(w * t), 0 * t], 1)
    return t, vel, acc
n = int(sys.argv[1])
t, vel, acc = circle(n)
simulate(params, t[:10], vel[:10], acc[:10])
start = time.perf_counter(); simulate(params, t, vel, acc); batch = time.perf_counter() - start
ts, vs, as_ = circle(20001)
t, vel, acc = (np.concatenate([x, y[len(x):]]) for x, y in ((t, ts), (vel, vs), (acc, as_)))
sim = Simulator(params)
m = 20001
for i in range(10):
    sim.step(t[i], vel[i], acc[i])
sim = Simulator(params)
start = time.perf_counter()
for i in range(m):
    sim.step(t[i], vel[i], acc[i])
stream = time.perf_counter() - start
errs = np.random.default_rng(0).normal(0.0, 1e-3, (2000, 3))
te, ve, ae = circle(20000)
simulate_ensemble(params, te[:10], ve[:10], ae[:10], initial_error=errs[:2])
start = time.perf_counter()
simulate_ensemble(params, te, ve, ae, initial_error=errs)
ens = time.perf_counter() - start
print(json.dumps({'steps_per_s': (n - 1) / batch, 'stream_us': stream / m * 1e6,
                  'ensemble_steps_per_s': 2000 * 19999 / ens}))
"""


def measure(pythonpath: str | None, samples: int) -> dict:
    """One fresh process: the three figures (REV's package first on the path, if given)."""
    env = dict(os.environ)
    if pythonpath:
        env['PYTHONPATH'] = pythonpath
        env['NUMBA_CACHE_DIR'] = os.path.join(pythonpath, '.numba_cache')
    proc = subprocess.run([sys.executable, '-c', CHILD, str(samples)], env=env, cwd='/',
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f'measuring {pythonpath or "this tree"} failed:\n{proc.stderr}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='bench_revisions', description=__doc__.split('\n')[1])
    parser.add_argument('rev', help='the git revision to compare with (e.g. 323f872)')
    parser.add_argument('--samples', type=int, default=1_000_000)
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='bench_rev_') as tmp:
        tree = os.path.join(tmp, 'rev')
        subprocess.run(['git', '-C', REPO, 'worktree', 'add', '--detach', tree, args.rev],
                       check=True, capture_output=True)
        try:
            print(f'compiling {args.rev} in {tree} (first use), then {args.repeat} rounds',
                  flush=True)
            measure(tree, 1000)
            rows = {args.rev: [], 'this tree': []}
            for _ in range(args.repeat):
                rows[args.rev].append(measure(tree, args.samples))
                rows['this tree'].append(measure(None, args.samples))
        finally:
            subprocess.run(['git', '-C', REPO, 'worktree', 'remove', '--force', tree],
                           check=False, capture_output=True)
    print(f"\n{'':<12}{'simulate() steps/s':>22}{'Simulator.step µs':>20}"
          f"{'ensemble steps/s':>20}   (median of {args.repeat}, best in brackets)")
    for name, runs in rows.items():
        steps = [r['steps_per_s'] for r in runs]
        stream = [r['stream_us'] for r in runs]
        ens = [r['ensemble_steps_per_s'] for r in runs]
        print(f'{name:<12}{statistics.median(steps):>14,.0f} ({max(steps):,.0f})'
              f'{statistics.median(stream):>12.2f} ({min(stream):.2f})'
              f'{statistics.median(ens) / 1e6:>12.1f} M ({max(ens) / 1e6:.1f} M)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
