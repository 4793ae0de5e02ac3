"""
foxglove/gyro_platform.json names only topics and fields that our bags have.

Every panel's topics and message paths are resolved against a bag made by the project's own
tools: a base at rest with the node's /diagnostics, replayed by ``gyro-platform replay``
(which writes the platform topics, /platform/imu and /tf), and, once, the bags ``make demo``
leaves (``python -m gyro_platform.demo``, shorter).  Fields are looked up in the ros2msg
schema stored in the bag, as Foxglove decodes it, and the plotted values are computed from
the messages with the path's functions: the arcmin and deg/h series must say what they plot.
"""
import json
import math
import os
import pathlib
import re
import subprocess
import sys

from conftest import child_env
from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.schemas import split_type
from gyro_platform.bag.writer import BagWriter
from gyro_platform.bag_replay import replay
from gyro_platform.node_parameters import node_values
from mcap.reader import make_reader
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
LAYOUT = os.path.join(ROOT, 'foxglove', 'gyro_platform.json')
ARCMIN = 10800.0 / math.pi                # arcmin per rad
DEG_PER_H = 180.0 / math.pi * 3600.0      # deg/h per rad/s
EARTH_RATE = 7.292115e-5                  # rad/s, the default earth_rate
LATITUDE = 48.0
T0 = 1_700_000_000 * 10**9
RATE, SECONDS = 10, 60
PANEL_TYPES = ('Plot', '3D', 'RawMessages', 'DiagnosticSummary', 'DiagnosticStatusPanel')
NUMERIC = frozenset(('float32', 'float64', 'byte', 'char', 'int8', 'uint8', 'int16', 'uint16',
                     'int32', 'uint32', 'int64', 'uint64'))
# FoxQL's scalar and operand functions (Foxglove docs, "message path syntax")
FUNCTIONS = {'abs': abs, 'negative': lambda x: -x, 'degrees': math.degrees,
             'radians': math.radians, 'sqrt': math.sqrt, 'round': round,
             'add': lambda x, a: x + a, 'sub': lambda x, a: x - a,
             'mul': lambda x, a: x * a, 'div': lambda x, a: x / a}
_PATH = re.compile(r'(?P<topic>/[A-Za-z0-9_/]*[A-Za-z0-9_])(?P<fields>(?:\.[A-Za-z_]\w*)*)'
                   r'(?P<functions>(?:\.@[a-z0-9]+(?:\([^()]*\))?)*)')


def load_layout() -> dict:
    with open(LAYOUT, encoding='utf-8') as f:
        return json.load(f)


def panels(kind: str) -> dict:
    """Return ``{panel id: config}`` of the layout's panels of one type."""
    return {pid: cfg for pid, cfg in load_layout()['configById'].items()
            if pid.split('!')[0] == kind}


def parse_path(path: str):
    """Return (topic, [fields], [(function, argument or None)]) of a message path."""
    match = _PATH.fullmatch(path)
    assert match, f'not a message path: {path!r}'
    fields = [f for f in match.group('fields').split('.') if f]
    functions = []
    for call in re.findall(r'@([a-z0-9]+)(?:\(([^()]*)\))?', match.group('functions')):
        name, arg = call
        assert name in FUNCTIONS, f'{path}: unknown function @{name}'
        functions.append((name, float(arg) if arg else None))
    return match.group('topic'), fields, functions


def schema_fields(text: str, root: str) -> dict:
    """Parse a ros2msg definition: ``{type: {field: (type, is_array)}}``, root under ``root``."""
    types = {}
    for i, section in enumerate(text.split('=' * 80 + '\n')):
        lines = section.splitlines()
        if i == 0:
            name = root
        else:
            assert lines[0].startswith('MSG: '), lines[0]
            name, lines = lines[0][5:].strip(), lines[1:]
        package = name.split('/')[0]
        fields = {}
        for line in lines:
            line = line.split('#', 1)[0].strip()
            if not line:
                continue
            field_type, rest = line.split(None, 1)
            field, _, default = rest.partition(' ')
            if '=' in field or default.strip().startswith('='):
                continue                                   # a constant
            base = re.sub(r'<=\d+$', '', field_type)         # bounded strings
            is_array = base.endswith(']')
            base = re.sub(r'\[[^\]]*\]$', '', base)
            if base not in NUMERIC | {'bool', 'string', 'wstring'} and '/' not in base:
                base = f'{package}/{base}'
            fields[field.strip()] = (base, is_array)
        types[name] = fields
    return types


