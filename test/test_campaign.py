"""
Campaigns: the same bits on 2 Dask workers as in one process, restarts, lost workers, envelopes.

The clusters are LocalClusters of worker processes bound to 127.0.0.1 without a dashboard;
the campaigns are small (a few hundred members over a few hundred samples).
"""
import json
import os
import shutil
import signal
import subprocess
import sys

import cloudpickle
from conftest import wait_for
from distributed import Client, LocalCluster, WorkerPlugin
from gyro_platform import run_campaign, simulate_ensemble
from gyro_platform.campaign_runner import (bag_motion, CampaignBusyError, CampaignMismatchError,
                                           load_campaign, local_cluster, Members, scenario_motion)
from gyro_platform.core.campaign_batches import (BaseMotion, Envelope, envelope_grid,
                                                 PERCENTILE_ERROR, SUMMARY_FIELDS, TILT_FLOOR)
from gyro_platform.core.parameters import ParameterError
import numpy as np
import pytest
from test_bag_compat import write_rosbags_bag

M = 200
# the plugin below travels to the workers by value (test modules are not importable there)
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def start_cluster(workers: int = 2) -> tuple[LocalCluster, Client]:
    cluster = local_cluster(workers, threads_per_worker=1)
    return cluster, Client(cluster)


@pytest.fixture(scope='module')
def client():
    cluster, dask_client = start_cluster()
    yield dask_client
    dask_client.close()
    cluster.close()


@pytest.fixture(scope='module')
def motion():
    return scenario_motion('ship', 40.0, 10.0)   # 401 samples


def monte_carlo(count: int = M, seed: int = 5) -> Members:
    """Random initial tilts and rates, and a per-member tuning ratio: every kind of column."""
    rng = np.random.default_rng(seed)
    err = np.zeros((count, 3))
    err[:, :2] = rng.normal(0.0, 1e-3, (count, 2))
    return Members(initial_error=err, initial_error_rate=rng.normal(0.0, 1e-6, (count, 3)),
                   overrides={'equatorial_inertia': 6.371e6 * rng.uniform(0.9, 1.1, count)})


PARAMS = {'system': 'physical_pendulum', 'polar_inertia': 6.371e6, 'initial_latitude': 30.0}


def reference(motion: BaseMotion, members: Members, keep='summary'):
    """All members in one simulate_ensemble call in this process."""
    return simulate_ensemble(PARAMS, motion.t, motion.velocity, motion.acceleration,
                             motion.position, keep=keep, **members.ensemble_arguments())


def assert_same_summaries(summary: dict, ref) -> None:
    for name, _ in SUMMARY_FIELDS:
        assert np.array_equal(summary[name], getattr(ref, name)), name


def assert_same_envelope(env: Envelope, ref_tilt: np.ndarray, t: np.ndarray, points: int):
    """Exact parts bit for bit; mean, std to rounding; percentiles within the stated error."""
    grid = envelope_grid(len(t), points)
    whole = Envelope.of_tilt(ref_tilt, t, grid)
    for name in ('sample_index', 't', 'count', 'minimum', 'maximum', 'histogram'):
        assert np.array_equal(getattr(env, name), getattr(whole, name)), name
    np.testing.assert_allclose(env.mean, whole.mean, rtol=1e-12, atol=0)
    np.testing.assert_allclose(env.std, whole.std, rtol=1e-9, atol=1e-18)
    x = ref_tilt[:, grid]
    for q in (0, 5, 25, 50, 75, 95, 100):
        exact = np.percentile(x, q, axis=0, method='inverted_cdf')
        got = env.percentile(q)
        big = exact >= TILT_FLOOR
        assert np.all(np.abs(got[big] / exact[big] - 1) <= PERCENTILE_ERROR * (1 + 1e-9)), q
        assert np.all(np.abs(got[~big] - exact[~big]) <= TILT_FLOOR), q


def test_envelope_merges_exactly_and_percentiles_within_half_a_bin():
    rng = np.random.default_rng(2)
    # tilts over 9 decades, exact zeros and values below the floor included
    tilt = 10.0 ** rng.uniform(-12, -3, (500, 60))
    tilt[::17, 3] = 0.0
    tilt[:5] = 3e-11
    t = np.arange(60) * 0.5
    grid = envelope_grid(60, 25)
    assert grid[0] == 0 and grid[-1] == 59 and len(grid) == 25
    merged = None
    for a, b in ((0, 7), (7, 200), (200, 201), (201, 500)):
        part = Envelope.of_tilt(tilt[a:b], t, grid)
        merged = part if merged is None else merged.merge(part)
    assert merged.count.tolist() == [500] * 25
    assert_same_envelope(merged, tilt, t, 25)
    # merging in another order changes no exact part
    other = Envelope.of_tilt(tilt[250:], t, grid).merge(Envelope.of_tilt(tilt[:250], t, grid))
    assert np.array_equal(other.histogram, merged.histogram)
    assert np.array_equal(other.maximum, merged.maximum)


