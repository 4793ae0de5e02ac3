"""
The replay (a chunk at a time) writes exactly what the node's path makes of the same messages.

An input bag with every anomaly (NaN, duplicates, steps back, a loop that restarts, gaps,
missing accelerations, fixes with and without a fix, a big-endian message the compiled
decoder hands to rclpy, a passthrough topic, an output topic in the input, frame_ids of many
lengths, epoch-sized stamps) is replayed, and fed one message at a time through what the
node does with a message (``Gate.push``, ``PlatformEncoder``): the same messages in the same
order, byte for byte; the same counters; the replay's output read by rosbags,
mcap-ros2-support and mcap; its metadata.yaml consistent; and its CDR equal to rclpy's.
"""
import struct

from geometry_msgs.msg import AccelStamped, QuaternionStamped, TwistStamped, Vector3Stamped
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.writer import BagWriter
from gyro_platform.bag_replay import OUTPUT_TOPICS, replay
from gyro_platform.core.gate import ACCELERATION, FIX, Gate, VELOCITY
from gyro_platform.node_parameters import core_params, gate_values, imu_covariances, node_values
from gyro_platform.wire.cdr import decode, DECODED, NAVSATFIX, PlatformEncoder, STAMPED_VECTOR
from gyro_platform.wire.outputs import PLATFORM_TYPES, TF_TYPE
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Imu, NavSatFix
from std_msgs.msg import String
import yaml

N = 1200                       # velocity samples at 100 Hz
T0 = 1_700_000_000_000_000_000
STEP = 10_000_000
FRAME = 'platform_local_enu'   # 18 chars: header padding of 5 bytes
PARAMS = {'initial_error': [1e-4, -2e-4, 5e-5], 'initial_latitude': 30.0, 'frame_id': FRAME,
          'max_speed': 80.0, 'max_gap': 0.05, 'reset_threshold': 0.5,
          'input_frame_id': '*'}     # the inputs' frames vary for the padding: take any


def big_endian_twist(ns, x, y, z):
    """Return a TwistStamped in big-endian CDR (encapsulation 00 00), frame 'be'."""
    sec, nsec = divmod(ns, 1_000_000_000)
    head = b'\x00\x00\x00\x00' + struct.pack('>iiI', sec, nsec, 3) + b'be\x00'
    head += b'\x00' * ((-(len(head) - 4)) % 8)
    return head + struct.pack('>6d', x, y, z, 0.0, 0.0, 0.0)


def anomaly_bag(path, rng):
    frames = ['', 'e', 'en', 'enu', 'enu_', 'local_en', 'a_long_frame_id_17']
    with BagWriter(path) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped')
        w.add_topic('/base/acceleration', 'geometry_msgs/msg/AccelStamped')
        w.add_topic('/base/fix', 'sensor_msgs/msg/NavSatFix')
        w.add_topic('/notes', 'std_msgs/msg/String')
        w.add_topic('/platform/tilt', 'geometry_msgs/msg/Vector3Stamped')   # never copied
        ns = T0
        for i in range(N):
            t = (ns - T0) / 1e9
            v = TwistStamped()
            v.header.stamp.sec, v.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            v.header.frame_id = frames[i % len(frames)]
            v.twist.linear.x = 15.0 * np.cos(0.1 * t) + 2.0
            v.twist.linear.y = 15.0 * np.sin(0.1 * t)
            a = AccelStamped()
            a.header = v.header
            a.accel.linear.x, a.accel.linear.y = -1.5 * np.sin(0.1 * t), 1.5 * np.cos(0.1 * t)
            r = rng.random()
            if r < 0.02:
                v.twist.linear.y = float('nan')
            elif r < 0.03:
                v.twist.linear.x = 100.0                       # above max_speed
            log = ns + 1000
            if i == 500:
                w.write('/base/velocity', big_endian_twist(ns, v.twist.linear.x,
                                                           v.twist.linear.y, 0.0), log)
            else:
                w.write('/base/velocity', v, log)
            if rng.random() < 0.03:
                w.write('/base/velocity', v, log)              # duplicate
            if i > 100 and rng.random() < 0.9:
                w.write('/base/acceleration', a, log)          # else: missing
            if rng.random() < 0.03:
                f = NavSatFix()
                f.header = v.header
                f.status.status = int(rng.choice([-1, 0, 2]))  # NO_FIX is ignored
                f.latitude, f.longitude = 30.0 + 1e-5 * i, 5.0
                w.write('/base/fix', f, log)
            if rng.random() < 0.01:
                w.write('/notes', String(data='x' * int(rng.integers(0, 30))), log)
            if i % 300 == 7:
                w.write('/platform/tilt', Vector3Stamped(), log)
            r = rng.random()
            if r < 0.02:
                back = TwistStamped()
                back.header.stamp.sec, back.header.stamp.nanosec = divmod(
                    ns - int(rng.integers(1, 30)) * STEP, 1_000_000_000)
                back.twist = v.twist
                w.write('/base/velocity', back, log)          # late, rejected
            if i == 800:
                ns -= 200 * STEP                               # the bag loops: reset
            elif r < 0.035:
                ns += int(rng.integers(6, 50)) * STEP          # gap
            ns += STEP
    return path


