"""
`replay` of bags as robots and damaged files give them (issues 16, 17).

A sim-time robot bag written with rosbags' ``Writer`` (odometry stamped on the simulation
clock, logged on the wall clock, the robot's own ``/tf``): one log time base in the output,
the robot's ``/tf`` kept apart from the platform's; topics named on the command line that
the bag lacks; the defaults the replay takes when data are missing, said and stored; Ctrl-C
at several points of a long replay, each leaving the ``.incomplete`` mark; damaged inputs
that give fewer states than velocity samples, saying how many and why.
"""
import os
import signal
import subprocess

from bag_fuzz import (_records_of, mcap_files, OP_CHUNK, parse_mcap, serialize,
                      undeclared_channel, write_ours, zero_range)
from conftest import VENV_BIN, wait_for
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.writer import DEFAULTS_KEY, INCOMPLETE_KEY
from gyro_platform.bag_replay import (INPUT_TF_TOPIC, LOG_OFFSET_KEY, LOSSES_KEY, replay,
                                      ReplayInterrupted)
from gyro_platform.cli import main
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

N = 500                               # odometry samples at 50 Hz
STEP = 20_000_000                     # ns
SIM0 = 12_000_000_000                 # the simulation clock starts near 0 (12 s)
WALL0 = 1_798_000_000_000_000_000     # logged in 2026 on the wall clock
LATENCY = 1_500_000                   # ns from stamp to log, constant here


