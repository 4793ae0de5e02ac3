"""
Bursts, floods and memory of gyro_platform_node, with either executor.

Processes on this machine, in a ROS domain of their own on loopback (``ros_procs``):

* the node: the installed console script ``gyro_platform_node`` with ``-p input_depth:=D
  -p diagnostics_period:=0.2``, optionally ``--events-executor``;
* a publisher (this file run with ``--publisher``): ``base/velocity`` only (the node then
  estimates the acceleration), its CDR bytes built beforehand and published back to back, as
  fast as one process can; stamps 1 ms apart (sample k at STAMP0 + k ms), a 25 m/s circle;
* this process: ``/diagnostics`` and a reliable ``platform/orientation`` reader (depth 1000)
  whose stamps name each output's sample, and whose message_lost event counts the samples the
  middleware lost on the way.

Three parts, one node start per case, one case at a time (2 cores):

1. **bursts**: N samples back to back into a node of input depth D.  Once ``received`` stops
   moving, one closing sample (the estimator counts the lost tail of a burst when a later
   sample comes).  Printed: received / N, the burst rate, and whether accepted +
   missing_estimated = the samples sent (the estimator's accuracy); then the smallest depth
   measured that held each burst, per executor.  Twice: with Fast DDS as it comes (stock), and
   with ``bench/fastdds_bursts.xml`` in the node and the publisher (profile: readers may hold
   more than 5000 samples, a larger shared-memory segment and port queue);
2. **floods**: the publisher publishes for S s without a pause; input taken / sent, and the
   outputs the node published (``published``) that our reliable reader did not get; the
   longest time without /diagnostics;
3. **memory**: the node's RSS (VmRSS): before, the peak during, and at the end of the pause
   after each of two floods in a row (flood, pause, flood, pause).  Bounded means the second
   flood does not raise the first one's high-water mark.

The flood cases ``out1000`` run the same node code with output writers of depth 1000 instead
of OUTPUT_QOS's 10 (the QoS patched in its process; ``--output-depth``): whether the writers'
depth is what the reader misses.  Nothing is asserted; figures are printed.
``--quick``: about 3 minutes instead of 7.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
from ros_procs import (bench_setup, node_command, NODE_EXE, Receiver, start_node,
                       START_TIMEOUT_S, stop_node, wait_until)

STAMP0_NS = 1_700_000_000 * 1_000_000_000   # stamp of sample 0
STEP_NS = 1_000_000                         # 1 ms between stamps
SPEED, RADIUS = 25.0, 800.0                 # the circle, m/s and m
DIAGNOSTICS_PERIOD_S = 0.2
SETTLE_TIMEOUT_S = 120.0    # for the node to work off a backlog after a burst or a flood
CLOSERS = 5                 # closing samples tried, one at a time, until one arrives
CHUNK = 5000                # messages built at once by the publisher
RSS_PERIOD_S = 0.2
TRACE_STEP_S = 2.5          # RSS printed every 2.5 s of each flood and its pause
PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'fastdds_bursts.xml')
# The node with its output writers' history depth patched (for --output-depth only).
PATCHED_NODE = ('import sys; import gyro_platform.ros.node as n; '
                'n.OUTPUT_QOS_PROFILE.depth = int(sys.argv.pop(1)); sys.exit(n.main())')


# ---------------------------------------------------------------------------- publisher
def velocity_messages(k0: int, n: int) -> list[bytes]:
    """CDR bytes of TwistStamped samples k0 .. k0 + n - 1 (frame 'enu', 1 ms apart)."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import serialize_message
    template = TwistStamped()
    template.header.frame_id = 'enu'
    base = np.frombuffer(serialize_message(template), dtype=np.uint8)
    k = np.arange(k0, k0 + n, dtype=np.int64)
    ns = STAMP0_NS + k * STEP_NS
    psi = SPEED / RADIUS * k * (STEP_NS * 1e-9)
    buf = np.tile(base, (n, 1))
    buf[:, 4:8] = (ns // 1_000_000_000).astype('<i4').view(np.uint8).reshape(n, 4)
    buf[:, 8:12] = (ns % 1_000_000_000).astype('<u4').view(np.uint8).reshape(n, 4)
    buf[:, 20:28] = (SPEED * np.cos(psi)).astype('<f8').view(np.uint8).reshape(n, 8)
    buf[:, 28:36] = (SPEED * np.sin(psi)).astype('<f8').view(np.uint8).reshape(n, 8)
    raw, size = buf.tobytes(), base.size
    return [raw[i * size:(i + 1) * size] for i in range(n)]


def run_publisher() -> int:
    """
    Publish on command from stdin (``--publisher`` mode); a JSON line answers each.

    ``burst N K0``: samples K0 .. K0+N-1 back to back; ``flood S K0``: from K0 for S seconds;
    ``one K``: one sample; ``quit``.
    """
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message

    rclpy.init()
    node = rclpy.create_node('bench_flood_publisher')
    pub = node.create_publisher(TwistStamped, 'base/velocity',
                                QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    check = deserialize_message(velocity_messages(7, 1)[0], TwistStamped)
    assert check.header.stamp.sec * 1_000_000_000 + check.header.stamp.nanosec == \
        STAMP0_NS + 7 * STEP_NS and abs(math.hypot(check.twist.linear.x,
                                                   check.twist.linear.y) - SPEED) < 1e-9
    print('ready', flush=True)
    for line in sys.stdin:
        words = line.split()
        if not words or words[0] == 'quit':
            break
        if words[0] == 'flood':
            duration, k = float(words[1]), int(words[2])
            start = time.monotonic()
            end = start + duration
            sent = 0
            while time.monotonic() < end:
                for data in velocity_messages(k + sent, CHUNK):
                    pub.publish(data)
                sent += CHUNK
        else:
            n, k = (int(words[1]), int(words[2])) if words[0] == 'burst' else (1, int(words[1]))
            messages = velocity_messages(k, n)
            start = time.monotonic()
            for data in messages:
                pub.publish(data)
            sent = n
        wall = time.monotonic() - start
        print(json.dumps({'sent': sent, 'wall_s': wall}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


class Publisher:
    """The publisher process; :meth:`command` sends one line and returns its JSON answer."""

    def __init__(self, env: dict):
        self.proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--publisher'],
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True)
        if self.proc.stdout.readline().strip() != 'ready':
            raise RuntimeError(f'publisher failed to start (exit {self.proc.poll()})')

    def command(self, line: str) -> dict:
        self.proc.stdin.write(line + '\n')
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        if not answer:
            raise RuntimeError(f'publisher exited ({self.proc.poll()}) on {line!r}')
        return json.loads(answer)

    def close(self) -> None:
        try:
            self.proc.stdin.write('quit\n')
            self.proc.stdin.close()
            self.proc.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait(timeout=5)


# ---------------------------------------------------------------------------- measuring
class RssSampler:
    """The node's VmRSS (MiB) every RSS_PERIOD_S s, in a thread: (monotonic time, MiB)."""

    def __init__(self, pid: int):
        self.path = f'/proc/{pid}/status'
        self.samples: list[tuple[float, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def read(self) -> float:
        try:
            with open(self.path) as f:
                for line in f:
                    if line.startswith('VmRSS:'):
                        return int(line.split()[1]) / 1024.0
        except OSError:
            pass
        return math.nan

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append((time.monotonic(), self.read()))
            self._stop.wait(RSS_PERIOD_S)

    def peak(self, t0: float, t1: float) -> float:
        values = [mib for t, mib in self.samples if t0 <= t <= t1]
        return max(values) if values else math.nan

    def trace(self, t0: float, t1: float, step_s: float) -> list[float]:
        """RSS at t0, t0 + step_s, ... up to t1 (the last sample before each)."""
        out, t = [], t0
        while t <= t1 + 1e-9:
            before = [mib for ts, mib in self.samples if ts <= t]
            out.append(before[-1] if before else math.nan)
            t += step_s
        return out

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def counters(receiver: Receiver) -> dict:
    """received, accepted, missing_estimated, published of the last /diagnostics, as ints."""
    values = receiver.values()
    return {key: int(values.get(key, 0) or 0)
            for key in ('received', 'accepted', 'missing_estimated', 'published')}


def settle(receiver: Receiver, timeout_s: float = SETTLE_TIMEOUT_S) -> tuple[dict, float]:
    """
    Wait until ``received`` stays put over three fresh /diagnostics.

    Returns the counters and the monotonic time when ``received`` last moved.
    """
    first = len(receiver.diagnostics)
    last = {'value': None, 'time': time.monotonic()}

    def quiet() -> bool:
        value = counters(receiver)['received']
        if value != last['value']:
            last.update(value=value, time=time.monotonic())
            return False
        return len(receiver.diagnostics) - first >= 3 and \
            time.monotonic() - last['time'] >= 2.5 * DIAGNOSTICS_PERIOD_S
    wait_until(quiet, timeout_s, 'the node to work off its input')
    return counters(receiver), last['time']


def close_stream(receiver: Receiver, publisher: Publisher, k: int, received: int) -> int:
    """Send closing samples k, k+1, ... one at a time until one arrives; return how many."""
    for attempt in range(CLOSERS):
        publisher.command(f'one {k + attempt}')
        try:
            wait_until(lambda: counters(receiver)['received'] > received,
                       5 * DIAGNOSTICS_PERIOD_S, 'a closing sample')
            return attempt + 1
        except RuntimeError:
            continue
    return CLOSERS


def diagnostics_gap(receiver: Receiver, wall0: float, wall1: float) -> float:
    """Return the longest time between the node's /diagnostics stamps in [wall0, wall1]."""
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in receiver.diagnostics]
    inside = [wall0] + [t for t in stamps if wall0 <= t <= wall1] + [wall1]
    return max(b - a for a, b in zip(inside, inside[1:]))


def outputs_in(receiver: Receiver, k0: int, k1: int) -> int:
    """Distinct outputs received for samples k0 <= k < k1."""
    stamps = np.array(receiver.stamp_ns, dtype=np.int64)
    k = (stamps - STAMP0_NS) // STEP_NS
    return int(np.unique(k[(k >= k0) & (k < k1)]).size)


class Case:
    """One node (real or patched) with its publisher, matched to our receiver."""

    def __init__(self, receiver: Receiver, env: dict, executor: str, depth: int, log_dir: str,
                 output_depth: int | None = None, profile: bool = False):
        params = {'input_depth': depth, 'diagnostics_period': DIAGNOSTICS_PERIOD_S}
        args = node_command(executor == 'events', params)
        name = f'{executor}_{depth}'
        if output_depth is not None:
            args = [sys.executable, '-c', PATCHED_NODE, str(output_depth)] + args[1:]
            name += f'_out{output_depth}'
        if profile:  # the node and the publisher; our receiver keeps the stock settings
            env = dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=PROFILE)
            name += '_profile'
        self.load1 = os.getloadavg()[0]
        receiver.diagnostics.clear()
        receiver.reset()
        self.receiver = receiver
        self.node = start_node(args, env, os.path.join(log_dir, f'flood_{name}.log'))
        self.publisher = None
        self.k = 0
        try:
            self.publisher = Publisher(env)
            wait_until(lambda: receiver.sub.get_publisher_count() >= 1, START_TIMEOUT_S,
                       'the node on platform/orientation', self.node)
            wait_until(lambda: receiver.node_sees_publishers(('velocity',)), START_TIMEOUT_S,
                       'the node to match the publisher', self.node)
            time.sleep(0.5)
            self.rss = RssSampler(self.node.pid)
        except BaseException:
            self.close()
            raise

    def burst(self, n: int) -> dict:
        """Publish n samples back to back; the closing sample; the counters' increases."""
        before, _ = settle(self.receiver)
        k0 = self.k
        summary = self.publisher.command(f'burst {n} {k0}')
        after, _ = settle(self.receiver)
        closers = close_stream(self.receiver, self.publisher, k0 + n, after['received'])
        self.k = k0 + n + closers
        time.sleep(2 * DIAGNOSTICS_PERIOD_S)
        end = counters(self.receiver)
        d = {key: end[key] - before[key] for key in end}
        published = d['published']
        return {'n': n, 'rate_hz': n / summary['wall_s'], 'received': d['received'] - 1,
                'accepted': d['accepted'], 'missing': d['missing_estimated'],
                'sent': n + closers, 'published': published,
                'outputs_missed': published - outputs_in(self.receiver, k0, self.k)}

    def flood(self, duration_s: float, pause_s: float) -> dict:
        """Publish for duration_s s, then pause; RSS before, peak, after the pause; losses."""
        before, _ = settle(self.receiver)
        rss_before = self.rss.read()
        k0 = self.k
        t0, wall0 = time.monotonic(), time.time()
        lost0 = self.receiver.lost
        summary = self.publisher.command(f'flood {duration_s:g} {k0}')
        t1 = time.monotonic()
        after, moved = settle(self.receiver)
        sent = summary['sent']
        closers = close_stream(self.receiver, self.publisher, k0 + sent, after['received'])
        self.k = k0 + sent + closers
        time.sleep(max(0.0, t1 + pause_s - time.monotonic()))
        t2 = time.monotonic()
        wall2 = time.time()
        end = counters(self.receiver)
        d = {key: end[key] - before[key] for key in end}
        return {'sent': sent, 'rate_hz': sent / summary['wall_s'],
                'received': d['received'] - 1, 'accepted': d['accepted'],
                'missing': d['missing_estimated'], 'published': d['published'],
                'outputs_missed': d['published'] - outputs_in(self.receiver, k0, self.k),
                'outputs_lost': self.receiver.lost - lost0, 'drain_s': max(0.0, moved - t1),
                'rss_before': rss_before,
                'rss_peak': self.rss.peak(t0, t2), 'rss_after': self.rss.read(),
                'closers': closers, 'rss_trace': self.rss.trace(t0, t2, TRACE_STEP_S),
                'diag_gap_s': diagnostics_gap(self.receiver, wall0, wall2)}

    def close(self) -> None:
        if getattr(self, 'rss', None) is not None:
            self.rss.stop()
        if self.publisher is not None:
            self.publisher.close()
        self.exit_code, self.exit_s = stop_node(self.node)


# ---------------------------------------------------------------------------- parts
def table(header: list[str], rows: list[list[str]]) -> None:
    """Print a markdown table."""
    print('| ' + ' | '.join(header) + ' |')
    print('|' + '---|' * len(header))
    for row in rows:
        print('| ' + ' | '.join(row) + ' |')


def run_bursts(receiver, env, cases, bursts, log_dir) -> list[dict]:
    """Part 1: every burst size into a fresh node per (Fast DDS settings, executor, depth)."""
    rows = []
    for profile, executor, depth in cases:
        settings = 'profile' if profile else 'stock'
        try:
            case = Case(receiver, env, executor, depth, log_dir, profile=profile)
        except RuntimeError as err:
            print(f'  burst {settings} {executor} depth {depth}: {err}', flush=True)
            continue
        try:
            for n in bursts:
                row = dict(case.burst(n), executor=executor, depth=depth, settings=settings,
                           load1=case.load1)
                rows.append(row)
                print(f"  burst {settings} {executor} depth {depth}: {row['received']} of {n} "
                      f"at {row['rate_hz']:.0f} Hz", flush=True)
        except RuntimeError as err:
            print(f'  burst {settings} {executor} depth {depth}: {err}', flush=True)
        finally:
            case.close()
    print('\nBursts: N velocity samples back to back from one process, stamps 1 ms apart, then '
          'one closing sample; Fast DDS stock, or with bench/fastdds_bursts.xml (profile) in '
          'the node and the publisher')
    table(['Fast DDS', 'executor', 'input_depth', 'N', 'burst Hz', 'received', 'received/N',
           'accepted + missing_estimated = sent', 'outputs missed', 'load1'],
          [[r['settings'], r['executor'], str(r['depth']), str(r['n']), f"{r['rate_hz']:.0f}",
            str(r['received']), f"{r['received'] / r['n']:.3f}",
            f"{r['accepted']} + {r['missing']} = {r['accepted'] + r['missing']} "
            f"{'==' if r['accepted'] + r['missing'] == r['sent'] else '!='} {r['sent']}",
            f"{r['outputs_missed']} of {r['published']}", f"{r['load1']:.1f}"] for r in rows])
    for settings in ('stock', 'profile'):
        measured = sorted({r['depth'] for r in rows if r['settings'] == settings})
        for executor in sorted({r['executor'] for r in rows if r['settings'] == settings}):
            for n in bursts:
                held = [r['depth'] for r in rows if (r['settings'], r['executor'], r['n'])
                        == (settings, executor, n) and r['received'] == n]
                print(f'{settings} {executor}: a burst of {n} held from input_depth '
                      f"{min(held) if held else 'none'} (of "
                      f"{', '.join(map(str, measured))})")
    return rows


def run_floods(receiver, env, cases, floods, duration_s, pause_s, log_dir) -> list[dict]:
    """Parts 2 and 3: per (executor, depth, output depth), floods in a row with pauses."""
    rows = []
    for executor, depth, output_depth in cases:
        label = executor + ('' if output_depth is None else f' out{output_depth}')
        try:
            case = Case(receiver, env, executor, depth, log_dir, output_depth)
        except RuntimeError as err:
            print(f'  flood {label} depth {depth}: {err}', flush=True)
            continue
        try:
            start = case.rss.read()
            for i in range(floods):
                row = dict(case.flood(duration_s, pause_s), executor=label, depth=depth,
                           flood=i + 1, rss_start=start, load1=case.load1)
                rows.append(row)
                print(f"  flood {i + 1} {label} depth {depth}: input {row['received']} of "
                      f"{row['sent']} at {row['rate_hz']:.0f} Hz, outputs missed "
                      f"{row['outputs_missed']} of {row['published']}, RSS "
                      f"{row['rss_before']:.0f} -> peak {row['rss_peak']:.0f} -> "
                      f"{row['rss_after']:.0f} MiB; RSS every {TRACE_STEP_S:g} s: "
                      + ' '.join(f'{x:.0f}' for x in row['rss_trace']), flush=True)
        except RuntimeError as err:
            print(f'  flood {label} depth {depth}: {err}', flush=True)
        finally:
            case.close()
    print(f'\nFloods: {duration_s:g} s back to back from one process, then {pause_s:g} s of '
          f'pause, {floods} in a row per node; outputs: a reliable reader of depth '
          f'{receiver.depth}; '
          '"out1000": the node with output writers of depth 1000 (patched); lost in DDS: what '
          "our reader's message_lost event counts (the rest were dropped from its own full "
          'history); RSS: VmRSS of '
          'the node, MiB; diag gap: the longest time without /diagnostics (period '
          f'{DIAGNOSTICS_PERIOD_S:g} s); drain: from the end of the flood to the last sample '
          'taken')
    table(['executor', 'input_depth', 'flood', 'input Hz', 'input taken', 'node Hz',
           'accepted + missing = sent', 'outputs missed, of them lost in DDS', 'diag gap s',
           'drain s',
           'RSS before', 'RSS peak', 'RSS after pause', 'load1'],
          [[r['executor'], str(r['depth']), str(r['flood']), f"{r['rate_hz']:.0f}",
            f"{r['received']} of {r['sent']} ({r['received'] / r['sent']:.1%})",
            f"{r['received'] / duration_s:.0f}",
            f"{r['accepted'] + r['missing']} "
            f"{'==' if r['accepted'] + r['missing'] == r['sent'] + r['closers'] else '!='} "
            f"{r['sent'] + r['closers']}",
            f"{r['outputs_missed']} of {r['published']} "
            f"({r['outputs_missed'] / max(r['published'], 1):.2%}), {r['outputs_lost']}",
            f"{r['diag_gap_s']:.1f}", f"{r['drain_s']:.1f}", f"{r['rss_before']:.0f}",
            f"{r['rss_peak']:.0f}", f"{r['rss_after']:.0f}", f"{r['load1']:.1f}"]
           for r in rows])
    by_case: dict = {}
    for r in rows:
        by_case.setdefault((r['executor'], r['depth']), []).append(r)
    for (executor, depth), runs in by_case.items():
        first = runs[0]
        rise = first['rss_peak'] - first['rss_start']
        untaken = first['sent'] - first['received']
        line = (f"{executor} depth {depth}: RSS {first['rss_start']:.0f} MiB at the start, "
                f'flood 1 raised it by {rise:+.0f} MiB ({rise / duration_s:.1f} MiB/s, '
                f'{rise * 2 ** 20 / max(untaken, 1):.0f} B per input sample not taken)')
        for r in runs[1:]:
            line += (f"; flood {r['flood']} raised the high-water mark by "
                     f"{r['rss_peak'] - max(x['rss_peak'] for x in runs[:r['flood'] - 1]):+.0f}"
                     ' MiB')
        print(line)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--quick', action='store_true',
                        help='a short version (about 3 minutes): fewer depths, 8 s floods at '
                        'input depth 1000 only')
    parser.add_argument('--executors', default='default,events',
                        help='comma-separated: default, events (both)')
    parser.add_argument('--depths', help='input depths of the bursts, stock Fast DDS '
                        '(100,1000,10000)')
    parser.add_argument('--profile-depths', help='input depths of the bursts with '
                        'bench/fastdds_bursts.xml (2000,20000; "" for none)')
    parser.add_argument('--bursts', default='2000,20000', help='burst sizes (2000,20000)')
    parser.add_argument('--flood', type=float, help='s per flood (15)')
    parser.add_argument('--pause', type=float, help='s of pause after each flood (8)')
    parser.add_argument('--floods', type=int, default=2, help='floods in a row per node (2)')
    parser.add_argument('--flood-depths', help='input depths of the floods (1000,10000)')
    parser.add_argument('--output-depth', type=int, metavar='D',
                        help='also flood EventsExecutor nodes whose output writers keep D '
                        'samples (the QoS patched in their process; 1000; 0 for none)')
    parser.add_argument('--parts', default='bursts,floods', help='bursts, floods (both)')
    parser.add_argument('--reader', choices=('raw', 'message'), default='raw',
                        help='our platform/orientation reader takes CDR bytes (raw) or '
                        'deserialises each message (message: a slower reader)')
    parser.add_argument('--reader-depth', type=int, default=1000,
                        help='history depth of our reliable platform/orientation reader (1000)')
    parser.add_argument('--publisher', action='store_true', help=argparse.SUPPRESS)
    options = parser.parse_args(argv)
    if options.publisher:
        return run_publisher()
    if not os.path.exists(NODE_EXE):
        print(f'bench_flood: {NODE_EXE} not found; run make venv first')
        return 1
    quick = options.quick

    def ints(text: str | None, default: str) -> list[int]:
        text = default if text is None else text
        return [int(x) for x in text.split(',') if x]
    executors = options.executors.split(',')
    depths = ints(options.depths, '1000,10000' if quick else '100,1000,10000')
    profile_depths = ints(options.profile_depths, '20000' if quick else '2000,20000')
    bursts = ints(options.bursts, '')
    duration = options.flood or (8.0 if quick else 15.0)
    pause = options.pause or (4.0 if quick else 8.0)
    flood_depths = ints(options.flood_depths, '1000' if quick else '1000,10000')
    output_depth = options.output_depth if options.output_depth is not None else \
        (0 if quick else 1000)
    burst_cases = [(False, e, d) for e in executors for d in depths] + \
        [(True, e, d) for e in executors for d in profile_depths]
    flood_cases = [(e, d, None) for e in executors for d in flood_depths]
    if output_depth and 'events' in executors:
        flood_cases += [('events', d, output_depth) for d in flood_depths]
    parts = options.parts.split(',')
    domain, env, log_dir = bench_setup('bench_flood')
    print(f'gyro_platform_node under bursts and floods, ROS_DOMAIN_ID {domain}, '
          f'load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, node logs in '
          f'{log_dir}', flush=True)
    receiver = Receiver(domain, raw=options.reader == 'raw', depth=options.reader_depth)
    try:
        if 'bursts' in parts:
            run_bursts(receiver, env, burst_cases, bursts, log_dir)
        if 'floods' in parts:
            run_floods(receiver, env, flood_cases, options.floods, duration, pause, log_dir)
    finally:
        receiver.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
