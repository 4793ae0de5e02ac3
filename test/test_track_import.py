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
import signal
import subprocess

from conftest import VENV_BIN
from gyro_platform.bag.reader import BagReader
from gyro_platform.cli import main
from gyro_platform.track_import import ImportInterrupted, parse_time, read_track, write_track
import pytest
from test_replay_realdata import sigint_once_writing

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
    ('time,breite,longitude,velocity_east,velocity_north\n0,1,2,3,4\n', [],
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
    """docs/real_data.md's five-line table imports; its ADS-B commands run as shown."""
    with open(os.path.join(ROOT, 'docs', 'real_data.md'), encoding='utf-8') as f:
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


# ---------------------------------------------------------------- real exports (issue 16)
def _two_aircraft(path, ids=True):
    """
    Write an OpenSky-like table of two aircraft 1 Hz, time-sorted, ties in an unlucky order.

    A (3c6444) flies east at 200 m/s from 50 N 8 E, B (4b1805) north at 150 m/s from 45 N
    2 E; at each second A's row comes first, except every fifth second.  Return (rows of A,
    rows of B) as (line number, t, lat, lon).
    """
    header = ['time', 'icao24', 'lat', 'lon', 'velocity', 'heading', 'vertrate', 'callsign',
              'onground', 'baroaltitude', 'geoaltitude']
    if not ids:
        header.remove('icao24')
    lines, rows = [header], {'3c6444': [], '4b1805': []}
    t0 = 1_714_543_920
    for t in range(30):
        a = ('3c6444', 50.0, 8.0 + 200.0 * t / (R * math.cos(math.radians(50.0))) * 180 /
             math.pi, 200.0, 90.0, 2.5, 3000 + 2.5 * t)
        b = ('4b1805', 45.0 + 150.0 * t / R * 180 / math.pi, 2.0, 150.0, 0.0, 0.0, 9000.0)
        for who, lat, lon, speed, track, vrate, alt in ((b, a) if t % 5 == 0 else (a, b)):
            cells = [t0 + t, who, f'{lat:.6f}', f'{lon:.6f}', speed, track, vrate, 'X',
                     'False', alt, alt + 50]
            if not ids:
                del cells[1]
            lines.append(cells)
            rows[who].append((len(lines), t, float(f'{lat:.6f}'), float(f'{lon:.6f}')))
    with open(path, 'w', newline='') as f:
        csv.writer(f).writerows(lines)
    return rows


def test_two_tracks_are_refused_selected_or_split(tmp_path, capsys):
    table = tmp_path / 'states.csv'
    rows = _two_aircraft(table)
    assert main(['import', str(table), '-o', str(tmp_path / 'one')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1
    assert ('2 tracks in column icao24 (4b1805 (30 rows), 3c6444 (30 rows)): choose one with '
            '--track ID or import each with --split') in err
    assert not (tmp_path / 'one').exists()
    # one chosen: only its rows, its exact positions, stamps and OpenSky velocity in m/s
    assert main(['import', str(table), '-o', str(tmp_path / 'b'), '--track', '4b1805']) == 0
    out = capsys.readouterr().out
    assert 'track icao24 = 4b1805 (30 rows of other tracks or without an id not read)' in out
    assert "note: speeds read as m/s (OpenSky's velocity is in m/s; --speed-unit sets it)" in out
    assert 'vertical motion dropped' not in out    # B: a constant altitude, no climb rate
    fixes = [m for topic, _, _, m in BagReader(tmp_path / 'b').messages()
             if topic == '/base/fix']
    assert [(f.latitude, f.longitude) for f in fixes] == [(r[2], r[3]) for r in rows['4b1805']]
    vel = [m for topic, _, _, m in BagReader(tmp_path / 'b').messages()
           if topic == '/base/velocity']
    assert all(abs(v.twist.linear.x) < 1e-12 and v.twist.linear.y == 150.0 for v in vel)
    assert main(['import', str(table), '-o', str(tmp_path / 'x'), '--track', 'nope']) == 2
    assert "no row with icao24 'nope' (ids: 4b1805, 3c6444)" in capsys.readouterr().err
    # split: one bag each, the vertical motion of A reported
    assert main(['import', str(table), '-o', str(tmp_path / 'all'), '--split']) == 0
    out = capsys.readouterr().out
    assert sorted(os.listdir(tmp_path)) == ['all_3c6444', 'all_4b1805', 'b', 'states.csv']
    assert 'vertrate up to 2.5' in out and 'baroaltitude 3000 .. 3072.5' in out
    for who in rows:
        info = BagReader(tmp_path / f'all_{who}').info()
        assert info.topics['/base/fix'].count == info.topics['/base/velocity'].count == 30


def test_two_tracks_without_ids_jump_by_row(tmp_path, capsys):
    """
    Without an id column the jumps between the aircraft are reported by row.

    At each second the first row wins (the other is a repeated time), so the kept rows switch
    aircraft where the ties are unlucky: each switch is a position jump and an implausible
    acceleration, reported by row, or left out on request.
    """
    table = tmp_path / 'states.csv'
    rows = _two_aircraft(table, ids=False)
    switches = [1, 5, 6, 10, 11, 15, 16, 20, 21, 25, 26]      # t where the first row changes
    assert main(['import', str(table), '-o', str(tmp_path / 'kept'),
                 '--max-warnings', '1000']) == 0
    captured = capsys.readouterr()
    jumps = re.findall(r'row (\d+): kept \(position jump\): ([\d.]+) km in 1.000 s',
                       captured.err)
    assert [int(r) for r, _ in jumps] == [2 + 2 * t for t in switches]
    assert all(600 < float(km) < 800 for _, km in jumps)
    accel = re.findall(r'row (\d+): kept \(implausible acceleration\): 250.000 m/s in '
                       r'1.000 s', captured.err)
    assert [int(r) for r in accel] == [2 + 2 * t for t in switches]
    assert 'implausible, kept: 11 position jump, 11 implausible acceleration' in captured.out
    assert 'left out: 30 repeated time' in captured.out
    assert main(['import', str(table), '-o', str(tmp_path / 'rejected'), '--reject-implausible',
                 '--max-warnings', '0']) == 0
    out = capsys.readouterr().out
    # B's row comes first at t = 0: B stays, A's rows jump from it and are left out
    assert 'rows: 60 read, 6 written, 54 left out' in out
    assert 'left out: 30 repeated time, 24 position jump, 12 implausible acceleration' in out
    fixes = [(m.latitude, m.longitude) for topic, _, _, m in
             BagReader(tmp_path / 'rejected').messages() if topic == '/base/fix']
    assert fixes == [(lat, lon) for _, t, lat, lon in rows['4b1805'] if t % 5 == 0]


def _ship(path, header, sep, unit_per_ms, step=10, n=30, extra=None):
    """Write a ship at 6 m/s on course 030 from 55 N 10 E, a row each ``step`` s."""
    lines = [sep.join(header)]
    lat, lon, psi = math.radians(55.0), math.radians(10.0), math.radians(30.0)
    for k in range(n):
        t = datetime_text(k * step)
        cells = {'t': t, 'lat': f'{math.degrees(lat):.6f}', 'lon': f'{math.degrees(lon):.6f}',
                 'sog': f'{6.0 * unit_per_ms:.4f}', 'cog': '30.0', 'id': '219000001'}
        lines.append(sep.join(cells[c] if c in cells else (extra or {}).get(c, '')
                              for c in _SHIP_KEYS[tuple(header)]))
        lat += 6.0 * step * math.cos(psi) / R
        lon += 6.0 * step * math.sin(psi) / (R * math.cos(lat))
    path.write_text('\n'.join(lines) + '\n')


def datetime_text(seconds):
    return f'2024-05-01T00:{seconds // 60:02d}:{seconds % 60:02d}Z'


AIS = ['Timestamp', 'Lat', 'Lon', 'SOG', 'COG', 'MMSI']
GNSS = ['utc', 'lat', 'lon', 'alt', 'speed_over_ground', 'course_over_ground']
PLAIN = ['time', 'latitude', 'longitude', 'speed', 'course']
_SHIP_KEYS = {tuple(AIS): ['t', 'lat', 'lon', 'sog', 'cog', 'id'],
              tuple(GNSS): ['t', 'lat', 'lon', 'alt', 'sog', 'cog'],
              tuple(PLAIN): ['t', 'lat', 'lon', 'sog', 'cog']}


@pytest.mark.parametrize('header, sep, note', [
    (AIS, ';', 'speeds read as kn (AIS and NMEA give SOG in knots; --speed-unit sets it)'),
    (GNSS, ',', 'speeds read as kn (NMEA gives the speed over ground in knots; --speed-unit '
                'sets it)'),
])
def test_ais_and_gnss_headers_need_no_flags(tmp_path, capsys, header, sep, note):
    table = tmp_path / 'ship.csv'
    _ship(table, header, sep, 1 / KN, extra={'alt': '12.5'})
    assert main(['import', str(table), '-o', str(tmp_path / 'bag')]) == 0
    out = capsys.readouterr().out
    assert 'velocity from ground_speed [kn] and track [deg from north]' in out
    assert f'note: {note}' in out and 'fit in' not in out      # no unit hint: they fit
    custom = BagReader(tmp_path / 'bag').custom_data()
    assert custom['gyro_platform.defaults'] == note           # said, and kept for report
    vel = [m for topic, _, _, m in BagReader(tmp_path / 'bag').messages()
           if topic == '/base/velocity']
    s = float(f'{6.0 / KN:.4f}') * 1852 / 3600
    assert len(vel) == 30
    for v in vel:       # the import's formula: s sin(track), s cos(track), exactly
        assert (v.twist.linear.x, v.twist.linear.y) == (s * math.sin(math.radians(30.0)),
                                                        s * math.cos(math.radians(30.0)))


def test_knots_read_as_metres_per_second_are_hinted(tmp_path, capsys):
    table = tmp_path / 'ship.csv'
    _ship(table, PLAIN, ',', 1 / KN)               # a 'speed' column, in knots
    assert main(['import', str(table), '-o', str(tmp_path / 'ms')]) == 0
    out = capsys.readouterr().out
    assert 'note: speeds read as m/s (the default; --speed-unit sets it)' in out
    hint = re.search(r'note: the speeds read as m/s are ([\d.]+) times what the positions '
                     r'imply; they fit in kn: --speed-unit kn\?', out)
    assert hint and abs(float(hint.group(1)) - 1 / KN) < 0.01
    assert 'fit in kn' in BagReader(tmp_path / 'ms').custom_data()['gyro_platform.defaults']
    assert main(['import', str(table), '-o', str(tmp_path / 'kn'), '--speed-unit', 'kn']) == 0
    out = capsys.readouterr().out
    assert 'fit in' not in out and 'note:' not in out       # given: nothing assumed
    # metres per second read as m/s: no hint either
    _ship(table, PLAIN, ',', 1.0)
    assert main(['import', str(table), '-o', str(tmp_path / 'ok')]) == 0
    assert 'fit in' not in capsys.readouterr().out


def test_millisecond_times_are_hinted_and_read(tmp_path, capsys):
    table = tmp_path / 'ms.csv'
    table.write_text('time,lat,lon,velocity,heading\n1714543920123,50.0,8.0,200,90\n'
                     '1714543921123,50.0,8.0028,200,90\n')
    assert main(['import', str(table), '-o', str(tmp_path / 'bag')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and ("row 2: '1714543920123' s is outside 1970-01-01 .. "
                                     '2038-01-19 (ROS stamps); as ms since the epoch it is '
                                     '2024-05-01T06:12:00.123Z: use --time-unit ms') in err
    assert not (tmp_path / 'bag').exists()
    assert main(['import', str(table), '-o', str(tmp_path / 'bag'), '--time-unit', 'ms']) == 0
    stamps = [log for _, _, log, _ in BagReader(tmp_path / 'bag').raw_messages()]
    assert stamps == [START_NS + 123_000_000] * 2 + [START_NS + 1_123_000_000] * 2
    assert parse_time('1714543920123456', 'us') == START_NS + 123_456_000


# ---------------------------------------------------------------- hostile tables (issue 17)
def test_what_is_not_a_regular_file_is_refused(tmp_path):
    fifo = tmp_path / 'fifo.csv'
    os.mkfifo(fifo)                              # no writer: opening it would block forever
    os.symlink('/dev/zero', tmp_path / 'zero.csv')
    for path, line in ((fifo, f'{fifo} is a named pipe (FIFO), not a regular file: expected a '
                              'CSV table'),
                       ('/dev/zero', '/dev/zero is a device, not a regular file: expected a CSV '
                                     'table'),
                       (tmp_path / 'zero.csv', f"{tmp_path / 'zero.csv'} is a device, not a "
                                               'regular file: expected a CSV table'),
                       (tmp_path, f'{tmp_path} is a folder, not a CSV file')):
        done = subprocess.run([os.path.join(VENV_BIN, 'gyro-platform'), 'import', str(path),
                               '-o', str(tmp_path / 'bag')],
                              capture_output=True, text=True, timeout=120)
        assert (done.returncode, done.stderr) == (2, f'gyro-platform: error: {line}\n')
        assert not (tmp_path / 'bag').exists()


def test_numbers_beyond_float_range_are_bad_rows(tmp_path):
    """Each such cell is a bad row with its number; 40 of them parse in bounded time."""
    lines = ['time,latitude,longitude,ground_speed,track', '1714543920,50,8,100,90']
    for k in range(20):
        lines.append('1e1000000,50,8,100,90' if k % 2 else '1e999990,50,8,100,90')
        lines.append(f'{1714543921 + k},50,8,1e999990,90')
    lines.append(f'{1714543990},-1e1000000,8,100,90')
    table = tmp_path / 'huge.csv'
    table.write_text('\n'.join(lines) + '\n')
    done = subprocess.run([os.path.join(VENV_BIN, 'gyro-platform'), 'import', str(table), '-o',
                           str(tmp_path / 'bag'), '--max-warnings', '100'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'Traceback' not in done.stderr
    bad_time = re.findall(r'row (\d+): left out \(bad time\): not a finite number of s',
                          done.stderr)
    assert [int(r) for r in bad_time] == list(range(3, 43, 2))
    bad_value = re.findall(r'row (\d+): left out \(bad value\): (\w+) ', done.stderr)
    assert bad_value == [(str(r), 'ground_speed') for r in range(4, 43, 2)] + \
        [('43', 'latitude')]
    assert 'rows: 42 read, 1 written, 41 left out' in done.stdout


class _InterruptAt(list):
    """Samples that send this process SIGINT when sample ``at`` is taken (deterministic)."""

    def __init__(self, samples, at):
        super().__init__(samples)
        self.at = at

    def __iter__(self):
        for k, s in enumerate(super().__iter__()):
            if k == self.at:
                os.kill(os.getpid(), signal.SIGINT)
            yield s


def test_an_interrupted_import_leaves_a_bag_marked_incomplete(tmp_path, capsys):
    table = tmp_path / 'flight.csv'
    write_adsb_csv(table)
    samples, summary = read_track(table, 'kn', {'time': 'timestamp', 'latitude': 'lat',
                                                'longitude': 'lon',
                                                'ground_speed': 'groundspeed'})
    out = tmp_path / 'bag'
    with pytest.raises(ImportInterrupted) as stopped:
        write_track(_InterruptAt(samples, 100), out)
    partial = f'{out}.incomplete'
    assert str(stopped.value) == (f'interrupted: 100 of {len(samples)} samples written; the '
                                  f'partial bag is {partial} (marked incomplete)')
    assert not out.exists() and not os.path.exists(f'{out}.partial')
    reader = BagReader(partial)
    assert reader.custom_data()['gyro_platform.incomplete'] == \
        f'import interrupted after 100 of {len(samples)} samples'
    assert reader.info().topics['/base/velocity'].count == 100     # a finished MCAP
    # every reader refuses or flags it
    assert main(['info', partial]) == 0
    assert 'INCOMPLETE BAG: import interrupted after 100' in capsys.readouterr().out
    params = os.path.join(ROOT, 'config', 'schuler_pendulum.yaml')
    with pytest.raises(SystemExit) as exit_info:
        main(['budget', '--params', params, '--bag', partial, '-o', str(tmp_path / 'b')])
    assert exit_info.value.code == 2
    assert 'is marked incomplete (import interrupted after 100' in capsys.readouterr().err
    assert main(['sweep', '--bag', partial, '--monte-carlo', '2', '-o', str(tmp_path / 's')]) \
        == 2
    assert 'is marked incomplete' in capsys.readouterr().err
    assert not (tmp_path / 'b').exists()


def test_ctrl_c_to_the_command_exits_130_and_leaves_the_mark(tmp_path):
    """
    Signal ``import`` once it writes: exit 130, one line, the bag kept marked incomplete.

    Should it have finished first, exit 0 and a complete bag (never one that only looks so).
    """
    table = tmp_path / 'long.csv'
    with open(table, 'w') as f:
        f.write('time,latitude,longitude,ground_speed,track\n')
        for k in range(200_000):
            f.write(f'{1714543920 + k / 10:.1f},50.0,{8.0 + k * 1e-6:.6f},10.0,90.0\n')
    out = tmp_path / 'bag'
    code, err = sigint_once_writing(['import', table, '-o', out, '--speed-unit', 'm/s'], out)
    if code == 0:
        assert 'gyro_platform.incomplete' not in BagReader(out).custom_data()
        return
    assert code == 130, err
    assert err.startswith('gyro-platform: interrupted: ') and err.endswith(
        f'samples written; the partial bag is {out}.incomplete (marked incomplete)\n'), err
    assert err.count('\n') == 1 and not out.exists() and not os.path.lexists(f'{out}.partial')
    assert 'gyro_platform.incomplete' in BagReader(f'{out}.incomplete').custom_data()