def test_in_process_campaign_equals_one_ensemble(motion, tmp_path):
    """Batches of 37 (not whole member chunks): every member's summary bit for bit."""
    members = monte_carlo()
    result = run_campaign(PARAMS, motion, members, str(tmp_path / 'c'), batch_size=37,
                          envelope_points=50, keep_tilt=True)
    ref = reference(motion, members, keep='tilt')
    assert result.batches_run == 6 and result.batches_skipped == 0
    assert_same_summaries(result.summary, ref)
    assert np.array_equal(result.tilt, ref.tilt)
    assert_same_envelope(result.envelope, ref.tilt, motion.t, 50)
    files = sorted(os.listdir(tmp_path / 'c'))
    assert files == ['batches', 'campaign.json', 'campaign.lock', 'envelope.csv',
                     'envelope.npz', 'manifest.json', 'members.npz', 'summary.csv']
    table = np.loadtxt(tmp_path / 'c' / 'summary.csv', delimiter=',', skiprows=1)
    assert table.shape[0] == M
    assert np.array_equal(table[:, 0], np.arange(M))
    header = open(tmp_path / 'c' / 'summary.csv').readline().strip().split(',')
    assert np.array_equal(table[:, header.index('max_tilt_rad')], ref.max_tilt)


def test_two_workers_equal_one_process_bit_for_bit(client, motion, tmp_path):
    members = monte_carlo()
    pids = set(client.run(os.getpid).values())
    assert len(pids) == 2 and os.getpid() not in pids
    result = run_campaign(PARAMS, motion, members, str(tmp_path / 'c'), batch_size=48,
                          envelope_points=40, client=client)
    ref = reference(motion, members, keep='tilt')
    assert result.batches_run == 5 and len(result.batch_compute_s) == 5
    assert_same_summaries(result.summary, ref)
    assert_same_envelope(result.envelope, ref.tilt, motion.t, 40)
    assert set(result.batch_process_ids) <= pids   # the workers ran them, not this process


def test_rerun_skips_finished_batches_and_refuses_other_inputs(motion, tmp_path):
    members = monte_carlo(150)
    out = str(tmp_path / 'c')
    first = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30)
    assert (first.batches_run, first.batches_skipped) == (5, 0)
    for k in (1, 3):   # as if the client had stopped before these two
        os.remove(os.path.join(out, 'batches', f'batch_{k:06d}.npz'))
    with pytest.raises(ValueError, match='2 of 5 batches not finished'):
        load_campaign(out)
    calls = []
    again = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                         on_batch=lambda done, total: calls.append((done, total)))
    assert (again.batches_run, again.batches_skipped) == (2, 3)
    assert calls == [(4, 5), (5, 5)]
    assert_same_summaries(again.summary, reference(motion, members))
    for name in ('count', 'minimum', 'maximum', 'histogram', 'mean', 'm2'):
        assert np.array_equal(getattr(again.envelope, name), getattr(first.envelope, name))
    done = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30)
    assert (done.batches_run, done.batches_skipped) == (0, 5)
    with pytest.raises(CampaignMismatchError, match='batch_size'):
        run_campaign(PARAMS, motion, members, out, batch_size=64, envelope_points=30)
    with pytest.raises(CampaignMismatchError, match='members'):
        run_campaign(PARAMS, motion, monte_carlo(150, seed=6), out, batch_size=32,
                     envelope_points=30)


def test_bad_member_fails_before_any_work_is_sent(client, motion, tmp_path):
    members = monte_carlo()
    members.overrides['pendulosity'] = np.ones(M)
    members.overrides['pendulosity'][137] = 2e6   # beyond the allowed 1e6
    count = client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.transition_counter)
    with pytest.raises(ParameterError, match='member 137') as err:
        run_campaign(PARAMS, motion, members, str(tmp_path / 'c'), batch_size=48,
                     client=client)
    assert 'pendulosity' in str(err.value) and '\n' not in str(err.value)
    assert client.run_on_scheduler(
        lambda dask_scheduler: dask_scheduler.transition_counter) == count
    assert not os.path.exists(tmp_path / 'c')