def one_message_at_a_time(bag, values):
    """Run the node's path over the messages: decode, ``Gate.push``, encode; the messages out."""
    gate = Gate(core_params(values), gate_values(values))
    encoder = PlatformEncoder(values['frame_id'], values['platform_frame_id'],
                              imu_covariances(values))
    kinds = {'/base/velocity': (VELOCITY, STAMPED_VECTOR),
             '/base/acceleration': (ACCELERATION, STAMPED_VECTOR), '/base/fix': (FIX, NAVSATFIX)}
    types = PLATFORM_TYPES + (TF_TYPE,)
    out = []

    def emit(released):
        for k in range(released.count):
            ns = int(released.ns[k])
            for which, topic in enumerate(OUTPUT_TOPICS):
                out.append((topic, types[which], ns, encoder.encode(which, ns, released.rows[k])))

    for topic, msg_type, log, data in BagReader(bag).raw_messages():
        if topic in OUTPUT_TOPICS:
            continue
        out.append((topic, msg_type, log, data))
        if topic not in kinds:
            continue
        kind, layout = kinds[topic]
        status, ns, x, y, z = decode(np.frombuffer(data, dtype=np.uint8), layout)
        if status != DECODED:   # the big-endian twist: rclpy reads it
            m = deserialize_message(data, TwistStamped)
            ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            x, y, z = m.twist.linear.x, m.twist.linear.y, m.twist.linear.z
        emit(gate.push(kind, ns, x, y, z))
    emit(gate.flush())
    return out, gate.counters


@pytest.fixture(scope='module')
def replays(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('replay')
    bag = anomaly_bag(tmp / 'input', np.random.default_rng(7))
    values = node_values(PARAMS)
    summary = replay(bag, tmp / 'output', values, progress=False)
    expected, counters = one_message_at_a_time(bag, values)
    return tmp, summary, expected, counters


def test_replay_equals_the_node_path(replays):
    tmp, summary, expected, counters = replays
    assert summary.counters == counters
    for key in ('rejected_nonfinite', 'rejected_speed', 'rejected_duplicate',
                'rejected_backwards', 'gaps', 'resets', 'unpaired', 'accepted', 'no_fix'):
        assert counters[key] > 0, key
    got = list(BagReader(tmp / 'output').raw_messages())
    assert len(got) == len(expected) > 4 * N
    assert got == expected            # topic, type, log time and CDR bytes, in order
    assert summary.states == counters['accepted'] == sum(
        1 for m in got if m[0] == '/platform/tilt')


def test_replay_metadata(replays):
    """metadata.yaml: the output's counts per topic, its name, the parameters it ran with."""
    tmp, summary, expected, _ = replays
    info = yaml.safe_load((tmp / 'output' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == ['output_0.mcap']
    assert info['message_count'] == len(expected)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts['/platform/orientation'] == summary.states
    assert counts['/notes'] == sum(1 for m in expected if m[0] == '/notes') > 0
    params = yaml.safe_load(info['custom_data']['gyro_platform.parameters'])
    assert params['initial_latitude'] == 30.0 and params['frame_id'] == FRAME
    assert not (tmp / 'output.partial').exists()


def test_replay_bag_is_read_by_rosbags_mcap_ros2_and_mcap(replays):
    tmp, bulk, _, _ = replays
    bag = tmp / 'output'
    with Reader(bag) as reader:
        # the input's 4 /platform/tilt are replaced; 6 outputs per state, /tf among them
        assert reader.message_count == bulk.messages - 4 + 6 * bulk.states
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        tilt = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                if c.topic == '/platform/tilt_enu']   # in frame_id
    assert len(tilt) == bulk.states and tilt[0].header.frame_id == FRAME
    with open(bag / 'output_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count == reader_count(bag)
        assert len(summary.chunk_indexes) == summary.statistics.chunk_count > 1
        orientation = [d.decoded_message for d in reader.iter_decoded_messages(
            topics=['/platform/orientation'])]
    assert len(orientation) == bulk.states
    q = orientation[-1].quaternion
    assert abs(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 - 1.0) < 1e-12


def reader_count(bag):
    return sum(t.count for t in BagReader(bag).info().topics.values())


def test_replay_output_cdr_is_rclpys(replays):
    """
    Check each output message: rclpy reads it, and serialize_message gives the same bytes.

    The bytes differ only in the header's alignment padding (uninitialised in rclpy, zero here).
    """
    tmp, _, _, _ = replays
    types = {'/platform/orientation': QuaternionStamped, '/platform/error': QuaternionStamped,
             '/platform/tilt': Vector3Stamped, '/platform/imu': Imu}
    seen = 0
    for topic, _, log_time, data in BagReader(tmp / 'output').raw_messages(list(types)):
        msg = deserialize_message(data, types[topic])
        frame = len(msg.header.frame_id)
        pad = slice(16 + frame + 1, 4 + ((16 + frame + 1 - 4 + 7) & ~7))
        again = bytearray(serialize_message(msg))
        again[pad] = bytes(pad.stop - pad.start)
        assert bytes(again) == data
        assert log_time == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        seen += 1
    assert seen > 4 * N // 2
