"""
The README and docs/ say what the code does: tables generated, examples that run as written.

* the parameter tables (core, node, base_motion, recorder) are the ones the specs generate;
* the walk-through's ``gyro-platform`` commands run in order, as written, on a small bag at
  ``bags/demo_latest`` (the demo itself runs in test_demo.py);
* the "Running it" commands name only parameters the executables have, with allowed values,
  the same latitude for the node and base_motion's fixes, and wait for the node;
* every Python block runs.
"""
import glob
import os
import re
import shlex
import sys

from gyro_platform.cli import main
from gyro_platform.node_parameters import load_params_file, NODE_BY_NAME
from gyro_platform.parameter_docs import markdown_table, readme_tables
from gyro_platform.ros.base_motion import BASE_MOTION_PARAMETERS
import numpy as np
import pytest
import yaml

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
README = os.path.join(REPO, 'README.md')
DOCS = [README] + sorted(glob.glob(os.path.join(REPO, 'docs', '*.md')))


def _text():
    """Return the README and every page of docs/, one after the other."""
    texts = []
    for path in DOCS:
        with open(path, encoding='utf-8') as f:
            texts.append(f.read())
    return '\n'.join(texts)


def _section(title):
    text = _text()
    start = text.index(title)
    end = re.compile(r'^#{2,3} ', re.M).search(text, start + len(title))
    return text[start:end.start() if end else len(text)]


def _blocks(text, language='bash'):
    return re.findall(rf'```{language}\n(.*?)```', text, re.S)


def _commands(block):
    """Return the block's commands: continuation lines joined, comments dropped."""
    lines = block.replace('\\\n', ' ').splitlines()
    return [shlex.split(line, comments=True) for line in lines if line.split('#')[0].strip()]


def test_readme_parameter_table_is_generated_from_the_specs():
    text = _text()
    block = re.search(r'<!-- PARAMETERS -->\n(.*?)\n<!-- /PARAMETERS -->', text, re.S)
    assert block, 'docs lost the PARAMETERS markers'
    assert block.group(1) == markdown_table(), \
        'docs/reference.md parameter table is stale: python -m gyro_platform.parameter_docs'
    for command in ('make demo', 'make test'):
        assert command in text


@pytest.mark.parametrize('name', sorted(readme_tables()))
def test_readme_executable_tables_are_generated_from_the_specs(name):
    block = re.search(rf'<!-- {name} -->\n(.*?)\n<!-- /{name} -->', _text(), re.S)
    assert block, f'docs lost the {name} markers'
    assert block.group(1) == readme_tables()[name], \
        'docs/node.md tables are stale: python -m gyro_platform.parameter_docs'


