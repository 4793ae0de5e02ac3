"""
`gyro-platform import`: a track table in, an input bag out, then replay and report.

The table is an ADS-B-like log made here (no network): an airliner climbing out at 1 Hz,
ground speed in knots and a track angle that turns through 360 deg and back, with a gap of
35 s, a duplicated row, a repeated time with other values, two swapped rows, a row without
speed, one without position, one with a bad latitude and one instant split over two rows.
"""
import csv
import math
import os
import re
import subprocess

from conftest import VENV_BIN
from gyro_platform.bag.reader import BagReader
from gyro_platform.cli import main
from gyro_platform.track_import import parse_time, read_track
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
KN = 1852.0 / 3600.0                     # m/s per knot
R = 6_371_000.0
START = '2024-05-01T06:12:00Z'
START_NS = 1_714_543_920 * 10**9         # calendar.timegm of START
HEADER = ['timestamp', 'icao24', 'callsign', 'lat', 'lon', 'groundspeed', 'track',
          'altitude', 'vertical_rate']
RENAMES = ['--column', 'time=timestamp', '--column', 'latitude=lat', '--column',
           'longitude=lon', '--column', 'ground_speed=groundspeed']
GAP = range(150, 185)                     # seconds with no row (lost coverage)


def climb_out(duration: int = 300):
    """
    Return nominal 1 Hz rows of a climb-out as dicts (t in s from START, ADS-B rounding).

    Runway 25 at Frankfurt, 150 kn at lift-off, +0.5 kn/s; a right turn at 3 deg/s from
    track 249 through north to 030 (t = 60..107 s), then a left turn back to 350 (200..213 s).
    """
    lat, lon = math.radians(50.0333), math.radians(8.5706)
    rows = []
    for t in range(duration):
        speed = min(150.0 + 0.5 * t, 250.0)
        track = 249.0 + 3.0 * min(max(t - 60, 0), 47) - 3.0 * min(max(t - 200, 0), 13.33)
        rows.append({'t': t, 'lat': round(math.degrees(lat), 5),
                     'lon': round(math.degrees(lon), 5), 'gs': round(speed, 1),
                     'track': round(track % 360.0, 1), 'alt': 364 + 30 * t})
        v = speed * KN
        lat += v * math.cos(math.radians(track)) / R
        lon += v * math.sin(math.radians(track)) / (R * math.cos(lat))
    return rows


def _line(r, **override):
    r = {**r, **override}
    stamp = f"2024-05-01T06:{12 + r['t'] // 60:02d}:{r['t'] % 60:02d}Z"
    return [stamp, '3c6444', 'DLH4AB', r['lat'], r['lon'], r['gs'], r['track'], r['alt'],
            1800]


def write_adsb_csv(path):
    """
    Write the test table; return what the import must make of it.

    ``expect``: the row number (line; header = 1) of each planted anomaly and the seconds
    kept with a velocity and with a fix.
    """
    nominal = [r for r in climb_out() if r['t'] not in GAP]
    lines, expect = [HEADER], {'velocity': set(), 'fix': set()}
    by_t = {r['t']: r for r in nominal}
    order = [r['t'] for r in nominal]
    i100 = order.index(100)
    order[i100], order[i100 + 1] = 101, 100      # 100 comes after 101: out of order
    for t in order:
        r = by_t[t]
        if t == 200:                              # a position without speed
            lines.append(_line(r, gs='', track=''))
            expect['no velocity'] = len(lines)
            expect['fix'].add(t)
            continue
        if t == 210:                              # a speed without position
            lines.append(_line(r, lat='', lon='nan'))
            expect['no position'] = len(lines)
            expect['velocity'].add(t)
            continue
        if t == 240:                              # a garbled latitude
            lines.append(_line(r, lat=91.5))
            expect['bad value'] = len(lines)
            continue
        if t == 250:                              # one instant as a position and a speed row
            lines.append(_line(r, gs='', track=''))
            lines.append(_line(r, lat='', lon=''))
            expect['merged'] = len(lines)
            expect['velocity'].add(t)
            expect['fix'].add(t)
            continue
        lines.append(_line(r))
        if t == 100:
            expect['out of order'] = len(lines)
            continue
        expect['velocity'].add(t)
        expect['fix'].add(t)
        if t == 40:                               # the receiver logged it twice
            lines.append(_line(r))
            expect['duplicate'] = len(lines)
        if t == 60:                               # same time, another speed: the first wins
            lines.append(_line(r, gs=r['gs'] + 7))
            expect['repeated time'] = len(lines)
    with open(path, 'w', newline='') as f:
        csv.writer(f).writerows(lines)
    expect['rows'] = len(lines) - 1
    expect['table'] = {r['t']: r for r in nominal}
    return expect


