"""
Monte Carlo campaigns on Dask: members in batches over one base motion, on any cluster.

:func:`run_campaign` splits the members into batches of consecutive indices, runs each batch
with the compiled :func:`~gyro_platform.core.ensemble.simulate_ensemble` where Dask puts it
(:func:`gyro_platform.core.campaign.run_batch`), and reduces it there: per member the summary
of an ``EnsembleResult``, per batch the tilt envelope on a decimated time grid
(:class:`~gyro_platform.core.campaign.Envelope`).  The same code runs in this process, on a
``LocalCluster`` of worker processes, or on any scheduler (a ``dask scheduler`` / ``dask
worker`` pair, dask-jobqueue's ``SLURMCluster``): pass ``client``, ``scheduler`` or ``workers``.

The answer does not depend on where it ran: a member's numbers depend only on its index and
the campaign's inputs, never on the batch size, the number of workers or the order in which
batches finish (batches are merged in index order).

Output directory::

    campaign.json        inputs (parameters, base motion source and SHA-256, member columns
                         and SHA-256, batch size, envelope grid) and versions
    members.npz          the per-member inputs (initial_error, initial_error_rate,
                         override.<name>)
    batches/batch_<k>.npz  one file per finished batch: its summary rows and its envelope
                         (and its per-sample tilt with keep_tilt), written atomically
    summary.csv          every member's summary (written when all batches are done)
    envelope.npz, envelope.csv   the merged envelope (mergeable form; a table of count, mean,
                         std, min, the percentiles and max per grid time)

Running again with the same directory and inputs skips the finished batches; different inputs
are refused.  A worker killed mid-batch is survived: the scheduler runs its batch again on
another worker, with the same result.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
import io
import json
import os
import platform
import threading
import time

from gyro_platform.core.campaign import (BaseMotion, batch_bounds, BatchResult, check_members,
                                         Envelope, envelope_grid, Members, PERCENTILE_ERROR,
                                         run_batch, SUMMARY_FIELDS)
from gyro_platform.core.parameters import validate_params
from gyro_platform.core.scenarios import make_scenario, sample_scenario
import numpy as np

FORMAT = 1
DEFAULT_BATCH_SIZE = 256  # members: 4 member chunks of the kernel
DEFAULT_ENVELOPE_POINTS = 200
DEFAULT_PERCENTILES = (5.0, 25.0, 50.0, 75.0, 95.0)
BATCH_PREFIX = 'gyro-platform-batch'
# numba's parallel member loop must not be entered by two threads of one worker at once
# (the workqueue threading layer aborts); with `dask worker --nthreads 1` it never waits.
_KERNEL_LOCK = threading.Lock()

__all__ = ['BaseMotion', 'CampaignMismatchError', 'CampaignResult', 'Members', 'bag_motion',
           'load_campaign', 'local_cluster', 'run_campaign', 'scenario_motion']


class CampaignMismatchError(ValueError):
    """The output directory holds a campaign with other inputs or versions."""


@dataclass
class CampaignResult:
    """
    A finished campaign, read back from its directory.

    ``member_index`` (M,); ``summary``: :data:`~gyro_platform.core.campaign.SUMMARY_FIELDS`
    name -> (M, ...) array (rad, s, quaternions); ``envelope``: the merged
    :class:`~gyro_platform.core.campaign.Envelope` (None without one); ``tilt`` (M, N) rad
    only with keep_tilt.  ``batches_run`` / ``batches_skipped``: batches this call ran and
    found already finished; ``wall_s``: this call's wall time; ``batch_compute_s``: the time
    each batch this call ran spent in :func:`run_batch` on its worker, s, and
    ``batch_process_ids`` the process it ran in (in the order they finished).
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
    from gyro_platform.bag.cdr import (BAD_QUATERNION, decode, DECODED, FOREIGN,
                                       heading_rotation, ODOMETRY)
    from gyro_platform.bag.inputs import accepted_types, foreign_decoder, input_layout
    from gyro_platform.bag.reader import BagReader   # mcap and rclpy: only for bags
    from gyro_platform.core.gate import ACCELERATION, FIX, VELOCITY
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
        status, ns, x, y, z = decode(np.frombuffer(data, dtype=np.uint8), layout, rot)
        if status == FOREIGN:
            if msg_type not in decoders:
                decoders[msg_type] = foreign_decoder(msg_type, layout, rot)
            status, ns, x, y, z = decoders[msg_type](data) or (status, ns, x, y, z)
        if status == BAD_QUATERNION:
            raise ValueError(f'{path}: an odometry message on {topic} has an orientation of '
                             f'norm {x:.9g}, not a unit quaternion: a campaign needs a clean '
                             'base motion (gyro-platform replay gates a bag)')
        if status != DECODED:
            raise ValueError(f'{path}: a message on {topic} does not decode')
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
                 on_batch=None) -> CampaignResult:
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

    Raises
    ------
    ParameterError
        For a bad member, before any batch is sent (the message names its index).
    CampaignMismatchError
        ``output`` holds a campaign with other inputs or versions.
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
    _prepare_directory(output, inputs, members)
    todo = [k for k in range(len(bounds)) if not os.path.exists(_batch_path(output, k))]
    compute, pids = [], []

    def finished(k: int, result: BatchResult, seconds: float, pid: int) -> None:
        _write_batch(output, k, result)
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
    if not os.path.exists(os.path.join(output, 'summary.csv')) or todo:
        _write_outputs(output, result, members)
    result.wall_s = time.perf_counter() - start_time
    return result


