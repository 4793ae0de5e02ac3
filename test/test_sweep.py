"""gyro-platform sweep: a campaign directory under bags/, its plots, a table, one-line errors."""
import csv
import math
import os
import re
import subprocess
import sys

from gyro_platform import simulate
from gyro_platform.cli import main
from gyro_platform.core.scenarios import make_scenario, sample_scenario
from gyro_platform.units import tilt_unit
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


def _cli(*args, cwd):
    exe = os.path.join(os.path.dirname(sys.executable), 'gyro-platform')
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=120, cwd=cwd)


# (arguments, what the one line must say): each would hang, allocate terabytes or raise
REFUSED = [
    (['--monte-carlo', '1000000000'],
     "parameter '--monte-carlo': 1000000000 members need about 238 GiB of memory"),
    (['--monte-carlo', '4', '--duration', '1e12'],
     "parameter '--duration': got 1000000000000.0, allowed: a finite float in [0, 1e+09]"),
    (['--monte-carlo', '4', '--duration', '1e9'],
     "parameter '--duration': 100000000001 samples (1e+09 s at 100 Hz) for 1 x a batch of 4 "
     'members need about'),
    (['--monte-carlo', '4', '--rate', '1e9'],
     "parameter '--rate': got 1000000000.0, allowed: a finite float in (0, 100000]"),
    (['--parameter', 'tuning_ratio', '--values', '0.01', '0.1', 'inf'],
     "parameter '--values': COUNT must be a positive integer, got inf"),
    (['--parameter', 'tuning_ratio', '--values', '0.01', 'inf', '3'],
     "parameter 'tuning_ratio': got inf, allowed: a finite float in (0, 1e+06]"),
    (['--parameter', 'gravity', '--values', '-1', '9.81', '3'],
     "parameter 'gravity': got -1.0, allowed: "),
    (['--monte-carlo', '4', '--tilt-sigma', '-1'],
     "parameter '--tilt-sigma': got -1.0, allowed: a finite float in [0, 3.14159]"),
    (['--monte-carlo', '4', '--seed', '-1'],
     "parameter '--seed': got -1, allowed: a finite int in [0, 9.0072e+15]"),
    (['--monte-carlo', '4', '--batch-size', '0'],
     "parameter '--batch-size': got 0, allowed: a finite int in [1, 2.14748e+09]"),
    (['--monte-carlo', '4', '--workers', '100000'],
     "parameter '--workers': got 100000, allowed: a finite int in [0, 256]"),
]


def test_sizes_and_options_are_checked_before_anything_runs(tmp_path):
    """Subprocess runs: exit 2, one line naming the option and the number, no traceback."""
    for args, want in REFUSED:
        done = _cli('sweep', *args, '-o', str(tmp_path / 'out'), cwd=tmp_path)
        assert done.returncode == 2, (args, done.stdout, done.stderr)
        assert done.stderr.count('\n') == 1 and 'Traceback' not in done.stderr, done.stderr
        assert done.stderr.startswith('gyro-platform: error: ' + want), (want, done.stderr)
        assert not (tmp_path / 'out').exists() and not (tmp_path / 'bags').exists()


def test_the_table_and_the_files_use_the_name_swept(tmp_path, capsys):
    """tuning_ratio swept: the table, the plot label and swept.csv say tuning_ratio."""
    out = tmp_path / 'tr'
    assert main(['sweep', '--scenario', 'circle', '--duration', '10', '--rate', '10',
                 '--parameter', 'tuning_ratio', '--values', '0.5', '1.5', '3',
                 '-o', str(out)]) == 0
    text = capsys.readouterr().out
    assert re.search(r'^ *tuning_ratio I1/\(lm R\) +max tilt/rad', text, re.M), text
    with open(out / 'swept.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ['member', 'tuning_ratio', 'max_tilt_rad', 'max_tilt_time_s',
                             'final_tilt_rad']
    assert [float(r['tuning_ratio']) for r in rows] == [0.5, 1.0, 1.5]
    summary = np.loadtxt(out / 'summary.csv', delimiter=',', skiprows=1)
    assert [float(r['max_tilt_rad']) for r in rows] == list(summary[:, -7])
