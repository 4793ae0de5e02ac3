"""
Monte Carlo campaigns on Dask: members in batches over one base motion, on any cluster.

:func:`run_campaign` splits the members into batches of consecutive indices, runs each batch
with the compiled :func:`~gyro_platform.core.ensemble.simulate_ensemble` where Dask puts it
(:func:`gyro_platform.core.campaign_batches.run_batch`), and reduces it there: per member the
summary
of an ``EnsembleResult``, per batch the tilt envelope on a decimated time grid
(:class:`~gyro_platform.core.campaign_batches.Envelope`).  The same code runs in this process, on a
``LocalCluster`` of worker processes, or on any scheduler (a ``dask scheduler`` / ``dask
worker`` pair, dask-jobqueue's ``SLURMCluster``): pass ``client``, ``scheduler`` or ``workers``.

The answer does not depend on where it ran: a member's numbers depend only on its index and
the campaign's inputs, never on the batch size, the number of workers or the order in which
batches finish (batches are merged in index order).

Output directory::

    campaign.json        inputs (parameters, base motion source and SHA-256, member columns
                         and SHA-256, batch size, envelope grid) and versions
    manifest.json        the SHA-256 and size of every finished batch file and of the merged
                         outputs, and the batches recomputed because their files were damaged
    campaign.lock        the lock a running campaign holds (``fcntl.flock``), with its pid
    members.npz          the per-member inputs (initial_error, initial_error_rate,
                         override.<name>)
    batches/batch_<k>.npz  one file per finished batch: its summary rows and its envelope
                         (and its per-sample tilt with keep_tilt)
    summary.csv          every member's summary (written when all batches are done)
    envelope.npz, envelope.csv   the merged envelope (mergeable form; a table of count, mean,
                         std, min, the percentiles and max per grid time)

Every file is written atomically (a temporary file, fsync, rename, fsync of the folder), and
the ``.npz`` files are zip archives with fixed time stamps, so the same numbers give the same
bytes.  Running again with the same directory and inputs skips the batches whose file matches
its checksum and recomputes the others (a damaged, missing or misplaced file: said in one line
and recorded in the manifest), so the merged result is the same bits as an undamaged run;
different inputs are refused, and so is a directory another campaign is running in.  A worker
killed mid-batch is survived: the scheduler runs its batch again on another worker, with the
same result.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
import errno
import fcntl
import hashlib
import io
import json
import os
import platform
import sys
import threading
import time
import zipfile

from gyro_platform.core.campaign_batches import (BaseMotion, batch_bounds, BatchResult,
                                                 check_members, Envelope, envelope_grid, Members,
                                                 PERCENTILE_ERROR, run_batch, SUMMARY_FIELDS)
from gyro_platform.core.parameters import validate_params
from gyro_platform.core.scenarios import make_scenario, sample_scenario
from gyro_platform.version import __version__
import numpy as np

FORMAT = 2            # 2: manifest.json with the checksums, campaign.lock
MANIFEST = 'manifest.json'
LOCK = 'campaign.lock'
# what a campaign that stopped before writing campaign.json may have left: not a foreign folder
_LEFTOVERS = {LOCK, 'batches', 'members.npz', MANIFEST, 'campaign.json.partial',
              'members.npz.partial', f'{MANIFEST}.partial'}
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)   # fixed zip member times: the same arrays, the same bytes
DEFAULT_BATCH_SIZE = 256  # members: 4 member chunks of the kernel
DEFAULT_ENVELOPE_POINTS = 200
DEFAULT_PERCENTILES = (5.0, 25.0, 50.0, 75.0, 95.0)
BATCH_PREFIX = 'gyro-platform-batch'
# numba's parallel member loop must not be entered by two threads of one worker at once
# (the workqueue threading layer aborts); with `dask worker --nthreads 1` it never waits.
_KERNEL_LOCK = threading.Lock()

__all__ = ['BaseMotion', 'CampaignBusyError', 'CampaignMismatchError', 'CampaignResult',
           'Members', 'bag_motion', 'load_campaign', 'local_cluster', 'run_campaign',
           'scenario_motion']


class CampaignMismatchError(ValueError):
    """The output directory holds a campaign with other inputs or versions."""


class CampaignBusyError(CampaignMismatchError):
    """Another process is running a campaign in the output directory."""


@dataclass
class CampaignResult:
    """
    A finished campaign, read back from its directory.

    ``member_index`` (M,); ``summary``: :data:`~gyro_platform.core.campaign_batches.SUMMARY_FIELDS`
    name -> (M, ...) array (rad, s, quaternions); ``envelope``: the merged
    :class:`~gyro_platform.core.campaign_batches.Envelope` (None without one); ``tilt`` (M, N) rad
    only with keep_tilt.  ``batches_run`` / ``batches_skipped``: batches this call ran and
    found already finished; ``batches_recomputed``: batch index -> why its file was not
    trusted (damaged, missing, misplaced), among ``batches_run``; ``wall_s``: this call's wall
    time; ``batch_compute_s``: the time each batch this call ran spent in :func:`run_batch` on
    its worker, s, and ``batch_process_ids`` the process it ran in (in the order they finished).
    """

    directory: str
    member_index: np.ndarray
    summary: dict
    envelope: Envelope | None
    batches_run: int = 0
    batches_skipped: int = 0
    wall_s: float = 0.0
    batch_compute_s: list = field(default_factory=list)
    batch_process_ids: list = field(default_factory=list)
    tilt: np.ndarray | None = None
    batches_recomputed: dict = field(default_factory=dict)


def scenario_motion(name: str, duration: float, rate: float, **options) -> BaseMotion:
    """Return a built-in scenario sampled at ``rate`` Hz from 0 to ``duration`` s."""
    if not (duration > 0 and rate > 0 and np.isfinite(duration * rate)):
        raise ValueError(f'duration and rate must be positive, got {duration!r}, {rate!r}')
    t = np.arange(int(round(duration * rate)) + 1) / rate
    motion = sample_scenario(make_scenario(name, **options), t)
    return BaseMotion(t, motion['velocity'], motion['acceleration'], source={
        'scenario': name, 'options': options, 'duration_s': duration, 'rate_hz': rate})


def bag_motion(path: str, velocity_topic: str = '/base/velocity',
               acceleration_topic: str = '/base/acceleration',
               fix_topic: str = '/base/fix', odometry_heading: float = 0.0) -> BaseMotion:
    """
    Read the base motion of a recorded bag once, as arrays.

    Sample times are the velocity messages' header stamps (ns / 1e9 s); the velocity topic
    may hold any type the replay takes (TwistStamped, TwistWithCovarianceStamped, Odometry
    rotated into ENU with ``odometry_heading``), decoded by the same kernels.  An
    acceleration is used when every velocity has one of the same stamp (else the simulator
    estimates it, as the replay does for unpaired velocities); a fix applies to the next
    velocity sample, as in the node's gate, and fixes with status NO_FIX are ignored.  The
    stamps must increase strictly and every message must decode: a bag with resets or
    rejected samples is for ``gyro-platform replay``.
    """
    from gyro_platform.wire.cdr import heading_rotation, ODOMETRY
    from gyro_platform.wire.inputs import accepted_types, input_layout, InputDecoder
    from gyro_platform.bag.reader import BagReader   # mcap and rclpy: only for bags
    from gyro_platform.core.gate import ACCELERATION, BAD_ORIENTATION, FIX, VELOCITY
    stamps, velocity, accel, fixes = [], [], {}, []
    pending_fix = None
    reader = BagReader(path)
    rot = heading_rotation(odometry_heading)
    kinds = {velocity_topic: VELOCITY, acceleration_topic: ACCELERATION, fix_topic: FIX}
    decoders: dict = {}
    rotated = False         # an Odometry velocity: the heading is part of the motion's source
    for topic, msg_type, _, data in reader.raw_messages(list(kinds)):
        kind = kinds[topic]
        layout = input_layout(kind, msg_type)
        rotated = rotated or layout == ODOMETRY
        if layout is None:
            raise ValueError(f"{path}: topic '{topic}' has type {msg_type}, expected "
                             f'{accepted_types(kind)}')
        if (kind, msg_type) not in decoders:
            decoders[kind, msg_type] = InputDecoder(kind, msg_type, rot)
        event = decoders[kind, msg_type].event(data)
        if event is None:
            raise ValueError(f'{path}: a message on {topic} does not decode')
        event_kind, ns, x, y, z = event
        if event_kind == BAD_ORIENTATION:
            raise ValueError(f'{path}: an odometry message on {topic} has an orientation of '
                             f'norm {x:.9g}, not a unit quaternion: a campaign needs a clean '
                             'base motion (gyro-platform replay gates a bag)')
        if kind == VELOCITY:
            stamps.append(ns)
            velocity.append((x, y, z))
            fixes.append(pending_fix if pending_fix is not None else (np.nan, np.nan))
            pending_fix = None
        elif kind == ACCELERATION:
            accel[ns] = (x, y, z)
        elif z >= 0:
            pending_fix = (x, y)
    if len(stamps) < 2:
        raise ValueError(f'{path}: {len(stamps)} velocity message(s) on {velocity_topic}; a '
                         'campaign needs at least two')
    ns = np.array(stamps, dtype=np.int64)
    if np.any(np.diff(ns) <= 0):
        k = int(np.flatnonzero(np.diff(ns) <= 0)[0]) + 1
        raise ValueError(f'{path}: velocity stamps do not increase at message {k}; a campaign '
                         'needs a clean base motion (gyro-platform replay gates a bag)')
    acc = np.array([accel[s] for s in stamps]) if all(s in accel for s in stamps) else None
    pos = np.array(fixes, dtype=np.float64)
    source = {'bag': os.path.abspath(path), 'velocity_topic': velocity_topic,
              'acceleration_topic': acceleration_topic, 'fix_topic': fix_topic,
              'acceleration': acc is not None}
    if rotated:
        source['odometry_heading'] = float(odometry_heading)
    return BaseMotion(ns / 1e9, np.array(velocity), acc,
                      None if np.isnan(pos).all() else pos, source=source)


def run_campaign(params: dict | None, motion: BaseMotion, members: Members, output: str, *,
                 batch_size: int = DEFAULT_BATCH_SIZE,
                 envelope_points: int | None = DEFAULT_ENVELOPE_POINTS,
                 keep_tilt: bool = False, client=None, scheduler: str | None = None,
                 workers: int | None = None, threads_per_worker: int | None = None,
                 on_batch=None, on_notice=None) -> CampaignResult:
    """
    Run a campaign: ``members`` over ``motion``, in batches, into the directory ``output``.

    Parameters
    ----------
    params : dict
        Parameters shared by all members (see :class:`gyro_platform.Simulator`).
    motion : BaseMotion
        The base motion (:func:`scenario_motion`, :func:`bag_motion`, or arrays); it goes to
        the cluster once, as one task every batch depends on.
    members : Members
        Per-member initial errors and parameter overrides; member i is row i.
    output : str
        The campaign directory: created, or an earlier run of the same campaign to finish
        (its finished batches are skipped).
    batch_size : int
        Members per batch (the unit of work, of restart and of rerun after a lost worker).
    envelope_points : int or None
        Time points of the tilt envelope (at most; evenly spread over the samples), or None
        for no envelope (then no per-sample output is computed at all).
    keep_tilt : bool
        Also keep every member's tilt at every sample ((M, N) rad, in the batch files and in
        the result): only for campaigns that fit in memory.
    client : distributed.Client, optional
        Run on this client's cluster (it is left open).
    scheduler : str, optional
        Address of a running scheduler, e.g. ``tcp://127.0.0.1:8786``.
    workers : int, optional
        Start a ``LocalCluster`` of this many worker processes on 127.0.0.1 (no dashboard),
        closed at the end.  Without client, scheduler and workers the batches run one after
        the other in this process.
    threads_per_worker : int, optional
        numba threads of each local worker (default: the cores shared evenly).
    on_batch : callable, optional
        Called as ``on_batch(done, total)`` after each batch is written.
    on_notice : callable, optional
        Called with a one-line text when finished batches are recomputed because their files
        are damaged, missing or misplaced (default: printed to stderr as a warning).

    Raises
    ------
    ParameterError
        For a bad member, before any batch is sent (the message names its index).
    CampaignMismatchError
        ``output`` holds a campaign with other inputs or versions.
    CampaignBusyError
        Another process is running a campaign in ``output`` (the message names its pid).
    ValueError
        Inconsistent arguments or base motion.

    """
    start_time = time.perf_counter()
    count = len(members)
    bounds = batch_bounds(count, int(batch_size))
    grid = None if envelope_points is None else envelope_grid(motion.t.shape[0],
                                                              int(envelope_points))
    base = validate_params(params)
    check_members(base, motion, members, int(batch_size))
    inputs = {'params': base, 'motion': _motion_inputs(motion),
              'members': {'count': count, 'columns': sorted(members.columns()),
                          'sha256': members.fingerprint()},
              'batch_size': int(batch_size),
              'envelope_grid': None if grid is None else grid.tolist(),
              'keep_tilt': bool(keep_tilt)}
    with _locked(output) as lock:
        try:
            _prepare_directory(output, inputs, members)
        except BaseException:
            lock.discard_if_unused()
            raise
        manifest = _read_manifest(output)
        verdicts = _verify_batches(output, bounds, manifest)
        todo = [k for k, why in enumerate(verdicts) if why is not None]
        damaged = {k: verdicts[k] for k in todo if verdicts[k] != _NOT_RUN}
        if damaged:
            (on_notice or _warn)(_damage_notice(output, damaged, len(bounds)))
            manifest['recomputed'].append({'time': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
                                           'batches': {str(k): v for k, v in damaged.items()}})
        for k in todo:
            manifest['batches'].pop(str(k), None)
        compute, pids = [], []

        def finished(k: int, result: BatchResult, seconds: float, pid: int) -> None:
            manifest['batches'][str(k)] = _write_batch(output, k, result)
            _write_manifest(output, manifest)   # after the batch: a listed file is whole
            compute.append(seconds)
            pids.append(pid)
            if on_batch is not None:
                on_batch(len(bounds) - len(todo) + len(compute), len(bounds))

        if todo and client is None and scheduler is None and not workers:
            for k in todo:
                a, b = bounds[k]
                finished(k, *_batch_task(base, motion, members.rows(a, b), a, grid, keep_tilt))
        elif todo:
            with _client(client, scheduler, workers, threads_per_worker) as dask_client:
                _run_on_cluster(dask_client, base, motion, members, bounds, todo, grid,
                                keep_tilt, finished)
        result = load_campaign(output)
        result.batches_run, result.batches_skipped = len(todo), len(bounds) - len(todo)
        result.batch_compute_s, result.batch_process_ids = compute, pids
        result.batches_recomputed = damaged
        if todo or not _outputs_intact(output, manifest):
            manifest['outputs'] = _write_outputs(output, result, members)
            _write_manifest(output, manifest)
    result.wall_s = time.perf_counter() - start_time
    return result


def load_campaign(output: str) -> CampaignResult:
    """Read a campaign directory's finished batches back, merged in member order."""
    meta = _read_meta(output)
    count, size = meta['inputs']['members']['count'], meta['inputs']['batch_size']
    bounds = batch_bounds(count, size)
    verdicts = _verify_batches(output, bounds, _read_manifest(output))
    missing = [k for k, why in enumerate(verdicts) if why in (_NOT_RUN, _MISSING)]
    if missing:
        raise ValueError(f'{output}: {len(missing)} of {len(bounds)} batches not finished '
                         f'(first: {missing[0]}); run the campaign again to finish it')
    damaged = {k: why for k, why in enumerate(verdicts) if why is not None}
    if damaged:   # not missing: damaged or misplaced
        raise ValueError(_damage_notice(output, damaged, len(bounds), 'not trusted')
                         + '; run the campaign again to recompute them')
    summary = {name: np.zeros((count,) + shape) for name, shape in SUMMARY_FIELDS}
    envelope, tilt = None, None
    for k, (a, b) in enumerate(bounds):
        with np.load(_batch_path(output, k)) as batch:
            if (int(batch['start']), int(batch['stop'])) != (a, b):
                raise ValueError(f'{_batch_path(output, k)} holds members {int(batch["start"])}'
                                 f' to {int(batch["stop"])}, not {a} to {b}; its manifest '
                                 'entry is wrong: run the campaign again in a new directory')
            for name, _ in SUMMARY_FIELDS:
                summary[name][a:b] = batch[name]
            if 'envelope.count' in batch:
                part = Envelope.from_arrays({name: batch[f'envelope.{name}']
                                             for name in Envelope.__dataclass_fields__})
                envelope = part if envelope is None else envelope.merge(part)
            if 'tilt' in batch:
                if tilt is None:
                    tilt = np.zeros((count, batch['tilt'].shape[1]))
                tilt[a:b] = batch['tilt']
    return CampaignResult(output, np.arange(count), summary, envelope, tilt=tilt)