class KillOnce(WorkerPlugin):
    """On a worker: the first run of the batch starting at ``start`` dies half-way through."""

    name = 'kill-once'

    def __init__(self, marker: str, log: str, start: int):
        self.marker, self.log, self.start = marker, log, start

    def setup(self, worker):
        from gyro_platform.core import campaign_batches as campaign
        real = campaign.simulate_ensemble
        plugin = self

        def simulate_then_die(*args, member_index, **kwargs):
            if int(member_index[0]) == plugin.start:
                with open(plugin.log, 'a') as f:
                    f.write(f'{os.getpid()}\n')
                if not os.path.exists(plugin.marker):
                    open(plugin.marker, 'w').close()
                    # real work first, so the worker dies in the middle of the batch
                    real(*args, member_index=member_index[:8], **_first(kwargs, 8))
                    os.kill(os.getpid(), signal.SIGKILL)
            return real(*args, member_index=member_index, **kwargs)
        campaign.simulate_ensemble = simulate_then_die


def _first(kwargs: dict, n: int) -> dict:
    out = dict(kwargs)
    for name in ('initial_error', 'initial_error_rate'):
        if out.get(name) is not None:
            out[name] = out[name][:n]
    out['overrides'] = {k: v[:n] for k, v in (out.get('overrides') or {}).items()} or None
    return out


def test_killed_worker_is_survived(motion, tmp_path):
    cluster, dask_client = start_cluster()
    try:
        marker, log = str(tmp_path / 'killed'), str(tmp_path / 'runs')
        dask_client.register_plugin(KillOnce(marker, log, start=96))
        before = set(dask_client.run(os.getpid).values())
        members = monte_carlo()
        result = run_campaign(PARAMS, motion, members, str(tmp_path / 'c'), batch_size=48,
                              envelope_points=40, client=dask_client)
        runs = open(log).read().split()
        after = set(dask_client.run(os.getpid).values())
    finally:
        dask_client.close()
        cluster.close()
    assert os.path.exists(marker)
    # the batch of members 96..143 began twice, in two processes: the first one was killed
    assert len(runs) == 2 and runs[0] != runs[1] and int(runs[0]) in before
    assert int(runs[0]) not in after
    assert result.batches_run == 5
    ref = reference(motion, members, keep='tilt')
    assert_same_summaries(result.summary, ref)
    assert_same_envelope(result.envelope, ref.tilt, motion.t, 40)


def test_campaign_over_a_bag(tmp_path):
    bag = write_rosbags_bag(tmp_path / 'bag', n=300)
    motion = bag_motion(str(bag))
    assert motion.t.shape == (300,) and motion.acceleration is not None
    assert motion.position is None
    assert motion.t[0] == 1.0 and motion.t[1] == 1.01
    np.testing.assert_array_equal(motion.velocity[:, 1], 10.0)
    members = monte_carlo(70)
    result = run_campaign(PARAMS, motion, members, str(tmp_path / 'c'), batch_size=30)
    assert result.batches_run == 3
    assert_same_summaries(result.summary, reference(motion, members))
    meta = open(tmp_path / 'c' / 'campaign.json').read()
    assert str(bag) in meta and motion.fingerprint() in meta


def test_members_checks():
    with pytest.raises(ValueError, match='differ in length'):
        Members(initial_error=np.zeros((3, 3)), overrides={'spin_rate': [1.0, 2.0]})
    with pytest.raises(ValueError, match='per-member values'):
        Members()
    m = Members(overrides={'noise_seed': np.arange(5)})
    assert m.rows(1, 3).overrides['noise_seed'].tolist() == [1, 2]
    assert Members.from_columns(m.columns()).fingerprint() == m.fingerprint()


def batch_file(out: str, k: int) -> str:
    return os.path.join(out, 'batches', f'batch_{k:06d}.npz')


