"""
Loops over many samples: a batch simulation, dead reckoning, and ensembles.

* :func:`run_samples` - one simulator over arrays of samples (``simulate()``);
* :func:`reckon` - the track alone (latitude, longitude), integrated exactly as the simulator
  integrates it: the one dead reckoner of the package (scenarios, reports);
* :func:`track_block` + :func:`members_block` - ensembles: the base motion, the track and the
  reference kinematics at every RK4 stage do not depend on the attitude, so they are computed
  once per block of samples and shared by all members, which then only integrate their
  attitude (vectorised over chunks of members, parallel over chunks).
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.drift import drift_z
from gyro_platform.core.kernel.kinematics import attitude_kinematics, degrees_lat_lon
from gyro_platform.core.kernel.layout import (C_ERRORS, C_FORM, CFG_SWITCHES, FIN_SIZE,
                                              GYROCOMPASS, I_CH, I_CHI, I_H, I_K, I_LAT, I_LON,
                                              I_N, I_SH, I_SHI, KIN_SIZE, M_COUNT, M_ERRVAL,
                                              M_STARTED, M_T, NOISE_SIZE, OK, OUT_SIZE, STAGES)
from gyro_platform.core.kernel.step import (attitude_step, begin_sample, check_sample,
                                            checked_step, config_tuple, end_sample, error_step,
                                            first_attitude, initial_attitude_state, NO_CONFIG,
                                            outputs, track_step)
from gyro_platform.jit import (column_into, jit, jit_inline, jit_parallel, prange, row_into,
                               tuple_setitem)
import numpy as np

# members advanced side by side: a chunk's state is (8, MEMBER_CHUNK), the member innermost
MEMBER_CHUNK = 64


@jit_inline
def _checked(mem, t, vel, acc, has_acc, pos, has_pos, i):
    """
    :func:`check_sample` of sample i against the simulator in ``mem``.

    Returns (status, value, acceleration row, fix flag, fix row).  The flags are computed, not
    constants: numba would compile another copy of begin_sample for a literal False.
    """
    started = mem[M_COUNT] != 0.0
    t_last = mem[M_T + int(mem[M_COUNT]) - 1] if started else 0.0
    ia = i if has_acc else 0
    ip = i if has_pos else 0
    fix = has_pos and not math.isnan(pos[ip, 0])
    st, val = check_sample(t[i], t_last, started, vel[i, 0], vel[i, 1], vel[i, 2], has_acc,
                           acc[ia, 0], acc[ia, 1], acc[ia, 2], fix, pos[ip, 0], pos[ip, 1])
    return st, val, ia, fix, ip


# =========================================================================== one simulator
@jit
def run_samples(cfg_vec, mem, t, vel, acc, has_acc, pos, has_pos, count, rows):
    """
    Run the simulator over samples [0, count) into rows (count, OUT_SIZE).

    vel, acc (N, 3) ENU (acc is ignored unless has_acc), pos (N, 2) degrees (rows of NaN:
    no fix; ignored unless has_pos).  Returns (status, index of the failing sample or count);
    ERR_NONFINITE when the state became non-finite (the row is not written).
    """
    cfg = config_tuple(cfg_vec)
    out = np.empty(OUT_SIZE)
    for i in range(count):
        ia = i if has_acc else 0
        ip = i if has_pos else 0
        fix = has_pos and not math.isnan(pos[ip, 0])
        st = checked_step(cfg, mem, t[i], vel[i, 0], vel[i, 1], vel[i, 2], has_acc, acc[ia, 0],
                          acc[ia, 1], acc[ia, 2], fix, pos[ip, 0], pos[ip, 1], out)
        if st != OK:
            return st, i
        for j in range(OUT_SIZE):
            rows[i, j] = out[j]
    return OK, count


@jit
def reckon(cfg_vec, mem, t, vel, acc, has_acc, pos, has_pos, count, lat, lon):
    """
    Dead reckoning over samples [0, count): latitude, longitude (deg) of the track.

    The same base motion and RK4 track as the simulator's, fixes included (pos as in
    :func:`run_samples`); ``cfg_vec`` needs only the Earth and the step (any trihedron but
    the fixed one).  ``mem`` carries the state from call to call.  Returns (status, index of
    the failing sample or count).
    """
    cfg = config_tuple(cfg_vec)
    for i in range(count):
        st, val, ia, fix, ip = _checked(mem, t, vel, acc, has_acc, pos, has_pos, i)
        if st != OK:
            mem[M_ERRVAL] = val
            return st, i
        st, first, t_prev, count_h, ae, an, hc, n, h, tail, anchor, kin, _ = begin_sample(
            cfg, mem, t[i], vel[i, 0], vel[i, 1], has_acc, acc[ia, 0], acc[ia, 1], fix,
            pos[ip, 0], pos[ip, 1])
        if st != OK:
            return st, i
        if not first:
            for j in range(n):
                tau = j * h
                tau_end = t[i] - t_prev if j == n - 1 else tau + h
                st, val, tail, _, kin = track_step(cfg, hc, tau, h, tau_end, tail, anchor, kin)
                if st != OK:
                    mem[M_ERRVAL] = val
                    return st, i
            st, tail, _, _ = end_sample(cfg, mem, count_h, ae, an, hc, t[i] - t_prev, tail,
                                        anchor, kin, fix, pos[ip, 0], pos[ip, 1])
            if st != OK:
                return st, i
        lat[i], lon[i] = degrees_lat_lon(tail[1], tail[2])
    return OK, count


# =========================================================================== ensembles
@jit
def track_block(cfg_vec, mem, t, vel, acc, has_acc, pos, has_pos, i0, count, kin, info,
                init_kin):
    """
    Compute the shared base motion of an ensemble over samples i0.. (``count`` at most).

    Advances the track in ``mem`` as the simulator does and stores the kinematics of every
    RK4 stage in kin (steps, STAGES, KIN_SIZE) and per sample: info (n, h, first kin row,
    half-angles, latitude, longitude).  init_kin[0] receives the first sample's kinematics,
    init_kin[1] the initial state's.  Stops early when kin is full (value: the rows the next
    interval needs).  Returns (status, value, samples done, kin rows used).
    """
    cfg = config_tuple(cfg_vec)
    steps = 0
    capacity = kin.shape[0]
    for s in range(count):
        i = i0 + s
        st, val, ia, fix, ip = _checked(mem, t, vel, acc, has_acc, pos, has_pos, i)
        if st != OK:
            return st, val, s, steps
        started = mem[M_STARTED] != 0.0
        st, first, t_prev, count_h, ae, an, hc, n, h, tail, anchor, k, k0 = begin_sample(
            cfg, mem, t[i], vel[i, 0], vel[i, 1], has_acc, acc[ia, 0], acc[ia, 1], fix,
            pos[ip, 0], pos[ip, 1])
        if st != OK:
            return st, mem[M_ERRVAL], s, steps
        if steps + n > capacity:  # an interval commits nothing in begin_sample: redo it later
            return OK, float(n), s, steps
        if first:
            k13 = attitude_kinematics(k)
            for j in range(KIN_SIZE):
                init_kin[0, j] = k13[j]
            _, hal = first_attitude(cfg, k13)
        else:
            if not started:
                k13 = attitude_kinematics(k0)
                for j in range(KIN_SIZE):
                    init_kin[1, j] = k13[j]
            for j in range(n):
                tau = j * h
                tau_end = t[i] - t_prev if j == n - 1 else tau + h
                st, val, tail, kins, k = track_step(cfg, hc, tau, h, tau_end, tail, anchor, k)
                if st != OK:
                    return st, val, s, steps
                for g in range(STAGES):
                    for q in range(KIN_SIZE):
                        kin[steps + j, g, q] = kins[g][q]
            st, tail, hal, _ = end_sample(cfg, mem, count_h, ae, an, hc, t[i] - t_prev, tail,
                                          anchor, k, fix, pos[ip, 0], pos[ip, 1])
            if st != OK:
                return st, mem[M_ERRVAL], s, steps
        info[s, I_N], info[s, I_H], info[s, I_K] = n, h, steps
        info[s, I_CH], info[s, I_SH], info[s, I_CHI], info[s, I_SHI] = hal
        info[s, I_LAT], info[s, I_LON] = degrees_lat_lon(tail[1], tail[2])
        steps += n
    return OK, 0.0, count, steps


@jit_inline
def kin_row(kin, r, g):
    """kin[r, g] as a KIN_SIZE-tuple."""
    return (kin[r, g, 0], kin[r, g, 1], kin[r, g, 2], kin[r, g, 3], kin[r, g, 4], kin[r, g, 5],
            kin[r, g, 6], kin[r, g, 7], kin[r, g, 8], kin[r, g, 9], kin[r, g, 10],
            kin[r, g, 11], kin[r, g, 12])


@jit_inline
def kin_rows(kin, r):
    """Return the five stage kinematics of step r."""
    return (kin_row(kin, r, 0), kin_row(kin, r, 1), kin_row(kin, r, 2), kin_row(kin, r, 3),
            kin_row(kin, r, 4))


@jit_inline
def init_row(init_kin, g):
    """init_kin[g] as a KIN_SIZE-tuple."""
    return (init_kin[g, 0], init_kin[g, 1], init_kin[g, 2], init_kin[g, 3], init_kin[g, 4],
            init_kin[g, 5], init_kin[g, 6], init_kin[g, 7], init_kin[g, 8], init_kin[g, 9],
            init_kin[g, 10], init_kin[g, 11], init_kin[g, 12])


@jit_inline
def config_row(cfgs, m):
    """:func:`config_tuple` of row m of a (M, CFG_SIZE) array, without making a view."""
    return row_into(NO_CONFIG, 0, cfgs, m)


@jit_inline
def member_config(cf, form, cfg_t, k):
    """
    Return the configuration tuple of member k of a chunk.

    The shared switches of cf with ``form`` (a constant at the call, so the branches on it
    fold away and the member loop is straight-line) and k's numbers from cfg_t (CFG_SIZE,
    chunk).
    """
    return column_into(tuple_setitem(cf, C_FORM, form), CFG_SWITCHES, cfg_t, k)


@jit_inline
def member_state(z, k):
    """Column k of a chunk's state z (8, MEMBER_CHUNK) as an 8-tuple."""
    return (z[0, k], z[1, k], z[2, k], z[3, k], z[4, k], z[5, k], z[6, k], z[7, k])