def versions() -> dict[str, str]:
    """Return the versions that can change a campaign's numbers."""
    out = {'gyro_platform': __version__, 'python': platform.python_version(),
           'numpy': np.__version__}
    for name in ('numba', 'llvmlite'):
        try:
            out[name] = __import__(name).__version__
        except ImportError:
            out[name] = 'absent'
    return out


def _dask_versions() -> dict[str, str]:
    """Return the versions of Dask (recorded; they do not change a member's numbers)."""
    out = {}
    for name in ('dask', 'distributed'):
        try:
            out[name] = __import__(name).__version__
        except ImportError:
            out[name] = 'absent'
    return out


def _batch_task(params, motion, members, start, grid, keep_tilt):
    """Run one batch (on a worker): its result, its compute time (s) and the process id."""
    with _KERNEL_LOCK:
        _numba_threads()
        began = time.perf_counter()
        result = run_batch(params, motion, members, start, grid, keep_tilt)
        return result, time.perf_counter() - began, os.getpid()


def _numba_threads() -> None:
    """
    Use NUMBA_NUM_THREADS threads in this thread's parallel kernels.

    A LocalCluster's worker sets its environment after it has imported numba (a spawned
    process first imports the parent's main module), so numba has not read the variable.
    """
    wanted = os.environ.get('NUMBA_NUM_THREADS')
    if not wanted:
        return
    try:
        import numba
    except ImportError:
        return
    n = max(1, min(int(wanted), numba.config.NUMBA_NUM_THREADS))
    if numba.get_num_threads() != n:
        numba.set_num_threads(n)


