"""
Replay throughput and memory: a one-hour 100 Hz base-motion bag, end to end.

Prints, side by side:

* the time merely to decode the bag with mcap-ros2-support (per-message Python decoding);
* the replay (compiled decoding, gate, simulator and encoding, a chunk at a time) end to end
  on the 5-, 10- and 60-minute bags;
* peak RSS of each run (each in a fresh child process), to show memory is flat in the bag's
  length.

Input samples = velocity + acceleration messages; a 100 Hz tick is one of each, and the
output bag gets five messages per tick (the two inputs copied plus three outputs).
``BENCH_REPLAY_MINUTES`` (default 60) scales the long bag, for a quick look.
"""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time

RATE_HZ = 100.0


def make_bag(path: str, minutes: float) -> int:
    """Write a base-motion bag: velocity + acceleration at 100 Hz; returns samples per topic."""
    import math
    from geometry_msgs.msg import AccelStamped, TwistStamped
    from rclpy.qos import qos_profile_sensor_data
    from gyro_platform.bag.writer import BagWriter
    n = int(minutes * 60 * RATE_HZ)
    v, a = TwistStamped(), AccelStamped()
    v.header.frame_id = a.header.frame_id = 'enu'
    with BagWriter(path) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', qos_profile_sensor_data)
        w.add_topic('/base/acceleration', 'geometry_msgs/msg/AccelStamped',
                    qos_profile_sensor_data)
        for i in range(n):
            ns = 1_700_000_000_000_000_000 + i * 10_000_000
            t = i / RATE_HZ
            sec, nsec = divmod(ns, 1_000_000_000)
            v.header.stamp.sec = a.header.stamp.sec = sec
            v.header.stamp.nanosec = a.header.stamp.nanosec = nsec
            w_turn = 2 * math.pi / 600.0      # a 10-minute circle at 15 m/s
            v.twist.linear.x = 15.0 * math.cos(w_turn * t)
            v.twist.linear.y = 15.0 * math.sin(w_turn * t)
            a.accel.linear.x = -15.0 * w_turn * math.sin(w_turn * t)
            a.accel.linear.y = 15.0 * w_turn * math.cos(w_turn * t)
            w.write('/base/velocity', v, ns)
            w.write('/base/acceleration', a, ns)
    return n


def peak_rss_mib() -> float:
    """
    Return the peak resident set of this process in MiB: VmHWM, which exec resets.

    getrusage's ru_maxrss is not used: Linux carries it across fork + exec, so a child would
    report at least its parent's size.
    """
    with open('/proc/self/status', encoding='ascii') as status:
        for line in status:
            if line.startswith('VmHWM:'):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def child(kind: str, bag: str, out: str) -> None:
    """Run one measurement in this (fresh) process; print JSON with seconds and peak RSS."""
    # imports (rclpy, numpy, mcap) are not part of the measured time
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    import gyro_platform.bag_replay  # noqa: F401
    load = 0.0
    if kind == 'replay':   # numba loads its cached machine code on first call: a fixed cost
        from gyro_platform.warm import warm
        load = warm()
    t0 = time.perf_counter()
    if kind == 'decode':
        n = 0
        files = sorted(os.path.join(bag, f) for f in os.listdir(bag) if f.endswith('.mcap'))
        for file in files:
            with open(file, 'rb') as f:
                for _ in make_reader(f, decoder_factories=[DecoderFactory()]) \
                        .iter_decoded_messages():
                    n += 1
    else:
        from gyro_platform.bag_replay import replay
        summary = replay(bag, out, {}, progress=False)
        n = summary.input_samples
    wall = time.perf_counter() - t0
    rss = peak_rss_mib()
    print(json.dumps({'n': n, 'wall_s': wall, 'peak_rss_mib': rss, 'load_s': load}))


def _run_child(kind: str, bag: str, out: str) -> dict:
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), '--child', kind, bag,
                           out], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f'{kind} on {bag} failed:\n{proc.stderr}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    """Generate the bags, run every measurement, print a table."""
    minutes = float(os.environ.get('BENCH_REPLAY_MINUTES', '60'))
    with tempfile.TemporaryDirectory(prefix='bench_replay_') as tmp:
        bags = {}
        for m in sorted({min(5.0, minutes), min(10.0, minutes), minutes}):
            label = f'{m:g} min'
            path = os.path.join(tmp, f'base_{m:g}min')
            if True:
                t0 = time.perf_counter()
                n = make_bag(path, m)
                dt = time.perf_counter() - t0
                size = sum(os.path.getsize(os.path.join(path, f)) for f in os.listdir(path))
                print(f'bag {label}: {n} velocity + {n} acceleration samples written in '
                      f'{dt:.1f} s ({2 * n / dt:,.0f} msgs/s, BagWriter incl. rclpy '
                      f'serialization), {size / 2**20:.1f} MiB')
            bags[label] = path
        rows = []
        short, *_, long_ = bags  # noqa: F841  (short: the warm-up)
        plan = [(long_, 'decode', 'decode only (mcap-ros2-support)')]
        plan += [(label, 'replay', 'replay (compiled, per chunk)') for label in bags]
        _run_child('replay', bags[short], os.path.join(tmp, 'warm_up'))  # the kernel cache
        for label, kind, name in plan:
            path = bags[label]
            out = os.path.join(tmp, f'out_{kind}_{os.path.basename(path)}')
            r = _run_child(kind, path, out)
            rows.append((label, name, r))
        print()
        print(f"{'bag':<8} {'run':<48} {'input samples':>13} {'wall s':>8} "
              f"{'samples/s':>11} {'x real time':>11} {'µs/sample':>9} {'peak RSS MiB':>12}")
        for label, name, r in rows:
            rate = r['n'] / r['wall_s']
            realtime = (r['n'] / 2 / RATE_HZ) / r['wall_s']
            print(f"{label:<8} {name:<48} {r['n']:>13,} {r['wall_s']:>8.2f} {rate:>11,.0f} "
                  f"{realtime:>11,.0f} {1e6 / rate:>9.2f} {r['peak_rss_mib']:>12.1f}")
        print('input samples = velocity + acceleration messages (2 per 10 ms tick); '
              '"x real time" = bag duration / wall time; decode-only counts messages decoded.')
        loads = [r['load_s'] for _, _, r in rows if r['load_s']]
        print(f'replay: loading the cached numba kernels once per process took '
              f'{min(loads):.2f}-{max(loads):.2f} s (not in the wall times above).')
        print('ticks/s = samples/s / 2; the output bag gets 5 messages per tick.  Peak RSS of '
              'the replays: compare the 10- and 60-minute rows (flat = bounded by chunks).')


if __name__ == '__main__':
    if len(sys.argv) == 5 and sys.argv[1] == '--child':
        child(*sys.argv[2:])
    else:
        main()
