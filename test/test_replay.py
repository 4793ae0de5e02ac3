"""`gyro-platform replay`: accepts rosbags-written bags, params files, clear errors."""
from gyro_platform import simulate
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag_replay import replay
from gyro_platform.cli import main
from gyro_platform.node_parameters import core_params, load_params_file, node_values
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from test_bag_compat import write_rosbags_bag

N = 400           # samples at 100 Hz


@pytest.fixture(scope='module')
def foreign_bag(tmp_path_factory):
    return write_rosbags_bag(tmp_path_factory.mktemp('replay') / 'foreign', n=N)


def test_cli_replay_of_a_rosbags_bag(foreign_bag, tmp_path, capsys):
    params = tmp_path / 'p.yaml'
    params.write_text('gyro_platform_node:\n  ros__parameters:\n    system: schuler_pendulum\n'
                      '    initial_error: [1.0e-4, 0.0, 0.0]\n    frame_id: local_enu\n'
                      '    input_frame_id: enu\n')      # the bag's inputs say 'enu'
    out = tmp_path / 'out'
    assert main(['replay', str(foreign_bag), '--params', str(params), '-o', str(out)]) == 0
    assert f'{2 * N} input samples -> {N} platform states' in capsys.readouterr().out
    info = BagReader(out).info()
    assert {k: v.count for k, v in info.topics.items()} == {
        '/base/velocity': N, '/base/acceleration': N, '/platform/orientation': N,
        '/platform/error': N, '/platform/tilt': N, '/platform/imu': N, '/tf': N,
        '/platform/tilt_enu': N}
    # readable by rosbags from the bag's own schemas; log time = the sample's stamp
    with AnyReader([out], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        tilt = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()
                if c.topic == '/platform/tilt']
    assert len(tilt) == N
    for log_time, msg in tilt[:5]:
        assert log_time == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert msg.header.frame_id == 'platform_ideal'     # the tilt is on the ideal axes
    assert tilt[0][1].vector.x == pytest.approx(1.0e-4, rel=1e-9)   # the initial error


def test_replay_equals_batch_simulate(foreign_bag, tmp_path):
    """Paired velocity + acceleration: replay == simulate() on the same samples (same path)."""
    values = node_values({'initial_error': [2e-4, -1e-4, 0.0]})
    replay(foreign_bag, tmp_path / 'out', values, progress=False)
    msgs = list(BagReader(foreign_bag).messages())
    vel = [m for t, _, _, m in msgs if t == '/base/velocity']
    acc = [m for t, _, _, m in msgs if t == '/base/acceleration']
    t = np.array([(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) / 1e9 for m in vel])
    v = np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z] for m in vel])
    a = np.array([[m.accel.linear.x, m.accel.linear.y, m.accel.linear.z] for m in acc])

    ref = simulate(core_params(values), t, v, a)
    out = list(BagReader(tmp_path / 'out').messages(['/platform/error', '/platform/tilt']))
    err = np.array([[m.quaternion.w, m.quaternion.x, m.quaternion.y, m.quaternion.z]
                    for tp, _, _, m in out if tp == '/platform/error'])
    tilt = np.array([[m.vector.x, m.vector.y, m.vector.z] for tp, _, _, m in out
                     if tp == '/platform/tilt'])
    assert err.shape == (N, 4)
    np.testing.assert_allclose(err, ref.error, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tilt, ref.error_angles, rtol=0, atol=1e-12)


def test_remapped_topics_and_missing_topic(foreign_bag, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['replay', str(foreign_bag), '-o', str(tmp_path / 'o1'),
              '--velocity-topic', '/nope'])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and "no velocity topic '/nope'" in err
    assert not (tmp_path / 'o1').exists()
    # the acceleration topic given as velocity: wrong type, clear error
    with pytest.raises(SystemExit):
        main(['replay', str(foreign_bag), '-o', str(tmp_path / 'o2'),
              '--velocity-topic', '/base/acceleration'])
    assert 'must differ' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['replay', str(foreign_bag), '-o', str(tmp_path / 'o2'),
              '--velocity-topic', '/base/acceleration', '--acceleration-topic',
              '/base/velocity'])
    assert 'expected geometry_msgs/msg/TwistStamped' in capsys.readouterr().err
    # an acceleration topic named that the bag does not hold: an error naming those it does
    with pytest.raises(SystemExit) as exit_info:
        main(['replay', str(foreign_bag), '-o', str(tmp_path / 'o3'), '-q',
              '--acceleration-topic', '/none'])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.endswith(
        "no acceleration topic '/none' (topics: /base/acceleration, /base/velocity); use "
        '--acceleration-topic\n')
    assert not (tmp_path / 'o3').exists()


def test_existing_output_and_truncated_input(foreign_bag, tmp_path, capsys):
    out = tmp_path / 'out'
    out.mkdir()
    with pytest.raises(SystemExit):
        main(['replay', str(foreign_bag), '-o', str(out), '-q'])
    assert 'already exists' in capsys.readouterr().err
    cut = tmp_path / 'cut.mcap'
    data = (foreign_bag / 'foreign.mcap').read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    with pytest.raises(SystemExit):
        main(['replay', str(cut), '-o', str(tmp_path / 'o4'), '-q'])
    err = capsys.readouterr().err
    assert 'truncated' in err and err.count('\n') == 1
    assert not (tmp_path / 'o4').exists()


def test_params_files(tmp_path, capsys):
    wild = tmp_path / 'w.yaml'
    wild.write_text('/**:\n  ros__parameters:\n    max_step: 1\n    max_speed: 50.0\n'
                    '    typo_param: 3\n')
    values = load_params_file(wild)
    assert values['max_step'] == 1.0 and values['max_speed'] == 50.0
    assert values['system'] == 'schuler_pendulum'     # default
    assert 'typo_param' in capsys.readouterr().err
    bad = tmp_path / 'b.yaml'
    bad.write_text('gyro_platform_node:\n  ros__parameters:\n    max_step: -1.0\n')
    with pytest.raises(SystemExit) as exit_info:
        main(['replay', 'x', '--params', str(bad), '-o', str(tmp_path / 'o')])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "parameter 'max_step'" in err and err.count('\n') == 1
    from gyro_platform.core.parameters import ParameterError
    with pytest.raises(ParameterError, match='no ros__parameters'):
        (tmp_path / 'n.yaml').write_text('a: 1\n')
        load_params_file(tmp_path / 'n.yaml')


def test_repo_config_files_load():
    import glob
    import os
    files = glob.glob(os.path.join(os.path.dirname(__file__), '..', 'config', '*.yaml'))
    assert files
    for path in files:
        load_params_file(path)
