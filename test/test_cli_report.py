"""`gyro-platform report`: the Schuler period found in a replayed oscillation, PNG plots."""
import math
import re

from gyro_platform.bag.writer import BagWriter
from gyro_platform.bag_report import report
from gyro_platform.cli import main
from gyro_platform.reporting.analysis import fft_period, zero_crossing_period
import pytest

R, G = 6_371_000.0, 9.81
SCHULER = 2 * math.pi * math.sqrt(R / G)       # 5063.5 s


def test_period_estimators_on_a_sine():
    import numpy as np
    t = np.arange(0.0, 3 * 5000.0, 2.0)
    x = 1e-4 * np.sin(2 * np.pi * t / 5000.0 + 0.3)
    assert fft_period(t, x) == pytest.approx(5000.0, rel=5e-3)
    assert zero_crossing_period(t, x) == pytest.approx(5000.0, rel=5e-3)
    assert fft_period(t[:100], x[:100]) is None      # 200 s: shorter than the band


@pytest.fixture(scope='module')
def replayed(tmp_path_factory):
    """
    Replay a base at rest, tilted 1e-4 rad.

    1 Hz velocity samples of 0 for 2.2 Schuler periods.
    """
    from geometry_msgs.msg import TwistStamped
    tmp = tmp_path_factory.mktemp('report')
    with BagWriter(tmp / 'rest') as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', None)
        m = TwistStamped()
        for i in range(int(2.2 * SCHULER)):
            m.header.stamp.sec = 100 + i
            w.write('/base/velocity', m, (100 + i) * 10**9)
    params = tmp / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    initial_error: [1.0e-4, 0.0, 0.0]\n'
                      '    earth_rate: 0.0\n    max_step: 1.0\n    initial_latitude: 30.0\n')
    assert main(['replay', str(tmp / 'rest'), '--params', str(params), '-o', str(tmp / 'out'),
                 '-q']) == 0
    return tmp / 'out'