@pytest.fixture(scope='module')
def imported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('track')
    table = tmp / 'adsb.csv'
    expect = write_adsb_csv(table)
    done = subprocess.run([os.path.join(VENV_BIN, 'gyro-platform'), 'import', str(table),
                           '-o', str(tmp / 'in'), '--speed-unit', 'kn', *RENAMES,
                           '--max-warnings', '5'],
                          capture_output=True, text=True, timeout=120)
    return tmp, table, expect, done


def test_import_reports_every_anomaly_by_row(imported):
    tmp, table, expect, done = imported
    assert done.returncode == 0, done.stderr
    warnings = done.stderr.splitlines()
    assert len(warnings) == 6                 # 5 one by one, then one line for the rest
    assert warnings[-1].endswith('1 more row(s) left out or kept in part (counted in the '
                                 'summary)')
    assert warnings[0] == (f"gyro-platform: warning: {table} row {expect['duplicate']}: left "
                           f'out (duplicate): time 2024-05-01T06:12:40Z is that of row '
                           f"{expect['duplicate'] - 1}, kept")
    assert f"row {expect['repeated time']}: left out (repeated time)" in warnings[1]
    assert f"row {expect['out of order']}: left out (out of order): time " \
           '2024-05-01T06:13:40Z is before' in warnings[2]
    assert f"row {expect['no velocity']}: kept as fix only (no velocity)" in warnings[3]
    assert f"row {expect['no position']}: kept as velocity only (no position)" in warnings[4]
    out = done.stdout
    rows = expect['rows']
    assert f'rows: {rows} read, {rows - 5} written, 4 left out, 1 merged into a row of the ' \
           'same time' in out
    n_vel, n_fix = len(expect['velocity']), len(expect['fix'])
    assert (n_vel, n_fix) == (262, 262)
    assert f'/base/velocity: {n_vel} samples; /base/fix: {n_fix} fixes' in out
    assert 'left out: 1 bad value, 1 duplicate, 1 repeated time, 1 out of order' in out
    assert 'kept in part: 1 no velocity, 1 no position' in out
    assert 'velocity from ground_speed [kn] and track [deg from north]' in out
    assert 'longest step between velocity samples: 36.000 s' in out
    assert 'time: 2024-05-01T06:12:00Z .. 2024-05-01T06:16:59Z (299.000 s)' in out


