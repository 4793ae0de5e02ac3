"""
Node benchmark: gyro_platform_node against a bare rclpy relay, across processes, both executors.

Three processes on this machine, in a ROS domain of their own on loopback:

* the node: the installed console script ``gyro_platform_node`` (default parameters,
  wall time, no ``use_sim_time``), optionally with ``--events-executor``; or, side by side in
  the same run, the **relay** (this file run with ``--relay``): a minimal rclpy node with the
  same topics, types and QoS that takes the same 2 messages in and publishes 3 out per sample
  (the velocity's stamp, constant values), spun the same way: what any rclpy node of this
  traffic costs, without the gate and the simulator;
* a publisher (this file run with ``--publisher``): ``base/acceleration`` (AccelStamped) then
  ``base/velocity`` (TwistStamped) per sample, same stamp, a 25 m/s circle; absolute-deadline
  pacing with ``sleep`` (no busy wait, no drift);
* this process: a subscriber on ``platform/orientation`` (reliable, depth 1000; ``--all-topics``
  adds ``platform/error`` and ``platform/tilt``) and ``/diagnostics``.

Measured per case, over the publishing window only (start-up, discovery and the drain are
outside it):

* loss: every output is counted and named by its stamp.  The stamp is the wall time
  (``time.time_ns()``) taken just before the sample's first publish, truncated to the
  microsecond, with the sample's sequence number modulo 1000 in the sub-microsecond digits;
  with the pacing this recovers each output's sequence number exactly, so missing, duplicated
  and reordered samples are found, not just counted;
* latency = receive wall time (first thing in the callback) - stamp: the whole path from the
  first input publish through the node to our callback (two DDS hops, the gate, the
  simulator); the stamp is within 1 µs of the publish time;
* CPU of the node process (psutil user + system time / wall time, % of one core);
* the achieved input rate, and how long the node takes to exit after SIGINT (exit code too).

Nothing is asserted: this prints a table, and the node/relay ratios of CPU and latency per
executor and rate.  ``--soak 600`` runs 1 kHz for 10 minutes per executor (node only).
The receiver spins rclpy's EventsExecutor through ``gyro_platform.ros.process`` (a third of the
CPU of the default executor), to leave the cores to the node.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
from ros_procs import (bench_setup, node_command, NODE_EXE, Receiver, start_node,
                       START_TIMEOUT_S, stop_node, wait_until)

HERE = os.path.dirname(os.path.abspath(__file__))

DRAIN_TIMEOUT_S = 5.0           # after the last publish, for the last outputs to arrive
SPEED, RADIUS = 25.0, 800.0     # the circle the publisher drives, m/s and m


# ---------------------------------------------------------------------------- stamps
def make_stamp_ns(wall_ns: int, seq: int) -> int:
    """Wall time truncated to µs, with ``seq % 1000`` in the sub-microsecond nanoseconds."""
    return wall_ns - wall_ns % 1000 + seq % 1000


def sequence_numbers(stamps_ns: np.ndarray, t0_ns: int, rate_hz: float) -> np.ndarray:
    """
    Recover each stamp's sequence number.

    ``seq % 1000`` is in the stamp, and the pacing puts sample k at t0 + k / rate plus a
    lateness far below 500 periods.
    """
    residue = stamps_ns % 1000
    approx = (stamps_ns - t0_ns) * 1e-9 * rate_hz
    return (np.round((approx - residue) / 1000.0) * 1000 + residue).astype(np.int64)


# ---------------------------------------------------------------------------- publisher
def run_publisher(rate_hz: float, duration_s: float) -> int:
    """Wait for a line on stdin, publish, print a JSON summary (``--publisher`` mode)."""
    import rclpy
    from geometry_msgs.msg import AccelStamped, TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node('bench_base_motion')
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub_v = node.create_publisher(TwistStamped, 'base/velocity', qos)
    pub_a = node.create_publisher(AccelStamped, 'base/acceleration', qos)
    vel, acc = TwistStamped(), AccelStamped()
    vel.header.frame_id = acc.header.frame_id = 'enu'
    print('ready', flush=True)
    sys.stdin.readline()  # "go": the node has matched our writers (its diagnostics say so)
    omega = SPEED / RADIUS
    n = int(round(rate_hz * duration_s))
    period_ns = 1e9 / rate_hz
    late_ns = []
    start = time.monotonic_ns() + 10_000_000
    t0_ns = time.time_ns() + 10_000_000
    for k in range(n):
        deadline = start + round(k * period_ns)
        delay = deadline - time.monotonic_ns()
        if delay > 0:
            time.sleep(delay * 1e-9)
        late_ns.append(time.monotonic_ns() - deadline)
        psi = omega * k / rate_hz
        c, s = math.cos(psi), math.sin(psi)
        stamp_ns = make_stamp_ns(time.time_ns(), k)
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        acc.header.stamp.sec = vel.header.stamp.sec = sec
        acc.header.stamp.nanosec = vel.header.stamp.nanosec = nsec
        acc.accel.linear.x, acc.accel.linear.y = -SPEED * omega * s, SPEED * omega * c
        vel.twist.linear.x, vel.twist.linear.y = SPEED * c, SPEED * s
        pub_a.publish(acc)
        pub_v.publish(vel)
    end = time.monotonic_ns()
    pub_v.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
    late = np.array(late_ns) * 1e-6
    print(json.dumps({'sent': n, 't0_ns': t0_ns, 'wall_s': (end - start) * 1e-9,
                      'late_p99_ms': float(np.percentile(late, 99)),
                      'late_max_ms': float(late.max())}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# ---------------------------------------------------------------------------- relay
def run_relay(events_executor: bool) -> int:
    """Run the bare rclpy relay (``--relay`` mode): 2 messages in, 3 out per sample."""
    import rclpy
    from geometry_msgs.msg import (AccelStamped, QuaternionStamped, TwistStamped,
                                   Vector3Stamped)
    from rclpy.executors import ExternalShutdownException
    from gyro_platform.ros.node import input_qos, OUTPUT_QOS_PROFILE
    from gyro_platform.ros.process import spin

    rclpy.init()
    node = rclpy.create_node('bench_relay')
    pub_o = node.create_publisher(QuaternionStamped, 'platform/orientation', OUTPUT_QOS_PROFILE)
    pub_e = node.create_publisher(QuaternionStamped, 'platform/error', OUTPUT_QOS_PROFILE)
    pub_t = node.create_publisher(Vector3Stamped, 'platform/tilt', OUTPUT_QOS_PROFILE)

    def on_velocity(msg: TwistStamped) -> None:
        for pub, cls in ((pub_o, QuaternionStamped), (pub_e, QuaternionStamped),
                         (pub_t, Vector3Stamped)):
            out = cls()
            out.header = msg.header
            pub.publish(out)

    qos = input_qos(1000)
    sub_v = node.create_subscription(TwistStamped, 'base/velocity', on_velocity, qos)
    sub_a = node.create_subscription(AccelStamped, 'base/acceleration', lambda _: None, qos)
    said = []

    def report_matched() -> None:   # the bench waits for this line, as for the diagnostics
        if not said and sub_v.get_publisher_count() and sub_a.get_publisher_count():
            said.append(True)
            print('matched', flush=True)
    node.create_timer(0.1, report_matched)
    try:
        spin(node, events_executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# ---------------------------------------------------------------------------- one case
def run_case(receiver: Receiver, env: dict, rate_hz: float, duration_s: float,
             executor: str, log_dir: str, target: str = 'node') -> dict:
    """Start the node (or the relay) and the publisher, measure one window, stop both."""
    import psutil
    events = executor == 'events'
    if target == 'relay':
        args = [sys.executable, os.path.abspath(__file__), '--relay'] + \
            (['--events-executor'] if events else [])
    else:
        args = node_command(events)
    node = start_node(args, env, os.path.join(log_dir, f'{target}_{executor}_{rate_hz:g}.log'),
                      pipe_stdout=target == 'relay')
    publisher = subprocess.Popen(
        [sys.executable, os.path.abspath(__file__), '--publisher', str(rate_hz),
         str(duration_s)], env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    result = {'target': target, 'executor': executor, 'rate_hz': rate_hz,
              'load1': os.getloadavg()[0]}
    try:
        assert publisher.stdout.readline().strip() == 'ready'
        receiver.diagnostics.clear()
        wait_until(lambda: receiver.sub.get_publisher_count() >= 1, START_TIMEOUT_S,
                   f'the {target} on platform/orientation', node)
        if target == 'relay':
            assert node.stdout.readline().strip() == 'matched'
        else:
            wait_until(receiver.node_sees_publishers, START_TIMEOUT_S,
                       'the node to match the publisher', node)
        receiver.reset()
        proc = psutil.Process(node.pid)
        cpu0, wall0 = proc.cpu_times(), time.monotonic()
        publisher.stdin.write('go\n')
        publisher.stdin.flush()
        summary = json.loads(publisher.stdout.readline())
        cpu1, wall1 = proc.cpu_times(), time.monotonic()
        sent = summary['sent']
        try:  # a lost sample never arrives: the drain timing out is the normal way then
            wait_until(lambda: len(receiver.recv_ns) >= sent, DRAIN_TIMEOUT_S, 'the drain')
        except RuntimeError:
            pass
    except RuntimeError as err:
        result['error'] = str(err)
        sent, summary = 0, None
    finally:
        if publisher.poll() is None:
            publisher.kill()
        publisher.wait(timeout=10)
        result['exit_code'], result['exit_s'] = stop_node(node)
    if summary is None:
        return result
    cpu = (cpu1.user + cpu1.system - cpu0.user - cpu0.system) / (wall1 - wall0) * 100.0
    recv = np.array(receiver.recv_ns, dtype=np.int64)
    stamps = np.array(receiver.stamp_ns, dtype=np.int64)
    seq = sequence_numbers(stamps, summary['t0_ns'], rate_hz)
    unique = np.unique(seq)
    latency_us = (recv - stamps) * 1e-3
    result.update(
        sent=sent, received=len(recv), lost=int(sent - np.isin(np.arange(sent), unique).sum()),
        duplicates=int(len(seq) - len(unique)), reordered=int(np.sum(np.diff(seq) < 0)),
        input_hz=sent / summary['wall_s'], cpu_pct=cpu,
        p50_us=float(np.percentile(latency_us, 50)) if len(recv) else math.nan,
        p99_us=float(np.percentile(latency_us, 99)) if len(recv) else math.nan,
        max_us=float(latency_us.max()) if len(recv) else math.nan,
        late_p99_ms=summary['late_p99_ms'], other_topics=dict(receiver.counts))
    return result


# ---------------------------------------------------------------------------- table
COLUMNS = (('target', '{}'), ('executor', '{}'), ('rate_hz', '{:g}'), ('input_hz', '{:.1f}'),
           ('sent', '{}'), ('received', '{}'), ('lost', '{}'), ('duplicates', '{}'),
           ('reordered', '{}'),
           ('p50_us', '{:.0f}'), ('p99_us', '{:.0f}'), ('max_us', '{:.0f}'),
           ('cpu_pct', '{:.1f}'), ('exit_code', '{}'), ('exit_s', '{:.2f}'),
           ('late_p99_ms', '{:.2f}'), ('load1', '{:.2f}'))


def print_table(rows: list[dict], all_topics: bool) -> None:
    header = [name for name, _ in COLUMNS] + (['error/tilt'] if all_topics else [])
    lines = []
    for row in rows:
        cells = [fmt.format(row[name]) if name in row else '-' for name, fmt in COLUMNS]
        if all_topics:
            counts = row.get('other_topics', {})
            cells.append(f"{counts.get('error', '-')}/{counts.get('tilt', '-')}")
        lines.append(cells)
    print('| ' + ' | '.join(header) + ' |')
    print('|' + '---|' * len(header))
    for cells in lines:
        print('| ' + ' | '.join(cells) + ' |')
    for row in rows:
        if 'error' in row:
            print(f"{row['target']} {row['executor']} @ {row['rate_hz']:g} Hz: {row['error']}")
    pairs = {}
    for row in rows:
        pairs.setdefault((row['executor'], row['rate_hz']), {})[row['target']] = row
    for (executor, rate), pair in pairs.items():
        node, relay = pair.get('node'), pair.get('relay')
        if node is None or relay is None or 'cpu_pct' not in node or 'cpu_pct' not in relay:
            continue
        print(f'{executor} @ {rate:g} Hz: node / relay CPU {node["cpu_pct"]:.1f} / '
              f'{relay["cpu_pct"]:.1f} % = {node["cpu_pct"] / relay["cpu_pct"]:.2f}x (target '
              f'<= 1.3x); median latency node - relay = '
              f'{node["p50_us"] - relay["p50_us"]:+.0f} µs (target <= +50 µs)')
    print('latency: first input publish -> our callback (2 DDS hops + node); cpu: node process, '
          '% of one core over the publishing window; exit: after SIGINT; late_p99_ms: how late '
          'the publisher woke for its deadlines (a contention gauge); load1: the 1-min load '
          f'average at the case start, on {os.cpu_count()} cores.', flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=15.0, help='s per case (15)')
    parser.add_argument('--rates', default='200,1000', help='Hz, comma-separated (200,1000)')
    parser.add_argument('--executors', default='default,events',
                        help='comma-separated: default, events (both)')
    parser.add_argument('--soak', type=float, default=0.0, metavar='S',
                        help='instead: 1 kHz for S seconds per executor (e.g. 600)')
    parser.add_argument('--all-topics', action='store_true',
                        help='also subscribe to and count platform/error and platform/tilt')
    parser.add_argument('--no-relay', action='store_true',
                        help='measure the node only (no relay beside it)')
    parser.add_argument('--publisher', nargs=2, type=float, metavar=('RATE', 'DURATION'),
                        help=argparse.SUPPRESS)
    parser.add_argument('--relay', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--events-executor', action='store_true', help=argparse.SUPPRESS)
    options = parser.parse_args(argv)
    if options.publisher:
        return run_publisher(*options.publisher)
    if options.relay:
        return run_relay(options.events_executor)
    if not os.path.exists(NODE_EXE):
        print(f'bench_node: {NODE_EXE} not found; run make venv first')
        return 1
    rates = [1000.0] if options.soak else [float(r) for r in options.rates.split(',')]
    duration = options.soak or options.duration
    executors = options.executors.split(',')
    domain, env, log_dir = bench_setup('bench_node')
    print(f'gyro_platform_node, {len(rates) * len(executors)} cases of {duration:g} s, '
          f'ROS_DOMAIN_ID {domain}, node logs in {log_dir}', flush=True)
    all_topics = options.all_topics or not (options.no_relay or options.soak)
    receiver = Receiver(domain, all_topics)
    targets = ['node'] if options.no_relay or options.soak else ['node', 'relay']
    rows = []
    try:
        for executor in executors:
            for rate in rates:
                for target in targets:
                    row = run_case(receiver, env, rate, duration, executor, log_dir, target)
                    rows.append(row)
                    print(f"  {target} {executor} @ {rate:g} Hz: lost {row.get('lost', '?')}, "
                          f"p50 {row.get('p50_us', math.nan):.0f} µs, "
                          f"p99 {row.get('p99_us', math.nan):.0f} µs, "
                          f"cpu {row.get('cpu_pct', math.nan):.1f} %", flush=True)
    finally:
        receiver.close()
    print_table(rows, all_topics)
    return 0


if __name__ == '__main__':
    sys.path.insert(0, HERE)
    sys.exit(main())
