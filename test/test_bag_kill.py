"""
The `recorder` node under SIGTERM and SIGKILL.

SIGTERM finalizes the bag; after SIGKILL `bag repair` recovers all but the last flush period
(the recorder's ``flush_period``, 0.5 s; the README promises no more), plus a margin of 0.3 s
for the scheduling of a loaded 2-core machine.
"""
import os
import signal
import time

from conftest import wait_for
from geometry_msgs.msg import TwistStamped
from gyro_platform.bag.reader import BagReader, BagReadError
from gyro_platform.bag.repair import repair_bag
import pytest
from rclpy.qos import qos_profile_sensor_data
import yaml

RATE_HZ = 200.0
FLUSH_PERIOD_S = 0.5    # the recorder's default
MARGIN_S = 0.3


def publish_until(pub, condition, timeout):
    """Publish TwistStamped at RATE_HZ with stamp = wall time until condition() holds."""
    msg = TwistStamped()
    deadline = time.monotonic() + timeout
    next_t = time.monotonic()
    sent = 0
    while not condition():
        assert time.monotonic() < deadline, 'timed out while publishing'
        ns = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        msg.twist.linear.x = float(sent)
        pub.publish(msg)
        sent += 1
        next_t += 1.0 / RATE_HZ
        time.sleep(max(0.0, next_t - time.monotonic()))
    return sent


def start_recording(ros, launch, bag):
    pub = ros.publisher(TwistStamped, '/base/velocity', qos_profile_sensor_data)
    rec = launch('recorder', '-t', '/base/velocity', '-o', str(bag))
    # the recorder discovers the type from our publisher, then subscribes
    wait_for(lambda: pub.get_subscription_count() >= 1, 30.0, 'the recorder to subscribe\n'
             + rec.logs())
    return pub, rec


def test_sigterm_finalizes(tmp_path, ros, launch):
    bag = tmp_path / 'term'
    pub, rec = start_recording(ros, launch, bag)
    t_end = time.monotonic() + 1.0
    sent = publish_until(pub, lambda: time.monotonic() > t_end, 10.0)
    time.sleep(0.2)   # let the last messages arrive before the signal
    assert rec.stop(signal.SIGTERM) == 0, rec.logs()
    ros.destroy(pub)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    count = info['topics_with_message_count'][0]['message_count']
    # best effort over loopback at 200 Hz loses nothing in practice; allow 2 %
    assert 0.98 * sent <= count <= sent
    assert len(list(BagReader(bag).messages())) == count
    qos = info['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles'][0]
    assert qos['reliability'] == 'best_effort'   # the publisher's offer, truthfully


def test_sigkill_then_repair_loses_at_most_a_flush_period(tmp_path, ros, launch):
    bag = tmp_path / 'killed'
    pub, rec = start_recording(ros, launch, bag)
    t_end = time.monotonic() + 3.0
    publish_until(pub, lambda: time.monotonic() > t_end, 15.0)
    kill_ns = time.time_ns()
    os.kill(rec.pid, signal.SIGKILL)
    rec.wait(10.0)
    ros.destroy(pub)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagReadError, match='bag repair'):
        BagReader(bag)
    (result,) = repair_bag(bag)
    assert result.repaired and result.messages > 0
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
              for _, _, _, m in BagReader(bag).messages()]
    assert len(stamps) == result.messages
    lost_s = (kill_ns - stamps[-1]) / 1e9
    assert lost_s <= FLUSH_PERIOD_S + MARGIN_S, f'{lost_s:.2f} s of data lost after SIGKILL'
    # what is there is gapless: no chunk in the middle went missing
    gaps = [(b - a) / 1e9 for a, b in zip(stamps, stamps[1:])]
    assert max(gaps) < 0.5