def test_report_finds_the_schuler_period(replayed, tmp_path, capsys):
    assert main(['report', str(replayed), '-o', str(tmp_path / 'plots')]) == 0
    out = capsys.readouterr().out
    assert 'dominant period (FFT)' in out and 'plot: ' in out
    r = report(replayed, tmp_path / 'plots2')
    assert r.samples == int(2.2 * SCHULER)
    # an undamped Schuler oscillation of amplitude 1e-4 rad about x0
    assert r.max_tilt == pytest.approx(1e-4, rel=1e-3)
    assert r.rms_tilt == pytest.approx(1e-4 / math.sqrt(2), rel=0.05)
    assert r.period_fft_s == pytest.approx(SCHULER, rel=0.01)
    assert r.period_zero_crossings_s == pytest.approx(SCHULER, rel=0.01)
    assert abs(r.azimuth_max) < 1e-9
    assert r.track_source.startswith('/base/velocity')
    names = sorted(p.rsplit('/', 1)[1] for p in r.plots)
    assert names == ['error_angles.png', 'tilt.png', 'track.png']
    for p in r.plots:
        with open(p, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'


def test_report_without_outputs_is_a_clear_error(tmp_path, capsys):
    with BagWriter(tmp_path / 'b') as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', None)
    with pytest.raises(SystemExit) as exit_info:
        main(['report', str(tmp_path / 'b')])
    assert exit_info.value.code == 2
    assert "no messages on '/platform/tilt'" in capsys.readouterr().err


def test_period_of_one_and_a_half_cycles_is_unbiased():
    """The least-squares refinement removes the window's bias on short records."""
    import numpy as np
    t = np.arange(0.0, 1.5 * SCHULER, 1.0)
    for phase in (0.0, 0.7, 2.0):
        x = 1e-3 * np.cos(2 * np.pi * t / SCHULER + phase) + 2e-4
        assert fft_period(t, x) == pytest.approx(SCHULER, rel=1e-3)


def test_angles_are_shown_in_the_unit_of_their_size():
    from gyro_platform.reporting.text import angle_unit, format_angle
    assert format_angle(math.radians(53.6139)) == '53.61 deg (9.357e-01 rad)'
    assert format_angle(1e-3) == '3.438 arcmin (1.000e-03 rad)'
    assert format_angle(1e-4).startswith('20.63 arcsec')
    assert format_angle(3e-16).startswith('0 (round-off')
    assert angle_unit(-0.5)[1] == 'deg'


def test_track_is_east_north_metres_from_the_start():
    import numpy as np
    from gyro_platform.reporting.analysis import track_east_north
    east, north = track_east_north(np.array([45.0, 46.0, 45.0]), np.array([0.0, 0.0, 1.0]), R)
    assert north[1] == pytest.approx(R * math.pi / 180)          # 111.2 km per degree
    assert east[2] == pytest.approx(R * math.cos(math.radians(45.0)) * math.pi / 180)
    assert east[0] == north[0] == 0.0


def test_report_default_output_is_fresh_under_bags(replayed, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(['report', str(replayed)]) == 0
    assert main(['report', str(replayed)]) == 0
    out = capsys.readouterr().out
    first, second = tmp_path / 'bags' / 'out_report', tmp_path / 'bags' / 'out_report_1'
    names = ['error_angles.png', 'tilt.png', 'track.png']
    assert sorted(p.name for p in first.iterdir()) == names
    assert sorted(p.name for p in second.iterdir()) == sorted(p.name for p in first.iterdir())
    assert 'plot: bags/out_report/tilt.png' in out and 'plot: bags/out_report_1/tilt.png' in out
    # an explicit -o that is taken is not overwritten either
    (tmp_path / 'mine').mkdir()
    (tmp_path / 'mine' / 'tilt.png').write_bytes(b'mine')
    r = report(replayed, tmp_path / 'mine')
    assert r.out_dir == str(tmp_path / 'mine_1')
    assert (tmp_path / 'mine' / 'tilt.png').read_bytes() == b'mine'


def test_report_states_the_input_gate_of_a_replay(replayed, tmp_path):
    r = report(replayed, tmp_path / 'plots')
    n = int(2.2 * SCHULER)
    assert r.input_summary == (f'{n} accepted, 0 lost before the node, 0 rejected, 0 gaps, '
                               '0 resets (from the replay)')
    assert f'input                             {n} accepted' in r.table()


def _rest_bag(path, seconds, bad=False):
    """Velocity 0 at 1 Hz; with ``bad`` a duplicate stamp, a NaN and a 5 s gap too."""
    from geometry_msgs.msg import TwistStamped
    with BagWriter(path) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', None)
        m = TwistStamped()
        stamps = list(range(seconds))
        if bad:
            stamps = stamps[:10] + [9, 10.5] + [s + 5 for s in stamps[11:]]
        for i, s in enumerate(stamps):
            m.header.stamp.sec, m.header.stamp.nanosec = int(100 + s), int(s % 1 * 1e9)
            m.twist.linear.x = float('nan') if (bad and i == 11) else 0.0
            w.write('/base/velocity', m, (100 + i) * 10**9)


def test_report_counts_rejections_gaps_and_says_why_no_period(tmp_path):
    _rest_bag(tmp_path / 'in', 300, bad=True)
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    initial_error: [1.0e-4, 0.0, 0.0]\n'
                      '    max_step: 1.0\n')
    assert main(['replay', str(tmp_path / 'in'), '--params', str(params), '-o',
                 str(tmp_path / 'out'), '-q']) == 0
    r = report(tmp_path / 'out', tmp_path / 'plots')
    # the 7 s step from 9 to 16 s holds 6 sample slots; the NaN at 10.5 s arrived (rejected,
    # not lost), so the gate counts 5 lost before it, shown beside the accepted and rejected
    assert r.input_summary == ('299 accepted, 5 lost before the node, 2 rejected (nonfinite 1, '
                               'duplicate 1), 1 gaps, 0 resets (from the replay)')
    assert r.period_fft_s is None and r.period_zero_crossings_s is None
    assert 'n/a (record 304 s is shorter than 1.5 Schuler periods, 7595 s)' in r.table()


def test_report_of_a_level_platform_shows_round_off_as_zero(tmp_path):
    _rest_bag(tmp_path / 'in', 120)
    assert main(['replay', str(tmp_path / 'in'), '-o', str(tmp_path / 'out'), '-q']) == 0
    r = report(tmp_path / 'out', tmp_path / 'plots')
    assert r.max_tilt < 1e-12
    rows = dict(r.rows())
    assert rows['max tilt'] == '0' or rows['max tilt'].startswith('0 (round-off')
    assert 'no tilt above round-off' in rows['dominant period (FFT)']


def test_report_reads_the_node_diagnostics(tmp_path):
    from geometry_msgs.msg import Vector3Stamped
    from gyro_platform.core.gate import COUNTERS
    from gyro_platform.ros.diagnostics import DiagnosticsSnapshot, to_message
    counters = dict.fromkeys(COUNTERS, 0)
    counters.update(accepted=500, rejected_speed=3, resets=1, gaps=2)
    snap = DiagnosticsSnapshot('/gyro_platform_node', 'schuler_pendulum', 1.0, 10, 503,
                               counters, counters, 500, 0, 0, None, 0.01, 1, 1e-16, 5.0, None)
    with BagWriter(tmp_path / 'node') as w:
        w.add_topic('/platform/tilt', 'geometry_msgs/msg/Vector3Stamped', None)
        w.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', None)
        m = Vector3Stamped()
        for i in range(10):
            m.header.stamp.sec, m.vector.x = i, 1e-3
            w.write('/platform/tilt', m, i * 10**9)
        w.write('/diagnostics', to_message(snap, m.header.stamp), 10 * 10**9)
    r = report(tmp_path / 'node', tmp_path / 'plots')
    # a node whose counters have no missing_estimated: the loss is not counted, and says so
    assert r.input_summary == ('500 accepted, lost: not counted, 3 rejected (speed 3), 2 gaps, '
                               "1 resets (from the node's last /diagnostics)")


def _holed_bag(path, holes):
    """Velocity 0 at 1 Hz for 400 s with the samples of ``holes`` (s) never written."""
    from geometry_msgs.msg import TwistStamped
    with BagWriter(path) as w:
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', None)
        m = TwistStamped()
        for s in range(400):
            if s in holes:
                continue
            m.header.stamp.sec = 100 + s
            w.write('/base/velocity', m, (100 + s) * 10**9)


def test_lost_samples_show_in_report_info_and_plots(tmp_path, capsys):
    """
    Samples lost before the node: counted, named in report and info, and shaded as spans.

    Holes of 30 s (from 50 s) and 5 s (from 200 s) in a 1 Hz stream: 35 samples never
    arrived; the spans without input are exactly from the sample before each hole to the
    one after it, in seconds from the first sample.
    """
    holes = set(range(50, 80)) | set(range(200, 205))
    _holed_bag(tmp_path / 'in', holes)
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    initial_error: [1.0e-4, 0.0, 0.0]\n'
                      '    max_step: 1.0\n    input_rate: 1.0\n')
    assert main(['replay', str(tmp_path / 'in'), '--params', str(params), '-o',
                 str(tmp_path / 'out'), '-q']) == 0
    capsys.readouterr()
    r = report(tmp_path / 'out', tmp_path / 'plots')
    assert r.lost == 35
    assert r.no_input == [(49.0, 80.0), (199.0, 205.0)]
    assert '365 accepted, 35 lost before the node, 0 rejected' in r.input_summary
    rows = dict(r.rows())
    assert rows['input lost'].startswith('35 samples of 400 (8.8 %) lost before the node')
    assert '2 spans without input on /base/velocity, 37 s in all' in rows['input lost']
    # the plot function shades exactly those spans
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    from gyro_platform.reporting.plots import mark_no_input
    fig, ax = plt.subplots()
    artists = mark_no_input(ax, r.no_input, 60.0)
    extents = [(a.get_x(), a.get_x() + a.get_width()) for a in artists]
    assert extents == [pytest.approx((49 / 60, 80 / 60)), pytest.approx((199 / 60, 205 / 60))]
    assert artists[0].get_label() == 'no input' and ax.get_legend_handles_labels()[1] == [
        'no input']
    plt.close(fig)
    # info: the missing column, a LOST line per topic, the gate's counters with the loss
    assert main(['info', str(tmp_path / 'in')]) == 0
    out = capsys.readouterr().out
    row = [line.split() for line in out.splitlines() if line.startswith('/base/velocity')][0]
    assert row[1] == '365' and row[6] == '35'
    assert re.search(r'^LOST: /base/velocity: 35 of 400 samples missing at 1 Hz, 2 spans '
                     r'without input, the longest 31\.000 s from 149\.000 s$', out, re.M), out
    assert main(['info', str(tmp_path / 'out')]) == 0
    out = capsys.readouterr().out
    assert 'input gate: 365 accepted, 35 lost before the node' in out


