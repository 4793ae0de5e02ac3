"""
Ensembles: M platforms over the same base motion, with per-member initial errors or bodies.

The base motion, the pivot's track and the reference kinematics at every RK4 stage do not depend
on the platform's attitude, so they are computed once per block of samples and shared by all
members (``kernel.batch.track_block``); each member then only integrates its attitude
(``kernel.batch.members_block``, parallel over members).  Every member's numbers are those of a
single :func:`gyro_platform.simulate` run with the member's parameters (tested).
"""
from __future__ import annotations

from dataclasses import dataclass

from gyro_platform.core.kernel import batch
from gyro_platform.core.kernel.face import (config_value, ensemble_buffers, final_field,
                                            info_field, new_finals, new_info, new_memory,
                                            new_stage_kinematics, new_state, switches)
from gyro_platform.core.kernel_status import kernel_error, NonFiniteStateError
from gyro_platform.core.parameters import CORE_BY_NAME, ParameterError, validate_params
from gyro_platform.core.simulator import sample_arrays
import numpy as np

KEEP = ('all', 'tilt', 'summary')
# Parameters that shape the shared track: members that differ in one get a track of their own.
TRACK_PARAMETERS = ('earth_radius', 'gravity', 'earth_rate', 'initial_latitude',
                    'initial_longitude', 'max_step')
# A group shares the configuration's switches too (kernel.face.SWITCHES): the track's
# kinematics depend on the trihedron's, and the vectorised member loop needs one form, spin law
# and ideal frame for all.
BLOCK_STEPS = 4096  # RK4 steps of kinematics kept at a time (4096 x 5 x 13 x 8 B = 2 MB)
MAX_BLOCK_STEPS = 1 << 20  # a longer interval than BLOCK_STEPS grows the block up to this


@dataclass
class EnsembleResult:
    """
    Outputs of :func:`simulate_ensemble` for M members at N sample times.

    Always: ``t`` (N,) s; ``latitude``, ``longitude`` (N,) deg of the shared track (members
    with their own track parameters: those of member 0); ``max_tilt`` (M,) rad and
    ``max_tilt_time`` (M,) s; ``final_orientation``, ``final_error`` (M, 4) w,x,y,z,
    ``final_tilt`` (M,) rad, ``final_error_angles`` (M, 3) rad at the last sample;
    ``max_norm_error`` (M,).  With keep='all': ``orientation``, ``error`` (M, N, 4),
    ``tilt`` (M, N), ``error_angles`` (M, N, 3); with keep='tilt': ``tilt`` only.
    """

    t: np.ndarray
    latitude: np.ndarray
    longitude: np.ndarray
    max_tilt: np.ndarray
    max_tilt_time: np.ndarray
    final_orientation: np.ndarray
    final_error: np.ndarray
    final_tilt: np.ndarray
    final_error_angles: np.ndarray
    max_norm_error: np.ndarray
    orientation: np.ndarray | None = None
    error: np.ndarray | None = None
    tilt: np.ndarray | None = None
    error_angles: np.ndarray | None = None


