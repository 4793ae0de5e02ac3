"""
Cross-reading of bags between ours and rosbags.

Our bags read by rosbags (Reader, AnyReader with an EMPTY typestore) and mcap-ros2-support; bags of
rosbags.rosbag2.Writer read by ours.
"""
from gyro_platform.bag.reader import BagReader
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from test_bag_writer import write_demo_bag


@pytest.fixture(scope='module')
def demo_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp('compat') / 'demo'
    write_demo_bag(bag, n=500)
    return bag


def test_rosbags_reader(demo_bag):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(demo_bag) as reader:
        assert reader.message_count == 600
        assert reader.duration == 499 * 10_000_000 + 1
        conns = {c.topic: c for c in reader.connections}
        assert conns['/base/velocity'].msgcount == 500
        assert conns['/base/velocity'].ext.offered_qos_profiles[0].depth == 5
        xs = [typestore.deserialize_cdr(raw, c.msgtype).twist.linear.x
              for c, _, raw in reader.messages(connections=[conns['/base/velocity']])]
    assert xs == [float(i) for i in range(500)]


def test_anyreader_with_empty_typestore_uses_bag_schemas(demo_bag):
    with AnyReader([demo_bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        msgs = [(c.topic, reader.deserialize(raw, c.msgtype))
                for c, _, raw in reader.messages()]
    assert len(msgs) == 600
    vel = [m for t, m in msgs if t == '/base/velocity']
    assert vel[7].twist.linear.y == -3.5 and vel[7].header.frame_id == 'enu'
    assert vel[7].header.stamp.nanosec == 70_000_000


def test_mcap_ros2_decoder(demo_bag):
    with open(demo_bag / 'demo_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        decoded = list(reader.iter_decoded_messages())
    assert len(decoded) == 600
    vel = [d.decoded_message for d in decoded if d.channel.topic == '/base/velocity']
    assert [m.twist.linear.x for m in vel] == [float(i) for i in range(500)]


def test_our_reader_yields_rclpy_messages(demo_bag):
    msgs = list(BagReader(demo_bag).messages(['/base/velocity']))
    assert len(msgs) == 500
    topic, msg_type, log_time, msg = msgs[3]
    assert (topic, msg_type) == ('/base/velocity', 'geometry_msgs/msg/TwistStamped')
    assert log_time == 1_700_000_000_000_000_000 + 30_000_000
    assert type(msg).__name__ == 'TwistStamped' and msg.twist.linear.x == 3.0
    single = list(BagReader(demo_bag / 'demo_0.mcap').raw_messages())
    assert len(single) == 600


def write_rosbags_bag(path, n=300, rate=100.0):
    """Write a bag with rosbags' own writer (MCAP storage, file <bag>.mcap, no type hash)."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    Twist = ts.types['geometry_msgs/msg/TwistStamped']
    Accel = ts.types['geometry_msgs/msg/AccelStamped']
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    Vector3 = ts.types['geometry_msgs/msg/Vector3']
    TwistMsg = ts.types['geometry_msgs/msg/Twist']
    AccelMsg = ts.types['geometry_msgs/msg/Accel']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        cv = writer.add_connection('/base/velocity', Twist.__msgtype__, typestore=ts)
        ca = writer.add_connection('/base/acceleration', Accel.__msgtype__, typestore=ts)
        for i in range(n):
            t_ns = 1_000_000_000 + int(round(i * 1e9 / rate))
            t = i / rate
            stamp = Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
            header = Header(stamp=stamp, frame_id='enu')
            v = Vector3(x=10.0 * np.sin(0.1 * t), y=10.0, z=0.0)
            a = Vector3(x=np.cos(0.1 * t), y=0.0, z=0.0)
            zero = Vector3(x=0.0, y=0.0, z=0.0)
            writer.write(cv, t_ns, ts.serialize_cdr(
                Twist(header=header, twist=TwistMsg(linear=v, angular=zero)), Twist.__msgtype__))
            writer.write(ca, t_ns, ts.serialize_cdr(
                Accel(header=header, accel=AccelMsg(linear=a, angular=zero)), Accel.__msgtype__))
    return path


def test_rosbags_writer_bag_is_readable(tmp_path):
    bag = write_rosbags_bag(tmp_path / 'foreign', n=50)
    reader = BagReader(bag)
    assert [f.rsplit('/', 1)[1] for f in reader.files] == ['foreign.mcap']
    info = reader.info()
    assert info.topics['/base/velocity'].count == 50
    msgs = list(reader.messages(['/base/velocity']))
    assert msgs[1][3].twist.linear.y == 10.0