def _hold(value):
    """Return ``value``: a task whose result is the base motion every batch depends on."""
    return value


def _run_on_cluster(client, params, motion, members, bounds, todo, grid, keep_tilt,
                    finished) -> None:
    """Submit the batches ``todo``, write each as it finishes; cancel the rest on an error."""
    from distributed import as_completed
    token = os.urandom(4).hex()
    # A task, not scatter(): if every worker holding the motion dies, the scheduler rebuilds it.
    motion_future = client.submit(_hold, motion, key=f'gyro-platform-motion-{token}')
    futures = {}
    for k in todo:
        a, b = bounds[k]
        future = client.submit(_batch_task, params, motion_future, members.rows(a, b), a, grid,
                               keep_tilt, key=f'{BATCH_PREFIX}-{k}-{token}')
        futures[future] = k
    try:
        for future in as_completed(futures):
            finished(futures[future], *future.result())
            future.release()
    finally:
        client.cancel(list(futures) + [motion_future])


@contextlib.contextmanager
def _client(client, scheduler, workers, threads_per_worker):
    """Yield a Dask client: the one given, one connected to ``scheduler``, or a local one."""
    if client is not None:
        yield client
        return
    from distributed import Client
    if scheduler is not None:
        with Client(scheduler) as connected:
            yield connected
        return
    with local_cluster(int(workers), threads_per_worker) as cluster, Client(cluster) as local:
        yield local


