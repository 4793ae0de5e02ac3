"""
Recording: the ``recorder`` refuses what it cannot do, the node tells a recording it lost.

Bad parameters or topic names: one line on stderr, exit status 2, no bag created.  A topic
that never appeared (misspelt): named when the recorder closes, beside what it recorded.  A
node whose disk fills: ERROR that stays, exit status 1.
"""
import signal

from conftest import wait_for
from geometry_msgs.msg import TwistStamped
from gyro_platform.bag.reader import BagReader
import pytest
from rclpy.qos import qos_profile_sensor_data
from test_bag_diskfull import tiny_tmpfs as small_disk  # noqa: F401  (a fixture)

START_S = 60.0


@pytest.mark.parametrize('args, why', [
    (['-t', '/a', '--ros-args', '-p', 'flush_period:=-1.0'], "'flush_period': got -1.0"),
    (['-t', '/a', '--ros-args', '-p', 'flush_period:=1e300'], "'flush_period': got 1e+300"),
    (['-t', '/a', '--ros-args', '-p', 'flush_period:=0.0'], "'flush_period': got 0.0"),
    (['-t', ''], "invalid topic name '': empty"),
    (['-t', '/'], "invalid topic name '/': empty"),
    (['-t', '/a b'], "invalid topic name '/a b'"),
    (['-t', '/ok', '-t', '/1abc'], "invalid topic name '/1abc'"),
    (['--ros-args', '-p', "topics:=['/x', 'bad//name']"], "invalid topic name 'bad//name'"),
])
def test_bad_parameters_and_topic_names_exit_2_with_one_line(launch, tmp_path, args, why):
    rec = launch('recorder', '-o', str(tmp_path / 'bag'), *args)
    assert rec.wait(START_S) == 2, rec.logs()
    lines = [line for line in rec.stderr().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith('recorder: error: '), rec.logs()
    assert why in lines[0], lines[0]
    assert not (tmp_path / 'bag').exists()


def test_a_topic_that_never_appears_is_named_at_close(launch, ros, tmp_path):
    pub = ros.publisher(TwistStamped, '/base/velocity', qos_profile_sensor_data)
    bag = tmp_path / 'bag'
    rec = launch('recorder', '-t', '/base/velocity', '-t', '/base/velocty', '-o', str(bag))
    # the recorder's own word that it subscribed (a subscription count could be another's)
    wait_for(lambda: 'recording /base/velocity (' in rec.stderr(), START_S,
             'the recorder to subscribe')
    assert rec.stop(signal.SIGINT) == 0, rec.logs()
    logs = rec.stderr()
    named = [line for line in logs.splitlines() if 'never appeared' in line]
    assert len(named) == 1 and '/base/velocty' in named[0], logs
    assert '/base/velocity' not in named[0]
    assert 'Failed to publish log message' not in logs, logs
    assert '/base/velocity' in BagReader(bag).info().topics
    ros.destroy(pub)


def test_node_disk_full_is_an_error_that_stays_then_exit_1(launch, ros, small_disk):  # noqa: F811
    """
    A node's bag on a 256 KiB tmpfs fills: ERROR from then on, publishing on, exit status 1.

    Once the disk is full /diagnostics say so in every message, the node simulates and
    publishes on, and at the end it says the recording is incomplete and exits with 1.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import QuaternionStamped
    from test_node_frames import reliable_node, twist
    diagnostics = ros.collect(DiagnosticArray, '/diagnostics')
    orientation = ros.collect(QuaternionStamped, 'platform/orientation')
    node, pub = reliable_node(launch, ros, diagnostics, TwistStamped, '-p', 'record:=true',
                              '-p', f'bag_path:={small_disk / "bag"}')

    sent = [0]

    def full():     # the index of the first ERROR, + 1 (0: none yet; send more)
        for _ in range(200):
            pub.publish(twist(sent[0], 'enu'))
            sent[0] += 1
        return next((i + 1 for i, d in enumerate(diagnostics)
                     if d.status[0].level == DiagnosticStatus.ERROR), 0)
    first = wait_for(full, 120.0, 'the disk to fill', poll=0.05) - 1
    assert 'No space left on device' in diagnostics[first].status[0].message
    n = len(diagnostics)
    wait_for(lambda: len(diagnostics) >= n + 3, 30.0, 'more diagnostics')
    assert all(d.status[0].level == DiagnosticStatus.ERROR for d in diagnostics[first:])
    published = len(orientation)
    for k in range(10):
        pub.publish(twist(sent[0] + k, 'enu'))
    wait_for(lambda: len(orientation) >= published + 10, 30.0, 'the node to publish on')
    assert node.stop() == 1, node.logs()
    assert 'the recording is incomplete (exit status 1)' in node.stderr()
    ros.destroy(pub)