@jit_inline
def set_member_state(z, k, y):
    """Column k of z := the 8-tuple y."""
    z[0, k], z[1, k], z[2, k], z[3, k] = y[0], y[1], y[2], y[3]
    z[4, k], z[5, k], z[6, k], z[7, k] = y[4], y[5], y[6], y[7]


@jit_inline
def member_noise(noise, k):
    """Column k of a chunk's noise states (NOISE_SIZE, MEMBER_CHUNK) as a tuple."""
    return (noise[0, k], noise[1, k], noise[2, k], noise[3, k], noise[4, k], noise[5, k],
            noise[6, k])


@jit_inline
def set_member_noise(noise, k, ns):
    """Column k of noise := the noise state ns."""
    for q in range(NOISE_SIZE):
        noise[q, k] = ns[q]


@jit_inline
def _plain_steps(cf, form, cfg_t, z, noise, best, h, kins):
    """Step the members without instrument errors: :func:`attitude_step` as in error_step."""
    for k in range(MEMBER_CHUNK):
        cfg = member_config(cf, form, cfg_t, k)
        y, e = attitude_step(cfg, member_state(z, k), h, kins,
                             drift_z(cfg, member_noise(noise, k)))
        set_member_state(z, k, y)
        best[2, k] = max(best[2, k], e)


