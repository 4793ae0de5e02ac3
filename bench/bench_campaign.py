"""
Campaign benchmark: one campaign in one process, on 1 and on 2 local Dask workers.

Prints, from one run on this machine: platform-steps/s of the same campaign (the ship
scenario, 100 Hz, one RK4 step per sample, Monte Carlo of initial tilts, with the tilt
envelope) run as one ``simulate_ensemble`` call, by ``run_campaign`` in this process, and by
``run_campaign`` on a LocalCluster of 1 worker (numba on both cores) and of 2 workers (one
core each); the scheduler overhead per batch (wall time minus the batches' own compute time,
over the batches, on 1 worker) and the batch size at which it falls below 5 % of a batch's
work; and the start of a worker that runs one batch, cold (an empty ``NUMBA_CACHE_DIR``: it
compiles the ensemble kernels), again with that directory, and warm (the installed package's
cache), each a ``dask worker`` process as a cluster starts it.  Cluster start-up is not in the
steps/s figures.  Nothing here is a test.

``python bench/bench_campaign.py --scheduler tcp://HOST:8786`` runs the same campaign on a
running scheduler instead of the local clusters.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

from distributed import Client
from gyro_platform.campaign_runner import local_cluster, Members, run_campaign, scenario_motion
from gyro_platform.core.ensemble import simulate_ensemble
import numpy as np

DURATION, RATE = 600.0, 100.0   # s, Hz: 60 001 samples, one RK4 step each (max_step 0.01 s)
MEMBERS = 2048
BATCH = 256
OVERHEAD_BATCHES = 48   # tiny batches whose wall time is mostly overhead
TARGET = 0.05


def monte_carlo(count: int, seed: int = 0) -> Members:
    """Random initial tilts of 1 mrad per axis."""
    tilts = np.zeros((count, 3))
    tilts[:, :2] = np.random.default_rng(seed).normal(0.0, 1e-3, (count, 2))
    return Members(initial_error=tilts)


def steps(motion, members: int) -> int:
    """Platform-steps of a campaign: members x sample intervals (one RK4 step each)."""
    return members * (motion.t.shape[0] - 1)


def timed_campaign(motion, members, batch, **where):
    """Return the result and wall time (s) of a campaign into a fresh directory."""
    out = tempfile.mkdtemp(prefix='bench_campaign_')
    try:
        start = time.perf_counter()
        result = run_campaign({}, motion, members, os.path.join(out, 'c'), batch_size=batch,
                              **where)
        return result, time.perf_counter() - start
    finally:
        shutil.rmtree(out, ignore_errors=True)


def on_cluster(workers: int, threads: int, fn, scheduler: str | None = None):
    """Run fn(client) on a fresh local cluster (or the given scheduler), warmed by one batch."""
    if scheduler:
        with Client(scheduler) as client:
            return fn(client)
    with local_cluster(workers, threads) as cluster, Client(cluster) as client:
        warm = scenario_motion('ship', 1.0, RATE)
        timed_campaign(warm, monte_carlo(2 * workers), 1, client=client)  # load kernels
        return fn(client)


def worker_start(scheduler_address: str, cache_dir: str | None) -> float:
    """
    Return the seconds from launching ``dask worker`` to its first batch's result.

    The worker is its own process started the way a cluster starts one (the recipe in the
    README), with ``NUMBA_CACHE_DIR`` set, or not set (then numba uses the cache next to the
    installed package that ``make`` compiled).
    """
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', NUMBA_NUM_THREADS='2')
    env.pop('NUMBA_CACHE_DIR', None)
    if cache_dir:
        env['NUMBA_CACHE_DIR'] = cache_dir
    motion = scenario_motion('ship', 10.0, RATE)
    dask = os.path.join(os.path.dirname(sys.executable), 'dask')
    start = time.perf_counter()
    worker = subprocess.Popen([dask, 'worker', scheduler_address, '--nworkers', '1',
                               '--nthreads', '1', '--host', '127.0.0.1', '--no-dashboard',
                               '--no-nanny'], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        with Client(scheduler_address) as client:
            client.wait_for_workers(1, timeout=120)
            timed_campaign(motion, monte_carlo(64), 64, client=client)
            return time.perf_counter() - start
    finally:
        worker.terminate()
        worker.wait(timeout=30)


def worker_starts() -> tuple[float, float, float]:
    """Cold, second (same NUMBA_CACHE_DIR) and warm (installed cache) worker starts, s."""
    from distributed import LocalCluster
    with LocalCluster(n_workers=0, host='127.0.0.1', dashboard_address=None,
                      scheduler_kwargs={'dashboard_address': '127.0.0.1:0'}) as cluster:
        address = cluster.scheduler_address
        with tempfile.TemporaryDirectory(prefix='numba_cache_') as empty:
            cold = worker_start(address, empty)
            again = worker_start(address, empty)
        warm = worker_start(address, None)
    return cold, again, warm


def main(argv=None) -> None:
    """Run the campaign benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--members', type=int, default=MEMBERS)
    parser.add_argument('--scheduler', default=None, help='a running scheduler to use too')
    parser.add_argument('--no-cold', action='store_true', help='skip the cold worker start')
    args = parser.parse_args(argv)
    motion = scenario_motion('ship', DURATION, RATE)
    members = monte_carlo(args.members)
    work = steps(motion, args.members)
    print(f'campaign: {args.members} members x {motion.t.shape[0]:,} samples (ship, '
          f'{DURATION:g} s at {RATE:g} Hz) = {work:.3g} platform-steps, batches of {BATCH}, '
          f'tilt envelope on 200 points', flush=True)

    simulate_ensemble({}, motion.t[:3], motion.velocity[:3], motion.acceleration[:3],
                      initial_error=np.zeros((2, 3)))   # load the kernels
    start = time.perf_counter()
    simulate_ensemble({}, motion.t, motion.velocity, motion.acceleration,
                      **members.ensemble_arguments())
    one_call = time.perf_counter() - start
    print(f'  one simulate_ensemble call (summary only):  {work / one_call / 1e6:6.1f} M '
          f'platform-steps/s ({one_call:.2f} s)', flush=True)
    _, wall = timed_campaign(motion, members, BATCH, envelope_points=None)
    print(f'  run_campaign in this process, no envelope:  {work / wall / 1e6:6.1f} M '
          f'platform-steps/s ({wall:.2f} s)', flush=True)
    _, wall = timed_campaign(motion, members, BATCH)
    print(f'  run_campaign in this process:               {work / wall / 1e6:6.1f} M '
          f'platform-steps/s ({wall:.2f} s)', flush=True)
    rates = {}
    for workers, threads in ((1, 2), (2, 1)):
        def run(client):
            return timed_campaign(motion, members, BATCH, client=client)
        _, wall = on_cluster(workers, threads, run)
        rates[workers] = work / wall
        print(f'  run_campaign on {workers} local worker{"s" if workers > 1 else " "} '
              f'({threads} numba thread{"s" if threads > 1 else ""} each): '
              f'{work / wall / 1e6:6.1f} M platform-steps/s ({wall:.2f} s)', flush=True)
    if args.scheduler:
        _, wall = on_cluster(0, 0, lambda c: timed_campaign(motion, members, BATCH, client=c),
                             scheduler=args.scheduler)
        print(f'  run_campaign on {args.scheduler}: {work / wall / 1e6:6.1f} M '
              f'platform-steps/s ({wall:.2f} s)', flush=True)

    # overhead per batch: many small batches on 1 worker; wall minus their compute time
    short = scenario_motion('ship', 2.0, RATE)
    small = monte_carlo(OVERHEAD_BATCHES * 64)

    def overhead(client):
        result, wall = timed_campaign(short, small, 64, client=client)
        return (wall - sum(result.batch_compute_s)) / result.batches_run, result
    per_batch, _ = on_cluster(1, 2, overhead)
    # work of one batch that costs 20 x the overhead, at the 1-worker rate
    needed = per_batch / TARGET * rates[1]
    members_needed = int(np.ceil(needed / (motion.t.shape[0] - 1)))
    print(f'  scheduler overhead per batch (1 worker, {OVERHEAD_BATCHES} batches): '
          f'{per_batch * 1e3:.1f} ms', flush=True)
    print(f'  overhead < {TARGET:.0%} for a batch of at least {needed:.3g} platform-steps: '
          f'{members_needed} members over this motion ({motion.t.shape[0]:,} samples); '
          f'{int(np.ceil(needed / (86400 * RATE)))} over a day at 100 Hz', flush=True)
    for batch in (64, BATCH):
        def sized(client, batch=batch):
            return timed_campaign(motion, members, batch, client=client)
        result, wall = on_cluster(1, 2, sized)
        share = 1.0 - sum(result.batch_compute_s) / wall
        print(f'    batches of {batch:4d} members on 1 worker: overhead {share:6.1%} of the '
              f'wall time ({wall:.2f} s, {result.batches_run} batches)', flush=True)

    if not args.no_cold:
        cold, again, warm = worker_starts()
        print(f'  dask worker start to its first batch (64 members x 1001 samples): cold '
              f'(empty NUMBA_CACHE_DIR: compiles the ensemble kernels) {cold:.1f} s; again with '
              f'that NUMBA_CACHE_DIR {again:.1f} s; warm (no NUMBA_CACHE_DIR: the installed '
              f"package's cache) {warm:.1f} s", flush=True)


if __name__ == '__main__':
    main()
