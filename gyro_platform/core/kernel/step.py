"""
One sample interval: classical RK4 in ⌈Δt / max_step⌉ equal steps, norm-stabilised.

The state is the track (ψ_free, φ, L) and the attitude (λ, λ') of C(4.10), or (λ, λ4) of the
gyrohorizoncompass.  The track does not depend on the attitude, so each RK4 step first runs
the track's stages (:func:`track_step`, which also gives the reference kinematics at every
stage) and then the attitude's on them (:func:`attitude_step`): one RK4 step of the joint
state, split so that ensembles compute the track once for all their members.

Stabilisation (docs/physics.md, "Numerics"): C(4.10) does not attract |λ| = 1 (ε'' = 2χε to
first order), so after every step λ is renormalised and λ' projected back onto λ·λ' = 0 and
C(3.11).
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.drift import (add_drift, draw_bias, drift_z, inertia, perturb,
                                             start_noise, torque_acceleration)
from gyro_platform.core.kernel.equations import accel_second_order, project_rate, rates_gyrocompass
from gyro_platform.core.kernel.kinematics import (anchor_for, attitude_kinematics, commit_history,
                                                  degrees_lat_lon, failed_kinematics,
                                                  first_kinematics, frame_half_angles, hermite,
                                                  interval_motion, jerk_dependent, keep_caches,
                                                  kept_kinematics, kinematics, kinematics_at,
                                                  sincos_near, spin)
from gyro_platform.core.kernel.layout import (C_A, C_DRIFT, C_ERROR, C_ERROR_RATE, C_ERRORS,
                                              C_FORM, C_GRAVITY, C_IDEAL, C_LAT0, C_LM, C_LM_K,
                                              C_LON0, C_MAX_STEP, C_RADIUS, C_TORQUE, C_TWO_H,
                                              CFG_SIZE, ERR_ACCELERATION, ERR_ANGULAR_MOMENTUM,
                                              ERR_FIX, ERR_NONFINITE, ERR_ORDER, ERR_STEPS,
                                              ERR_TIME, ERR_VELOCITY, GYROCOMPASS, IDEAL_DARBOUX,
                                              LATITUDE_LIMIT_DEG, M_ACCEL, M_COUNT, M_DRIFT_ANGLE,
                                              M_ERROR_TIME, M_ERRVAL, M_HAS_ACCEL, M_IMPULSE,
                                              M_KIN_VALID, M_LAT0, M_LON0, M_NOISE, M_SEEDED,
                                              M_STARTED, M_T, M_V, M_Y, MAX_INTERVAL_STEPS,
                                              NOISE_SIZE, O_ANG, O_ERR, O_F, O_H, O_LAT, O_LON,
                                              O_N, O_NORM, O_ORI, O_T, O_TILT, O_W, OK, Y_ATTITUDE,
                                              Y_LAT, Y_LON, Y_PSI)
from gyro_platform.core.kernel.quaternion import (from_rotation_vector, multiply,
                                                  rotate_to_instrument, swing_twist)
from gyro_platform.jit import jit, jit_inline, row_into

NAN = math.nan
NO_KIN = (NAN,) * 13
NO_CONFIG = (0.0,) * CFG_SIZE    # the tuple config_tuple fills


@jit_inline
def substeps(interval, max_step):
    """⌈interval/max_step⌉, at least 1 (the 1e-9 slack keeps interval = max_step at one)."""
    return max(1, math.ceil(interval / max_step - 1e-9))


@jit_inline
def config_tuple(cfg):
    """Return the configuration vector as a tuple: by value, calls cost no refcounting."""
    return row_into(NO_CONFIG, 0, cfg, 0)


# =========================================================================== the track
@jit_inline
def track_step(cfg, hc, tau, h, tau_end, tail, anchor, kin):
    """
    One RK4 step of the track (ψ_free, φ, L), and the kinematics at its stages.

    ``kin`` is the :func:`kinematics` at (tau, tail), the previous step's end.  Returns
    (status, value, new tail, kinematics at the four stages and at tau_end (attitude fields),
    the full kinematics at tau_end).
    """
    y0, y1, y2 = tail
    f = 0.5 * h
    a1, b1, c1 = kin[15], kin[16], kin[17]
    kin2 = kinematics_at(cfg, hc, tau + f, y0 + f * a1, y1 + f * b1, anchor)
    if kin2[0] != OK:
        return kin2[0], kin2[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN), kin2
    a2, b2, c2 = kin2[15], kin2[16], kin2[17]
    kin3 = kinematics_at(cfg, hc, tau + f, y0 + f * a2, y1 + f * b2, anchor)
    if kin3[0] != OK:
        return kin3[0], kin3[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN), kin3
    a3, b3, c3 = kin3[15], kin3[16], kin3[17]
    kin4 = kinematics_at(cfg, hc, tau + h, y0 + h * a3, y1 + h * b3, anchor)
    if kin4[0] != OK:
        return kin4[0], kin4[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN), kin4
    a4, b4, c4 = kin4[15], kin4[16], kin4[17]
    g = h / 6.0
    new = (y0 + g * (a1 + 2.0 * a2 + 2.0 * a3 + a4), y1 + g * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
           y2 + g * (c1 + 2.0 * c2 + 2.0 * c3 + c4))
    kin5 = kinematics_at(cfg, hc, tau_end, new[0], new[1], anchor)
    if kin5[0] != OK:
        return kin5[0], kin5[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN), kin5
    return OK, 0.0, new, (attitude_kinematics(kin), attitude_kinematics(kin2),
                          attitude_kinematics(kin3), attitude_kinematics(kin4),
                          attitude_kinematics(kin5)), kin5


# =========================================================================== the attitude
@jit_inline
def attitude_rates(cfg, z, k):
    """
    (λ', Λ'') of C(4.10), or (λ', λ4', 0, 0, 0) of the gyrohorizoncompass.

    z = (λ, Λ' or λ4), k = the attitude kinematics at the stage.
    """
    if cfg[C_FORM] == GYROCOMPASS:
        kk = inertia(cfg)
        a0, a1, a2, a3, a4 = rates_gyrocompass(z[0], z[1], z[2], z[3], z[4], k[0], k[1], k[2],
                                               k[6], k[7], k[8], cfg[C_LM], cfg[C_RADIUS],
                                               cfg[C_GRAVITY], cfg[C_TORQUE] * kk,
                                               cfg[C_TORQUE + 1] * kk)
        return (a0, a1, a2, a3, a4, 0.0, 0.0, 0.0)
    r, dr = spin(cfg, k[11], k[12])
    a4, a5, a6, a7 = accel_second_order(z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], k[0],
                                        k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8],
                                        cfg[C_A], cfg[C_LM_K], cfg[C_GRAVITY], r, dr)
    t0, t1, t2, t3 = torque_acceleration(cfg, z[0], z[1], z[2], z[3])     # L of C(1.1)
    return (z[4], z[5], z[6], z[7], a4 + t0, a5 + t1, a6 + t2, a7 + t3)


@jit_inline
def axpy8(z, f, k):
    """Return z + f k for 8-tuples."""
    return (z[0] + f * k[0], z[1] + f * k[1], z[2] + f * k[2], z[3] + f * k[3],
            z[4] + f * k[4], z[5] + f * k[5], z[6] + f * k[6], z[7] + f * k[7])


@jit_inline
def attitude_step(cfg, z, h, kins, ez):
    """
    One RK4 step of the attitude z (8-tuple) on the track's stage kinematics ``kins``.

    Then λ is renormalised and (C(4.10)) λ' projected with the kinematics at the step's end,
    onto C(3.11) with the spin law's r plus the drift ``ez`` about z.  Returns (z,
    ||λ| - 1| before the renormalisation).
    """
    k1 = attitude_rates(cfg, z, kins[0])
    k2 = attitude_rates(cfg, axpy8(z, 0.5 * h, k1), kins[1])
    k3 = attitude_rates(cfg, axpy8(z, 0.5 * h, k2), kins[2])
    k4 = attitude_rates(cfg, axpy8(z, h, k3), kins[3])
    g = h / 6.0
    y = (z[0] + g * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
         z[1] + g * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
         z[2] + g * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
         z[3] + g * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
         z[4] + g * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
         z[5] + g * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
         z[6] + g * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
         z[7] + g * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]))
    norm = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3])
    inv = 1.0 / norm
    l0, l1, l2, l3 = y[0] * inv, y[1] * inv, y[2] * inv, y[3] * inv
    if cfg[C_FORM] == GYROCOMPASS:
        return (l0, l1, l2, l3, y[4], y[5], y[6], y[7]), abs(norm - 1.0)
    k = kins[4]
    r, _ = spin(cfg, k[11], k[12])
    d0, d1, d2, d3 = project_rate(l0, l1, l2, l3, y[4], y[5], y[6], y[7], k[0], k[1], k[2],
                                  r + ez)
    return (l0, l1, l2, l3, d0, d1, d2, d3), abs(norm - 1.0)


@jit_inline
def error_step(cfg, z, ns, h, kins, gyrocompass):
    """
    :func:`attitude_step` with the instrument errors: then their random parts at its end.

    ns is the noise state (kernel/drift.py).  Returns (z, ||λ| - 1|, ns, drift
    angle (3), torque impulse (2)) over the step.
    """
    z, err = attitude_step(cfg, z, h, kins, drift_z(cfg, ns))
    if cfg[C_ERRORS] == 0.0:
        return z, err, ns, (0.0, 0.0, 0.0), (0.0, 0.0)
    k = kins[4]
    r, _ = spin(cfg, k[11], k[12])
    z, ns, angle, impulse = perturb(cfg, z, ns, h, r, k[0], k[1], k[2], gyrocompass)
    return z, err, ns, angle, impulse


# =========================================================================== initial state
@jit_inline
def initial_attitude(cfg, ch, sh, chi, shi, r0, r0_d):
    """
    λ and the unprojected λ' from the ideal motion and the initial error (8 floats).

    λ = μ∘ε with μ = about_z(ψ_ideal - ψ) the ideal frame relative to the reference trihedron
    and ε = exp(φ/2) the initial error; λ' = ½ μ∘(u_ideal + δ)∘ε with δ the initial error
    rate in ideal axes.  (ch, sh), (chi, shi): half-angle cosines and sines of the trihedron's
    and the ideal frame's azimuths.
    """
    m0, m3 = chi * ch + shi * sh, shi * ch - chi * sh
    e0, e1, e2, e3 = from_rotation_vector(cfg[C_ERROR], cfg[C_ERROR + 1], cfg[C_ERROR + 2])
    lam = multiply(m0, 0.0, 0.0, m3, e0, e1, e2, e3)
    rel = (r0_d if cfg[C_IDEAL] == IDEAL_DARBOUX else 0.0) - r0
    mu = multiply(m0, 0.0, 0.0, m3, 0.0, cfg[C_ERROR_RATE], cfg[C_ERROR_RATE + 1],
                  cfg[C_ERROR_RATE + 2] + rel)
    d = multiply(mu[0], mu[1], mu[2], mu[3], e0, e1, e2, e3)
    return lam[0], lam[1], lam[2], lam[3], 0.5 * d[0], 0.5 * d[1], 0.5 * d[2], 0.5 * d[3]


@jit_inline
def initial_attitude_state(cfg, k, ns, seeded):
    """
    Build the attitude at the first interval's start (ψ_free = 0) from the kinematics k.

    λ and the projected λ' (C(4.10)), or λ and λ4 = lm R q (the gyrohorizoncompass, which
    needs 2H ≥ lm v: else ERR_ANGULAR_MOMENTUM).  With instrument errors the platform turns
    at the drift ε = ε_c + b(0) more; b(0) is drawn from the generator in ``ns`` when
    ``seeded`` (a restart goes on with the stream), else from a newly seeded one.  Returns
    (status, value, z, ns).
    """
    p0, q0, r0, r0_d, dr0_d = k[0], k[1], k[2], k[11], k[12]
    ch, sh, chi, shi = frame_half_angles(cfg, 1.0, 0.0, k[9], k[10])
    l0, l1, l2, l3, d0, d1, d2, d3 = initial_attitude(cfg, ch, sh, chi, shi, r0, r0_d)
    if cfg[C_ERRORS] != 0.0:
        if seeded:
            ns = draw_bias(cfg, int(ns[0]), int(ns[1]), int(ns[2]), int(ns[3]))
        else:
            ns = start_noise(cfg)
    if cfg[C_FORM] == GYROCOMPASS:
        u2 = 2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1)
        ay = rotate_to_instrument(l0, l1, l2, l3, p0, q0, r0)[1]
        lam4 = cfg[C_LM] * cfg[C_RADIUS] * (u2 + ay)
        two_h = cfg[C_TWO_H]
        if two_h != 0.0 and two_h < abs(lam4):
            return ERR_ANGULAR_MOMENTUM, abs(lam4), (l0, l1, l2, l3, 0.0, 0.0, 0.0, 0.0), ns
        return OK, 0.0, (l0, l1, l2, l3, lam4, 0.0, 0.0, 0.0), ns
    r, _ = spin(cfg, r0_d, dr0_d)
    d0, d1, d2, d3 = add_drift(l0, l1, l2, l3, d0, d1, d2, d3, cfg[C_DRIFT] + ns[4],
                               cfg[C_DRIFT + 1] + ns[5], 0.0)
    d0, d1, d2, d3 = project_rate(l0, l1, l2, l3, d0, d1, d2, d3, p0, q0, r0,
                                  r + drift_z(cfg, ns))
    return OK, 0.0, (l0, l1, l2, l3, d0, d1, d2, d3), ns


@jit_inline
def first_attitude(cfg, k):
    """
    (λ and λ', half-angles (ch, sh, chi, shi)) at the first sample, k its kinematics.

    λ' as the first interval will start (:func:`initial_attitude_state`) but without the
    random bias b(0), which is drawn there; for the gyrohorizoncompass λ4 = lm R q.
    """
    ch, sh, chi, shi = frame_half_angles(cfg, 1.0, 0.0, k[9], k[10])
    l0, l1, l2, l3, d0, d1, d2, d3 = initial_attitude(cfg, ch, sh, chi, shi, k[2], k[11])
    if cfg[C_FORM] == GYROCOMPASS:
        u2 = 2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1)
        ay = rotate_to_instrument(l0, l1, l2, l3, k[0], k[1], k[2])[1]
        return (l0, l1, l2, l3, cfg[C_LM] * cfg[C_RADIUS] * (u2 + ay), 0.0, 0.0, 0.0), \
            (ch, sh, chi, shi)
    r, _ = spin(cfg, k[11], k[12])
    d0, d1, d2, d3 = add_drift(l0, l1, l2, l3, d0, d1, d2, d3, cfg[C_DRIFT], cfg[C_DRIFT + 1],
                               0.0)
    d0, d1, d2, d3 = project_rate(l0, l1, l2, l3, d0, d1, d2, d3, k[0], k[1], k[2],
                                  r + cfg[C_DRIFT + 2])
    return (l0, l1, l2, l3, d0, d1, d2, d3), (ch, sh, chi, shi)


# =========================================================================== outputs
@jit_inline
def outputs(l0, l1, l2, l3, c, s, ci, si):
    """
    Orientation, error, tilt and error angles of the attitude λ.

    (c, s), (ci, si): cosine and sine of half the azimuths of the trihedron and of the ideal
    frame.  orientation = about_z(ψ)∘λ (platform relative to ENU), error = ideal̄∘orientation,
    both with a non-negative scalar part.  Returns (orientation (4), error (4), tilt, error
    angles (3)).
    """
    o0, o1, o2, o3 = c * l0 - s * l3, c * l1 - s * l2, c * l2 + s * l1, c * l3 + s * l0
    if o0 < 0.0:
        o0, o1, o2, o3 = -o0, -o1, -o2, -o3
    e0, e1, e2, e3 = ci * o0 + si * o3, ci * o1 + si * o2, ci * o2 - si * o1, ci * o3 - si * o0
    if e0 < 0.0:
        e0, e1, e2, e3 = -e0, -e1, -e2, -e3
    # C(1.3): sin(θ/2) = √(λ1² + λ2²) for the tilt θ of z (the ideal frame's z is up too)
    tilt = 2.0 * math.atan2(math.sqrt(o1 * o1 + o2 * o2), math.sqrt(o0 * o0 + o3 * o3))
    ax, ay, psi = swing_twist(e0, e1, e2, e3, tilt)
    return o0, o1, o2, o3, e0, e1, e2, e3, tilt, ax, ay, psi


@jit_inline
def sensed(cfg, z, k):
    """
    Return what instruments on the platform read, platform axes: ω (rad/s) and f (m/s²).

    ω the absolute angular velocity (C(1.6) solved: vector part of 2 λ̄∘λ' plus A ω0; for the
    gyrohorizoncompass (0, λ4/(lm R), -M_x/λ4), C(2.2)); f = A (w1, w2, w3 + g) the specific
    force at the pivot, C(1.7).  k: the attitude kinematics at the sample.
    """
    l0, l1, l2, l3 = z[0], z[1], z[2], z[3]
    fx, fy, fz = rotate_to_instrument(l0, l1, l2, l3, k[6], k[7], k[8] + cfg[C_GRAVITY])
    if cfg[C_FORM] == GYROCOMPASS:
        m_x = -cfg[C_LM] * fy + cfg[C_TORQUE] * inertia(cfg)
        return 0.0, z[4] / (cfg[C_LM] * cfg[C_RADIUS]), -m_x / z[4], fx, fy, fz
    d0, d1, d2, d3 = z[4], z[5], z[6], z[7]
    ax, ay, az = rotate_to_instrument(l0, l1, l2, l3, k[0], k[1], k[2])
    return (2.0 * (l0 * d1 - l1 * d0 - l2 * d3 + l3 * d2) + ax,
            2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1) + ay,
            2.0 * (l0 * d3 - l3 * d0 - l1 * d2 + l2 * d1) + az, fx, fy, fz)


@jit_inline
def write_outputs(out, cfg, t, z, k, ch, sh, chi, shi, lat, lon, norm_error, n, h):
    """Fill the output vector of one sample; k its attitude kinematics."""
    o = outputs(z[0], z[1], z[2], z[3], ch, sh, chi, shi)
    for j in range(4):
        out[O_ORI + j], out[O_ERR + j] = o[j], o[4 + j]
    out[O_TILT] = o[8]
    for j in range(3):
        out[O_ANG + j] = o[9 + j]
    w = sensed(cfg, z, k)
    for j in range(3):
        out[O_W + j] = w[j]
        out[O_F + j] = w[3 + j]
    out[O_LAT], out[O_LON] = degrees_lat_lon(lat, lon)
    out[O_T], out[O_NORM], out[O_N], out[O_H] = t, norm_error, n, h


# =========================================================================== one sample
@jit_inline
def check_sample(t, t_last, has_last, ve, vn, vu, has_a, ae, an, au, has_pos, lat_deg, lon_deg):
    """
    Check a sample's input: (status, value); OK when the simulator can take it.

    Finite time that increases, finite velocity (and acceleration), a fix with finite degrees
    within the latitude limit.
    """
    if not math.isfinite(t):
        return ERR_TIME, t
    if has_last and not t > t_last:
        return ERR_ORDER, t_last
    if not (math.isfinite(ve) and math.isfinite(vn) and math.isfinite(vu)):
        return ERR_VELOCITY, 0.0
    if has_a and not (math.isfinite(ae) and math.isfinite(an) and math.isfinite(au)):
        return ERR_ACCELERATION, 0.0
    if has_pos and not (math.isfinite(lon_deg) and abs(lat_deg) <= LATITUDE_LIMIT_DEG):
        return ERR_FIX, lat_deg
    return OK, 0.0


@jit
def begin_sample(cfg, mem, t, ve, vn, has_a, ae, an, has_pos, lat_fix, lon_fix):
    """
    Start a sample (checked input): the first sample, or the interval from the previous one.

    The first sample only fixes the initial position and history; it is committed at once.
    For an interval: its base motion, its step count n and length h, the track at its start
    (the initial track at the first interval), the anchor and the kinematics at its start;
    ``kin0`` is the kinematics of the initial state (first interval only, else the start's).
    Nothing of an interval is committed here.  Returns (status, first, t_prev, count, ae, an,
    hc, n, h, tail, anchor, kin, kin0); on failure the value goes to mem[M_ERRVAL].
    """
    hc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if mem[M_COUNT] == 0.0:
        lat, lon = cfg[C_LAT0], cfg[C_LON0]
        if has_pos:
            lat, lon = math.radians(lat_fix), math.radians(lon_fix)
        a0e, a0n = (ae, an) if has_a else (0.0, 0.0)
        kin = first_kinematics(cfg, ve, vn, a0e, a0n, lat)
        tail = (0.0, lat, lon)
        anchor = (0.0, 0.0, 1.0, lat, 0.0, 1.0, 1.0, 0.0)
        if kin[0] != OK:  # nothing recorded: the simulator stays fresh
            mem[M_ERRVAL] = kin[1]
            return kin[0], True, t, 0, ae, an, hc, 0, 0.0, tail, anchor, kin, kin
        mem[M_LAT0], mem[M_LON0] = lat, lon
        mem[M_COUNT], mem[M_T], mem[M_V], mem[M_V + 1] = 1.0, t, ve, vn
        mem[M_HAS_ACCEL] = 1.0 if has_a else 0.0
        mem[M_ACCEL], mem[M_ACCEL + 1] = a0e, a0n
        return OK, True, t, 1, a0e, a0n, hc, 0, 0.0, tail, anchor, kin, kin
    t_prev = mem[M_T + int(mem[M_COUNT]) - 1]
    n = substeps(t - t_prev, cfg[C_MAX_STEP])
    tail = (mem[M_Y + Y_PSI], mem[M_Y + Y_LAT], mem[M_Y + Y_LON])
    anchor = (0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0)
    fail = failed_kinematics(ERR_STEPS, float(n))
    if n > MAX_INTERVAL_STEPS:
        mem[M_ERRVAL] = n
        return ERR_STEPS, False, t_prev, 0, ae, an, hc, n, 0.0, tail, anchor, fail, fail
    t_prev, count, ae, an, hc = interval_motion(mem, t, ve, vn, has_a, ae, an)
    h = (t - t_prev) / n
    started = mem[M_STARTED] != 0.0
    kin0 = fail
    if not started:
        tail = (0.0, mem[M_LAT0], mem[M_LON0])
        ve0, vn0, dve0, dvn0, ddve0, ddvn0 = hermite(hc, 0.0)
        kin0 = kinematics(cfg, ve0, vn0, dve0, dvn0, ddve0, ddvn0, tail[1], math.sin(tail[1]),
                          math.cos(tail[1]), 1.0, 0.0)
        if kin0[0] != OK:
            mem[M_ERRVAL] = kin0[1]
            return kin0[0], False, t_prev, count, ae, an, hc, n, h, tail, anchor, kin0, kin0
    anchor = anchor_for(cfg, mem, tail[0], tail[1])
    if started and mem[M_KIN_VALID] != 0.0 and not jerk_dependent(cfg):
        kin = kept_kinematics(mem)  # the last sample's end: v, v' and the track are continuous
    else:
        kin = kinematics_at(cfg, hc, 0.0, tail[0], tail[1], anchor)
        if kin[0] != OK:
            mem[M_ERRVAL] = kin[1]
            return kin[0], False, t_prev, count, ae, an, hc, n, h, tail, anchor, kin, kin0
    if started:
        kin0 = kin
    return OK, False, t_prev, count, ae, an, hc, n, h, tail, anchor, kin, kin0


@jit
def end_sample(cfg, mem, count, ae, an, hc, tau_end, tail, anchor, kin, has_pos, lat_fix,
               lon_fix):
    """
    Finish an interval: a fix replaces the track's position, then history, track, caches commit.

    Returns (status, tail, the frames' half angles (ch, sh, chi, shi), the kinematics at the
    end); nothing is committed on failure (the value goes to mem[M_ERRVAL]).
    """
    if has_pos:  # a fix moves the pivot: the kinematics at the end move with it
        tail = (tail[0], math.radians(lat_fix), math.radians(lon_fix))
        kin = kinematics_at(cfg, hc, tau_end, tail[0], tail[1], anchor)
        if kin[0] != OK:
            mem[M_ERRVAL] = kin[1]
            return kin[0], tail, (1.0, 0.0, 1.0, 0.0), kin
    mem[M_Y + Y_PSI], mem[M_Y + Y_LAT], mem[M_Y + Y_LON] = tail
    mem[M_STARTED] = 1.0
    commit_history(mem, count, ae, an)
    keep_caches(mem, anchor, kin)
    shf, chf = sincos_near(0.5 * tail[0], 0.5 * anchor[0], anchor[7], anchor[6])
    return OK, tail, frame_half_angles(cfg, chf, shf, kin[11], kin[12]), kin


@jit_inline
def step_sample(cfg, mem, t, ve, vn, has_a, ae, an, has_pos, lat_fix, lon_fix, out):
    """
    Advance the simulator in ``mem`` to the sample at t (checked input) and fill ``out``.

    The first sample only fixes the initial state; each later one integrates the interval
    from the previous sample.  ``mem`` is committed only when the interval and its outputs
    succeed.  Returns a status; the offending value goes to mem[M_ERRVAL].
    """
    st, first, t_prev, count, ae, an, hc, n, h, tail, anchor, kin, kin0 = begin_sample(
        cfg, mem, t, ve, vn, has_a, ae, an, has_pos, lat_fix, lon_fix)
    if st != OK:
        return st
    if first:
        k1 = attitude_kinematics(kin)
        z, hal = first_attitude(cfg, k1)
        write_outputs(out, cfg, t, z, k1, hal[0], hal[1], hal[2], hal[3], tail[1], tail[2],
                      0.0, 0, 0.0)
        return OK
    ns = (mem[M_NOISE], mem[M_NOISE + 1], mem[M_NOISE + 2], mem[M_NOISE + 3],
          mem[M_NOISE + 4], mem[M_NOISE + 5], mem[M_NOISE + 6])
    if mem[M_STARTED] != 0.0:
        y = M_Y + Y_ATTITUDE
        z = (mem[y], mem[y + 1], mem[y + 2], mem[y + 3], mem[y + 4], mem[y + 5], mem[y + 6],
             mem[y + 7])
    else:
        st, val, z, ns = initial_attitude_state(cfg, attitude_kinematics(kin0), ns,
                                                mem[M_SEEDED] != 0.0)
        if st != OK:
            mem[M_ERRVAL] = val
            return st
    gyrocompass = cfg[C_FORM] == GYROCOMPASS
    norm_error = 0.0
    a0 = a1 = a2 = i0 = i1 = 0.0       # ∫ε dt and ∫L dt over the interval
    for i in range(n):
        tau = i * h
        tau_end = t - t_prev if i == n - 1 else tau + h
        st, val, tail, kins, kin = track_step(cfg, hc, tau, h, tau_end, tail, anchor, kin)
        if st != OK:
            mem[M_ERRVAL] = val
            return st
        z, err, ns, angle, impulse = error_step(cfg, z, ns, h, kins, gyrocompass)
        a0, a1, a2 = a0 + angle[0], a1 + angle[1], a2 + angle[2]
        i0, i1 = i0 + impulse[0], i1 + impulse[1]
        if err > norm_error:
            norm_error = err
    for j in range(8):      # finite inputs, yet the model broke down: never a NaN output
        if not math.isfinite(z[j]):
            mem[M_ERRVAL] = t
            return ERR_NONFINITE
    st, tail, hal, kin = end_sample(cfg, mem, count, ae, an, hc, t - t_prev, tail, anchor,
                                    kin, has_pos, lat_fix, lon_fix)
    if st != OK:
        return st
    for j in range(8):
        mem[M_Y + Y_ATTITUDE + j] = z[j]
    if cfg[C_ERRORS] != 0.0:
        mem[M_SEEDED] = 1.0
        for j in range(NOISE_SIZE):
            mem[M_NOISE + j] = ns[j]
        mem[M_DRIFT_ANGLE] += a0
        mem[M_DRIFT_ANGLE + 1] += a1
        mem[M_DRIFT_ANGLE + 2] += a2
        mem[M_IMPULSE] += i0
        mem[M_IMPULSE + 1] += i1
        mem[M_ERROR_TIME] += t - t_prev
    write_outputs(out, cfg, t, z, attitude_kinematics(kin), hal[0], hal[1], hal[2], hal[3],
                  tail[1], tail[2], norm_error, n, h)
    return OK


@jit
def checked_step(cfg, mem, t, ve, vn, vu, has_a, ae, an, au, has_pos, lat, lon, out):
    """:func:`check_sample` then :func:`step_sample`: the one way a sample enters a simulator."""
    started = mem[M_COUNT] != 0.0
    t_last = mem[M_T + int(mem[M_COUNT]) - 1] if started else 0.0
    st, val = check_sample(t, t_last, started, ve, vn, vu, has_a, ae, an, au, has_pos, lat, lon)
    if st != OK:
        mem[M_ERRVAL] = val
        return st
    return step_sample(cfg, mem, t, ve, vn, has_a, ae, an, has_pos, lat, lon, out)


@jit
def sample_step(cfg_vec, mem, t, ve, vn, vu, has_a, ae, an, au, has_pos, lat, lon, out):
    """:func:`checked_step` from Python; ``cfg_vec`` the configuration vector."""
    return checked_step(config_tuple(cfg_vec), mem, t, ve, vn, vu, has_a, ae, an, au,
                        has_pos, lat, lon, out)