class Bag:
    """A bag's topics, types and stored schemas, and its first message per topic."""

    def __init__(self, path):
        self.path = str(path)
        reader = BagReader(path)
        self.topics = {t.name: t.type for t in reader.info().topics.values()}
        self.schemas = {}
        for file in reader.files:
            with open(file, 'rb') as f:
                summary = make_reader(f).get_summary()
            for channel in summary.channels.values():
                schema = summary.schemas[channel.schema_id]
                root = '/'.join(split_type(schema.name)[::2])
                self.schemas[channel.topic] = (root, schema_fields(schema.data.decode(), root))
        self.first = {}
        self.all = {}
        # rclpy for what is installed; /tf (no tf2_msgs here) by rosbags from the bag's schema
        for topic, _, _, msg in reader.messages([t for t in self.topics if t != '/tf']):
            self.first.setdefault(topic, msg)
            self.all.setdefault(topic, []).append(msg)
        if '/tf' in self.topics:
            with AnyReader([pathlib.Path(path)],
                           default_typestore=get_typestore(Stores.EMPTY)) as bag:
                for c, _, raw in bag.messages([c for c in bag.connections if c.topic == '/tf']):
                    msg = bag.deserialize(raw, c.msgtype)
                    self.first.setdefault('/tf', msg)
                    self.all.setdefault('/tf', []).append(msg)

    def field_type(self, topic: str, fields: list) -> str:
        """Return the type a field path ends on, from the bag's own schema of the topic."""
        assert topic in self.topics, f'{self.path} has no topic {topic} (topics: ' \
                                     f'{", ".join(sorted(self.topics))})'
        current, types = self.schemas[topic]
        for field in fields:
            assert current in types, f'{topic}: {current} is not a message, has no .{field}'
            assert field in types[current], \
                f'{topic}: {current} has no field {field!r} (fields: {list(types[current])})'
            current, is_array = types[current][field]
            assert not is_array, f'{topic}.{field} is an array'
        return current

    def value(self, path: str, msg=None):
        """Return the value the path plots for ``msg`` (default: the topic's first message)."""
        topic, fields, functions = parse_path(path)
        value = self.first[topic] if msg is None else msg
        for field in fields:
            value = getattr(value, field)
        for name, arg in functions:
            value = FUNCTIONS[name](value) if arg is None else FUNCTIONS[name](value, arg)
        return value


def rest_input_bag(path):
    """
    Write a base at rest at 48 N, 11 E as the node records it, with the node's /diagnostics.

    10 Hz velocity and fix for 60 s; a DiagnosticArray a second, built by the node's own
    ``gyro_platform.ros.diagnostics.to_message`` for a node ``/gyro_platform_node``.
    """
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TwistStamped
    from gyro_platform.ros.diagnostics import DiagnosticsSnapshot, to_message
    from sensor_msgs.msg import NavSatFix, NavSatStatus
    with BagWriter(path) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped')
        w.add_topic('/base/fix', 'sensor_msgs/msg/NavSatFix')
        w.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        vel, fix = TwistStamped(), NavSatFix()
        vel.header.frame_id = fix.header.frame_id = 'enu'
        fix.status.status, fix.latitude, fix.longitude = NavSatStatus.STATUS_FIX, LATITUDE, 11.0
        for k in range(RATE * SECONDS + 1):
            ns = T0 + k * 10**9 // RATE
            stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            fix.header.stamp = vel.header.stamp = stamp
            w.write('/base/fix', fix, ns)
            w.write('/base/velocity', vel, ns)
            if k % RATE == RATE - 1:
                snap = DiagnosticsSnapshot(
                    node_name='/gyro_platform_node', system='schuler_pendulum', period_s=1.0,
                    received_in_period=RATE, received_total=k + 1,
                    counters={'accepted': k + 1}, previous={'accepted': k + 1 - RATE},
                    published=k + 1, step_errors=0, step_errors_previous=0,
                    last_step_error=None, integration_step_s=0.01, substeps=10,
                    norm_error=0.0, last_sample_time_s=ns / 1e9, last_rejection=None)
                w.write('/diagnostics', to_message(snap, stamp), ns)
    return path


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('layout')
    values = node_values({'initial_error': [1e-4, -5e-5, 2e-5], 'initial_latitude': LATITUDE,
                          'initial_longitude': 11.0, 'max_step': 0.1})
    replay(rest_input_bag(tmp / 'rest'), tmp / 'out', values, progress=False)
    return Bag(tmp / 'out')