def test_no_input_spans_head_tail_and_nominal():
    import numpy as np
    from gyro_platform.reporting.analysis import no_input_spans
    t = np.array([10, 11, 12, 20, 21]) * 10**9
    assert no_input_spans(t) == [(12 * 10**9, 20 * 10**9)]
    # the sender's first and last stamps known: a lost head and tail are spans too
    assert no_input_spans(t, 1e9, 0, 30 * 10**9) == [
        (0, 10 * 10**9), (12 * 10**9, 20 * 10**9), (21 * 10**9, 30 * 10**9)]
    assert no_input_spans(np.arange(5) * 10**9, 1e9, 0, 4 * 10**9) == []
    assert no_input_spans(np.zeros(0, dtype=np.int64)) == []


def _tilt_bag(path, amplitude, period=SCHULER, seconds=3 * SCHULER):
    """Write a /platform/tilt record of x = amplitude sin(2πt/period) at 5 s steps."""
    from geometry_msgs.msg import Vector3Stamped
    with BagWriter(path) as w:
        w.add_topic('/platform/tilt', 'geometry_msgs/msg/Vector3Stamped', None)
        m = Vector3Stamped()
        for k in range(int(seconds / 5)):
            m.header.stamp.sec = 5 * k
            m.vector.x = amplitude * math.sin(2 * math.pi * 5 * k / period)
            w.write('/platform/tilt', m, 5 * k * 10**9)


