"""
Reference kinematics: the pivot's absolute motion, the trihedra, the base-motion interpolant.

Inputs are the Earth-relative velocity (v_e, v_n) in ENU components and the time derivatives
of those components.  On the sphere of radius R turning at U (docs/physics.md, "Base motion"):

* absolute velocity V = v_E + U×P, with U×P = (U R cos φ, 0, 0) in ENU;
* absolute acceleration W = d/dt(V components) + ω_geo × V, ω_geo = (-φ', (U + L') cos φ, r0g);
* C(4.12) p0 = -v2/R, q0 = v1/R with (v1, v2) the components of V in x0, y0;
* C(4.13) q0' = w1/R - p0 r0, p0' = -w2/R + q0 r0, w3 = -R(p0² + q0²).

The trihedra differ only in their azimuth ψ (x0 at ψ counter-clockwise from east):
``GEOGRAPHIC`` ψ = 0; ``AZIMUTH_FREE`` C(4.14) r0 ≡ 0, ψ' = -r0g integrated with the state;
``DARBOUX`` C(2.3)-(2.4) x0 along V, needs |V| > 0 and the jerk (for r0').

Between samples the velocity is the cubic Hermite interpolant through (v, a) at both ends
(4th-order accurate like RK4, and it supplies the jerk).  Without an acceleration input, a at
a sample is the derivative of the polynomial through the last four velocity samples (causal,
3rd-order accurate); the first interval uses its chord.
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.layout import (ANCHOR_SIZE, AZIMUTH_FREE, C_EARTH_RATE, C_IDEAL,
                                              C_INV_RADIUS, C_NEED_DARBOUX, C_RADIUS, C_SPIN_LAW,
                                              C_SPIN_RATE, C_TRIHEDRON, DARBOUX, ERR_POLE,
                                              ERR_SLOW, FIXED, GEOGRAPHIC, HISTORY,
                                              IDEAL_AZIMUTH_FREE, IDEAL_DARBOUX, LATITUDE_LIMIT,
                                              M_ACCEL, M_ANCHOR, M_ANCHOR_VALID, M_COUNT,
                                              M_HAS_ACCEL, M_KIN, M_KIN_VALID, M_T, M_V, M_WORK_T,
                                              M_WORK_V, MIN_SPEED2, OK, SPIN_DARBOUX)
from gyro_platform.jit import jit, jit_inline

NAN = math.nan
ANCHOR_REACH = 5e-4  # rad: RK4 stages stay well within sincos_near's 1e-3 series range


# =========================================================================== trigonometry
@jit_inline
def sincos_near(x, x0, s0, c0):
    """
    (sin x, cos x) from s0 = sin x0, c0 = cos x0: a short series when x is near x0.

    Within |x - x0| < 1e-3 the truncation is below 1e-24 and the result within 2 ulp of the
    library's; it saves the sine and cosine calls of every RK4 stage (the latitude and the
    azimuth-free azimuth move by ~1e-6 rad per step).
    """
    d = x - x0
    if abs(d) < 1e-3:
        d2 = d * d
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0))
        return s0 * cd + c0 * sd, c0 * cd - s0 * sd
    return math.sin(x), math.cos(x)


@jit_inline
def half_angle(c, s):
    """(cos θ/2, sin θ/2) for θ = atan2(s, c) in (-π, π], from its cosine and sine."""
    if c >= 0.0:
        ch = math.sqrt(0.5 * (1.0 + c))
        return ch, s / (2.0 * ch)
    sh = math.copysign(math.sqrt(0.5 * (1.0 - c)), s)
    return s / (2.0 * sh), sh


@jit_inline
def frame_half_angles(cfg, chf, shf, cd, sd):
    """
    Half-angle cosines and sines of the trihedron's and the ideal frame's azimuths.

    (chf, shf) are those of ψ_free, (cd, sd) the cosine and sine of the Darboux azimuth.
    Returns (ch, sh, ch_ideal, sh_ideal).
    """
    tri = cfg[C_TRIHEDRON]
    ch, sh = 1.0, 0.0
    if tri == AZIMUTH_FREE:
        ch, sh = chf, shf
    elif tri == DARBOUX:
        ch, sh = half_angle(cd, sd)
    ideal = cfg[C_IDEAL]
    if ideal == IDEAL_DARBOUX:
        if tri == DARBOUX:
            return ch, sh, ch, sh
        chi, shi = half_angle(cd, sd)
        return ch, sh, chi, shi
    if ideal == IDEAL_AZIMUTH_FREE and tri != FIXED:
        return ch, sh, chf, shf
    return ch, sh, 1.0, 0.0


# =========================================================================== kinematics
@jit_inline
def failed_kinematics(status, value):
    """Return the :func:`kinematics` tuple of a failure: the status, its value, NaNs."""
    return (status, value, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN,
            NAN, NAN, NAN)


@jit_inline
def kinematics(cfg, ve, vn, dve, dvn, ddve, ddvn, lat, s, c, cpf, spf):
    """
    Compute the reference kinematics and the rates of the track (ψ_free, φ, L) at an instant.

    ``lat`` latitude (rad) with s, c its sine and cosine; (cpf, spf) cosine and sine of the
    azimuth-free azimuth ψ_free.  Returns (status, value, p0, q0, r0, p0', q0', r0', w1, w2,
    w3, cos ψ_d, sin ψ_d, r0_d, r0_d', ψ_free', φ', L') with ψ_d the Darboux azimuth (NaN
    unless needed); ``status`` is OK, ERR_POLE (value: latitude, rad) or ERR_SLOW (value:
    absolute speed, m/s).
    """
    tri = int(cfg[C_TRIHEDRON])
    if tri == FIXED:
        return (OK, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                0.0, 0.0, 0.0)
    # Divisions are slow and serial: by 1/R and 1/cos φ multiplications instead (1 ulp apart).
    R = cfg[C_RADIUS]
    inv_r = cfg[C_INV_RADIUS]
    U = cfg[C_EARTH_RATE]
    if not abs(lat) <= LATITUDE_LIMIT:
        return failed_kinematics(ERR_POLE, lat)
    inv_c = 1.0 / c
    tan = s * inv_c
    dlat = vn * inv_r                   # φ' = v_n/R
    ddlat = dvn * inv_r
    ur = U * R
    Ve = ve + ur * c                    # V = v_E + U×P
    Vn = vn
    dVe = dve - ur * s * dlat
    ddVe = ddve - ur * (c * dlat * dlat + s * ddlat)
    tan_r = tan * inv_r
    r0g = U * s + ve * tan_r            # (U + L') sin φ
    dr0g = U * c * dlat + dve * tan_r + ve * dlat * inv_r * inv_c * inv_c
    We = dVe - r0g * Vn                 # W = d/dt(V components) + ω_geo × V
    Wn = dvn + r0g * Ve
    Wu = -(Ve * Ve + Vn * Vn) * inv_r   # C(4.13) w3 = -R(p0² + q0²)
    cd = NAN
    sd = NAN
    r0_d = NAN
    dr0_d = NAN
    if cfg[C_NEED_DARBOUX] != 0.0 or tri == DARBOUX:
        speed2 = Ve * Ve + Vn * Vn
        if speed2 < MIN_SPEED2:
            return failed_kinematics(ERR_SLOW, math.sqrt(speed2))
        inv_s2 = 1.0 / speed2
        inv_speed = math.sqrt(inv_s2)
        cd, sd = Ve * inv_speed, Vn * inv_speed  # cos, sin of ψ_d = atan2(Vn, Ve)
        dpsi = (Ve * dvn - Vn * dVe) * inv_s2
        ddpsi = ((Ve * ddvn - Vn * ddVe) - 2.0 * dpsi * (Ve * dVe + Vn * dvn)) * inv_s2
        r0_d = r0g + dpsi
        dr0_d = dr0g + ddpsi
    if tri == GEOGRAPHIC:
        r0, dr0, cp, sp = r0g, dr0g, 1.0, 0.0
    elif tri == AZIMUTH_FREE:
        r0, dr0, cp, sp = 0.0, 0.0, cpf, spf
    else:
        r0, dr0, cp, sp = r0_d, dr0_d, cd, sd
    v1 = Ve * cp + Vn * sp
    v2 = -Ve * sp + Vn * cp
    w1 = We * cp + Wn * sp
    w2 = -We * sp + Wn * cp
    p0 = -v2 * inv_r                    # C(4.12)
    q0 = v1 * inv_r
    dq0 = w1 * inv_r - p0 * r0          # C(4.13)
    dp0 = -w2 * inv_r + q0 * r0
    return (OK, 0.0, p0, q0, r0, dp0, dq0, dr0, w1, w2, Wu, cd, sd, r0_d, dr0_d,
            -r0g, dlat, ve * inv_r * inv_c)


@jit_inline
def attitude_kinematics(kin):
    """
    Pick the fields of a :func:`kinematics` tuple the attitude needs (KIN_SIZE values).

    (p0, q0, r0, p0', q0', r0', w1, w2, w3, cos ψ_d, sin ψ_d, r0_d, r0_d').
    """
    return (kin[2], kin[3], kin[4], kin[5], kin[6], kin[7], kin[8], kin[9], kin[10], kin[11],
            kin[12], kin[13], kin[14])


@jit_inline
def spin(cfg, r0_d, dr0_d):
    """(r, r') of the spin law (rad/s, rad/s²)."""
    if cfg[C_SPIN_LAW] == SPIN_DARBOUX:
        return r0_d, dr0_d
    return cfg[C_SPIN_RATE], 0.0


@jit_inline
def jerk_dependent(cfg):
    """
    Whether the kinematics depend on v'' (Darboux r0', or the Darboux spin law's r').

    Then they jump at a sample, where the Hermite pieces meet with different v''.
    """
    return cfg[C_TRIHEDRON] == DARBOUX or cfg[C_SPIN_LAW] == SPIN_DARBOUX


@jit
def first_kinematics(cfg, ve, vn, ae, an, lat):
    """Kinematics of the first sample: v, a as given, v'' = 0, ψ_free = 0."""
    return kinematics(cfg, ve, vn, ae, an, 0.0, 0.0, lat, math.sin(lat), math.cos(lat), 1.0,
                      0.0)


# =========================================================================== base motion
@jit_inline
def hermite(hc, tau):
    """(ve, vn, ve', vn', ve'', vn'') at tau s into the interval; hc = (c0e, c0n, ... c3n)."""
    ve = hc[0] + tau * (hc[2] + tau * (hc[4] + tau * hc[6]))
    vn = hc[1] + tau * (hc[3] + tau * (hc[5] + tau * hc[7]))
    dve = hc[2] + tau * (2.0 * hc[4] + 3.0 * tau * hc[6])
    dvn = hc[3] + tau * (2.0 * hc[5] + 3.0 * tau * hc[7])
    ddve = 2.0 * hc[4] + 6.0 * tau * hc[6]
    ddvn = 2.0 * hc[5] + 6.0 * tau * hc[7]
    return ve, vn, dve, dvn, ddve, ddvn


@jit_inline
def hermite_coefficients(h, v0e, v0n, a0e, a0n, v1e, v1n, a1e, a1n):
    """Fit the cubic through (v0, a0) and (v1, a1) over h s, per component (8 coefficients)."""
    inv_h = 1.0 / h
    che = (v1e - v0e) * inv_h
    chn = (v1n - v0n) * inv_h
    return (v0e, v0n, a0e, a0n, (3.0 * che - 2.0 * a0e - a1e) * inv_h,
            (3.0 * chn - 2.0 * a0n - a1n) * inv_h, (a0e + a1e - 2.0 * che) * (inv_h * inv_h),
            (a0n + a1n - 2.0 * chn) * (inv_h * inv_h))


@jit_inline
def derivative_at_last(mem, count, component):
    """
    Differentiate, at its last time, the polynomial through the scratch history.

    Times mem[M_WORK_T:][:count], values: velocity component ``component`` of mem[M_WORK_V:]
    (east, north interleaved).  Lagrange form: l_j'(t_n) = Π_{m≠j,n}(t_n - t_m) /
    Π_{m≠j}(t_j - t_m) for j ≠ n, and l_n'(t_n) = Σ_{m≠n} 1/(t_n - t_m).
    """
    n = count - 1
    tn = mem[M_WORK_T + n]
    acc = 0.0
    for m in range(n):
        acc += 1.0 / (tn - mem[M_WORK_T + m])
    out = mem[M_WORK_V + 2 * n + component] * acc
    for j in range(n):
        num = 1.0
        den = 1.0
        for m in range(n + 1):
            if m != j:
                den *= mem[M_WORK_T + j] - mem[M_WORK_T + m]
                if m != n:
                    num *= tn - mem[M_WORK_T + m]
        out = out + mem[M_WORK_V + 2 * j + component] * (num / den)
    return out


@jit_inline
def interval_motion(mem, t, ve, vn, has_a, ae, an):
    """
    Set up the base motion over the interval ending at the new sample (t, v, a).

    Writes the new history into the scratch slots, estimates a when it is not given, takes the
    chord for the first interval without a given acceleration.  Returns (t_prev, count of the
    new history, ae, an, Hermite coefficients).
    """
    nh = int(mem[M_COUNT])
    t_prev = mem[M_T + nh - 1]
    v_prev_e, v_prev_n = mem[M_V + 2 * nh - 2], mem[M_V + 2 * nh - 1]
    start = 1 if nh == HISTORY else 0
    m = 0
    for i in range(start, nh):
        mem[M_WORK_T + m] = mem[M_T + i]
        mem[M_WORK_V + 2 * m], mem[M_WORK_V + 2 * m + 1] = mem[M_V + 2 * i], mem[M_V + 2 * i + 1]
        m += 1
    mem[M_WORK_T + m] = t
    mem[M_WORK_V + 2 * m], mem[M_WORK_V + 2 * m + 1] = ve, vn
    m += 1
    if not has_a:
        ae = derivative_at_last(mem, m, 0)
        an = derivative_at_last(mem, m, 1)
    if mem[M_HAS_ACCEL] != 0.0:
        a_prev_e, a_prev_n = mem[M_ACCEL], mem[M_ACCEL + 1]
    else:  # first interval without a given acceleration: the chord
        a_prev_e, a_prev_n = (ve - v_prev_e) / (t - t_prev), (vn - v_prev_n) / (t - t_prev)
    hc = hermite_coefficients(t - t_prev, v_prev_e, v_prev_n, a_prev_e, a_prev_n, ve, vn,
                              ae, an)
    return t_prev, m, ae, an, hc


@jit_inline
def commit_history(mem, count, ae, an):
    """Keep the new history (the scratch slots) and the acceleration at the last sample."""
    for i in range(count):
        mem[M_T + i] = mem[M_WORK_T + i]
        mem[M_V + 2 * i], mem[M_V + 2 * i + 1] = mem[M_WORK_V + 2 * i], mem[M_WORK_V + 2 * i + 1]
    mem[M_COUNT] = count
    mem[M_ACCEL], mem[M_ACCEL + 1], mem[M_HAS_ACCEL] = ae, an, 1.0


# =========================================================================== anchors, caches
@jit_inline
def make_anchor(cfg, psi, lat):
    """
    Make the anchor at an interval's start.

    (ψ0, sin ψ0, cos ψ0, φ0, sin φ0, cos φ0, cos ψ0/2, sin ψ0/2).
    """
    chf, shf = 1.0, 0.0
    free = cfg[C_IDEAL] == IDEAL_AZIMUTH_FREE and cfg[C_TRIHEDRON] != FIXED
    if cfg[C_TRIHEDRON] == AZIMUTH_FREE or free:
        chf, shf = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (psi, 2.0 * shf * chf, (chf - shf) * (chf + shf), lat, math.sin(lat), math.cos(lat),
            chf, shf)


@jit_inline
def anchor_for(cfg, mem, psi, lat):
    """
    Return the anchor kept in ``mem``, or a new one.

    The kept anchor serves while ψ_free and φ stay within ANCHOR_REACH of it: the sines and
    cosines of an anchor are library calls, four per new anchor.
    """
    a = M_ANCHOR
    if (mem[M_ANCHOR_VALID] != 0.0 and abs(psi - mem[a]) < ANCHOR_REACH
            and abs(lat - mem[a + 3]) < ANCHOR_REACH):
        return (mem[a], mem[a + 1], mem[a + 2], mem[a + 3], mem[a + 4], mem[a + 5],
                mem[a + 6], mem[a + 7])
    return make_anchor(cfg, psi, lat)


@jit_inline
def keep_caches(mem, anchor, kin):
    """Store the anchor and the kinematics at the committed sample."""
    for j in range(ANCHOR_SIZE):
        mem[M_ANCHOR + j] = anchor[j]
    mem[M_ANCHOR_VALID] = 1.0
    k = M_KIN  # kin is heterogeneous (an int status first): no loop over it
    mem[k], mem[k + 1], mem[k + 2], mem[k + 3] = kin[2], kin[3], kin[4], kin[5]
    mem[k + 4], mem[k + 5], mem[k + 6], mem[k + 7] = kin[6], kin[7], kin[8], kin[9]
    mem[k + 8], mem[k + 9], mem[k + 10], mem[k + 11] = kin[10], kin[11], kin[12], kin[13]
    mem[k + 12], mem[k + 13], mem[k + 14], mem[k + 15] = kin[14], kin[15], kin[16], kin[17]
    mem[M_KIN_VALID] = 1.0


@jit_inline
def kept_kinematics(mem):
    """Return the :func:`kinematics` tuple stored by :func:`keep_caches`."""
    k = M_KIN
    return (OK, 0.0, mem[k], mem[k + 1], mem[k + 2], mem[k + 3], mem[k + 4], mem[k + 5],
            mem[k + 6], mem[k + 7], mem[k + 8], mem[k + 9], mem[k + 10], mem[k + 11],
            mem[k + 12], mem[k + 13], mem[k + 14], mem[k + 15])


@jit  # one compiled copy for every caller: a third of the compile time, as fast
def kinematics_at(cfg, hc, tau, psi_free, lat, anchor):
    """:func:`kinematics` at tau s into the interval for the track (ψ_free, φ)."""
    ve, vn, dve, dvn, ddve, ddvn = hermite(hc, tau)
    s, co = sincos_near(lat, anchor[3], anchor[4], anchor[5])
    if cfg[C_TRIHEDRON] == AZIMUTH_FREE:
        spf, cpf = sincos_near(psi_free, anchor[0], anchor[1], anchor[2])
    else:
        spf, cpf = 0.0, 1.0
    return kinematics(cfg, ve, vn, dve, dvn, ddve, ddvn, lat, s, co, cpf, spf)


@jit_inline
def degrees_lat_lon(lat, lon):
    """(latitude, longitude wrapped to [-180, 180)) in degrees."""
    lon_deg = math.degrees(lon)
    if -180.0 <= lon_deg < 180.0:
        return math.degrees(lat), lon_deg
    return math.degrees(lat), -((-lon_deg + 180.0) % 360.0 - 180.0)