def test_imported_samples_are_the_table_in_enu(imported):
    tmp, _, expect, _ = imported
    table = expect['table']
    msgs = list(BagReader(tmp / 'in').messages())
    vel = [(log, m) for topic, _, log, m in msgs if topic == '/base/velocity']
    fix = [(log, m) for topic, _, log, m in msgs if topic == '/base/fix']
    assert len(vel) == len(expect['velocity']) and len(fix) == len(expect['fix'])

    def seconds(log, m):
        ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        assert ns == log and (ns - START_NS) % 10**9 == 0   # log time = stamp, whole s
        return (ns - START_NS) // 10**9
    assert [seconds(*v) for v in vel] == sorted(expect['velocity'])
    assert [seconds(*f) for f in fix] == sorted(expect['fix'])
    turned_through_north = False
    for log, m in vel:
        r = table[seconds(log, m)]
        speed = r['gs'] * KN
        assert m.twist.linear.x == pytest.approx(speed * math.sin(math.radians(r['track'])),
                                                 rel=1e-12, abs=1e-12)
        assert m.twist.linear.y == pytest.approx(speed * math.cos(math.radians(r['track'])),
                                                 rel=1e-12, abs=1e-12)
        assert m.twist.linear.z == 0.0 and m.header.frame_id == 'enu'
        assert math.hypot(m.twist.linear.x, m.twist.linear.y) == pytest.approx(speed)
        turned_through_north |= r['track'] < 5.0 and m.twist.linear.x > 0
    assert turned_through_north
    # the row at 60 s that came twice keeps its first speed
    first60 = next(m for log, m in vel if seconds(log, m) == 60)
    assert math.hypot(first60.twist.linear.x, first60.twist.linear.y) == \
        pytest.approx(table[60]['gs'] * KN)
    for log, m in fix:
        r = table[seconds(log, m)]
        assert (m.latitude, m.longitude) == (r['lat'], r['lon'])
        assert m.status.status == 0 and math.isnan(m.altitude)   # STATUS_FIX


def test_replay_and_report_of_the_imported_track(imported, capsys):
    tmp, _, expect, _ = imported
    assert main(['replay', str(tmp / 'in'), '-o', str(tmp / 'out')]) == 0
    n = len(expect['velocity'])
    out = capsys.readouterr().out
    assert f'{n + len(expect["fix"])} input samples -> {n} platform states' in out
    # four steps longer than max_gap (1 s): t = 99 -> 101, 149 -> 185, 199 -> 201, 239 -> 241
    assert 'gate: gaps=4' in out
    counts = {k: v.count for k, v in BagReader(tmp / 'out').info().topics.items()}
    assert counts['/platform/tilt'] == counts['/base/velocity'] == n
    assert main(['report', str(tmp / 'out'), '-o', str(tmp / 'plots')]) == 0
    out = capsys.readouterr().out
    assert re.search(rf'^samples +{n}$', out, re.M)
    assert re.search(r'^duration +299\.000 s of sample time$', out, re.M)
    assert re.search(r'^base track from +/base/fix$', out, re.M)
    assert sorted(os.listdir(tmp / 'plots')) == ['error_angles.png', 'tilt.png', 'track.png']


def test_velocity_columns_and_units(tmp_path):
    table = tmp_path / 't.csv'
    table.write_text('Time;Latitude;Longitude;Velocity_East;Velocity_North\n'
                     '0.5;10;20;36;-72\n1.25;10.0001;20;0;3.6e1\n')
    samples, summary = read_track(table, 'km/h')
    assert [(s.ns, s.east, s.north) for s in samples] == [
        (500_000_000, 10.0, -20.0), (1_250_000_000, 0.0, 10.0)]
    assert summary.velocity_from == 'velocity_east, velocity_north [km/h]'
    assert not summary.problems


def test_times():
    assert parse_time('2024-05-01T06:12:00Z') == START_NS
    assert parse_time('2024-05-01 06:12:00') == START_NS           # no zone: UTC
    assert parse_time('2024-05-01T08:12:00+02:00') == START_NS
    assert parse_time('2024-05-01T06:12:00.123456789123Z') == START_NS + 123_456_789
    assert parse_time('2024-05-01T06:12:00,5') == START_NS + 500_000_000
    assert parse_time('1714543920.000000001') == START_NS + 1
    assert parse_time('0') == 0
    for bad in ('-1', '2024-13-01T00:00:00', '06:12:00', 'inf', '2040-01-01T00:00:00Z'):
        with pytest.raises(ValueError):
            parse_time(bad)


