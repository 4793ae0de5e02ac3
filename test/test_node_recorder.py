"""
The ``recorder`` refuses what it cannot do at start, and names what it never saw at close.

Bad parameters or topic names: one line on stderr, exit status 2, no bag created.  A topic
that never appeared (misspelt): named when the recorder closes, beside what it recorded.
"""
import signal

from conftest import wait_for
from geometry_msgs.msg import TwistStamped
from gyro_platform.bag.reader import BagReader
import pytest
from rclpy.qos import qos_profile_sensor_data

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
    wait_for(lambda: pub.get_subscription_count() >= 1, START_S, 'the recorder to subscribe')
    assert rec.stop(signal.SIGINT) == 0, rec.logs()
    logs = rec.stderr()
    named = [line for line in logs.splitlines() if 'never appeared' in line]
    assert len(named) == 1 and '/base/velocty' in named[0], logs
    assert '/base/velocity' not in named[0]
    assert 'Failed to publish log message' not in logs, logs
    assert '/base/velocity' in BagReader(bag).info().topics
    ros.destroy(pub)