def simulate_ensemble(params: dict | None, t, velocity_enu, acceleration_enu=None,
                      position=None, *, initial_error=None, initial_error_rate=None,
                      overrides: dict | None = None, keep: str = 'summary',
                      member_index=None) -> EnsembleResult:
    """
    Simulate M platforms over one sampled base motion (compiled, parallel over members).

    Parameters
    ----------
    params : dict
        Parameters shared by all members (see :class:`gyro_platform.Simulator`).
    t, velocity_enu, acceleration_enu, position
        As for :func:`gyro_platform.simulate`: (N,) s, (N, 3) m/s ENU, (N, 3) m/s² or None,
        (N, 2) fixes in degrees (rows of NaN: no fix) or None.
    initial_error : (M, 3) array_like, optional
        Per-member rotation vector (rad, ideal axes) from the ideal to the actual frame.
    initial_error_rate : (M, 3) array_like, optional
        Per-member error rate (rad/s, ideal axes).
    overrides : dict of str to (M,) array_like, optional
        Per-member values of numeric parameters, e.g. ``{'equatorial_inertia': ...}`` for a
        sweep of the tuning ratio I1/(lm R); (M, 3) for vector parameters such as
        ``disturbance_torque``.
    keep : {'summary', 'tilt', 'all'}
        What per-sample outputs to keep: none (memory O(M)), the tilt (M, N), or everything.
    member_index : (M,) array_like of int, optional
        The members' indices in a larger campaign (default 0 .. M-1): error messages name
        members by them, and a member's random streams (the instrument errors' noise) derive
        from ``noise_seed`` and its index, so that its result does not depend on how the
        campaign is split into ensembles.

    Raises
    ------
    ParameterError
        For a bad parameter of any member (the message names the member).
    ValueError
        For inconsistent shapes or bad samples (the reference path's message).

    """
    if keep not in KEEP:
        raise ValueError(f"keep must be one of {', '.join(map(repr, KEEP))}, got {keep!r}")
    t, vel, acc, pos = sample_arrays(t, velocity_enu, acceleration_enu, position)
    n = t.shape[0]
    if n == 0:
        raise ValueError('an ensemble needs at least one sample')
    members = _member_parameters(params, initial_error, initial_error_rate, overrides)
    m_count = len(members)
    index = np.arange(m_count) if member_index is None else \
        np.asarray(member_index, dtype=np.int64).reshape(-1)
    if index.shape != (m_count,):
        raise ValueError(f'member_index must have one index per member ({m_count}), got '
                         f'{index.shape}')
    members = [_validated(p, int(index[i])) for i, p in enumerate(members)]
    cfgs = np.array([_config(p, int(index[i])) for i, p in enumerate(members)])
    res = EnsembleResult(
        t=t.copy(), latitude=np.zeros(n), longitude=np.zeros(n), max_tilt=np.zeros(m_count),
        max_tilt_time=np.zeros(m_count), final_orientation=np.zeros((m_count, 4)),
        final_error=np.zeros((m_count, 4)), final_tilt=np.zeros(m_count),
        final_error_angles=np.zeros((m_count, 3)), max_norm_error=np.zeros(m_count))
    if keep == 'all':
        res.orientation, res.error = np.zeros((m_count, n, 4)), np.zeros((m_count, n, 4))
        res.error_angles = np.zeros((m_count, n, 3))
    if keep != 'summary':
        res.tilt = np.zeros((m_count, n))
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(members):
        key = tuple(p[name] for name in TRACK_PARAMETERS) + tuple(switches(cfgs[i]))
        groups.setdefault(key, []).append(i)
    motion = (t, vel, np.zeros((1, 3)) if acc is None else acc, acc is not None,
              np.zeros((1, 2)) if pos is None else pos, pos is not None)
    for g, rows in enumerate(groups.values()):
        _run_group(cfgs, np.array(rows), index[rows], motion, keep, res,
                   track_outputs=(g == 0))
    return res


def _member_parameters(params, initial_error, initial_error_rate, overrides) -> list[dict]:
    """Return validated parameter dicts, one per member."""
    base = validate_params(params)
    columns: dict[str, np.ndarray] = {}
    for name, value in (overrides or {}).items():
        if name in ('initial_error', 'initial_error_rate'):
            raise ValueError(f'give {name} as its own (M, 3) argument, not in overrides')
        spec = CORE_BY_NAME.get(name)
        if spec is not None and spec.kind == 'vector3':      # e.g. disturbance_torque
            arr = np.asarray(value, dtype=float)
            if arr.ndim != 2 or arr.shape[1] != 3:
                raise ValueError(f'override {name} must be (M, 3), got {arr.shape}')
            columns[name] = arr
        else:
            columns[name] = np.asarray(value).reshape(-1)
    for name, value in (('initial_error', initial_error),
                        ('initial_error_rate', initial_error_rate)):
        if value is not None:
            arr = np.asarray(value, dtype=float)
            if arr.ndim != 2 or arr.shape[1] != 3:
                raise ValueError(f'{name} must be (M, 3), got {arr.shape}')
            columns[name] = arr
    sizes = {name: len(col) for name, col in columns.items()}
    if len(set(sizes.values())) > 1:
        raise ValueError(f'per-member arrays differ in length: {sizes}')
    m_count = next(iter(sizes.values())) if sizes else 1
    if m_count < 1:
        raise ValueError('an ensemble needs at least one member')
    members = []
    for i in range(m_count):
        p = dict(base)
        for name, col in columns.items():
            value = col[i]
            p[name] = value.tolist() if isinstance(value, np.ndarray) else value.item()
        members.append(p)
    return members


def _validated(p: dict, member: int) -> dict:
    """One member's parameters, validated; the error names the member."""
    try:
        return validate_params(p)
    except ParameterError as err:
        raise ParameterError(err.name, f'member {member}: {err}') from None


def _config(p: dict, member: int) -> np.ndarray:
    """Return the configuration vector of one member's parameters (validated)."""
    try:
        return new_state(p, member, validated=True).config
    except ParameterError as err:
        raise ParameterError(err.name, f'member {member}: {err}') from None