@jit_inline
def _error_steps(cf, form, cfg_t, z, noise, best, h, kins):
    """Step the members with their instrument errors (:func:`error_step`)."""
    for k in range(MEMBER_CHUNK):
        y, e, ns, _, _ = error_step(member_config(cf, form, cfg_t, k), member_state(z, k),
                                    member_noise(noise, k), h, kins, form == 1.0)
        set_member_state(z, k, y)
        set_member_noise(noise, k, ns)
        best[2, k] = max(best[2, k], e)


@jit
def advance_steps(cf, cfg_t, z, noise, best, h, kins, errors):
    """
    One RK4 step of a chunk's members: the vectorised loop.

    The helpers get the form as a literal (the branches on it fold away).  ``errors``: whether
    any member of the chunk has instrument errors; without, the loop calls
    :func:`attitude_step` as :func:`error_step` does for such a member (the same arithmetic,
    the same bits) but with no branch per member, so that it stays straight-line and
    vectorises across the chunk (about 3 times the platform-steps/s).
    """
    if cf[C_FORM] == GYROCOMPASS:
        if errors:
            _error_steps(cf, 1.0, cfg_t, z, noise, best, h, kins)
        else:
            _plain_steps(cf, 1.0, cfg_t, z, noise, best, h, kins)
    elif errors:
        _error_steps(cf, 0.0, cfg_t, z, noise, best, h, kins)
    else:
        _plain_steps(cf, 0.0, cfg_t, z, noise, best, h, kins)