def load_campaign(output: str) -> CampaignResult:
    """Read a campaign directory's finished batches back, merged in member order."""
    with open(os.path.join(output, 'campaign.json'), encoding='utf-8') as f:
        meta = json.load(f)
    count, size = meta['inputs']['members']['count'], meta['inputs']['batch_size']
    bounds = batch_bounds(count, size)
    missing = [k for k in range(len(bounds)) if not os.path.exists(_batch_path(output, k))]
    if missing:
        raise ValueError(f'{output}: {len(missing)} of {len(bounds)} batches not finished '
                         f'(first: {missing[0]}); run the campaign again to finish it')
    summary = {name: np.zeros((count,) + shape) for name, shape in SUMMARY_FIELDS}
    envelope, tilt = None, None
    for k, (a, b) in enumerate(bounds):
        with np.load(_batch_path(output, k)) as batch:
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
    import gyro_platform
    out = {'gyro_platform': gyro_platform.__version__, 'python': platform.python_version(),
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


def _prepare_directory(output: str, inputs: dict, members: Members) -> None:
    """Create the campaign directory, or check that it holds this very campaign."""
    meta_path = os.path.join(output, 'campaign.json')
    inputs, found = _jsonable(inputs), _jsonable(versions())
    if os.path.exists(meta_path):
        with open(meta_path, encoding='utf-8') as f:
            meta = json.load(f)
        for what, ours, theirs in (('inputs', inputs, meta.get('inputs')),
                                   ('versions', found, meta.get('versions'))):
            if ours != theirs:
                keys = sorted(k for k in set(ours) | set(theirs or {})
                              if ours.get(k) != (theirs or {}).get(k))
                raise CampaignMismatchError(
                    f'{output} holds a campaign with other {what} ({", ".join(keys)}); '
                    'choose another directory')
        return
    if os.path.lexists(output) and not os.path.isdir(output):
        raise CampaignMismatchError(f'{output} exists and is not a directory; choose another '
                                    'output')
    if os.path.isdir(output) and os.listdir(output):
        raise CampaignMismatchError(f'{output} exists and is not a campaign directory; choose '
                                    'another one')
    os.makedirs(os.path.join(output, 'batches'), exist_ok=True)
    with open(os.path.join(output, 'members.npz'), 'wb') as f:
        np.savez(f, **members.columns())
    meta = {'format': FORMAT, 'created': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
            'inputs': inputs, 'versions': found, 'scheduler_versions': _dask_versions(),
            'percentile_error': PERCENTILE_ERROR}
    _atomic_write(meta_path, json.dumps(meta, indent=1).encode())


def _batch_path(output: str, k: int) -> str:
    return os.path.join(output, 'batches', f'batch_{k:06d}.npz')


def _atomic_write(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all (a killed client leaves no half file)."""
    partial = f'{path}.partial'
    with open(partial, 'wb') as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(partial, path)


def _write_batch(output: str, k: int, result: BatchResult) -> None:
    arrays = {'start': np.int64(result.start), 'stop': np.int64(result.stop)}
    arrays.update(result.summary)
    if result.envelope is not None:
        arrays.update({f'envelope.{name}': value
                       for name, value in result.envelope.arrays().items()})
    if result.tilt is not None:
        arrays['tilt'] = result.tilt
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    _atomic_write(_batch_path(output, k), buffer.getvalue())


def _write_outputs(output: str, result: CampaignResult, members: Members,
                   percentiles=DEFAULT_PERCENTILES) -> None:
    """Write summary.csv and the merged envelope (npz and csv)."""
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
    _atomic_write(os.path.join(output, 'summary.csv'), text.getvalue().encode())
    env = result.envelope
    if env is None:
        return
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **env.arrays())
    _atomic_write(os.path.join(output, 'envelope.npz'), buffer.getvalue())
    table = np.column_stack([env.t, env.count, env.mean, env.std, env.minimum]
                            + [env.percentile(q) for q in percentiles] + [env.maximum])
    head = ['t_s', 'count', 'mean_rad', 'std_rad', 'min_rad'] + [
        f'p{q:g}_rad' for q in percentiles] + ['max_rad']
    text = io.StringIO()
    np.savetxt(text, table, fmt=['%.17g', '%d'] + ['%.17g'] * (table.shape[1] - 2),
               delimiter=',', header=','.join(head), comments='')
    _atomic_write(os.path.join(output, 'envelope.csv'), text.getvalue().encode())
