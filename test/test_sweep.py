"""gyro-platform sweep: table on stdout, a PNG of the spread, one-line errors."""
import math

from gyro_platform import simulate
from gyro_platform.cli import main
from gyro_platform.core.scenarios import make_scenario, sample_scenario
import numpy as np
import pytest


def test_tuning_ratio_sweep_writes_plot(tmp_path, capsys):
    out = tmp_path / 'sweep.png'
    assert main(['sweep', '--scenario', 'circle', '--duration', '20', '--rate', '20',
                 '--parameter', 'tuning_ratio', '--values', '0.5', '1.5', '5',
                 '-o', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'I1/(lm R)' in text and 'members: 5' in text
    rows = [line.split() for line in text.splitlines() if line.strip()[:1].isdigit()]
    assert len(rows) == 5
    assert [float(r[0]) for r in rows] == [0.5, 0.75, 1.0, 1.25, 1.5]
    tilt = [float(r[1]) for r in rows]
    # From rest on its ideal motion, the Schuler-tuned member (ratio 1) stays level to round-off;
    # the detuned ones are tilted by the circling base, more the further from tuning.
    assert tilt[2] < 1e-12
    assert min(tilt[0], tilt[1], tilt[3], tilt[4]) > 1e-9
    assert tilt[0] > tilt[1] and tilt[4] > tilt[3]
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_monte_carlo(tmp_path, capsys):
    """Each row is the member's own simulate(): max tilt, when, final tilt (6 digits)."""
    out = tmp_path / 'mc.png'
    assert main(['sweep', '--scenario', 'ship', '--duration', '10', '--rate', '10',
                 '--monte-carlo', '8', '--seed', '3', '--tilt-sigma', '1e-3', '-o',
                 str(out)]) == 0
    text = capsys.readouterr().out
    assert 'members: 8' in text
    rows = [[float(x) for x in line.split()] for line in text.splitlines()
            if line.strip()[:1].isdigit()]
    tilts = np.zeros((8, 3))
    tilts[:, :2] = np.random.default_rng(3).normal(0.0, 1e-3, (8, 2))
    motion = sample_scenario(make_scenario('ship'), np.arange(101) / 10.0)
    expected = []
    for tilt in tilts:
        res = simulate({'system': 'schuler_pendulum', 'initial_error': tilt.tolist()},
                       motion['t'], motion['velocity'], motion['acceleration'])
        expected.append((math.hypot(*tilt[:2]), res.tilt.max(),
                         motion['t'][np.argmax(res.tilt)], res.tilt[-1]))
    assert len(rows) == 8
    for row, want in zip(rows, sorted(expected)):
        assert row == pytest.approx(want, rel=1e-5, abs=1e-12)
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_errors_are_one_line(tmp_path, capsys):
    out = tmp_path / 'x.png'
    out.write_bytes(b'keep')
    assert main(['sweep', '--monte-carlo', '2', '-o', str(out)]) == 2
    assert out.read_bytes() == b'keep'
    assert main(['sweep', '-o', str(tmp_path / 'y.png')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith('gyro-platform: error:') for e in err)
    with pytest.raises(SystemExit):
        main(['sweep', '--scenario', 'nowhere'])
