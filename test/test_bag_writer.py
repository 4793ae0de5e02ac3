"""BagWriter: rosbag2 layout, schemas, channel metadata, flushing, never overwriting."""
import os
import time

from geometry_msgs.msg import QuaternionStamped, TwistStamped
from gyro_platform.bag.schemas import full_definition, type_hash
from gyro_platform.bag.writer import BagExistsError, BagWriteError, BagWriter
from mcap.reader import make_reader
import pytest
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from rclpy.serialization import serialize_message
import yaml

# The exact key set of rosbag2's metadata.yaml version 9 (rosbag2 Jazzy).
METADATA_KEYS = ['version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
                 'topics_with_message_count', 'compression_format', 'compression_mode',
                 'relative_file_paths', 'files', 'custom_data', 'ros_distro']
TOPIC_KEYS = ['name', 'type', 'serialization_format', 'offered_qos_profiles',
              'type_description_hash']
QOS_KEYS = ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions']


def twist(i: int) -> TwistStamped:
    m = TwistStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(i * 10_000_000, 1_000_000_000)
    m.header.frame_id = 'enu'
    m.twist.linear.x, m.twist.linear.y = float(i), -0.5 * i
    return m


def write_demo_bag(bag_dir, n=500):
    """Write n TwistStamped on /base/velocity (sensor QoS) + n/5 QuaternionStamped (reliable)."""
    with BagWriter(bag_dir) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', qos_profile_sensor_data)
        w.add_topic('/platform/orientation', 'geometry_msgs/msg/QuaternionStamped',
                    QoSProfile(depth=10))
        for i in range(n):
            w.write('/base/velocity', twist(i), 1_700_000_000_000_000_000 + i * 10_000_000)
            if i % 5 == 0:
                q = QuaternionStamped()
                q.quaternion.w = 1.0
                w.write('/platform/orientation', serialize_message(q),
                        1_700_000_000_000_000_000 + i * 10_000_000)
    return w


def test_layout_and_metadata_yaml(tmp_path):
    bag = tmp_path / 'demo'
    w = write_demo_bag(bag)
    assert sorted(os.listdir(bag)) == ['demo_0.mcap', 'metadata.yaml']
    assert (w.written, w.dropped, w.failed, w.error) == (600, 0, False, None)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert list(info) == METADATA_KEYS
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 600
    assert info['starting_time'] == {'nanoseconds_since_epoch': 1_700_000_000_000_000_000}
    assert info['duration'] == {'nanoseconds': 499 * 10_000_000}
    assert info['relative_file_paths'] == ['demo_0.mcap']
    assert info['files'][0]['message_count'] == 600
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    vel = topics['/base/velocity']
    assert vel['message_count'] == 500
    assert list(vel['topic_metadata']) == TOPIC_KEYS
    assert vel['topic_metadata']['type_description_hash'] == \
        'RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64'
    (qos,) = vel['topic_metadata']['offered_qos_profiles']
    assert list(qos) == QOS_KEYS
    assert (qos['history'], qos['depth'], qos['reliability'], qos['durability']) == \
        ('keep_last', 5, 'best_effort', 'volatile')
    assert qos['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert topics['/platform/orientation']['message_count'] == 100


def test_mcap_records(tmp_path):
    bag = tmp_path / 'demo'
    write_demo_bag(bag)
    with open(bag / 'demo_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        schema = schemas['geometry_msgs/msg/TwistStamped']
        assert schema.encoding == 'ros2msg'
        text = schema.data.decode()
        assert text == full_definition('geometry_msgs/msg/TwistStamped')
        # root verbatim first, then each dependency once, sorted, depth-first
        root = open(os.path.join(os.environ.get('VIRTUAL_ENV', os.sys.prefix), 'share',
                                 'geometry_msgs', 'msg', 'TwistStamped.msg')).read()
        assert text.startswith(root + '\n' + '=' * 80 + '\nMSG: geometry_msgs/Twist\n')
        deps = [line[5:] for line in text.splitlines() if line.startswith('MSG: ')]
        assert deps == ['geometry_msgs/Twist', 'geometry_msgs/Vector3', 'std_msgs/Header',
                        'builtin_interfaces/Time']
        channels = {c.topic: c for c in summary.channels.values()}
        vel = channels['/base/velocity']
        assert vel.message_encoding == 'cdr'
        assert set(vel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        assert vel.metadata['topic_type_hash'] == type_hash('geometry_msgs/msg/TwistStamped')
        offered = yaml.safe_load(vel.metadata['offered_qos_profiles'])
        assert offered[0]['reliability'] == 'best_effort'
        meta = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert len(meta) == 1
        inner = yaml.safe_load(meta[0].metadata['serialized_metadata'])
        assert inner['message_count'] == 600
        stamps = [m.log_time for _, c, m in reader.iter_messages(topics=['/base/velocity'])]
        assert stamps == [1_700_000_000_000_000_000 + i * 10_000_000 for i in range(500)]


def test_existing_bag_is_never_overwritten(tmp_path):
    bag = tmp_path / 'demo'
    write_demo_bag(bag, n=10)
    before = (bag / 'demo_0.mcap').read_bytes()
    with pytest.raises(BagExistsError, match='already exists'):
        BagWriter(bag)
    assert (bag / 'demo_0.mcap').read_bytes() == before
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagExistsError):
        BagWriter(tmp_path / 'empty')


def test_unwritable_path_is_a_clear_error(tmp_path):
    (tmp_path / 'file').write_text('x')
    with pytest.raises(BagWriteError, match='cannot create bag'):
        BagWriter(tmp_path / 'file' / 'bag')


def test_flush_period_puts_data_on_disk_without_close(tmp_path):
    bag = tmp_path / 'live'
    w = BagWriter(bag, flush_period_s=0.05)
    w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', None)
    path = bag / 'live_0.mcap'
    w.write('/base/velocity', twist(0), 1)
    size0 = path.stat().st_size
    deadline = time.monotonic() + 5.0
    i = 1
    # a handful of 80-byte messages stays far below the 64 KiB chunk: only the timed flush
    # can move them to the file
    while path.stat().st_size == size0 and time.monotonic() < deadline:
        w.write('/base/velocity', twist(i), 1 + i)
        i += 1
        time.sleep(0.01)
    assert path.stat().st_size > size0, 'flush_period_s did not flush'
    assert i < 500
    w.close()
    w.close()  # idempotent
    assert w.written == i


def test_write_after_close_is_counted_as_dropped(tmp_path):
    w = write_demo_bag(tmp_path / 'demo', n=5)
    assert w.write('/base/velocity', twist(9), 99) is False
    assert w.dropped == 1 and w.written == 6


def test_unknown_type_is_a_clear_error(tmp_path):
    from gyro_platform.bag.schemas import SchemaError
    with BagWriter(tmp_path / 'b') as w:
        with pytest.raises(SchemaError, match='no .msg file'):
            w.add_topic('/x', 'nonexistent_msgs/msg/Foo', None)