def local_cluster(workers: int, threads_per_worker: int | None = None, **env):
    """
    Return a ``LocalCluster`` of ``workers`` processes, everything bound to 127.0.0.1.

    One Dask thread per worker, ``threads_per_worker`` numba threads each (default: the cores
    shared evenly); no dashboard, and the scheduler's HTTP endpoint on a free loopback port.
    ``env``: more environment variables of the worker processes.  They are set after the
    worker has imported the parent's main module, so settings numba reads at import
    (``NUMBA_CACHE_DIR``) only take effect for a worker started with them, e.g. by ``dask
    worker``; the thread count is applied at each batch.
    """
    from distributed import LocalCluster
    threads = threads_per_worker or max(1, (os.cpu_count() or 1) // workers)
    env = {'NUMBA_NUM_THREADS': str(threads), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           **{k: str(v) for k, v in env.items()}}
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        host='127.0.0.1', dashboard_address=None,
                        scheduler_kwargs={'dashboard_address': '127.0.0.1:0'}, env=env)


def _motion_inputs(motion: BaseMotion) -> dict:
    return {'source': motion.source, 'samples': int(motion.t.shape[0]),
            't_first_s': float(motion.t[0]), 't_last_s': float(motion.t[-1]),
            'acceleration': motion.acceleration is not None,
            'position': motion.position is not None, 'sha256': motion.fingerprint()}