def sim_time_bag(path):
    """Write an Odometry robot (sim time) with its /tf odom -> base_link, by rosbags."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    odom_t, tf_t = 'nav_msgs/msg/Odometry', 'tf2_msgs/msg/TFMessage'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        c_odom = writer.add_connection('/odom', odom_t, typestore=ts)
        c_tf = writer.add_connection('/tf', tf_t, typestore=ts)
        for i in range(N):
            ns = SIM0 + i * STEP
            stamp = T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)
            header = T['std_msgs/msg/Header'](stamp=stamp, frame_id='odom')
            vec = T['geometry_msgs/msg/Vector3']
            quat = T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
            pose = T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=0.02 * i, y=0.0, z=0.0),
                orientation=quat)
            linear = vec(x=1.0, y=0.1 * np.sin(0.01 * i), z=0.0)
            twist = T['geometry_msgs/msg/Twist'](linear=linear,
                                                 angular=vec(x=0.0, y=0.0, z=0.0))
            odom = T[odom_t](
                header=header, child_frame_id='base_link',
                pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose,
                                                               covariance=np.zeros(36)),
                twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=twist,
                                                                 covariance=np.zeros(36)))
            log = WALL0 + i * STEP + LATENCY
            writer.write(c_odom, log, ts.serialize_cdr(odom, odom_t))
            tf = T[tf_t](transforms=[T['geometry_msgs/msg/TransformStamped'](
                header=header, child_frame_id='base_link',
                transform=T['geometry_msgs/msg/Transform'](
                    translation=vec(x=0.02 * i, y=0.0, z=0.0), rotation=quat))])
            writer.write(c_tf, log, ts.serialize_cdr(tf, tf_t))
    return path


@pytest.fixture(scope='module')
def robot(tmp_path_factory):
    return sim_time_bag(tmp_path_factory.mktemp('robot') / 'sim')


def test_sim_time_bag_keeps_one_log_time_base_and_the_robots_tf_apart(robot, tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['replay', str(robot), '-o', str(out), '--velocity-topic', '/odom']) == 0
    said = capsys.readouterr().out
    offset = WALL0 + LATENCY - SIM0
    info_in, info = BagReader(robot).info(), BagReader(out).info()
    # the output spans what the input spans (was 56 years: ours at 1970, the robot's at 2026)
    assert (info.start_ns, info.end_ns) == (info_in.start_ns, info_in.end_ns)
    logs = {}
    platform = ['/platform/tilt', '/platform/orientation', '/platform/error', '/platform/imu']
    for topic, _, log, msg in BagReader(out).messages(platform + ['/odom']):
        logs.setdefault(topic, []).append((log, msg))
    odom_logs = [log for log, _ in logs['/odom']]
    for topic in platform:
        assert len(logs[topic]) == N
        for k, (log, msg) in enumerate(logs[topic]):
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            assert stamp == SIM0 + k * STEP              # headers keep the sample time
            assert log == stamp + offset == odom_logs[k]   # logged on the input's clock
    custom = BagReader(out).custom_data()
    assert int(custom[LOG_OFFSET_KEY]) == offset
    assert f"the input's log times are {offset / 1e9:.3f} s from its velocity stamps" in said
    # the robot's tree on /input/tf, byte for byte; /tf holds the platform's transforms only
    assert INPUT_TF_TOPIC == '/input/tf'
    robot_tf = [d for _, _, _, d in BagReader(robot).raw_messages(['/tf'])]
    assert [d for _, _, _, d in BagReader(out).raw_messages(['/input/tf'])] == robot_tf
    ts = get_typestore(Stores.ROS2_JAZZY)      # (tf2_msgs is not among rclpy's wheels)
    ours = [(log, ts.deserialize_cdr(d, 'tf2_msgs/msg/TFMessage'))
            for _, _, log, d in BagReader(out).raw_messages(['/tf'])]
    assert len(ours) == N
    for k, (log, msg) in enumerate(ours):
        assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == \
            [('enu', 'platform')] and log == odom_logs[k]
    assert info.topics['/input/tf'].type == 'tf2_msgs/msg/TFMessage'
    # the defaults taken for the missing data: said once each, and kept for report
    lines = [line[len('  default: '):] for line in said.splitlines()
             if line.startswith('  default: ')]
    assert lines[:3] == [
        'no fixes on /base/fix: the track starts at initial_latitude 0 deg (the default), '
        'initial_longitude 0 deg (the default)',
        'no acceleration on /base/acceleration: the simulator estimates it from the velocity '
        'samples',
        'odometry on /odom: its odom frame taken as ENU turned by odometry_heading 0 deg (the '
        'default)']
    assert custom[DEFAULTS_KEY].splitlines() == lines
    assert LOSSES_KEY not in custom
    # a bag of ours replayed again: its /tf is replaced, the robot's stays on /input/tf
    again = tmp_path / 'again'
    assert main(['replay', str(out), '-o', str(again), '--velocity-topic', '/odom', '-q']) == 0
    counts = {k: v.count for k, v in BagReader(again).info().topics.items()}
    assert (counts['/tf'], counts['/input/tf'], counts['/platform/tilt']) == (N, N, N)
    assert '/input/tf_1' not in counts


def test_defaults_name_the_parameters_given(robot, tmp_path):
    values = {'initial_latitude': 45.0, 'odometry_heading': 30.0}
    s = replay(robot, tmp_path / 'out', values, velocity_topic='/odom', progress=False)
    assert s.defaults[0] == ('no fixes on /base/fix: the track starts at initial_latitude 45 '
                             'deg (from the parameters), initial_longitude 0 deg (the default)')
    assert not any(line.startswith('odometry on') for line in s.defaults)


def test_a_topic_named_that_is_not_in_the_bag_is_an_error(robot, tmp_path, capsys):
    for option, what in (('--fix-topic', 'fix'), ('--acceleration-topic', 'acceleration')):
        with pytest.raises(SystemExit) as exit_info:
            main(['replay', str(robot), '-o', str(tmp_path / 'out'), '--velocity-topic',
                  '/odom', option, '/gps'])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert err == (f"gyro-platform: error: {robot}: no {what} topic '/gps' (topics: "
                       f'/odom, /tf); use {option}\n')
        assert not os.path.lexists(tmp_path / 'out')
        assert not os.path.lexists(f"{tmp_path / 'out'}.partial")


# ---------------------------------------------------------------- interrupted (issue 17)
def sigint_once_writing(argv, out):
    """Run gyro-platform ARGV; SIGINT it once ``<out>.partial`` exists; (status, stderr)."""
    proc = subprocess.Popen([os.path.join(VENV_BIN, 'gyro-platform'), *map(str, argv)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: os.path.lexists(f'{out}.partial') or proc.poll() is not None, 300,
                 'the partial output')
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err


@pytest.fixture(scope='module')
def long_bag(tmp_path_factory):
    return write_ours(str(tmp_path_factory.mktemp('long') / 'long'), seconds=60.0)


@pytest.mark.parametrize('point', ['first chunk', 'middle', 'last chunk'])
def test_sigint_at_any_point_leaves_the_incomplete_mark(long_bag, tmp_path, point):
    """SIGINT sent from the progress callback at a chunk of the replay: deterministic."""
    total = BagReader(long_bag).info().message_count
    sent = []

    def progress(done, of):
        assert of == total
        due = {'first chunk': True, 'middle': done >= total // 2,
               'last chunk': done == total}[point]
        if due and not sent:
            sent.append(done)
            os.kill(os.getpid(), signal.SIGINT)
    out = tmp_path / 'out'
    with pytest.raises(ReplayInterrupted) as stopped:
        replay(long_bag, out, {}, progress=progress)
    kept = f'{out}.incomplete'
    assert stopped.value.path == kept
    assert not os.path.lexists(out) and not os.path.lexists(f'{out}.partial')
    reader = BagReader(kept)               # a finished MCAP, marked
    assert reader.custom_data()[INCOMPLETE_KEY] == \
        f'interrupted after {sent[0]} of {total} input messages'
    assert reader.info().topics['/base/velocity'].count <= sent[0]
    assert DEFAULTS_KEY not in reader.custom_data() or 'incomplete' not in \
        reader.custom_data()[DEFAULTS_KEY]


def test_sigint_to_the_command_leaves_the_mark_or_a_complete_output(long_bag, tmp_path):
    """
    Signal the command once its output exists: exit 130 and the mark.

    Never an output that looks complete; should it have finished first, exit 0 and a
    complete one.
    """
    out = tmp_path / 'out'
    code, err = sigint_once_writing(['replay', long_bag, '-o', out, '-q'], out)
    if code == 0:
        assert INCOMPLETE_KEY not in BagReader(out).custom_data()
        return
    assert code == 130, err
    assert err.startswith('gyro-platform: interrupted after ') and err.endswith(
        f'the partial output is {out}.incomplete (marked incomplete)\n'), err
    assert not os.path.lexists(out) and not os.path.lexists(f'{out}.partial')
    assert INCOMPLETE_KEY in BagReader(f'{out}.incomplete').custom_data()


# ---------------------------------------------------------------- losses said (issue 17)
def _damaged(tmp_path, how):
    bag = write_ours(str(tmp_path / how), seconds=20.0)
    path = mcap_files(bag)[0]
    data = bytearray(open(path, 'rb').read())
    rng = np.random.default_rng(3)
    if how == 'zeroed_chunk':
        zero_range(data, rng, 'chunk_body')
    elif how == 'zeroed_data':
        chunks = _records_of(data, (OP_CHUNK,))
        start, (_, last, length) = chunks[0][1], chunks[-1]
        data[start:last + 9 + length] = bytes(last + 9 + length - start)
    else:
        model = parse_mcap(bytes(data))
        undeclared_channel(model, rng, 0.15)
        data = bytearray(serialize(model))
    with open(path, 'wb') as f:
        f.write(data)
    return bag


@pytest.mark.parametrize('how', ['zeroed_data', 'undeclared'])
def test_fewer_states_than_velocity_samples_say_how_many_and_why(tmp_path, capsys, how):
    bag = _damaged(tmp_path, how)
    declared = BagReader(bag).info().topics['/base/velocity'].count
    out = tmp_path / 'out'
    code = main(['replay', bag, '-o', str(out)])
    said = capsys.readouterr()
    assert code == 0, said.err
    states = BagReader(out).info().topics.get('/platform/tilt')
    states = states.count if states else 0
    lost = [line[len('  lost: '):] for line in said.out.splitlines()
            if line.startswith('  lost: ')]
    assert BagReader(out).custom_data()[LOSSES_KEY].splitlines() == lost
    if how == 'undeclared':       # the summary counts what is declared: 15 % are elsewhere
        assert states == declared == 1700
        assert lost == ['300 message(s) on channels the file never declares were not read: '
                        'velocity samples among them (their topic is unknown) gave no state']
        return
    assert (declared, states) == (2000, 0)
    assert lost == ['2000 of 2000 velocity samples gave no platform state: 2000 the summary '
                    'counts are not in the data section (damaged or zeroed records)']


@pytest.mark.parametrize('target', ['folder', 'file'])
def test_a_repaired_input_says_what_its_repair_lost(tmp_path, capsys, target):
    """A zeroed chunk: replay refuses, repair rebuilds, the replay says what is missing."""
    bag = _damaged(tmp_path, 'zeroed_chunk')
    out = tmp_path / 'out'
    with pytest.raises(SystemExit):
        main(['replay', bag, '-o', str(out)])
    assert 'try: gyro-platform bag repair' in capsys.readouterr().err
    # the folder, or the file the message names (then no metadata.yaml is rewritten)
    assert main(['bag', 'repair', bag if target == 'folder' else mcap_files(bag)[0]]) == 0
    capsys.readouterr()
    kept = BagReader(bag).info().topics['/base/velocity'].count
    assert main(['replay', bag, '-o', str(out)]) == 0
    said = capsys.readouterr().out
    states = BagReader(out).info().topics['/platform/tilt'].count
    assert states == kept < 2000
    line = (f'{2000 - kept} of 2000 velocity samples gave no platform state: {2000 - kept} '
            'were lost when bag repair rebuilt the input')
    assert f'  lost: {line}' in said.splitlines()
    assert BagReader(out).custom_data()[LOSSES_KEY] == line
