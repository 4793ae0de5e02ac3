"""`gyro-platform info`: rates from the header stamps, times as ISO 8601 and seconds."""
import os
import re
import subprocess
import sys

from gyro_platform.bag.writer import BagWriter, INCOMPLETE_KEY
from gyro_platform.bag_info import has_header, iso
from gyro_platform.cli import main
import pytest

T0 = 1_750_000_000          # s, 2025-06-15T15:06:40Z


def _bag(path, incomplete=None):
    """100 Hz velocity stamps with a 1 s gap, logged 5 times faster; a 10 Hz String topic."""
    from geometry_msgs.msg import TwistStamped
    from std_msgs.msg import String
    with BagWriter(path) as w:
        if incomplete:
            w.custom_data[INCOMPLETE_KEY] = incomplete
        w.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped', None)
        w.add_topic('/note', 'std_msgs/msg/String', None)
        m = TwistStamped()
        stamps = [k * 10_000_000 for k in range(200)] + \
                 [3_000_000_000 + k * 10_000_000 for k in range(100)]
        for i, ns in enumerate(stamps):
            m.header.stamp.sec, m.header.stamp.nanosec = T0 + ns // 10**9, ns % 10**9
            w.write('/base/velocity', m, T0 * 10**9 + i * 2_000_000)   # 5x real time
        for k in range(7):
            w.write('/note', String(data='x'), T0 * 10**9 + k * 100_000_000)


def _rows(out):
    rows = {}
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[0].startswith('/'):
            rows[parts[0]] = parts
    return rows


def test_rates_come_from_the_stamps_and_fall_back_to_log_time(tmp_path, capsys):
    _bag(tmp_path / 'b')
    assert main(['info', str(tmp_path / 'b')]) == 0
    out = capsys.readouterr().out
    rows = _rows(out)
    # 300 messages over 0.6 s of log time would be 498 Hz; the stamps say 100 Hz
    assert rows['/base/velocity'][1:4] == ['300', '100.000', 'stamps']
    assert float(rows['/base/velocity'][5]) == pytest.approx(3.99)   # span of the stamps
    assert float(rows['/base/velocity'][4]) == pytest.approx(T0)     # first stamp, s
    assert rows['/note'][1:5] == ['7', '10.000', 'log', 'time']
    assert re.search(r'^start: +2025-06-15T15:06:40\.000Z +\(1750000000\.000 s\)', out, re.M)
    assert re.search(r'^end: +2025-06-15T15:06:40\.600Z +\(1750000000\.600 s\)', out, re.M)
    assert 'INCOMPLETE' not in out


def test_incomplete_bag_is_flagged_first(tmp_path, capsys):
    _bag(tmp_path / 'b', incomplete='interrupted after 10 of 20 input messages')
    assert main(['info', str(tmp_path / 'b')]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith('INCOMPLETE BAG: interrupted after 10 of 20 input messages')


def test_header_detection_and_iso():
    assert has_header('ros2msg', b'# comment\n\nstd_msgs/Header header # stamp\nTwist twist\n')
    assert not has_header('ros2msg', b'string data\n')
    assert not has_header('ros2idl', b'std_msgs/Header header\n')
    assert iso(0) == '1970-01-01T00:00:00.000Z'
    assert iso(1_750_000_000_123_456_789) == '2025-06-15T15:06:40.123Z'


def test_a_closed_pipe_ends_quietly(tmp_path):
    """``gyro-platform info BAG | head``: the reader is gone; no traceback, no error, 141."""
    _bag(tmp_path / 'b')
    read_end, write_end = os.pipe()
    os.close(read_end)                      # every write of the command fails with EPIPE
    try:
        done = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'gyro-platform'),
                               'info', str(tmp_path / 'b')], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert done.returncode == 141, done.stderr
    assert done.stderr == ''


def test_version_is_the_package_version():
    """``gyro-platform --version``: package.xml's version (setup.py reads it from there)."""
    import gyro_platform
    root = os.path.join(os.path.dirname(__file__), '..')
    with open(os.path.join(root, 'package.xml'), encoding='utf-8') as f:
        version = re.search(r'<version>([^<]+)</version>', f.read()).group(1)
    done = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'gyro-platform'),
                           '--version'], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout == f'gyro-platform {version}\n'
    assert gyro_platform.__version__ == version


def test_progress_bars_on_a_terminal_and_lines_for_the_first_compile(capsys):
    """A tqdm bar on a terminal's stderr; the compile's groups as lines elsewhere."""
    import io
    from gyro_platform.progress import ProgressBar
    from gyro_platform.warm import KERNELS, warm

    class Terminal(io.StringIO):
        def isatty(self):
            return True
    term = Terminal()
    with ProgressBar(4, 'sweep', 'batch', stream=term) as bar:
        bar.done(1, 4)
        bar.done(4, 4)
    assert 'sweep: 100%' in term.getvalue() and '4/4' in term.getvalue()
    plain = io.StringIO()
    with ProgressBar(4, 'sweep', stream=plain) as bar:
        bar.done(4, 4)
    assert plain.getvalue() == ''                # not a terminal, no lines asked: quiet
    assert warm(progress=True) > 0
    err = capsys.readouterr().err.splitlines()
    assert err == [f'compiling numba kernels: {i + 1}/{len(KERNELS)} {label}'
                   for i, (label, _) in enumerate(KERNELS)]
