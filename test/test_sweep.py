"""gyro-platform sweep: a campaign directory under bags/, its plots, a table, one-line errors."""
import math
import os

from gyro_platform import simulate
from gyro_platform.cli import main
from gyro_platform.commands.sweep import tilt_unit
from gyro_platform.core.scenarios import make_scenario, sample_scenario
import numpy as np
import pytest


PNG = b'\x89PNG\r\n\x1a\n'


def test_tuning_ratio_sweep_writes_plot(tmp_path, capsys):
    out = tmp_path / 'sweep'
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
    assert (out / 'max_tilt.png').read_bytes()[:8] == PNG
    assert (out / 'envelope.png').read_bytes()[:8] == PNG
    summary = np.loadtxt(out / 'summary.csv', delimiter=',', skiprows=1)
    assert summary.shape[0] == 5


def test_monte_carlo(tmp_path, capsys):
    """Each row is the member's own simulate(): max tilt, when, final tilt (6 digits)."""
    out = tmp_path / 'mc'
    assert main(['sweep', '--scenario', 'ship', '--duration', '10', '--rate', '10',
                 '--monte-carlo', '8', '--seed', '3', '--tilt-sigma', '1e-3', '-o',
                 str(out), '--batch-size', '3']) == 0
    text = capsys.readouterr().out
    assert 'members: 8' in text
    rows = [[float(x) for x in line.split()] for line in text.splitlines()
            if line.strip()[:1].isdigit()]
    assert 'batches run on this process' in text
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
    assert (out / 'envelope.png').read_bytes()[:8] == PNG
    assert len(os.listdir(out / 'batches')) == 3
    # the envelope is the members' tilt over time: at t = 0 every member has its initial tilt
    env = np.loadtxt(out / 'envelope.csv', delimiter=',', skiprows=1)
    initial = np.hypot(tilts[:, 0], tilts[:, 1])
    assert env[0, 0] == 0.0 and env[-1, 0] == 10.0
    assert env[0, 4] == pytest.approx(initial.min(), rel=1e-12)
    assert env[0, -1] == pytest.approx(initial.max(), rel=1e-12)


def test_runs_in_order_get_fresh_directories_under_bags(tmp_path, capsys, monkeypatch):
    """The README's commands, run one after the other: nothing refused, nothing overwritten."""
    monkeypatch.chdir(tmp_path)
    mc = ['sweep', '--monte-carlo', '20', '--duration', '5', '--rate', '10']
    sweep = ['sweep', '--parameter', 'tuning_ratio', '--values', '0.8', '1.2', '3',
             '--duration', '5', '--rate', '10']
    for argv in (mc, sweep, mc):
        assert main(argv) == 0
    made = sorted(os.listdir(tmp_path / 'bags'))
    assert len(made) == 3 and all(name.startswith('sweep_') for name in made)
    assert os.listdir(tmp_path) == ['bags']   # no plot in the working directory
    for name in made:
        assert (tmp_path / 'bags' / name / 'envelope.png').read_bytes()[:8] == PNG
    capsys.readouterr()


def test_two_local_workers(tmp_path, capsys):
    out = tmp_path / 'dask'
    assert main(['sweep', '--monte-carlo', '130', '--duration', '20', '--rate', '10',
                 '--batch-size', '40', '--workers', '2', '-o', str(out)]) == 0
    text = capsys.readouterr().out
    assert '4 batches run on 2 local workers' in text and 'members: 130' in text
    assert (out / 'envelope.png').read_bytes()[:8] == PNG
    assert len(np.loadtxt(out / 'summary.csv', delimiter=',', skiprows=1)) == 130
    # run again: the campaign is there, nothing to do
    assert main(['sweep', '--monte-carlo', '130', '--duration', '20', '--rate', '10',
                 '--batch-size', '40', '-o', str(out)]) == 0
    assert '0 batches run on this process, 4 already done' in capsys.readouterr().out


def test_tilt_units_follow_the_magnitude():
    assert tilt_unit(1e-5)[0] == 'arcsec'
    assert tilt_unit(1e-3)[0] == 'arcmin'
    assert tilt_unit(0.1) == ('deg', math.radians(1.0))


def test_errors_are_one_line(tmp_path, capsys):
    out = tmp_path / 'x.png'
    out.write_bytes(b'keep')
    assert main(['sweep', '--monte-carlo', '2', '-o', str(out)]) == 2
    assert out.read_bytes() == b'keep'
    assert main(['sweep', '-o', str(tmp_path / 'y')]) == 2
    assert main(['sweep', '--monte-carlo', '2', '--duration', '5', '--rate', '10', '-o',
                 str(tmp_path / 'y')]) == 0
    assert main(['sweep', '--monte-carlo', '3', '--duration', '5', '--rate', '10', '-o',
                 str(tmp_path / 'y')]) == 2   # another campaign's directory: refused
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith('gyro-platform: error:') for e in err)
    assert 'other inputs (members)' in err[2]
    with pytest.raises(SystemExit):
        main(['sweep', '--scenario', 'nowhere'])