@jit
def track_max_tilt(z, best, i):
    """best[0] := max tan²(tilt/2) and best[1] := its sample index i (tilt of λ: z from up)."""
    for k in range(MEMBER_CHUNK):
        den = z[0, k] * z[0, k] + z[3, k] * z[3, k]
        ratio = (z[1, k] * z[1, k] + z[2, k] * z[2, k]) / den if den > 0.0 else math.inf
        higher = ratio > best[0, k]
        best[0, k] = ratio if higher else best[0, k]
        best[1, k] = i if higher else best[1, k]


@jit
def advance_chunk(c, cfgs, cfg_t, z, noise, status, fail, kin, info, init_kin, o0, count,
                  keep, m_count, ori, err, tilt, ang, best, final):
    """
    Chunk c's members over a track block: the attitude RK4 steps on the shared kinematics.

    keep: 2 = all outputs into ori/err (M, N, 4), tilt (M, N), ang (M, N, 3) at sample
    o0 + s; 1 = tilt only; 0 = none.  best (3, MEMBER_CHUNK): largest tan²(tilt/2), its
    sample index, largest ||λ| - 1|; final: the outputs at the block's last sample.  A
    failure at the initial state (ERR_ANGULAR_MOMENTUM) goes to status, its value to fail.
    """
    m0 = c * MEMBER_CHUNK
    real = min(MEMBER_CHUNK, m_count - m0)  # members past m_count only pad the chunk
    cf = config_row(cfgs, m0)
    errors = False
    for k in range(MEMBER_CHUNK):
        errors = errors or cfg_t[C_ERRORS, k] != 0.0
    for s in range(count):
        i = o0 + s
        if i == 0:
            for k in range(MEMBER_CHUNK):
                y, _ = first_attitude(config_row(cfgs, m0 + k), init_row(init_kin, 0))
                set_member_state(z, k, y)
        else:
            if i == 1:
                for k in range(MEMBER_CHUNK):
                    st, val, y, ns = initial_attitude_state(
                        config_row(cfgs, m0 + k), init_row(init_kin, 1),
                        member_noise(noise, k), i < 0)   # not seeded (a computed False)
                    status[k], fail[k] = st, val
                    set_member_state(z, k, y)
                    set_member_noise(noise, k, ns)
            n = int(info[s, I_N])
            h = info[s, I_H]
            r = int(info[s, I_K])
            for j in range(n):
                advance_steps(cf, cfg_t, z, noise, best, h, kin_rows(kin, r + j), errors)
        track_max_tilt(z, best, i)
        if keep == 2 or s == count - 1:
            for k in range(real):
                m = m0 + k
                o = outputs(z[0, k], z[1, k], z[2, k], z[3, k], info[s, I_CH], info[s, I_SH],
                            info[s, I_CHI], info[s, I_SHI])
                if s == count - 1:
                    for q in range(FIN_SIZE):      # the FINAL table: outputs()'s order
                        final[m, q] = o[q]
                if keep == 2:
                    for q in range(4):
                        ori[m, i, q] = o[q]
                        err[m, i, q] = o[4 + q]
                    tilt[m, i] = o[8]
                    for q in range(3):
                        ang[m, i, q] = o[9 + q]
        if keep == 1:
            for k in range(real):
                tilt[m0 + k, i] = 2.0 * math.atan2(
                    math.sqrt(z[1, k] * z[1, k] + z[2, k] * z[2, k]),
                    math.sqrt(z[0, k] * z[0, k] + z[3, k] * z[3, k]))


@jit_parallel
def members_block(cfgs, cfg_t, z, noise, status, fail, kin, info, init_kin, o0, count, keep,
                  m_count, ori, err, tilt, ang, best, final):
    """
    Every member's attitude over ``count`` samples of a track block, from sample o0 on.

    Members are padded to whole chunks: cfgs (C * MEMBER_CHUNK, CFG_SIZE), cfg_t (C,
    CFG_SIZE, MEMBER_CHUNK) its chunked transpose, z (C, 8, MEMBER_CHUNK), noise (C,
    NOISE_SIZE, MEMBER_CHUNK) the members' noise states, best (C, 3,
    MEMBER_CHUNK), status, fail (C, MEMBER_CHUNK), final (C * MEMBER_CHUNK, FIN_SIZE); m_count
    members are real.  All share every code (trihedron, form, spin law, ideal frame).
    """
    for c in prange(z.shape[0]):
        advance_chunk(c, cfgs, cfg_t[c], z[c], noise[c], status[c], fail[c], kin, info,
                      init_kin, o0, count, keep, m_count, ori, err, tilt, ang, best[c], final)
