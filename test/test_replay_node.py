"""
The replay equals the live node, and both equal simulate().

The same bag's velocity samples published to ``gyro_platform_node`` give the same outputs as
``gyro-platform replay``: the same bytes, message by message; and the same numbers as
:func:`gyro_platform.simulate` on the same samples.  The platform has random instrument errors
(a white disturbance torque) beside a constant one: the same ``noise_seed`` and input give
the same output bit for bit everywhere.
"""

from conftest import node_matched, wait_for
from geometry_msgs.msg import QuaternionStamped, TwistStamped, Vector3Stamped
from gyro_platform import simulate
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.writer import BagWriter
from gyro_platform.bag_replay import replay
from gyro_platform.node_parameters import core_params, load_params_file
import numpy as np
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu

N = 300
PARAMS = """gyro_platform_node:
  ros__parameters:
    system: schuler_pendulum
    initial_latitude: 45.0
    initial_error: [2.0e-4, -1.0e-4, 5.0e-5]
    disturbance_torque: [1.0e-4, -2.0e-4, 0.0]
    torque_noise_density: 3.0e-2
    noise_seed: 7
    frame_id: enu
"""


def velocity_bag(path):
    """N TwistStamped samples at 100 Hz, epoch-sized stamps, a turning, accelerating base."""
    with BagWriter(path) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', qos_profile_sensor_data)
        for i in range(N):
            ns = 1_700_000_000_000_000_000 + i * 10_000_000
            t = i * 0.01
            m = TwistStamped()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            m.header.frame_id = 'enu'
            m.twist.linear.x = 20.0 * np.cos(0.3 * t) + 0.5 * t
            m.twist.linear.y = 20.0 * np.sin(0.3 * t)
            w.write('/base/velocity', m, ns)
    return path


def test_replay_equals_live_node(tmp_path, ros, launch):
    bag = velocity_bag(tmp_path / 'input')
    params = tmp_path / 'params.yaml'
    params.write_text(PARAMS)

    outputs = {name: ros.collect(cls, name, raw=True) for name, cls in (
        ('/platform/orientation', QuaternionStamped), ('/platform/error', QuaternionStamped),
        ('/platform/tilt', Vector3Stamped), ('/platform/imu', Imu))}
    pub = ros.publisher(TwistStamped, '/base/velocity', qos_profile_sensor_data)
    node = launch('gyro_platform_node', '--ros-args', '--params-file', str(params))
    wait_for(lambda: node_matched(ros, [pub], [o.subscription for o in outputs.values()]),
             30.0, 'the node to match our publisher and subscriptions')
    msgs = [m for _, _, _, m in BagReader(bag).messages(['/base/velocity'])]
    tilt = outputs['/platform/tilt']
    for i, msg in enumerate(msgs):
        # lock step: each sample's output comes back before the next is sent.  The input is
        # best effort (sensor QoS), so a sample lost on the way is sent again; the outputs are
        # reliable, so a sample that was processed is never sent twice.
        for _attempt in range(20):
            pub.publish(msg)
            try:
                wait_for(lambda: len(tilt) > i, 0.5, f'the output of sample {i}')
                break
            except AssertionError:
                continue
        assert len(tilt) == i + 1, f'sample {i} got no output\n' + node.logs()
    wait_for(lambda: all(len(o) >= N for o in outputs.values()), 30.0,
             f'{N} outputs on each topic from the node\n' + node.logs())
    node.stop()

    out = tmp_path / 'replayed'
    summary = replay(bag, out, load_params_file(params), progress=False)
    assert summary.states == N
    replayed = {}
    for topic, _, log_time, data in BagReader(out).raw_messages(list(outputs)):
        replayed.setdefault(topic, []).append(data)
    for topic, live in outputs.items():
        assert len(live) == len(replayed[topic]) == N, topic
        assert list(live) == replayed[topic], f'{topic}: live and replay bytes differ'
    tilt = [deserialize_message(d, Vector3Stamped) for d in replayed['/platform/tilt']]
    for (_, _, log_time, _), msg in zip(BagReader(out).raw_messages(['/platform/tilt']), tilt):
        assert log_time == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    # and it is not trivially zero: the platform did move
    assert max(abs(m.vector.x) + abs(m.vector.y) for m in tilt) > 1e-5
    # simulate() on the same samples: the same bits (t = stamps from the first, as the gate)
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs])
    vel = np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z] for m in msgs])
    result = simulate(core_params(load_params_file(params)), (stamps - stamps[0]) / 1e9, vel)
    got = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in tilt])
    assert np.array_equal(got, result.error_angles)
    noiseless = simulate({**core_params(load_params_file(params)), 'torque_noise_density': 0.0},
                         (stamps - stamps[0]) / 1e9, vel)
    assert not np.allclose(got, noiseless.error_angles, rtol=0, atol=1e-9)   # the noise acts
