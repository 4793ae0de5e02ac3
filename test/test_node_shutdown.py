"""
SIGINT and SIGTERM end gyro_platform_node (both executors) and base_motion, with exit code 0.

Each process is started as a subprocess and first shown to be running: the node by two
/diagnostics messages (so its steady-clock timer fires, also under the EventsExecutor, which
in rclpy 7.1.6 starves its timers when spun with its own ``spin()``), base_motion by samples
on base/velocity.  Then one signal; the process must exit with 0 within EXIT_S.  EXIT_S is a
hang detector, not a speed claim (a clean exit takes well under a second here; the bench
reports the time).
"""
import signal

from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
import pytest

START_S = 120.0   # start-up (a cold numba cache compiles kernels) + discovery
EXIT_S = 5.0      # a hang, not slowness, fails this (rclpy's own executor shutdown waits 1 s)
SIGNALS = [pytest.param(signal.SIGINT, id='SIGINT'), pytest.param(signal.SIGTERM, id='SIGTERM')]


def assert_exits_cleanly(ros, proc, received, sig, what: str) -> None:
    """Wait for two messages in ``received`` from ``proc``, send ``sig``, expect exit code 0."""
    def running():
        if proc.popen.poll() is not None:
            raise AssertionError(f'{proc.name} exited early\n' + proc.logs())
        return len(received) >= 2
    wait_for(running, START_S, what)
    ros.destroy(received.subscription)
    proc.popen.send_signal(sig)
    assert proc.wait(timeout=EXIT_S) == 0, proc.logs()


@pytest.mark.parametrize('sig', SIGNALS)
@pytest.mark.parametrize('executor', ['default', 'events'])
def test_node_exits_cleanly_on_signal(launch, ros, executor, sig):
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    extra = ['--events-executor'] if executor == 'events' else []
    node = launch('gyro_platform_node', *extra, '--ros-args', '-p', 'diagnostics_period:=0.1')
    assert_exits_cleanly(ros, node, diagnostics, sig, 'two /diagnostics messages from the node')


@pytest.mark.parametrize('sig', SIGNALS)
def test_base_motion_exits_cleanly_on_signal(launch, ros, sig):
    velocity = ros.collect(TwistStamped, 'base/velocity')
    proc = launch('base_motion', '--ros-args', '-p', 'rate:=20.0', '-p', 'duration:=0.0')
    assert_exits_cleanly(ros, proc, velocity, sig, 'samples from base_motion')


@pytest.mark.parametrize('delay', [0.3, 0.6, 1.0, 2.0])
@pytest.mark.parametrize('name', ['gyro_platform_node', 'recorder'])
def test_ctrl_c_while_starting_is_one_line_not_a_traceback(launch, name, delay):
    """
    SIGINT at any moment of the start (imports, kernels, ROS): exit 0, no traceback.

    Whatever phase the signal meets (the delay only spreads them), the outcome is the same:
    while importing, one line ('interrupted while starting'); later, the normal end.
    """
    import time
    proc = launch(name, *(['-t', '/x'] if name == 'recorder' else []))
    time.sleep(delay)
    proc.popen.send_signal(signal.SIGINT)
    assert proc.wait(timeout=START_S) == 0, proc.logs()
    assert 'Traceback' not in proc.stderr(), proc.logs()
    assert 'Failed to publish log message' not in proc.stderr(), proc.logs()