def truncate(path: str) -> None:
    with open(path, 'r+b') as f:
        f.truncate(os.path.getsize(path) // 2)


def zero_length(path: str) -> None:
    open(path, 'wb').close()


def flip_bit(path: str) -> None:
    """Flip one bit in the middle of the file: inside the compressed arrays."""
    data = bytearray(open(path, 'rb').read())
    data[len(data) // 2] ^= 0x10
    open(path, 'wb').write(bytes(data))


# each way a batch file gets damaged, as (what, damage(out)); the batches are 5 of 32 members
DAMAGES = {
    'truncated': lambda out: truncate(batch_file(out, 0)),
    'zero-length': lambda out: zero_length(batch_file(out, 1)),
    'bit-flipped': lambda out: flip_bit(batch_file(out, 2)),
    # a valid batch file in the wrong slot: it reads, but holds members 128..149
    'wrong slot': lambda out: shutil.copyfile(batch_file(out, 4), batch_file(out, 3)),
    'missing': lambda out: os.remove(batch_file(out, 4)),
}
DIRECTORY_FILES = ('summary.csv', 'envelope.csv', 'envelope.npz', 'members.npz')


def directory_bytes(out: str) -> dict:
    """Every file of a campaign directory that holds numbers, as bytes."""
    files = {name: open(os.path.join(out, name), 'rb').read() for name in DIRECTORY_FILES}
    for name in sorted(os.listdir(os.path.join(out, 'batches'))):
        files[f'batches/{name}'] = open(os.path.join(out, 'batches', name), 'rb').read()
    return files


@pytest.fixture(scope='module')
def undamaged(motion, tmp_path_factory):
    """One undamaged campaign of 150 members in batches of 32, with the tilt of each."""
    members = monte_carlo(150)
    out = str(tmp_path_factory.mktemp('undamaged') / 'c')
    result = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                          keep_tilt=True)
    return members, out, result, directory_bytes(out)


@pytest.mark.parametrize('damage', list(DAMAGES) + ['all at once'])
def test_damaged_batch_files_are_recomputed_bit_for_bit(undamaged, motion, tmp_path, damage):
    """The old code died with BadZipFile/EOFError, or merged a wrong-slot file silently."""
    members, ref_out, ref, ref_bytes = undamaged
    out = str(tmp_path / 'c')
    shutil.copytree(ref_out, out)
    for name in (list(DAMAGES) if damage == 'all at once' else [damage]):
        DAMAGES[name](out)
    assert directory_bytes(out) != ref_bytes
    with pytest.raises(ValueError, match='run the campaign again') as err:
        load_campaign(out)
    assert '\n' not in str(err.value)
    notices = []
    healed = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                          keep_tilt=True, on_notice=notices.append)
    expect = {'truncated': {0}, 'zero-length': {1}, 'bit-flipped': {2}, 'wrong slot': {3},
              'missing': {4}}.get(damage, {0, 1, 2, 3, 4})
    assert set(healed.batches_recomputed) == expect
    assert healed.batches_run == len(expect) and healed.batches_skipped == 5 - len(expect)
    assert len(notices) == 1 and '\n' not in notices[0]
    assert f'recomputing {len(expect)} of 5 finished batches' in notices[0]
    if damage == 'wrong slot':
        assert "batch 3: holds batch 4's results" in notices[0]
    # the same bits as the undamaged run: every batch file, summary.csv, the envelope
    assert directory_bytes(out) == ref_bytes
    assert_same_summaries(healed.summary, reference(motion, members))
    assert np.array_equal(healed.tilt, ref.tilt)
    for name in ('count', 'minimum', 'maximum', 'histogram', 'mean', 'm2'):
        assert np.array_equal(getattr(healed.envelope, name), getattr(ref.envelope, name))
    manifest = json.load(open(os.path.join(out, 'manifest.json')))
    assert manifest['batches'] == json.load(open(os.path.join(ref_out, 'manifest.json')))[
        'batches']
    assert [set(map(int, r['batches'])) for r in manifest['recomputed']] == [expect]
    again = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                         keep_tilt=True, on_notice=notices.append)
    assert (again.batches_run, again.batches_skipped, len(notices)) == (0, 5, 1)


def test_damaged_outputs_and_manifest_are_rewritten(undamaged, motion, tmp_path):
    members, ref_out, _, ref_bytes = undamaged
    out = str(tmp_path / 'c')
    shutil.copytree(ref_out, out)
    truncate(os.path.join(out, 'summary.csv'))
    flip_bit(os.path.join(out, 'envelope.npz'))
    again = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                         keep_tilt=True)
    assert again.batches_run == 0 and directory_bytes(out) == ref_bytes
    # a manifest that does not read: no file is trusted, all five are recomputed
    open(os.path.join(out, 'manifest.json'), 'wb').write(b'{"batches": {"0": ')
    notices = []
    again = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                         keep_tilt=True, on_notice=notices.append)
    assert again.batches_run == 5 and len(notices) == 1 and 'not in the manifest' in notices[0]
    assert directory_bytes(out) == ref_bytes
    # a campaign.json that does not read is refused in one line, nothing touched
    open(os.path.join(out, 'campaign.json'), 'wb').write(b'\x00\xff garbage')
    with pytest.raises(CampaignMismatchError, match='does not read as a campaign') as err:
        run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                     keep_tilt=True)
    assert '\n' not in str(err.value) and directory_bytes(out) == ref_bytes