def _jsonable(value):
    return json.loads(json.dumps(value, default=lambda o: o.tolist() if hasattr(o, 'tolist')
                                 else str(o)))


def _read_meta(output: str) -> dict:
    """Return campaign.json of ``output`` (CampaignMismatchError if it does not read)."""
    path = os.path.join(output, 'campaign.json')
    try:
        with open(path, encoding='utf-8') as f:
            meta = json.load(f)
        meta['inputs']['members']['count'], meta['inputs']['batch_size']
        return meta
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise CampaignMismatchError(f'{path} does not read as a campaign ({reason}); choose '
                                    'another directory') from None


def _prepare_directory(output: str, inputs: dict, members: Members) -> None:
    """Create the campaign directory, or check that it holds this very campaign."""
    meta_path = os.path.join(output, 'campaign.json')
    inputs, found = _jsonable(inputs), _jsonable(versions())
    if os.path.exists(meta_path):
        meta = _read_meta(output)
        for what, ours, theirs in (('inputs', inputs, meta.get('inputs')),
                                   ('versions', found, meta.get('versions'))):
            if ours != theirs:
                keys = sorted(k for k in set(ours) | set(theirs or {})
                              if ours.get(k) != (theirs or {}).get(k))
                raise CampaignMismatchError(
                    f'{output} holds a campaign with other {what} ({", ".join(keys)}); '
                    'choose another directory')
        return
    batches = os.path.join(output, 'batches')
    if set(os.listdir(output)) - _LEFTOVERS or (os.path.isdir(batches) and os.listdir(batches)):
        raise CampaignMismatchError(f'{output} exists and is not a campaign directory; choose '
                                    'another one')
    os.makedirs(batches, exist_ok=True)
    _atomic_write(os.path.join(output, 'members.npz'), _npz_bytes(members.columns()))
    meta = {'format': FORMAT, 'created': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
            'inputs': inputs, 'versions': found, 'scheduler_versions': _dask_versions(),
            'percentile_error': PERCENTILE_ERROR}
    _atomic_write(os.path.join(output, MANIFEST), _manifest_bytes(_empty_manifest()))
    _atomic_write(meta_path, json.dumps(meta, indent=1).encode())   # last: now it is one