def test_layout_is_a_foxglove_layout():
    layout = load_layout()
    assert set(layout) >= {'configById', 'layout', 'globalVariables', 'userNodes',
                           'playbackConfig'}

    def leaves(node):
        if isinstance(node, str):
            return [node]
        assert node['direction'] in ('row', 'column') and 0 < node['splitPercentage'] < 100
        return leaves(node['first']) + leaves(node['second'])
    ids = leaves(layout['layout'])
    assert sorted(ids) == sorted(layout['configById'])        # every panel shown once
    assert {pid.split('!')[0] for pid in ids} == set(PANEL_TYPES)
    for pid, cfg in layout['configById'].items():
        assert cfg.get('foxglovePanelTitle'), f'{pid} has no title'


@pytest.mark.parametrize('pid', sorted(panels('Plot')))
def test_plot_series_are_numeric_fields_of_the_bag(bag, pid):
    """Per plot: /platform/tilt and /platform/error now, /platform/imu with the Imu work."""
    config = panels('Plot')[pid]
    assert config['xAxisVal'] == 'timestamp' and config['paths']
    for series in config['paths']:
        topic, fields, _ = parse_path(series['value'])
        assert bag.field_type(topic, fields) in NUMERIC, series['value']
        assert series['label'] and series['enabled']
        assert isinstance(bag.value(series['value']), float)


def test_tilt_and_error_plots_are_in_arcmin(bag):
    tilt = panels('Plot')['Plot!tilt']
    errors = panels('Plot')['Plot!error_angles']
    for config in (tilt, errors):
        assert 'arcmin' in config['foxglovePanelTitle']
        assert all(s['label'].endswith('[arcmin]') for s in config['paths'])
    by_label = {s['label']: s['value'] for c in (tilt, errors) for s in c['paths']}
    x, y = (by_label[f'tilt about {a}0 [arcmin]'] for a in 'xy')
    psi = by_label['azimuth error ψ [arcmin]']
    q = {a: by_label[f'error about {a}0, 2 q.{a} (small angles) [arcmin]'] for a in 'xyz'}
    tilts = bag.all['/platform/tilt']
    errors = bag.all['/platform/error']
    assert len(tilts) == len(errors) == RATE * SECONDS + 1
    # the first sample is the initial error (rad), up to its swing-twist split (~1e-9 rad)
    assert bag.value(x, tilts[0]) == pytest.approx(1e-4 * ARCMIN, rel=1e-4)
    assert bag.value(y, tilts[0]) == pytest.approx(-5e-5 * ARCMIN, rel=1e-4)
    assert bag.value(psi, tilts[0]) == pytest.approx(2e-5 * ARCMIN, rel=1e-4)
    for t, e in zip(tilts, errors):
        assert bag.value(x, t) == pytest.approx(t.vector.x * ARCMIN, rel=1e-12)
        # small angles: 2 q of the error quaternion is its rotation vector, in arcmin too
        # (the two differ by second-order terms, ~1e-9 rad = 3e-6 arcmin here)
        assert bag.value(q['x'], e) == pytest.approx(bag.value(x, t), rel=0, abs=1e-5)
        assert bag.value(q['y'], e) == pytest.approx(bag.value(y, t), rel=0, abs=1e-5)
        assert bag.value(q['z'], e) == pytest.approx(bag.value(psi, t), rel=0, abs=1e-5)
    assert abs(bag.value(x, tilts[-1]) - bag.value(x, tilts[0])) > 1e-6   # it moves


def test_tilt_about_east_and_north_is_plotted_from_tilt_enu(bag):
    """The east/north series read /platform/tilt_enu (frame enu), in arcmin, beside x0/y0."""
    by_label = {s['label']: s['value'] for s in panels('Plot')['Plot!tilt']['paths']}
    east, north = by_label['tilt about east [arcmin]'], by_label['tilt about north [arcmin]']
    x0 = by_label['tilt about x0 [arcmin]']
    enu, ideal = bag.all['/platform/tilt_enu'], bag.all['/platform/tilt']
    assert len(enu) == len(ideal) == RATE * SECONDS + 1
    assert {m.header.frame_id for m in enu} == {'enu'}
    assert {m.header.frame_id for m in ideal} == {'platform_ideal'}
    for m in enu:
        assert bag.value(east, m) == pytest.approx(m.vector.x * ARCMIN, rel=1e-12)
        assert bag.value(north, m) == pytest.approx(m.vector.y * ARCMIN, rel=1e-12)
    # at the first sample the ideal (azimuth-free) axes are ENU's: the same numbers
    assert bag.value(east, enu[0]) == pytest.approx(bag.value(x0, ideal[0]), rel=1e-9)


