"""Error budgets (``gyro-platform budget``): contributions against closed forms, and the CLI."""
from __future__ import annotations

import csv
import math
import os

from gyro_platform.cli import main
from gyro_platform.core.campaign_batches import BaseMotion
from gyro_platform.core.error_budget import error_budget
import numpy as np
import pytest

R, G = 6_371_000.0, 9.81
NU = math.sqrt(G / R)
T_S = 2.0 * math.pi / NU


def at_rest(duration: float, dt: float) -> BaseMotion:
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    return BaseMotion(t, np.zeros((len(t), 3)), np.zeros((len(t), 3)))


def test_contributions_are_the_closed_forms():
    """
    Each source's contribution is its closed form.

    ins_platform at rest, non-rotating: a drift ε gives (ε/ν) sin νt, a torque L (an
    accelerometer bias L/lm) gives (L/(lm g))(1 - cos νt); each source's max and RMS over a
    Schuler period (sampled every 0.5 s, so the peaks are hit within 1e-6) match them.
    """
    eps, torque = 1e-7, 2e-5
    params = {'system': 'ins_platform', 'earth_rate': 0.0, 'max_step': 0.5,
              'drift_rate': [eps, 0.0, 0.0], 'disturbance_torque': [0.0, torque, 0.0]}
    motion = at_rest(T_S, 0.5)
    budget = error_budget(params, motion)
    parts = {p.source: p for p in budget.parts}
    assert list(parts) == ['torque', 'drift']
    assert parts['drift'].tilt_max == pytest.approx(eps / NU, rel=1e-6)
    assert parts['drift'].tilt_rms == pytest.approx(eps / NU / math.sqrt(2), rel=1e-3)
    assert parts['torque'].tilt_max == pytest.approx(2 * torque / G, rel=1e-6)
    assert parts['torque'].tilt_rms == pytest.approx(torque / G * math.sqrt(1.5), rel=1e-3)
    assert budget.ideal_tilt_max == 0.0
    assert budget.root_sum_square('tilt_max') == pytest.approx(
        math.hypot(eps / NU, 2 * torque / G), rel=1e-6)
    # at right angles (x tilt, y tilt), the two add as vectors: the total's tilt is their norm
    t = motion.t
    expected = np.hypot(eps / NU * np.sin(NU * t), torque / G * (1 - np.cos(NU * t)))
    assert np.max(np.abs(budget.total.tilt - expected)) <= 1e-6 * expected.max()


def test_a_random_source_is_the_same_alone_and_with_the_others():
    """
    The random source's realisation is the same alone and with the others.

    A drift about z and an angle random walk: the azimuth errors add (linear regime), so the
    all-sources azimuth equals the sum of the parts' to 1e-9 of its size: the white drift's
    realisation is the same alone and together.
    """
    params = {'system': 'ins_platform', 'earth_rate': 0.0, 'max_step': 1.0,
              'drift_rate': [0.0, 0.0, 1e-7], 'drift_noise_density': 1e-6, 'noise_seed': 5}
    budget = error_budget(params, at_rest(3000.0, 10.0))
    summed = sum(p.azimuth for p in budget.parts)
    assert np.max(np.abs(budget.total.azimuth - summed)) <= 1e-9 * np.max(np.abs(summed))
    assert np.std(budget.parts[1].azimuth) > 0                 # the noise did something


