"""
A full disk never raises from write()/close(): failed state, clear error, drops counted.

Both paths are real ENOSPC on this machine: /dev/full as the MCAP stream (always), and a
256 KiB tmpfs mounted by the test (needs root; skipped with the reason otherwise).
"""
import os
import subprocess
import uuid

from gyro_platform.bag.reader import BagReader
from gyro_platform.bag.repair import repair_bag
from gyro_platform.bag.writer import BagWriter
import pytest
from test_bag_writer import twist

TOPIC = '/base/velocity'


def fill(writer, n):
    results = [writer.write(TOPIC, twist(i), 1_000_000 + i) for i in range(n)]
    return results


def test_dev_full_stream(tmp_path):
    # unbuffered: BagWriter's own buffer is the only one, so every byte meets ENOSPC there
    with open('/dev/full', 'wb', buffering=0) as stream:
        w = BagWriter(tmp_path / 'bag', stream=stream, flush_period_s=0.0)
        w.add_topic(TOPIC, 'geometry_msgs/msg/TwistStamped', None)
        results = fill(w, 100)   # flush_period 0: every write flushes, the first one fails
        assert results[0] is False and not any(results)
        assert w.failed
        assert 'No space left on device' in w.error
        assert w.written == 0 and w.dropped == 100
        w.close()                 # must not raise
        w.close()
    assert w.failed and w.dropped == 100


@pytest.fixture
def tiny_tmpfs(tmp_path):
    mnt = tmp_path / f'tmpfs-{uuid.uuid4().hex[:6]}'
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root (the /dev/full test still covers ENOSPC)')
    proc = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=256k', 'tmpfs', str(mnt)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {proc.stderr.strip()}')
    try:
        yield mnt
    finally:
        subprocess.run(['umount', '-l', str(mnt)], check=False)


def test_tmpfs_fills_up(tiny_tmpfs):
    bag = tiny_tmpfs / 'full'
    w = BagWriter(bag, flush_period_s=0.0)
    w.add_topic(TOPIC, 'geometry_msgs/msg/TwistStamped', None)
    n = 20_000     # ~1.6 MB of CDR; zstd-compressed ~4x, still well above 256 KiB
    results = fill(w, n)
    assert w.failed, 'the 256 KiB tmpfs never filled up'
    assert 'No space left on device' in w.error
    first_fail = results.index(False)
    assert not any(results[first_fail:]), 'a write succeeded after the failure'
    assert w.written + w.dropped == n
    assert w.written > 0
    w.close()   # does not raise; tells how to recover
    assert 'bag repair' in w.error
    assert not (bag / 'metadata.yaml').exists()
    # what reached the disk is recoverable once there is room again: copy it out
    out = tiny_tmpfs.parent / 'rescued'
    out.mkdir()
    (out / 'full_0.mcap').write_bytes((bag / 'full_0.mcap').read_bytes())
    (result,) = repair_bag(out)
    assert result.repaired
    # every message counted as written reached the disk; the one whose flush failed is counted
    # dropped although its chunk may have made it before the failing index write
    assert w.written <= result.messages <= w.written + 1
    msgs = list(BagReader(out).messages())
    assert len(msgs) == result.messages
    assert [m[2] for m in msgs] == [1_000_000 + i for i in range(len(msgs))]


def test_tmpfs_fills_up_between_flushes(tiny_tmpfs):
    """
    The node's case: chunks go out by size, not by flush; ``on_disk`` is what repair recovers.

    (A chunk that met ENOSPC half-written is lost; the messages counted on disk are exactly
    those of the chunks that got out before it.)
    """
    bag = tiny_tmpfs / 'full'
    w = BagWriter(bag, flush_period_s=3600.0)
    w.add_topic(TOPIC, 'geometry_msgs/msg/TwistStamped', None)
    n = 40_000
    fill(w, n)
    assert w.failed and 'No space left on device' in w.error
    on_disk = w.on_disk
    assert w.written == on_disk > 0 and w.written + w.dropped == n
    w.close()
    out = tiny_tmpfs.parent / 'rescued'
    out.mkdir()
    (out / 'full_0.mcap').write_bytes((bag / 'full_0.mcap').read_bytes())
    (result,) = repair_bag(out)
    assert result.messages == on_disk