def _run_group(cfgs: np.ndarray, index: np.ndarray, names: np.ndarray, motion: tuple, keep,
               res, track_outputs: bool) -> None:
    """Run the members ``index`` (rows; ``names``: their member indices) into ``res``."""
    t, vel, acc, has_acc, pos, has_pos = motion
    n = t.shape[0]
    cfg_g = np.ascontiguousarray(cfgs[index])
    track_cfg = cfg_g[0]
    mem = new_memory()
    kin, init_kin = new_stage_kinematics(BLOCK_STEPS)
    m_count = len(index)
    # structure of arrays in whole chunks of members, the member index innermost; the pad
    # members repeat member 0 (finite numbers) and are dropped at the end
    chunk = batch.MEMBER_CHUNK
    chunks = -(-m_count // chunk)
    padded = np.concatenate([cfg_g, np.repeat(cfg_g[:1], chunks * chunk - m_count, 0)])
    cfg_t = np.ascontiguousarray(padded.reshape(chunks, chunk, -1).transpose(0, 2, 1))
    z, noise = ensemble_buffers(chunks, chunk)
    status = np.zeros((chunks, chunk), dtype=np.int64)
    fail = np.zeros((chunks, chunk))
    best = np.zeros((chunks, 3, chunk))
    best[:, 0] = -1.0
    final = new_finals(chunks * chunk)
    keep_code = {'all': 2, 'tilt': 1, 'summary': 0}[keep]
    dummy4, dummy3, dummy1 = np.zeros((1, 1, 4)), np.zeros((1, 1, 3)), np.zeros((1, 1))
    ori = np.zeros((m_count, n, 4)) if keep == 'all' else dummy4
    err = np.zeros((m_count, n, 4)) if keep == 'all' else dummy4
    ang = np.zeros((m_count, n, 3)) if keep == 'all' else dummy3
    tilt = np.zeros((m_count, n)) if keep != 'summary' else dummy1
    done = 0
    while done < n:
        info = new_info(min(n - done, BLOCK_STEPS))
        st, val, count, _ = batch.track_block(track_cfg, mem, t, vel, acc, has_acc, pos,
                                              has_pos, done, info.shape[0], kin, info,
                                              init_kin)
        if st:
            i = done + count
            raise kernel_error(int(st), float(val), t=t[i], velocity=vel[i],
                               acceleration=acc[i] if has_acc else None,
                               position=pos[i] if has_pos else None)
        if count == 0:  # one interval longer than the block: grow it
            if val > MAX_BLOCK_STEPS:
                raise ValueError(f'the sample interval ending at t={t[done]!r} s needs '
                                 f'{int(val):,} RK4 steps of max_step, more than an ensemble '
                                 f'takes ({MAX_BLOCK_STEPS:,}): raise max_step')
            kin, _ = new_stage_kinematics(int(val))
            continue
        batch.members_block(padded, cfg_t, z, noise, status, fail, kin, info, init_kin, done,
                            count, keep_code, m_count, ori, err, tilt, ang, best, final)
        if track_outputs:
            res.latitude[done:done + count] = info_field(info, 'lat')[:count]
            res.longitude[done:done + count] = info_field(info, 'lon')[:count]
        failed = np.flatnonzero(status.reshape(-1)[:m_count])
        if failed.size:
            m = failed[0]
            cause = kernel_error(int(status.flat[m]), float(fail.flat[m]),
                                 two_h=float(config_value(cfg_g[m], 'two_h')))
            raise ParameterError('angular_momentum', f'member {int(names[m])}: '
                                 + str(cause).split(': ', 1)[1])
        bad = np.flatnonzero(~np.isfinite(z).all(axis=1).reshape(-1)[:m_count])
        if bad.size:      # the model broke down for a member: never a NaN result
            i = done + count - 1
            raise NonFiniteStateError(
                f'member {int(names[bad[0]])}: the state became non-finite by sample {i} '
                f'(t={float(t[i])!r} s): the parameters are outside where the model holds '
                '(docs/physics.md)', index=i)
        done += count
    best = best.transpose(1, 0, 2).reshape(3, -1)[:, :m_count]
    final = final[:m_count]
    res.max_tilt[index] = 2.0 * np.arctan(np.sqrt(best[0]))
    res.max_tilt_time[index] = t[best[1].astype(np.int64)]
    res.max_norm_error[index] = best[2]
    res.final_orientation[index] = final_field(final, 'orientation')
    res.final_error[index] = final_field(final, 'error')
    res.final_tilt[index] = final_field(final, 'tilt')
    res.final_error_angles[index] = final_field(final, 'error_angles')
    if keep == 'all':
        res.orientation[index], res.error[index], res.error_angles[index] = ori, err, ang
    if keep != 'summary':
        res.tilt[index] = tilt