def test_imu_rate_plot_is_in_deg_per_hour(bag):
    """Needs /platform/imu: at rest the platform turns with the local vertical, U cos(lat)."""
    config = panels('Plot')['Plot!imu_rate']
    assert 'deg/h' in config['foxglovePanelTitle']
    assert bag.topics.get('/platform/imu') == 'sensor_msgs/msg/Imu', 'no /platform/imu'
    for imu in bag.all['/platform/imu']:
        rate = [bag.value(s['value'], imu) for s in config['paths']]
        assert math.hypot(*rate) == pytest.approx(
            EARTH_RATE * math.cos(math.radians(LATITUDE)) * DEG_PER_H, rel=1e-3)
        assert imu.header.frame_id == 'platform'


def test_3d_panel_follows_the_platform_in_enu(bag):
    """Needs /tf: one transform enu -> platform per output sample."""
    config = panels('3D')['3D!platform']
    assert bag.topics.get('/tf') == 'tf2_msgs/msg/TFMessage', 'no /tf'
    tf = bag.all['/tf']
    assert len(tf) == len(bag.all['/platform/tilt'])
    parents = {t.header.frame_id for m in tf for t in m.transforms}
    children = {t.child_frame_id for m in tf for t in m.transforms}
    assert config['followTf'] in children and config['followTf'] == 'platform'
    assert parents == {'enu'} and 'enu' not in children          # enu is the fixed frame
    frames = parents | children
    for key in config['transforms']:
        assert key.startswith('frame:') and key[len('frame:'):] in frames, key
    for layer in config['layers'].values():
        assert layer['frameId'] == 'enu'


def test_raw_messages_panel(bag):
    config = panels('RawMessages')['RawMessages!orientation']
    topic, fields, functions = parse_path(config['topicPath'])
    assert bag.field_type(topic, fields) == 'geometry_msgs/Quaternion' and not functions
    q = bag.value(config['topicPath'])
    assert math.fsum(c * c for c in (q.x, q.y, q.z, q.w)) == pytest.approx(1.0, abs=1e-12)


def check_diagnostics(bag):
    """Both panels read /diagnostics; the status panel shows the node's simulator status."""
    statuses = {(s.hardware_id, s.name) for m in bag.all['/diagnostics'] for s in m.status}
    for kind in ('DiagnosticSummary', 'DiagnosticStatusPanel'):
        for config in panels(kind).values():
            assert bag.topics[config['topicToRender']] == 'diagnostic_msgs/msg/DiagnosticArray'
    status = panels('DiagnosticStatusPanel')['DiagnosticStatusPanel!node']
    assert (status['selectedHardwareId'], status['selectedName']) in statuses, statuses


def test_diagnostics_panels(bag):
    check_diagnostics(bag)


def test_every_topic_and_field_exists_in_a_make_demo_bag(tmp_path, ros_domain_id):
    """
    Run ``make demo``'s program for 50 simulated s; resolve the whole layout in its bags.

    The demo leaves the node's recording and a (detuned) replay of it; a topic may come from
    either (/tf is in the replay, and in the recording when the node records it).
    """
    done = subprocess.run([sys.executable, '-m', 'gyro_platform.demo', '--periods', '0.01',
                           '--bags', str(tmp_path)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=240, env=child_env(ros_domain_id, MPLBACKEND='Agg'))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    recording = next(p for p in tmp_path.iterdir() if re.fullmatch(r'demo_[\d-]+', p.name))
    bags = [Bag(recording), Bag(f'{recording}_detuned')]

    def where(topic):
        found = [b for b in bags if topic in b.topics]
        assert found, f'no bag of make demo has {topic}'
        return found[0]
    layout = load_layout()['configById']
    for config in layout.values():
        for path in [s['value'] for s in config.get('paths', ())] + \
                [config[k] for k in ('topicPath', 'topicToRender') if k in config]:
            topic, fields, _ = parse_path(path)
            where(topic).field_type(topic, fields)
    check_diagnostics(where('/diagnostics'))
    frames = {t.child_frame_id for m in where('/tf').all['/tf'] for t in m.transforms}
    assert layout['3D!platform']['followTf'] in frames
