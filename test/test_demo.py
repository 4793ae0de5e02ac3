"""
``make demo``, shortened: the node and base_motion live, the summary, the next commands.

The real demo runs two Schuler periods (about 100 s of wall time); this one runs 0.06 of a
period at 50 times real time (about 6 s plus start-up), which exercises every step: the
processes, the recording, the detuned replay, the byte-for-byte check, the plots, the
``bags/demo_latest`` link and the three commands it prints, which are then run as printed.
"""
import math
import os
import re
import shlex
import subprocess
import sys

from conftest import child_env
from gyro_platform.cli import main
import pytest


@pytest.fixture(scope='module')
def demo(tmp_path_factory, ros_domain_id):
    """Run the short demo in a fresh folder; (folder, its stdout)."""
    cwd = tmp_path_factory.mktemp('demo')
    done = subprocess.run([sys.executable, '-m', 'gyro_platform.demo', '--periods', '0.06',
                           '--time-scale', '50'], cwd=cwd, env=child_env(ros_domain_id),
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return cwd, done.stdout


def test_demo_summary_side_by_side(demo):
    _, out = demo
    samples = math.ceil(0.06 * 5063.48) * 5 + 1          # ceil(0.06 T_S) s at 5 Hz, + 1
    assert re.search(r'^max tilt +3\.438 arcmin +\S+ arcmin$', out, re.M), out
    assert re.search(r'^system +schuler_pendulum +physical_pendulum$', out, re.M)
    assert re.search(r'^predicted 2π√\(I1/\(lm g\)\) +84\.39 min \(5063 s\) +86\.48 min', out,
                     re.M)
    # 304 s: shorter than the estimators need, and the summary says so
    assert 'n/a (record 304 s is shorter than 1.5 Schuler periods, 7595 s)' in out
    sent, simulated = map(int, re.search(r'samples: (\d+) published by base_motion, (\d+) '
                                         'simulated by the node', out).groups())
    assert sent == samples
    assert simulated >= 0.99 * sent        # best effort: a stalled machine may drop a few
    assert re.search(rf'^accepted/rejected/gaps/resets +{simulated} / 0 / 0 / 0 +'
                     rf'{simulated} / 0 / 0 / 0$', out, re.M), out
    assert 'node outputs vs a replay of the recorded inputs: byte-identical' in out


def test_demo_leaves_bags_plots_and_a_latest_link(demo):
    cwd, out = demo
    bag = re.search(r'^bag: +(\S+) +the node\'s recording \(also bags/demo_latest\)$', out,
                    re.M).group(1)
    assert os.path.realpath(cwd / 'bags' / 'demo_latest') == os.path.realpath(cwd / bag)
    assert os.path.isfile(cwd / bag / 'metadata.yaml')
    assert os.path.isfile(cwd / (bag + '_detuned') / 'metadata.yaml')
    plots = sorted(os.listdir(cwd / (bag + '_report')))
    assert plots == ['error_angles.png', 'tilt.png', 'track.png', 'tuned_vs_detuned.png']


def test_demo_next_commands_run_as_printed(demo, monkeypatch, capsys):
    cwd, out = demo
    lines = out[out.index('next, try'):].splitlines()[1:]
    commands = [shlex.split(line) for line in lines if line.startswith('  gyro-platform ')]
    assert [c[1] for c in commands] == ['info', 'replay', 'report']
    monkeypatch.chdir(cwd)
    for args in commands:
        assert main(args[1:]) == 0, args
    printed = capsys.readouterr().out
    assert re.search(r'^/base/velocity +\d+ +5\.000  stamps', printed, re.M)
    assert 'plot: ' in printed


def test_demo_says_any_loss_in_its_first_summary_line(demo):
    """The first line after the run: all samples arrived, or how many were lost and where."""
    _, out = demo
    lines = out.splitlines()
    heads = ('demo: all ', 'demo: LOST ')
    first = next(i for i, line in enumerate(lines) if line.startswith(heads))
    assert first < next(i for i, line in enumerate(lines) if line.startswith('system '))
    sent, simulated = map(int, re.search(r'samples: (\d+) published by base_motion, (\d+) '
                                         'simulated by the node', out).groups())
    if simulated == sent:
        assert lines[first] == f'demo: all {sent} samples reached the node (none lost)'
    else:
        assert lines[first].startswith(f'demo: LOST {sent - simulated} of {sent} samples')
        assert 'shaded in the plots' in lines[first]
    assert re.search(r'^lost between stamps \(gate\) +\d+ +\d+$', out, re.M), out
