"""Truncated and corrupt input gives one-line errors; `bag repair` rebuilds a readable bag."""
import os
import subprocess
import sys

from gyro_platform.bag.reader import BagReader, BagReadError
from gyro_platform.bag.repair import repair_bag
from gyro_platform.cli import main
from mcap.reader import make_reader
import pytest
from rosbags.rosbag2 import Reader
from test_bag_writer import write_demo_bag


@pytest.fixture
def demo(tmp_path):
    bag = tmp_path / 'demo'
    write_demo_bag(bag, n=3000)   # 3600 messages, several 64 KiB chunks
    return bag


def truncate_like_a_kill(bag, fraction):
    """Cut the .mcap (no footer) and drop metadata.yaml, as a SIGKILLed recorder leaves it."""
    path = bag / f'{bag.name}_0.mcap'
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * fraction)])
    (bag / 'metadata.yaml').unlink()
    return path, data


def test_missing_input_is_one_line():
    with pytest.raises(BagReadError) as err:
        BagReader('/nonexistent/bag')
    assert str(err.value) == 'no such bag: /nonexistent/bag'


def test_not_a_bag(tmp_path):
    (tmp_path / 'x.mcap').write_bytes(b'hello world, not mcap at all' * 10)
    with pytest.raises(BagReadError, match='not an MCAP file'):
        BagReader(tmp_path / 'x.mcap')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagReadError, match='not a bag'):
        BagReader(tmp_path / 'empty')


def test_truncated_input_is_a_clear_error(demo):
    truncate_like_a_kill(demo, 0.6)
    with pytest.raises(BagReadError) as err:
        BagReader(demo)
    text = str(err.value)
    assert '\n' not in text and 'truncated' in text and 'gyro-platform bag repair' in text


def test_corrupt_chunk_is_a_clear_error_and_repair_skips_it(demo):
    path = demo / 'demo_0.mcap'
    with open(path, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 3
    data = bytearray(path.read_bytes())
    victim = chunks[1]
    with open(path, 'rb') as f:
        victim_count = sum(1 for _, _, m in make_reader(f).iter_messages()
                           if victim.message_start_time <= m.log_time <= victim.message_end_time)
    # flip bytes inside the compressed payload of the second chunk
    mid = victim.chunk_start_offset + victim.chunk_length // 2
    data[mid:mid + 16] = bytes(b ^ 0xFF for b in data[mid:mid + 16])
    path.write_bytes(bytes(data))
    with pytest.raises(BagReadError) as err:
        for _ in BagReader(demo).raw_messages():
            pass
    assert '\n' not in str(err.value) and 'corrupt' in str(err.value)
    # footer intact but a chunk damaged: repair skips that chunk and keeps all the others
    (result,) = repair_bag(demo)
    assert result.repaired and result.skipped_chunks == 1
    assert result.kept_as == str(path) + '.corrupt'
    msgs = list(BagReader(demo).raw_messages())
    assert len(msgs) == 3600 - victim_count


def test_repair_after_truncation(demo):
    path, original = truncate_like_a_kill(demo, 0.6)
    truncated = path.read_bytes()
    (result,) = repair_bag(demo)
    assert result.repaired and result.kept_as == str(path) + '.truncated'
    assert open(result.kept_as, 'rb').read() == truncated      # never destroy data
    assert 0 < result.messages < 3600
    # every message of the intact chunks is back, in order, and rosbags reads the bag
    with Reader(demo) as reader:
        assert reader.message_count == result.messages
        stamps = [t for _, t, _ in reader.messages()]
    assert stamps == sorted(stamps)
    msgs = list(BagReader(demo).messages(['/base/velocity']))
    assert [m[3].twist.linear.x for m in msgs] == [float(i) for i in range(len(msgs))]
    # loss bounded by what was cut: at most one 64 KiB chunk beyond the cut
    assert len(msgs) >= 0.6 * 3000 - 1200


def test_cli_info_and_repair(demo, capsys):
    assert main(['info', str(demo)]) == 0
    out = capsys.readouterr().out
    assert '/base/velocity' in out and '3000' in out and 'geometry_msgs/msg/TwistStamped' in out
    assert 'duration:  29.990 s' in out
    truncate_like_a_kill(demo, 0.5)
    with pytest.raises(SystemExit) as exit_info:
        main(['info', str(demo)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'gyro-platform bag repair' in err
    assert main(['bag', 'repair', str(demo)]) == 0
    out = capsys.readouterr().out
    assert 'recovered' in out and '.truncated' in out
    assert main(['info', str(demo)]) == 0
    capsys.readouterr()
    # repairing again changes nothing: no file is rebuilt or rewritten
    before = {f: (demo / f).read_bytes() for f in os.listdir(demo)}
    assert main(['bag', 'repair', str(demo)]) == 0
    out = capsys.readouterr().out
    assert out.count('nothing to repair') == 2, out     # the .mcap and metadata.yaml
    assert {f: (demo / f).read_bytes() for f in os.listdir(demo)} == before
    assert sorted(before) == ['demo_0.mcap', 'demo_0.mcap.truncated', 'metadata.yaml']


@pytest.mark.parametrize('argv', [['--help'], ['info', '--help'], ['bag', '--help'],
                                  ['bag', 'repair', '--help'], ['replay', '--help'],
                                  ['report', '--help']])
def test_every_subcommand_has_help(argv):
    proc = subprocess.run([sys.executable, '-m', 'gyro_platform.cli'] + argv,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert 'usage: gyro-platform' in proc.stdout
