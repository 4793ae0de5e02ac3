"""
What the ROS benchmarks share: environment, domains, the node's process, a receiver.

Every ROS process of a bench runs on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in
a ``ROS_DOMAIN_ID`` of :data:`DOMAIN_RANGE` (the tests use 100..199).  The node is the
installed console script ``gyro_platform_node``, started by :func:`start_node` and stopped by
:func:`stop_node` (SIGINT, then SIGKILL after :data:`EXIT_TIMEOUT_S`).  :class:`Receiver` is
this process's own rclpy node: ``platform/orientation`` (reliable, depth 1000) and
``/diagnostics``.
"""
from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import threading
import time

VENV_BIN = os.path.join(sys.prefix, 'bin')
NODE_EXE = os.path.join(VENV_BIN, 'gyro_platform_node')
DOMAIN_RANGE = (200, 231)       # the benches' ROS_DOMAIN_IDs (tests use 100..199)
START_TIMEOUT_S = 60.0          # node start-up incl. a cold numba cache, plus discovery
EXIT_TIMEOUT_S = 10.0           # after SIGINT; then SIGKILL (and the table says so)
BOOTSTRAP_GUARD = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'
_STAMP = struct.Struct('<iI')   # header.stamp after the 4-byte CDR encapsulation


def bench_env(domain_id: int) -> dict:
    """Environment of every ROS process here: loopback discovery, our own domain."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    if BOOTSTRAP_GUARD in env and not env.get('LD_LIBRARY_PATH'):
        del env[BOOTSTRAP_GUARD]  # the wheels' rule: keep or drop both together
    return env


def pick_domain() -> int:
    """Return a ROS_DOMAIN_ID of DOMAIN_RANGE for this process."""
    low, high = DOMAIN_RANGE
    return low + os.getpid() % (high - low)


def bench_setup(name: str) -> tuple[int, dict, str]:
    """(domain, environment, log folder) of a bench run; this process stays on loopback too."""
    domain = pick_domain()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # our own receiver, too
    log_dir = os.path.join(os.environ.get('TMPDIR', '/tmp'), f'{name}_{os.getpid()}')
    os.makedirs(log_dir, exist_ok=True)
    return domain, bench_env(domain), log_dir


def wait_until(condition, timeout_s: float, what: str, proc=None) -> None:
    """Poll ``condition`` every 20 ms; RuntimeError on timeout or when ``proc`` exits."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f'{what}: process exited with {proc.returncode}')
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out after {timeout_s:g} s waiting for {what}')
        time.sleep(0.02)


def node_command(events_executor: bool, params: dict | None = None) -> list[str]:
    """Command line of the installed node, ``-p name:=value`` for each of ``params``."""
    args = [NODE_EXE] + (['--events-executor'] if events_executor else [])
    if params:
        args.append('--ros-args')
        for name, value in params.items():
            args += ['-p', f'{name}:={value}']
    return args


def start_node(args: list[str], env: dict, log_path: str, pipe_stdout: bool = False):
    """Start ``args`` (the node, or a stand-in); stderr (and stdout) go to ``log_path``."""
    log = open(log_path, 'w')
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE if pipe_stdout else log,
                            stderr=log, text=True)
    proc.bench_log = log
    return proc


def stop_node(proc) -> tuple:
    """SIGINT, wait, SIGKILL after EXIT_TIMEOUT_S: return (exit code or 'KILLED', seconds)."""
    start = time.monotonic()
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout=EXIT_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=5)
        code = 'KILLED'
    log = getattr(proc, 'bench_log', None)
    if log is not None:
        log.close()
    return code, time.monotonic() - start


class Receiver:
    """
    Our rclpy node in a private context, spun by an EventsExecutor in a thread.

    ``raw``: take ``platform/orientation`` as CDR bytes and read only the stamp (a fraction of
    the CPU per message: for floods).  ``lost``: the samples of ``platform/orientation`` that
    the middleware reports lost on the way (its message_lost event), as opposed to those
    dropped from our own full history.
    """

    def __init__(self, domain_id: int, all_topics: bool = False, raw: bool = False,
                 depth: int = 1000):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from gyro_platform.ros.process import make_executor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('bench_receiver', context=self.context)
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.recv_ns: list[int] = []
        self.stamp_ns: list[int] = []
        self.counts = {'error': 0, 'tilt': 0}
        self.diagnostics: list = []
        self.lost = 0
        self.lost_at: list[tuple[float, int]] = []   # (monotonic time, samples lost then)
        self.depth = depth
        callback = self._on_orientation_raw if raw else self._on_orientation
        self.sub = self.node.create_subscription(
            QuaternionStamped, 'platform/orientation', callback, qos, raw=raw,
            event_callbacks=SubscriptionEventCallbacks(message_lost=self._on_lost))
        self.subs = [self.sub, self.node.create_subscription(
            DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)]
        if all_topics:
            for name, kind in (('error', QuaternionStamped), ('tilt', Vector3Stamped)):
                self.subs.append(self.node.create_subscription(
                    kind, f'platform/{name}', self._counter(name), qos))
        self.executor = make_executor(True, self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_orientation(self, msg) -> None:
        now = time.time_ns()  # first: the latency ends here
        stamp = msg.header.stamp
        self.recv_ns.append(now)
        self.stamp_ns.append(stamp.sec * 1_000_000_000 + stamp.nanosec)

    def _on_orientation_raw(self, data: bytes) -> None:
        now = time.time_ns()
        sec, nanosec = _STAMP.unpack_from(data, 4)
        self.recv_ns.append(now)
        self.stamp_ns.append(sec * 1_000_000_000 + nanosec)

    def _on_lost(self, info) -> None:
        self.lost = info.total_count
        self.lost_at.append((time.monotonic(), info.total_count_change))

    def _counter(self, name):
        def count(_msg):
            self.counts[name] += 1
        return count

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException
        from gyro_platform.ros.process import spin_events_executor
        try:
            spin_events_executor(self.executor, self.context)
        except ExternalShutdownException:  # close() shuts the context down
            pass

    def values(self) -> dict[str, str]:
        """Return the values of the last /diagnostics received ({} before the first)."""
        from gyro_platform.ros.diagnostics import values_of
        return values_of(self.diagnostics[-1]) if self.diagnostics else {}

    def node_sees_publishers(self, kinds=('velocity', 'acceleration')) -> bool:
        """Tell whether the node's diagnostics report our writers of ``base/<kind>``."""
        from gyro_platform.ros.diagnostics import values_of
        for msg in reversed(self.diagnostics[-3:]):
            values = values_of(msg)
            if all(values.get(f'{kind}_publishers', '0') != '0' for kind in kinds):
                return True
        return False

    def reset(self) -> None:
        """Forget the outputs received so far."""
        self.recv_ns.clear()
        self.stamp_ns.clear()
        self.counts = {'error': 0, 'tilt': 0}

    def close(self) -> None:
        """Shut our context down and stop the spinning thread."""
        self.context.try_shutdown()
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
