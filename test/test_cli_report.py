"""`gyro-platform report`: the Schuler period found in a replayed oscillation, PNG plots."""
import math

from gyro_platform.bag.writer import BagWriter
from gyro_platform.cli import main
from gyro_platform.report import fft_period, report, zero_crossing_period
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