class _Lock:
    """The exclusive lock of a campaign directory (see :func:`_locked`)."""

    def __init__(self, output: str, fd: int, created: bool):
        self.output, self.fd, self.created = output, fd, created

    def discard_if_unused(self) -> None:
        """Remove the lock file (and the folder if made here) when no campaign got started."""
        if os.path.exists(os.path.join(self.output, 'campaign.json')):
            return
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(self.output, LOCK))
            if self.created:
                os.rmdir(self.output)


@contextlib.contextmanager
def _locked(output: str):
    """
    Hold the exclusive lock of ``output`` (created if needed) for a campaign's run.

    ``fcntl.flock`` on ``campaign.lock``, released by the kernel when the process ends however
    it ends; the file holds the holder's pid for the message of the one refused.
    """
    if os.path.lexists(output) and not os.path.isdir(output):
        raise CampaignMismatchError(f'{output} exists and is not a directory; choose another '
                                    'output')
    created = not os.path.lexists(output)
    os.makedirs(output, exist_ok=True)
    path = os.path.join(output, LOCK)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            holder = (os.pread(fd, 32, 0).decode('ascii', 'replace').split() or ['unknown'])[0]
            os.close(fd)
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            raise CampaignBusyError(f'{output} is in use by another campaign (pid {holder}); '
                                    'wait for it to end or choose another directory') from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)   # the holder we waited for removed this file: lock the new one
    pid = f'{os.getpid()}\n'.encode()
    os.pwrite(fd, pid, 0)   # then cut: a reader never sees an empty file
    os.ftruncate(fd, len(pid))
    try:
        yield _Lock(output, fd, created)
    finally:
        os.close(fd)