@pytest.mark.parametrize('content, args, message', [
    ('', [], 'is empty'),
    ('time,latitude,longitude,ground_speed\n0,1,2,3\n', [],
     'missing column track (header: time, latitude, longitude, ground_speed)'),
    ('time,lat,longitude,velocity_east,velocity_north\n0,1,2,3,4\n', [],
     'missing column latitude'),
    ('time,latitude,longitude\n0,1,2\n', [], 'no velocity columns'),
    ('time,latitude,longitude,ground_speed,track\n', [], 'a header but no rows'),
    ('time,latitude,longitude,ground_speed,track\n,1,2,3,4\n1,1,2,x,4\n2,1,2,,\n', [],
     'no usable rows: none of the 3 rows has a valid time and velocity (1 missing time, '
     '1 bad value, 1 no velocity)'),
    ('time,latitude,longitude,ground_speed,track\n0,1,2,3,4\n', ['--column', 'speed=gs'],
     "unknown column 'speed'"),
    ('time,latitude,longitude,ground_speed,track\n0,1,2,3,4\n',
     ['--column', 'ground_speed=gs'], "no column 'gs' (given by --column ground_speed=gs)"),
])
def test_malformed_tables_are_one_line_errors(tmp_path, capsys, content, args, message):
    table = tmp_path / 't.csv'
    table.write_text(content)
    assert main(['import', str(table), '-o', str(tmp_path / 'bag'), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith('gyro-platform: error: ') and err.count('\n') == 1, err
    assert message in err
    assert not (tmp_path / 'bag').exists()


def test_existing_output_and_unreadable_input(tmp_path, capsys):
    table = tmp_path / 't.csv'
    table.write_bytes(b'time,latitude\x00\xff\xfe\n')
    (tmp_path / 'bag').mkdir()
    assert main(['import', str(table), '-o', str(tmp_path / 'bag')]) == 2
    assert 'already exists; bags are never overwritten' in capsys.readouterr().err
    assert main(['import', str(table), '-o', str(tmp_path / 'b2')]) == 2
    assert 'not a text file' in capsys.readouterr().err
    assert main(['import', str(tmp_path / 'none.csv'), '-o', str(tmp_path / 'b3')]) == 2
    err = capsys.readouterr().err
    assert 'cannot read' in err and 'No such file' in err and err.count('\n') == 1
    assert not (tmp_path / 'b2').exists() and not (tmp_path / 'b3').exists()


def test_the_readme_commands(tmp_path, capsys):
    """The README's five-line table imports; its ADS-B commands run as shown."""
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        section = f.read().split('## Real stacks', 1)[1].split('\n## ', 1)[0]
    example = re.search(r'```csv\n(.*?)```', section, re.S).group(1)
    assert len(example.splitlines()) == 5
    (tmp_path / 'example.csv').write_text(example)
    assert main(['import', str(tmp_path / 'example.csv'), '-o', str(tmp_path / 'ex'),
                 '--speed-unit', 'kn']) == 0
    assert 'rows: 4 read, 4 written, 0 left out' in capsys.readouterr().out
    commands = re.search(r'```bash\n(.*?)```', section, re.S).group(1).replace('\\\n', ' ')
    commands = [c.split() for c in commands.splitlines() if c.strip()]
    assert [c[:2] for c in commands] == [['gyro-platform', 'import'],
                                         ['gyro-platform', 'replay'],
                                         ['gyro-platform', 'report']]
    write_adsb_csv(tmp_path / 'flight.csv')
    os.symlink(os.path.join(ROOT, 'config'), tmp_path / 'config')
    outputs = []
    for command in commands:
        done = subprocess.run([os.path.join(VENV_BIN, command[0]), *command[1:]],
                              cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        outputs.append(done.stdout)
    assert '/base/velocity: 262 samples; /base/fix: 262 fixes' in outputs[0]
    assert '262 platform states' in outputs[1]
    assert re.search(r'^samples +262$', outputs[2], re.M)