def test_quick_start_puts_the_commands_on_path():
    commands = _commands(_blocks(_section('## Quick start'))[0])
    assert commands[0] == ['make', 'demo']
    assert ['source', '.venv/bin/activate'] in commands
    assert ['export', 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST'] in commands
    for exe in ('gyro-platform', 'gyro_platform_node', 'base_motion', 'recorder', 'activate'):
        assert os.access(os.path.join(os.path.dirname(sys.executable), exe), os.R_OK), exe


def _ros_parameters(args):
    """``--params-file`` and ``-p name:=value`` of a command line, as (file, {name: value})."""
    params_file, values = None, {}
    for i, arg in enumerate(args):
        if arg == '--params-file':
            params_file = args[i + 1]
        elif arg == '-p':
            name, value = args[i + 1].split(':=', 1)
            values[name] = yaml.safe_load(value)
    return params_file, values


def test_running_it_commands_are_valid_and_consistent():
    commands = [c for block in _blocks(_section('### Running it')) for c in _commands(block)]
    by_exe = {c[0]: c for c in commands}
    assert set(by_exe) == {'gyro_platform_node', 'base_motion', 'gyro-platform'}
    params_file, node = _ros_parameters(by_exe['gyro_platform_node'])
    node_values = load_params_file(os.path.join(REPO, params_file))
    for name, value in node.items():
        node_values[name] = NODE_BY_NAME[name].check(value)      # a known name, allowed value
    _, motion = _ros_parameters(by_exe['base_motion'])
    specs = {spec.name: spec for spec in BASE_MOTION_PARAMETERS}
    for name, value in motion.items():
        specs[name].check(value)
    # base_motion's fixes set the node's position: the same latitude, and the first sample waits
    assert motion['initial_latitude'] == node_values['initial_latitude']
    assert motion['wait_for_subscribers'] >= 1
    samples = int(motion['duration'] * motion['rate']) + 1
    assert f'{samples:,}'.replace(',', ' ') in _section('### Running it')
    # the report reads the bag the node records
    assert node_values['record'] is True
    assert by_exe['gyro-platform'] == ['gyro-platform', 'report', node_values['bag_path']]


@pytest.fixture()
def clone(tmp_path, monkeypatch):
    """Return a working directory like a clone after ``make demo``: config/, bags/demo_latest."""
    from geometry_msgs.msg import AccelStamped, TwistStamped
    from gyro_platform.bag.writer import BagWriter
    from gyro_platform.bag_replay import replay
    from gyro_platform.core.scenarios import make_scenario, sample_scenario
    from sensor_msgs.msg import NavSatFix
    monkeypatch.chdir(tmp_path)
    os.symlink(os.path.join(REPO, 'config'), 'config')
    os.makedirs('bags')
    t = np.arange(0.0, 300.0, 0.1)
    s = sample_scenario(make_scenario('aircraft', initial_latitude=45.0), t)
    with BagWriter('motion') as w:
        for topic, kind in (('/base/velocity', 'geometry_msgs/msg/TwistStamped'),
                            ('/base/acceleration', 'geometry_msgs/msg/AccelStamped'),
                            ('/base/fix', 'sensor_msgs/msg/NavSatFix')):
            w.add_topic(topic, kind, None)
        for i, ti in enumerate(t):
            ns = int(round(ti * 1e9))
            vel, acc, fix = TwistStamped(), AccelStamped(), NavSatFix()
            for m in (vel, acc, fix):
                m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
            vel.twist.linear.x, vel.twist.linear.y = (float(v) for v in s['velocity'][i, :2])
            acc.accel.linear.x, acc.accel.linear.y = (float(a) for a in s['acceleration'][i, :2])
            fix.latitude, fix.longitude = float(s['latitude'][i]), float(s['longitude'][i])
            w.write('/base/fix', fix, ns)
            w.write('/base/acceleration', acc, ns)
            w.write('/base/velocity', vel, ns)
    replay('motion', 'bags/demo_small', load_params_file('config/schuler_pendulum.yaml'),
           progress=False)
    os.symlink('demo_small', 'bags/demo_latest')
    return tmp_path


def test_walk_through_runs_as_written(clone, capsys):
    text = _text()
    walk = text[text.index('**Replay and report, a walk-through**'):]
    commands = _commands(_blocks(walk)[0])
    assert commands[0] == ['make', 'demo']
    outputs = []
    for args in commands[1:]:
        assert args[0] == 'gyro-platform'
        assert main(args[1:]) == 0, args
        outputs.append(capsys.readouterr().out)
    info, _, report = outputs
    assert re.search(r'^/base/velocity +3000 +10\.000  stamps', info, re.M)
    assert 'max tilt' in report and 'deg' in report.split('max tilt')[1].splitlines()[0]
    assert os.path.isfile('bags/pendulum/metadata.yaml')
    assert sorted(os.listdir('bags/pendulum_report')) == ['error_angles.png', 'tilt.png',
                                                          'track.png']


def test_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)        # the campaign example writes bags/study1
    blocks = _blocks(_text(), 'python')
    assert len(blocks) >= 2
    for block in blocks:
        exec(compile(block, 'docs', 'exec'), {})
    assert os.path.isfile(os.path.join('bags', 'study1', 'summary.csv'))


def test_readme_names_the_inputs_and_counters():
    text = _text()
    for name in ('velocity_input', 'odometry_heading', 'rejected_orientation', 'rejected_stamp',
                 'missing_estimated', 'late_acceleration', 'platform_frame_id', 'record_tf',
                 'status_period', 'noise_seed'):
        assert f'`{name}`' in text, name