def test_no_period_is_claimed_beyond_small_angles(tmp_path):
    """A tilt of 2 rad (115°: a tumbling pendulum) gets no period, and says why."""
    _tilt_bag(tmp_path / 'big', 2.0)
    r = report(tmp_path / 'big', tmp_path / 'plots')
    assert r.period_fft_s is None and r.period_zero_crossings_s is None
    rows = dict(r.rows())
    assert 'beyond the small-angle regime (≤ 10°)' in rows['dominant period (FFT)']
    assert 'past 90° the pendulum tumbles' in rows['dominant period (FFT)']
    # the same record at 1 mrad: the period is measured
    _tilt_bag(tmp_path / 'small', 1e-3)
    small = report(tmp_path / 'small', tmp_path / 'plots2')
    assert small.period_fft_s == pytest.approx(SCHULER, rel=1e-3)


def test_predicted_period_of_each_system_from_its_parameters():
    """2π√(I1/(lm g)): closed forms; the Schuler period for a tuned system; none for a top."""
    from gyro_platform.reporting.analysis import predicted_period
    p, why = predicted_period({'system': 'physical_pendulum', 'equatorial_inertia': 1.05 * R,
                               'polar_inertia': 1.05 * R})
    assert why == '' and p == pytest.approx(2 * math.pi * math.sqrt(1.05 * R / G), rel=1e-14)
    for system in ('schuler_pendulum', 'ins_platform', 'gyrohorizoncompass'):
        assert predicted_period({'system': system})[0] == pytest.approx(SCHULER, rel=1e-14)
    p, why = predicted_period({'system': 'lagrange_top', 'equatorial_inertia': 0.1,
                               'polar_inertia': 0.05, 'pendulosity': -0.5,
                               'spin_rate': 100.0})
    assert p is None and 'no pendulum period' in why


def test_report_states_the_predicted_period_of_the_run(replayed, tmp_path):
    r = report(replayed, tmp_path / 'plots')
    assert r.predicted_period_s == pytest.approx(SCHULER, rel=1e-14)
    assert dict(r.rows())['predicted period 2π√(I1/(lm g))'] == \
        '84.39 min (5063 s) (schuler_pendulum)'
    assert r.period_fft_s == pytest.approx(r.predicted_period_s, rel=0.01)


def test_report_says_the_defaults_the_replay_assumed(tmp_path):
    """A bag without fixes: the replay's latitude default reaches the report's table."""
    _rest_bag(tmp_path / 'in', 30)
    assert main(['replay', str(tmp_path / 'in'), '-o', str(tmp_path / 'out'), '-q']) == 0
    r = report(tmp_path / 'out', tmp_path / 'plots')
    assumed = [value for name, value in r.rows() if name == 'default assumed']
    assert any('initial_latitude' in line for line in assumed), r.table()
    assert not [name for name, _ in r.rows() if name == 'not simulated']