def test_budget_command(tmp_path, capsys):
    params = tmp_path / 'errors.yaml'
    params.write_text('gyro_platform_node:\n  ros__parameters:\n    system: ins_platform\n'
                      '    initial_latitude: 45.0\n    max_step: 0.1\n'
                      '    drift_rate: [4.848137e-8, 0.0, 4.848137e-8]\n'
                      '    drift_noise_density: 5.817764e-7\n    noise_seed: 1\n')
    out = tmp_path / 'budget'
    assert main(['budget', '--params', str(params), '--scenario', 'ship', '--duration', '600',
                 '--rate', '5', '-o', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'constant gyro drift' in text and 'root-sum-square' in text and 'all sources' in text
    with open(out / 'budget.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert [r['source'] for r in rows] == ['drift', 'drift_noise', 'rss', 'all']
    assert all(float(r['tilt_max_rad']) > 0 for r in rows)
    assert os.path.getsize(out / 'budget.png') > 10_000
    # never overwrites, and a file without error sources is a one-line error
    with pytest.raises(SystemExit) as end:
        main(['budget', '--params', str(params), '--duration', '60', '-o', str(out)])
    assert end.value.code == 2 and 'already exists' in capsys.readouterr().err
    plain = tmp_path / 'plain.yaml'
    plain.write_text('gyro_platform_node:\n  ros__parameters:\n    system: ins_platform\n')
    with pytest.raises(SystemExit) as end:
        main(['budget', '--params', str(plain), '--duration', '60', '-o',
              str(tmp_path / 'b2')])
    err = capsys.readouterr().err
    assert end.value.code == 2 and err.count('\n') == 1 and 'error source' in err


ERRORS = ('gyro_platform_node:\n  ros__parameters:\n    system: ins_platform\n'
          '    initial_latitude: 45.0\n    max_step: 0.1\n'
          '    drift_rate: [4.848137e-8, 0.0, 4.848137e-8]\n'
          '    drift_noise_density: 5.817764e-7\n    noise_seed: 1\n')


def test_one_unit_per_quantity_in_the_table_and_the_plot(tmp_path):
    """Tilt in one unit, azimuth in one, the same in every column, row and plot panel."""
    from gyro_platform.reporting.budget_tables import table, units
    from gyro_platform.reporting.plots import plot_budget as plot
    budget = error_budget({'system': 'ins_platform', 'earth_rate': 0.0, 'max_step': 1.0,
                           'drift_rate': [1e-7, 0.0, 1e-5]}, at_rest(3000.0, 10.0))
    u = units(budget)
    # 1e-5 rad/s for 3000 s about z: 0.03 rad of azimuth (arcmin... deg); the tilt far less
    assert u['azimuth'][0] == 'deg' and u['tilt'][0] != u['azimuth'][0]
    text = table(budget, 'ins_platform', 3000.0)
    assert f"tilt in {u['tilt'][0]}, azimuth error in {u['azimuth'][0]}" in text
    assert text.splitlines()[2].split() == [f"[{u['tilt'][0]}]"] * 2 + [
        f"[{u['azimuth'][0]}]"] * 2
    labels = plot(budget, str(tmp_path / 'b.png'))
    assert labels == [f"tilt [{u['tilt'][0]}]", f"azimuth error [{u['azimuth'][0]}]"]
    # the numbers are in those units: the all-sources azimuth max, 0.03 rad, in degrees
    total = [line for line in text.splitlines() if line.startswith('all ')][0].split()
    assert float(total[3]) == pytest.approx(math.degrees(budget.total.azimuth_max), rel=1e-3)


def test_budget_sizes_are_checked_before_anything_runs(tmp_path):
    """``--duration 1e9`` (10^10 samples) and ``--rate 1e9``: one line, exit 2, in seconds."""
    import subprocess
    import sys
    params = tmp_path / 'errors.yaml'
    params.write_text(ERRORS)
    exe = os.path.join(os.path.dirname(sys.executable), 'gyro-platform')
    for args, want in ((['--duration', '1e9'], "parameter '--duration': 10000000001 samples "
                        '(1e+09 s at 10 Hz) for 4 runs (each error source alone, all '
                        'together, none) need about'),
                       (['--rate', '1e9'], "parameter '--rate': got 1000000000.0, allowed: "
                        'a finite float in (0, 100000]')):
        done = subprocess.run([exe, 'budget', '--params', str(params), *args, '-o',
                               str(tmp_path / 'out')], capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 2, done.stderr
        assert done.stderr.count('\n') == 1 and 'Traceback' not in done.stderr, done.stderr
        assert done.stderr.startswith('gyro-platform: error: ' + want), done.stderr
        assert 'shorten --duration or lower --rate' in done.stderr or '--rate' in args
        assert not (tmp_path / 'out').exists()
