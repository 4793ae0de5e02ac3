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


def _cli(*argv, timeout=120):
    """Run the installed command in a process of its own: a hang is a timeout, not a stall."""
    return subprocess.run([os.path.join(os.path.dirname(sys.executable), 'gyro-platform'),
                           *map(str, argv)], capture_output=True, text=True, timeout=timeout)


def test_what_is_not_a_regular_file_is_refused_unchanged(demo, tmp_path):
    """A .mcap that is a symlink to /dev/zero, or a FIFO: one line, exit 2, nothing moved."""
    mcap = demo / 'demo_0.mcap'
    mcap.unlink()
    os.symlink('/dev/zero', mcap)
    before = sorted(os.listdir(demo))
    commands = (('bag', 'repair', demo), ('info', demo), ('replay', demo, '-o', tmp_path / 'o'))
    for argv in commands:
        done = _cli(*argv)
        assert done.returncode == 2 and done.stderr.count('\n') == 1, done.stderr
        assert f'{mcap} is a device or socket, not a regular file: not a bag file' in \
            done.stderr
    assert sorted(os.listdir(demo)) == before and not (tmp_path / 'o').exists()
    fifo = tmp_path / 'pipe.mcap'
    os.mkfifo(fifo)                          # no writer: an open would block forever
    for argv in (('bag', 'repair', fifo), ('info', fifo)):
        done = _cli(*argv)
        assert done.returncode == 2 and \
            f'{fifo} is a named pipe (FIFO), not a regular file' in done.stderr


def test_a_folder_of_two_copies_is_repaired_file_by_file(demo):
    """Two copies of one truncated .mcap (and a hard link of it): each rebuilt, all listed."""
    path, _ = truncate_like_a_kill(demo, 0.6)
    copy = demo / 'demo_1.mcap'
    copy.write_bytes(path.read_bytes())
    os.link(path, demo / 'linked.mcap')
    done = _cli('bag', 'repair', demo)
    assert done.returncode == 0, done.stderr
    recovered = [int(w) for line in done.stdout.splitlines() if 'recovered' in line
                 for w in line.split()[1:2]]
    assert len(recovered) == 3 and len(set(recovered)) == 1
    info = BagReader(demo).info()
    names = sorted(os.path.basename(f) for f in info.files)
    assert names == ['demo_0.mcap', 'demo_1.mcap', 'linked.mcap']
    assert info.message_count == 3 * recovered[0]


def test_repair_keeps_the_marks_and_counts_what_it_lost(tmp_path):
    """custom_data survives a rebuild (an incomplete mark stays); lost messages are counted."""
    from gyro_platform.bag.writer import BagWriter, INCOMPLETE_KEY, REPAIRED_KEY
    import yaml
    bag = tmp_path / 'b'
    w = BagWriter(bag, chunk_size=4096)
    w.add_topic('/notes', 'std_msgs/msg/String')
    from std_msgs.msg import String
    for i in range(2000):
        w.write('/notes', String(data=f'note {i}'), 1_000_000_000 + i)
    w.custom_data[INCOMPLETE_KEY] = 'interrupted after 2000 of 9000 input messages'
    w.close()
    path = bag / 'b_0.mcap'
    data = bytearray(path.read_bytes())
    with open(path, 'rb') as f:       # zero the compressed body of the second chunk
        chunk = list(make_reader(f).get_summary().chunk_indexes)[1]
    start = chunk.chunk_start_offset + 9 + 8 * 3 + 4 + 4 + len('zstd') + 8   # the records
    data[start:start + chunk.compressed_size] = bytes(chunk.compressed_size)
    path.write_bytes(data)
    assert main(['bag', 'repair', str(bag)]) == 0
    reader = BagReader(bag)
    custom = reader.custom_data()
    assert custom[INCOMPLETE_KEY] == 'interrupted after 2000 of 9000 input messages'
    kept = reader.info().topics['/notes'].count
    assert 0 < kept < 2000
    assert yaml.safe_load(custom[REPAIRED_KEY]) == {'/notes': [kept, 2000]}
