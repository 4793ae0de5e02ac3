"""
Shared fixtures for the cross-process ROS tests.

* ``ros_domain_id`` (module): a ROS_DOMAIN_ID of its own for each test module, from 100..199,
  claimed with an exclusive lock file (:func:`claim_domain`), so that test runs side by side on
  one machine (two ``make test``, a bench) never share a domain.  Discovery stays on loopback.
* ``ros`` (module): an in-process :class:`RosHarness` in that domain (its own rclpy Context,
  an executor spinning in a background thread) to publish inputs and collect outputs.
* ``launch`` (function): starts console scripts of this venv as subprocesses in that domain;
  every process still running at teardown gets SIGINT, then SIGKILL after 10 s.
* :func:`wait_for`: poll a condition until it holds or a timeout expires (no bare sleeps).

Environment rule of the PyPI ROS wheels: their bootstrap guard
``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` and ``LD_LIBRARY_PATH`` are kept or dropped together.
"""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

# A shell starts background jobs with SIGINT ignored and children inherit that; the tests stop
# their nodes with SIGINT (as a terminal or ros2 launch does), so the children must not.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

VENV_BIN = os.path.join(sys.prefix, 'bin')  # /work/main/.venv/bin when run by make test
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOMAIN_RANGE = (100, 200)
DOMAIN_LOCKS = os.path.join('/tmp', f'gyro_platform_domains_{os.getuid()}')
BOOTSTRAP_GUARD = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'


def wait_for(condition, timeout: float, what: str = 'condition', poll: float = 0.01):
    """Return ``condition()``'s first truthy value; AssertionError after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')
        time.sleep(poll)


def child_env(domain_id: int, **extra) -> dict:
    """Environment for a child ROS process in ``domain_id`` (loopback discovery only)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env['PYTHONUNBUFFERED'] = '1'
    env['PYTHONFAULTHANDLER'] = '1'     # a crash prints its Python stack into the logs
    if BOOTSTRAP_GUARD in env and not env.get('LD_LIBRARY_PATH'):
        del env[BOOTSTRAP_GUARD]  # let the bootstrapper compute LD_LIBRARY_PATH again
    env.update({k: str(v) for k, v in extra.items()})
    return env


def claim_domain(low: int = DOMAIN_RANGE[0], high: int = DOMAIN_RANGE[1]):
    """
    Return ``(domain_id, lock_file)``: a domain of [low, high) no other live process holds.

    The claim is an exclusive ``flock`` on ``DOMAIN_LOCKS/<id>.lock``, dropped by the kernel
    when the file is closed or its process dies, so a crashed run leaves nothing claimed.  The
    search starts at a pid-derived offset to spread concurrent runs.
    """
    os.makedirs(DOMAIN_LOCKS, exist_ok=True)
    span = high - low
    start = os.getpid() * 7
    for i in range(span):
        domain = low + (start + i) % span
        f = open(os.path.join(DOMAIN_LOCKS, f'{domain}.lock'), 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return domain, f
    raise RuntimeError(f'all ROS domains {low}..{high - 1} are claimed by other test runs')


@pytest.fixture(scope='module')
def ros_domain_id():
    domain, lock = claim_domain()
    yield domain
    lock.close()


class RosProcess:
    """A console script running as a child process; output goes to files."""

    def __init__(self, name: str, args, env: dict, log_dir):
        self.name = name
        self.out_path = os.path.join(str(log_dir), f'{name}.{id(self)}.out')
        self.err_path = os.path.join(str(log_dir), f'{name}.{id(self)}.err')
        self._out = open(self.out_path, 'w')
        self._err = open(self.err_path, 'w')
        exe = os.path.join(VENV_BIN, name)
        self.popen = subprocess.Popen([exe, *args], env=env, stdout=self._out, stderr=self._err,
                                      cwd=str(log_dir))

    @property
    def pid(self) -> int:
        return self.popen.pid

    def wait(self, timeout: float) -> int:
        """Exit code; AssertionError (with the logs) if still running after ``timeout`` s."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'{self.name} still running after {timeout:g} s\n'
                                 + self.logs()) from None

    def stop(self, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig`` and wait for the exit code (SIGKILL after ``timeout`` s)."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=5)
        return self.popen.returncode

    def stderr(self) -> str:
        self._err.flush()
        with open(self.err_path) as f:
            return f.read()

    def stdout(self) -> str:
        self._out.flush()
        with open(self.out_path) as f:
            return f.read()

    def logs(self) -> str:
        return f'--- {self.name} stdout\n{self.stdout()}--- {self.name} stderr\n{self.stderr()}'

    def close(self) -> None:
        self.stop()
        self._out.close()
        self._err.close()


@pytest.fixture
def launch(ros_domain_id, tmp_path):
    """Provide ``start(name, *args, **env) -> RosProcess``; cwd is the test's tmp_path."""
    started = []

    def start(name: str, *args, **env):
        proc = RosProcess(name, list(args), child_env(ros_domain_id, **env), tmp_path)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.close()


class Received(list):
    """Messages received on one subscription (``.subscription`` is the rclpy Subscription)."""

    subscription = None


class RosHarness:
    """The test's own rclpy node in a private Context, spun in a background thread."""

    def __init__(self, domain_id: int, name: str = 'test_harness'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException
        try:
            self.executor.spin()
        except (ExternalShutdownException, Exception):  # context shut down at teardown
            pass

    def publisher(self, msg_type, topic: str, qos=10):
        with self._lock:
            return self.node.create_publisher(msg_type, topic, qos)

    def collect(self, msg_type, topic: str, qos=None, raw: bool = False) -> 'Received':
        """
        Subscribe (reliable, depth 1000 by default); messages are appended to the result.

        ``raw``: collect the serialized bytes as they arrived instead of messages.
        """
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        received = Received()
        qos = qos or QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        with self._lock:
            received.subscription = self.node.create_subscription(
                msg_type, topic, received.append, qos, raw=raw)
        return received

    def destroy(self, entity) -> None:
        with self._lock:
            if hasattr(entity, 'get_subscription_count'):
                self.node.destroy_publisher(entity)
            else:
                self.node.destroy_subscription(entity)

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.context.try_shutdown()
        self._thread.join(timeout=5)


@pytest.fixture(scope='module')
def ros(ros_domain_id):
    harness = RosHarness(ros_domain_id)
    yield harness
    harness.close()


def node_matched(ros_harness, publishers=(), subscriptions=(), count: int = 1):
    """Tell whether every publisher has >= count subscribers and every subscription publishers."""
    return (all(p.get_subscription_count() >= count for p in publishers)
            and all(s.get_publisher_count() >= count for s in subscriptions))