def _batch_path(output: str, k: int) -> str:
    return os.path.join(output, 'batches', f'batch_{k:06d}.npz')


def _fsync_dir(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all (a killed client leaves no half file)."""
    partial = f'{path}.partial'
    with open(partial, 'wb') as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(partial, path)
    _fsync_dir(os.path.dirname(path) or '.')   # the rename itself survives a power cut


def _npz_bytes(arrays: dict) -> bytes:
    """Return ``arrays`` as a compressed ``.npz`` whose bytes depend on the arrays only."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, 'w', zipfile.ZIP_DEFLATED) as archive:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(f'{name}.npy', date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, 'w', force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
    return buffer.getvalue()


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _file_entry(path: str, limit: int | None = None) -> dict | None:
    """
    Return the checksum entry of the regular file at ``path`` (None if it cannot be read).

    At most ``limit`` + 1 bytes are read: a file longer than its entry says is wrong anyway
    (and a symlink to ``/dev/zero`` or a FIFO in its place is not read at all).
    """
    digest, size = hashlib.sha256(), 0
    try:
        if not os.path.isfile(path):
            return None
        with open(path, 'rb') as f:
            while limit is None or size <= limit:
                block = f.read(1 << 20)
                if not block:
                    break
                digest.update(block)
                size += len(block)
    except OSError:
        return None
    return {'sha256': digest.hexdigest(), 'bytes': size}


def _empty_manifest() -> dict:
    return {'format': FORMAT, 'batches': {}, 'outputs': {}, 'recomputed': []}


def _manifest_bytes(manifest: dict) -> bytes:
    return json.dumps(manifest, indent=1, sort_keys=True).encode()


def _read_manifest(output: str) -> dict:
    """Return the manifest; an empty one if it is missing or does not read (all unverified)."""
    try:
        with open(os.path.join(output, MANIFEST), encoding='utf-8') as f:
            manifest = json.load(f)
        if not (isinstance(manifest.get('batches'), dict)
                and isinstance(manifest.get('outputs'), dict)
                and isinstance(manifest.get('recomputed'), list)):
            raise ValueError('not a manifest')
        return manifest
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        return _empty_manifest()


def _write_manifest(output: str, manifest: dict) -> None:
    _atomic_write(os.path.join(output, MANIFEST), _manifest_bytes(manifest))


_NOT_RUN = 'not run'
_MISSING = 'missing'


def _verify_batches(output: str, bounds: list, manifest: dict) -> list:
    """
    Per batch: None when its file matches its manifest entry, else why not.

    ``_NOT_RUN`` for a batch with neither file nor entry (not finished yet, nothing to say);
    otherwise a short reason: missing, empty, truncated, holds another batch, checksum.
    """
    listed = manifest['batches']
    owner = {entry['sha256']: int(k) for k, entry in listed.items()
             if _valid_entry(entry) and k.isdigit()}
    verdicts = []
    for k, (a, b) in enumerate(bounds):
        want = listed.get(str(k))
        path = _batch_path(output, k)
        exists = os.path.lexists(path)
        if not _valid_entry(want) or (want.get('start'), want.get('stop')) != (a, b):
            verdicts.append('not in the manifest' if exists else _NOT_RUN)
            continue
        got = _file_entry(path, want['bytes']) if exists else None
        if got is None:
            verdicts.append(_MISSING if not exists else 'unreadable')
        elif got['sha256'] == want.get('sha256') and got['bytes'] == want.get('bytes'):
            verdicts.append(None)
        elif owner.get(got['sha256'], k) != k:
            verdicts.append(f"holds batch {owner[got['sha256']]}'s results")
        elif got['bytes'] == 0:
            verdicts.append('empty')
        elif got['bytes'] < want.get('bytes', 0):
            verdicts.append(f"truncated to {got['bytes']} of {want['bytes']} bytes")
        else:
            verdicts.append('checksum mismatch')
    return verdicts


def _damage_notice(output: str, damaged: dict, total: int, doing: str = 'recomputing') -> str:
    """One line: which batch files of ``output`` are not trusted, and why."""
    shown = '; '.join(f'batch {k}: {why}' for k, why in list(damaged.items())[:4])
    more = f'; and {len(damaged) - 4} more' if len(damaged) > 4 else ''
    return (f'campaign {output}: {doing} {len(damaged)} of {total} finished batches whose '
            f'files are damaged, missing or misplaced ({shown}{more})')


def _warn(text: str) -> None:
    print(f'gyro-platform: warning: {text}', file=sys.stderr, flush=True)


def _outputs_intact(output: str, manifest: dict) -> bool:
    """Tell whether every merged output written before matches its checksum."""
    listed = manifest['outputs']
    return bool(listed) and all(
        _valid_entry(entry) and _file_entry(os.path.join(output, name), entry['bytes'])
        == {'sha256': entry['sha256'], 'bytes': entry['bytes']}
        for name, entry in listed.items())


def _valid_entry(entry) -> bool:
    return (isinstance(entry, dict) and isinstance(entry.get('sha256'), str)
            and isinstance(entry.get('bytes'), int) and entry['bytes'] >= 0)


def _write_batch(output: str, k: int, result: BatchResult) -> dict:
    """Write batch ``k``'s file; return its manifest entry (checksum, size, members)."""
    arrays = {'start': np.int64(result.start), 'stop': np.int64(result.stop)}
    arrays.update(result.summary)
    if result.envelope is not None:
        arrays.update({f'envelope.{name}': value
                       for name, value in result.envelope.arrays().items()})
    if result.tilt is not None:
        arrays['tilt'] = result.tilt
    data = _npz_bytes(arrays)
    _atomic_write(_batch_path(output, k), data)
    return {'sha256': _sha256(data), 'bytes': len(data), 'start': int(result.start),
            'stop': int(result.stop)}


def _write_outputs(output: str, result: CampaignResult, members: Members,
                   percentiles=DEFAULT_PERCENTILES) -> dict:
    """Write summary.csv and the merged envelope (npz and csv); return their checksums."""
    written = {}

    def write(name: str, data: bytes) -> None:
        _atomic_write(os.path.join(output, name), data)
        written[name] = {'sha256': _sha256(data), 'bytes': len(data)}

    names = ['member']
    columns = [result.member_index[:, None]]
    for name, col in members.columns().items():
        col = col.reshape(len(members), -1)
        names += [name] if col.shape[1] == 1 else [f'{name}_{c}' for c in 'xyz'[:col.shape[1]]]
        columns.append(col)
    units = {'max_tilt': 'rad', 'max_tilt_time': 's', 'final_tilt': 'rad',
             'final_error_angles': 'rad', 'max_norm_error': '1'}
    for name, shape in SUMMARY_FIELDS:
        if name in ('final_error', 'final_orientation'):
            continue   # quaternions: in the batch files
        col = result.summary[name].reshape(len(members), -1)
        names += ([f'{name}_{units[name]}'] if not shape else
                  [f'{name}_{c}_{units[name]}' for c in 'xyz'])
        columns.append(col)
    table = np.hstack([c.astype(np.float64) for c in columns])
    text = io.StringIO()
    np.savetxt(text, table, fmt=['%d'] + ['%.17g'] * (table.shape[1] - 1), delimiter=',',
               header=','.join(names), comments='')
    write('summary.csv', text.getvalue().encode())
    env = result.envelope
    if env is None:
        return written
    write('envelope.npz', _npz_bytes(env.arrays()))
    table = np.column_stack([env.t, env.count, env.mean, env.std, env.minimum]
                            + [env.percentile(q) for q in percentiles] + [env.maximum])
    head = ['t_s', 'count', 'mean_rad', 'std_rad', 'min_rad'] + [
        f'p{q:g}_rad' for q in percentiles] + ['max_rad']
    text = io.StringIO()
    np.savetxt(text, table, fmt=['%.17g', '%d'] + ['%.17g'] * (table.shape[1] - 2),
               delimiter=',', header=','.join(head), comments='')
    write('envelope.csv', text.getvalue().encode())
    return written