def test_damaged_batches_are_recomputed_on_the_cluster(client, undamaged, motion, tmp_path):
    members, ref_out, _, ref_bytes = undamaged
    out = str(tmp_path / 'c')
    shutil.copytree(ref_out, out)
    for damage in DAMAGES.values():
        damage(out)
    notices = []
    healed = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                          keep_tilt=True, client=client, on_notice=notices.append)
    assert healed.batches_run == 5 and len(notices) == 1
    assert set(healed.batch_process_ids) <= set(client.run(os.getpid).values())
    assert directory_bytes(out) == ref_bytes


HOLDER = """
import sys, time
from gyro_platform import run_campaign
from gyro_platform.campaign_runner import Members, scenario_motion
import numpy as np
out, flag = sys.argv[1], sys.argv[2]

def hold(done, total):
    open(flag, 'w').write('running')
    while True:        # holds the campaign's lock until the test kills this process
        time.sleep(0.05)

run_campaign({'system': 'schuler_pendulum'}, scenario_motion('ship', 5.0, 10.0),
             Members(initial_error=np.zeros((4, 3))), out, batch_size=2, on_batch=hold)
"""


def test_second_campaign_on_a_directory_is_refused_with_the_holders_pid(tmp_path):
    out, flag = str(tmp_path / 'c'), str(tmp_path / 'running')
    # run from tmp_path: the installed package, not the source tree (its kernels are warm)
    holder = subprocess.Popen([sys.executable, '-c', HOLDER, out, flag], cwd=str(tmp_path),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_for(lambda: os.path.exists(flag) or holder.poll() is not None, 120,
                 'the first campaign to finish a batch')
        assert holder.poll() is None, holder.stderr.read().decode()
        members = Members(initial_error=np.zeros((4, 3)))
        motion = scenario_motion('ship', 5.0, 10.0)
        before = directory_bytes_listing(out)
        # in this process: the library call
        with pytest.raises(CampaignBusyError, match=f'pid {holder.pid}'):
            run_campaign({'system': 'schuler_pendulum'}, motion, members, out, batch_size=2)
        # from the command line: one line, exit 2
        cli = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'gyro-platform'),
                              'sweep', '--monte-carlo', '4', '--duration', '5', '--rate', '10',
                              '--batch-size', '2', '-o', out],
                             capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
        assert cli.returncode == 2, cli.stderr
        lines = cli.stderr.strip().splitlines()
        assert len(lines) == 1 and f'in use by another campaign (pid {holder.pid})' in lines[0]
        assert directory_bytes_listing(out) == before
    finally:
        holder.kill()
        holder.wait(timeout=60)
    # the holder died holding it: the kernel released the lock, the campaign finishes here
    done = run_campaign({'system': 'schuler_pendulum'}, motion, members, out, batch_size=2)
    assert (done.batches_run, done.batches_skipped) == (1, 1)


def directory_bytes_listing(out: str) -> dict:
    """Every file under ``out`` with its bytes (the lock file's pid included)."""
    files = {}
    for folder, _, names in os.walk(out):
        for name in names:
            path = os.path.join(folder, name)
            files[os.path.relpath(path, out)] = open(path, 'rb').read()
    return files


def test_a_batch_replaced_by_a_device_is_not_read(undamaged, motion, tmp_path):
    """A symlink to /dev/zero in a batch's place: not hashed forever, recomputed."""
    members, ref_out, _, ref_bytes = undamaged
    out = str(tmp_path / 'c')
    shutil.copytree(ref_out, out)
    os.remove(batch_file(out, 2))
    os.symlink('/dev/zero', batch_file(out, 2))
    notices = []
    healed = run_campaign(PARAMS, motion, members, out, batch_size=32, envelope_points=30,
                          keep_tilt=True, on_notice=notices.append)
    assert healed.batches_recomputed == {2: 'unreadable'} and len(notices) == 1
    assert directory_bytes(out) == ref_bytes
