"""
Compiled twin of the reference numpy core: one sample interval per call, scalar-expanded.

The reference is ``simulator.py`` + ``dynamics.py`` + ``equations.py`` + ``trihedra.py`` +
``earth.py`` + ``base_motion.py``; every function here mirrors one there, with the same operation
order where it is cheap to keep, so the two paths agree to round-off (tested to 1e-12):

* :func:`hermite` / :func:`derivative_at_last` - base_motion.py (cubic Hermite velocity, the
  4-sample derivative estimate);
* :func:`kinematics` - earth.absolute_motion + trihedra.reference_kinematics + the tail rates;
* :func:`accel_second_order` - equations.second_order_acceleration, C(4.10) with χ from C(4.6);
* :func:`rates_gyrocompass` - equations.gyrocompass_rates, C(2.1)-(2.2);
* :func:`project_rate` - equations.project_rate (λ·λ' = 0 and C(3.11));
* :func:`sample_step` - Simulator.step: first sample, acceleration estimate, chord for the first
  interval, RK4 sub-steps with renormalisation, position override, commit only on success.

Everything is ``@njit(cache=True)``: the first call on a machine compiles (cost in the README),
later processes load the machine code from ``__pycache__`` next to this file.

State ``y``: second order [λ0..λ3, λ0'..λ3', ψ_free, φ, L] (11); gyrohorizoncompass
[λ0..λ3, λ4, ψ_free, φ, L] (8 used of 11).  ``mem`` holds the sample history (see ``M_*``).
"""
from __future__ import annotations

import math

from gyro_platform.core.earth import POLAR_LIMIT_DEG
from gyro_platform.core.trihedra import DARBOUX_MIN_SPEED
import numba
from numba import njit
import numpy as np

# ---- configuration vector (float64), built by make_config
C_TRI, C_NEED_D, C_FORM, C_SPIN, C_IDEAL, C_A, C_LMK, C_LM, C_R, C_G, C_U = range(11)
C_SPIN_RATE, C_TWO_H, C_MAX_STEP, C_ERR, C_ERR_RATE, C_INV_R = 11, 12, 13, 14, 17, 20
CFG_SIZE = 21
TRIHEDRON_CODES = {'azimuth_free': 0, 'darboux': 1, 'geographic': 2, 'fixed': 3}
SPIN_CODES = {'constant': 0, 'darboux': 1, 'gyrocompass': 2}
IDEAL_CODES = {'azimuth_free': 0, 'darboux': 1, 'fixed': 2}
FORM_SECOND, FORM_GYROCOMPASS = 0, 1

# ---- memory vector: sample history and flags of one simulator
M_NH, M_T, M_V, M_APREV, M_HAS_APREV, M_Y_VALID, M_LAT0, M_LON0 = 0, 1, 5, 13, 15, 16, 17, 18
M_ERRVAL = 19
# caches that only save work: the kinematics at the last committed sample (KIN_FULL values,
# kinematics()[2:]) and the sine/cosine anchor of :func:`make_anchor` (ANCHOR_SIZE values)
M_KIN_VALID, M_KIN, M_ANCHOR_VALID, M_ANCHOR = 20, 21, 37, 38
KIN_FULL, ANCHOR_SIZE = 16, 8
MEM_SIZE = M_ANCHOR + ANCHOR_SIZE
STATE_SIZE = 11
# work rows: the new history's times and velocities (east, north interleaved)
W_T, W_V, WORK_ROWS, WORK_WIDTH = 0, 1, 2, 8
# ---- kinematics at the RK4 stages: (p0, q0, r0, p0', q0', r0', w1, w2, w3, cos ψ_d, sin ψ_d,
# r0_d, r0_d') at the four stages and at the step's end
KIN_SIZE, STAGES = 13, 5
# ---- output vector of one sample
O_T, O_ORI, O_ERR, O_TILT, O_ANG = 0, 1, 5, 9, 10
O_LAT, O_LON, O_NORM, O_N, O_H = 13, 14, 15, 16, 17
OUT_SIZE = 18

# ---- status codes (the Python side turns them into the reference's exceptions)
OK, ERR_POLE, ERR_SLOW, ERR_ANGULAR_MOMENTUM, ERR_INPUT = 0, 1, 2, 3, 4

# error_model='numpy': no zero-division branch on every '/' (a 2x difference here).
# fastmath 'contract' only: a*b + c may become one FMA (one rounding instead of two; the
# numpy agreement stays ~1e-15).  The flags that assume no NaN/inf or reassociate sums are
# left out: NaN marks "no fix" and failures.
FM = {'contract'}
jit = njit(cache=True, error_model='numpy', fastmath=FM)
# Helpers that take arrays are inlined at the numba IR level: a call boundary costs the
# reference counting of every array argument (atomic operations, ~100 ns a step here).  The
# others pass tuples, by value; the configuration too (:func:`config_tuple`).
jit_inline = njit(cache=True, error_model='numpy', inline='always', fastmath=FM)

POLAR_LIMIT = math.radians(POLAR_LIMIT_DEG)
MIN_SPEED2 = DARBOUX_MIN_SPEED ** 2
HISTORY = 4
NAN = math.nan


# =========================================================================== kinematics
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
    Returns (ch, sh, ch_ideal, sh_ideal) (Dynamics.outputs, Dynamics.ideal_azimuth).
    """
    tri = cfg[C_TRI]
    ch, sh = 1.0, 0.0
    if tri == 0.0:
        ch, sh = chf, shf
    elif tri == 1.0:
        ch, sh = half_angle(cd, sd)
    ideal = cfg[C_IDEAL]
    if ideal == 1.0:
        if tri == 1.0:
            return ch, sh, ch, sh
        chi, shi = half_angle(cd, sd)
        return ch, sh, chi, shi
    if ideal == 0.0 and tri != 3.0:
        return ch, sh, chf, shf
    return ch, sh, 1.0, 0.0


@jit_inline
def failed_kinematics(status, value):
    """Return the :func:`kinematics` tuple of a failure: the status, its value, NaNs."""
    return (status, value, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN,
            NAN, NAN, NAN)


@jit_inline
def kinematics(cfg, ve, vn, dve, dvn, ddve, ddvn, lat, s, c, cpf, spf):
    """
    Compute reference kinematics and tail rates at one instant (earth.absolute_motion + trihedra).

    ``lat`` latitude (rad) with s, c its sine and cosine; (cpf, spf) cosine and sine of the
    azimuth-free azimuth ψ_free.  Returns (status, value, p0, q0, r0, dp0, dq0, dr0, w1, w2,
    w3, cd, sd, r0_d, dr0_d, dpsi_free, dlat, dlon) with (cd, sd) the cosine and sine of the
    Darboux azimuth (NaN unless needed); ``status`` is OK, ERR_POLE (value: latitude, rad)
    or ERR_SLOW (value: absolute speed, m/s).
    """
    tri = int(cfg[C_TRI])
    if tri == 3:
        return (OK, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                0.0, 0.0, 0.0)
    # Divisions are slow and serial: by 1/R and 1/cos φ multiplications instead (1 ulp apart).
    R = cfg[C_R]
    inv_r = cfg[C_INV_R]
    U = cfg[C_U]
    if abs(lat) > POLAR_LIMIT:
        return failed_kinematics(ERR_POLE, lat)
    inv_c = 1.0 / c
    tan = s * inv_c
    dlat = vn * inv_r
    ddlat = dvn * inv_r
    ur = U * R
    Ve = ve + ur * c
    Vn = vn
    dVe = dve - ur * s * dlat
    ddVe = ddve - ur * (c * dlat * dlat + s * ddlat)
    tan_r = tan * inv_r
    r0g = U * s + ve * tan_r
    dr0g = U * c * dlat + dve * tan_r + ve * dlat * inv_r * inv_c * inv_c
    We = dVe - r0g * Vn
    Wn = dvn + r0g * Ve
    Wu = -(Ve * Ve + Vn * Vn) * inv_r
    cd = NAN
    sd = NAN
    r0_d = NAN
    dr0_d = NAN
    if cfg[C_NEED_D] != 0.0 or tri == 1:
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
    if tri == 2:
        r0, dr0, cp, sp = r0g, dr0g, 1.0, 0.0
    elif tri == 0:
        r0, dr0, cp, sp = 0.0, 0.0, cpf, spf
    else:
        r0, dr0, cp, sp = r0_d, dr0_d, cd, sd
    v1 = Ve * cp + Vn * sp
    v2 = -Ve * sp + Vn * cp
    w1 = We * cp + Wn * sp
    w2 = -We * sp + Wn * cp
    p0 = -v2 * inv_r
    q0 = v1 * inv_r
    dq0 = w1 * inv_r - p0 * r0
    dp0 = -w2 * inv_r + q0 * r0
    return (OK, 0.0, p0, q0, r0, dp0, dq0, dr0, w1, w2, Wu, cd, sd, r0_d, dr0_d,
            -r0g, dlat, ve * inv_r * inv_c)


@jit_inline
def spin(cfg, r0_d, dr0_d):
    """(r, r') of the spin law (rad/s, rad/s²)."""
    if cfg[C_SPIN] == 1.0:
        return r0_d, dr0_d
    return cfg[C_SPIN_RATE], 0.0


@jit_inline
def rate_z_in_instrument(l0, l1, l2, l3, x, y, z):
    """Return (A v)_z: the third instrument component of a vector v given in reference axes."""
    return (2.0 * (l1 * l3 + l0 * l2) * x + 2.0 * (l2 * l3 - l0 * l1) * y
            + (l0 * l0 - l1 * l1 - l2 * l2 + l3 * l3) * z)


@jit_inline
def project_rate(l0, l1, l2, l3, d0, d1, d2, d3, p0, q0, r0, r):
    """λ' put back on λ·λ' = 0 and C(3.11) with spin r; λ unit.  Returns λ' (4 floats)."""
    u1 = 2.0 * (l0 * d1 - l1 * d0 - l2 * d3 + l3 * d2)
    u2 = 2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1)
    u3 = r - rate_z_in_instrument(l0, l1, l2, l3, p0, q0, r0)
    return (0.5 * (-l1 * u1 - l2 * u2 - l3 * u3),
            0.5 * (l0 * u1 + l2 * u3 - l3 * u2),
            0.5 * (l0 * u2 - l1 * u3 + l3 * u1),
            0.5 * (l0 * u3 + l1 * u2 - l2 * u1))


@jit_inline
def accel_second_order(l0, l1, l2, l3, d0, d1, d2, d3, p0, q0, r0, dp0, dq0, dr0,
                       w1, w2, w3, a, lmk, g, r, dr):
    """Λ'' of C(4.10): -A Λ' - B Λ + χ Λ, with A, B of C(4.10)-(4.11) and χ of C(4.6)."""
    wg = w3 + g
    chi = (-(d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3)
           - p0 * (l0 * d1 - l1 * d0 + l2 * d3 - l3 * d2)
           - q0 * (l0 * d2 - l2 * d0 - l1 * d3 + l3 * d1)
           - r0 * (l0 * d3 - l3 * d0 + l1 * d2 - l2 * d1)
           - lmk * (w1 * (l0 * l2 + l1 * l3) + w2 * (l2 * l3 - l0 * l1)
                    - wg * (l1 * l1 + l2 * l2)))
    ar = a * r
    # A Λ' = M_ω Λ' - a r E3 Λ', with E3 μ = (-μ3, μ2, -μ1, μ0)
    ad0 = -p0 * d1 - q0 * d2 - r0 * d3 + ar * d3
    ad1 = p0 * d0 - r0 * d2 + q0 * d3 - ar * d2
    ad2 = q0 * d0 + r0 * d1 - p0 * d3 + ar * d1
    ad3 = r0 * d0 - q0 * d1 + p0 * d2 - ar * d0
    # M_ω Λ, M_ω' Λ, (M_w + M_g) Λ
    ml0 = -p0 * l1 - q0 * l2 - r0 * l3
    ml1 = p0 * l0 - r0 * l2 + q0 * l3
    ml2 = q0 * l0 + r0 * l1 - p0 * l3
    ml3 = r0 * l0 - q0 * l1 + p0 * l2
    s0 = lmk * (-w1 * l1 - w2 * l2 - wg * l3) - ar * ml0 - dr * l0
    s1 = lmk * (w1 * l0 - wg * l2 + w2 * l3) - ar * ml1 - dr * l1
    s2 = lmk * (w2 * l0 + wg * l1 - w1 * l3) - ar * ml2 - dr * l2
    s3 = lmk * (wg * l0 - w2 * l1 + w1 * l2) - ar * ml3 - dr * l3
    cb = lmk * wg - ar * r
    b0 = 0.5 * ((-dp0 * l1 - dq0 * l2 - dr0 * l3) - s3 + cb * l0)
    b1 = 0.5 * ((dp0 * l0 - dr0 * l2 + dq0 * l3) + s2 + cb * l1)
    b2 = 0.5 * ((dq0 * l0 + dr0 * l1 - dp0 * l3) - s1 + cb * l2)
    b3 = 0.5 * ((dr0 * l0 - dq0 * l1 + dp0 * l2) + s0 + cb * l3)
    return (-ad0 - b0 + chi * l0, -ad1 - b1 + chi * l1,
            -ad2 - b2 + chi * l2, -ad3 - b3 + chi * l3)


@jit_inline
def rates_gyrocompass(l0, l1, l2, l3, lam4, p0, q0, r0, w1, w2, w3, lm, R, g):
    """
    Return (λ', λ4') of the gyrohorizoncompass C(2.1)-(2.2).

    p ≡ 0, q = λ4/(lm R), r = -M_x/λ4.
    """
    wg = w3 + g
    fx = ((l0 * l0 + l1 * l1 - l2 * l2 - l3 * l3) * w1 + 2.0 * (l1 * l2 + l0 * l3) * w2
          + 2.0 * (l1 * l3 - l0 * l2) * wg)
    fy = (2.0 * (l1 * l2 - l0 * l3) * w1 + (l0 * l0 - l1 * l1 + l2 * l2 - l3 * l3) * w2
          + 2.0 * (l2 * l3 + l0 * l1) * wg)
    m_x = -lm * fy
    q = lam4 / (lm * R)
    r = -m_x / lam4
    # ½(λ∘(0, 0, q, r) - (0, p0, q0, r0)∘λ)
    return (0.5 * ((-l2 * q - l3 * r) - (-p0 * l1 - q0 * l2 - r0 * l3)),
            0.5 * ((l2 * r - l3 * q) - (p0 * l0 - r0 * l2 + q0 * l3)),
            0.5 * ((l0 * q - l1 * r) - (q0 * l0 + r0 * l1 - p0 * l3)),
            0.5 * ((l0 * r + l1 * q) - (r0 * l0 - q0 * l1 + p0 * l2)),
            lm * fx)


@jit
def from_rotation_vector(x, y, z):
    """exp(φ/2) of the rotation vector φ = (x, y, z), rad."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-8:
        half = 0.5 - angle * angle / 48.0
        return 1.0 - angle * angle / 8.0, half * x, half * y, half * z
    f = math.sin(angle / 2) / angle
    return math.cos(angle / 2), f * x, f * y, f * z


@jit
def multiply(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product a∘b."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@jit_inline
def wrap(angle):
    """Wrap to (-π, π] (within 1 ulp of π of quaternion._wrap, which rounds via π)."""
    if -math.pi < angle <= math.pi:
        return angle
    return -((-angle + math.pi) % (2 * math.pi) - math.pi)


@jit
def initial_attitude(cfg, ch, sh, chi, shi, r0, r0_d):
    """
    λ and the unprojected λ' from the ideal motion and the initial error (8 floats).

    (ch, sh), (chi, shi): half-angle cosines and sines of the trihedron's and the ideal
    frame's azimuths; μ = about_z(ψ_ideal - ψ).
    """
    m0, m3 = chi * ch + shi * sh, shi * ch - chi * sh
    e0, e1, e2, e3 = from_rotation_vector(cfg[C_ERR], cfg[C_ERR + 1], cfg[C_ERR + 2])
    lam = multiply(m0, 0.0, 0.0, m3, e0, e1, e2, e3)
    rel = (r0_d if cfg[C_IDEAL] == 1.0 else 0.0) - r0
    mu = multiply(m0, 0.0, 0.0, m3, 0.0, cfg[C_ERR_RATE], cfg[C_ERR_RATE + 1],
                  cfg[C_ERR_RATE + 2] + rel)
    d = multiply(mu[0], mu[1], mu[2], mu[3], e0, e1, e2, e3)
    return lam[0], lam[1], lam[2], lam[3], 0.5 * d[0], 0.5 * d[1], 0.5 * d[2], 0.5 * d[3]


@jit_inline
def substeps(interval, max_step):
    """⌈interval/max_step⌉ (1e-9 slack), at least 1 (integrate.substeps)."""
    return max(1, math.ceil(interval / max_step - 1e-9))


# =========================================================================== configuration
@jit_inline
def config_tuple(cfg):
    """Return the configuration vector as a tuple: passed by value, calls cost no refcounting."""
    return (cfg[0], cfg[1], cfg[2], cfg[3], cfg[4], cfg[5], cfg[6], cfg[7], cfg[8], cfg[9],
            cfg[10], cfg[11], cfg[12], cfg[13], cfg[14], cfg[15], cfg[16], cfg[17], cfg[18],
            cfg[19], cfg[20])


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
    """base_motion.HermiteInterval: the cubic through (v0, a0) and (v1, a1) over h s."""
    inv_h = 1.0 / h
    che = (v1e - v0e) * inv_h
    chn = (v1n - v0n) * inv_h
    return (v0e, v0n, a0e, a0n, (3.0 * che - 2.0 * a0e - a1e) * inv_h,
            (3.0 * chn - 2.0 * a0n - a1n) * inv_h, (a0e + a1e - 2.0 * che) * (inv_h * inv_h),
            (a0n + a1n - 2.0 * chn) * (inv_h * inv_h))


@jit_inline
def derivative_at_last(work, count, component):
    """
    Return base_motion.derivative_at_last over the times work[W_T, :count].

    The values are the velocity component ``component`` of work[W_V] (east, north interleaved).
    """
    n = count - 1
    tn = work[W_T, n]
    acc = 0.0
    for m in range(n):
        acc += 1.0 / (tn - work[W_T, m])
    out = work[W_V, 2 * n + component] * acc
    for j in range(n):
        num = 1.0
        den = 1.0
        for m in range(n + 1):
            if m != j:
                den *= work[W_T, j] - work[W_T, m]
                if m != n:
                    num *= tn - work[W_T, m]
        out = out + work[W_V, 2 * j + component] * (num / den)
    return out


@jit_inline
def interval_motion(cfg, mem, work, t, ve, vn, has_a, ae, an):
    """
    Simulator._advance's motion: history (into work), acceleration estimate, chord.

    Returns (t_prev, count of the new history, ae, an, Hermite coefficients).
    """
    nh = int(mem[M_NH])
    t_prev = mem[M_T + nh - 1]
    v_prev_e, v_prev_n = mem[M_V + 2 * nh - 2], mem[M_V + 2 * nh - 1]
    start = 1 if nh == HISTORY else 0
    m = 0
    for i in range(start, nh):
        work[W_T, m] = mem[M_T + i]
        work[W_V, 2 * m], work[W_V, 2 * m + 1] = mem[M_V + 2 * i], mem[M_V + 2 * i + 1]
        m += 1
    work[W_T, m] = t
    work[W_V, 2 * m], work[W_V, 2 * m + 1] = ve, vn
    m += 1
    if not has_a:
        ae = derivative_at_last(work, m, 0)
        an = derivative_at_last(work, m, 1)
    if mem[M_HAS_APREV] != 0.0:
        a_prev_e, a_prev_n = mem[M_APREV], mem[M_APREV + 1]
    else:  # first interval without a given acceleration: the chord
        a_prev_e, a_prev_n = (ve - v_prev_e) / (t - t_prev), (vn - v_prev_n) / (t - t_prev)
    hc = hermite_coefficients(t - t_prev, v_prev_e, v_prev_n, a_prev_e, a_prev_n, ve, vn,
                              ae, an)
    return t_prev, m, ae, an, hc


@jit_inline
def commit_history(mem, work, count, ae, an):
    """Keep the new history (work rows W_T, W_V) and the acceleration at the last sample."""
    for i in range(count):
        mem[M_T + i] = work[W_T, i]
        mem[M_V + 2 * i], mem[M_V + 2 * i + 1] = work[W_V, 2 * i], work[W_V, 2 * i + 1]
    mem[M_NH] = count
    mem[M_APREV], mem[M_APREV + 1], mem[M_HAS_APREV] = ae, an, 1.0


# =========================================================================== the track
@jit_inline
def make_anchor(cfg, psi, lat):
    """
    Return the anchor at an interval's start.

    (ψ0, sin ψ0, cos ψ0, φ0, sin φ0, cos φ0, cos ψ0/2, sin ψ0/2).
    """
    chf, shf = 1.0, 0.0
    if cfg[C_TRI] == 0.0 or (cfg[C_IDEAL] == 0.0 and cfg[C_TRI] != 3.0):
        chf, shf = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (psi, 2.0 * shf * chf, (chf - shf) * (chf + shf), lat, math.sin(lat), math.cos(lat),
            chf, shf)


ANCHOR_REACH = 5e-4  # rad: stages stay well within sincos_near's 1e-3 series range


@jit_inline
def anchor_for(cfg, mem, psi, lat):
    """
    Return the anchor kept in ``mem``, or a new one.

    The kept anchor serves while ψ_free and φ stay within ANCHOR_REACH of it: the sines and cosines
    of an anchor are library calls, four per new anchor.
    """
    a = M_ANCHOR
    if (mem[M_ANCHOR_VALID] != 0.0 and abs(psi - mem[a]) < ANCHOR_REACH
            and abs(lat - mem[a + 3]) < ANCHOR_REACH):
        return (mem[a], mem[a + 1], mem[a + 2], mem[a + 3], mem[a + 4], mem[a + 5],
                mem[a + 6], mem[a + 7])
    return make_anchor(cfg, psi, lat)


@jit_inline
def keep_caches(mem, anchor, kin):
    """Store the anchor and the kinematics at the committed sample (see M_KIN)."""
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


@jit_inline
def jerk_dependent(cfg):
    """
    Return whether the kinematics depend on v'' (Darboux r0', or the Darboux spin law's r').

    Then they jump at a sample, where the Hermite pieces meet with different v''.
    """
    return cfg[C_TRI] == 1.0 or cfg[C_SPIN] == 1.0


@jit_inline
def kinematics_at(cfg, hc, tau, psi_free, lat, anchor):
    """:func:`kinematics` at tau s into the interval for the tail (ψ_free, φ)."""
    ve, vn, dve, dvn, ddve, ddvn = hermite(hc, tau)
    s, co = sincos_near(lat, anchor[3], anchor[4], anchor[5])
    if cfg[C_TRI] == 0.0:
        spf, cpf = sincos_near(psi_free, anchor[0], anchor[1], anchor[2])
    else:
        spf, cpf = 0.0, 1.0
    return kinematics(cfg, ve, vn, dve, dvn, ddve, ddvn, lat, s, co, cpf, spf)


@jit_inline
def attitude_kinematics(kin):
    """
    Return the fields of a :func:`kinematics` tuple the attitude needs.

    They are (p0, q0, r0, p0', q0', r0', w1, w2, w3, cos ψ_d, sin ψ_d, r0_d, r0_d').
    """
    return (kin[2], kin[3], kin[4], kin[5], kin[6], kin[7], kin[8], kin[9], kin[10], kin[11],
            kin[12], kin[13], kin[14])


NO_KIN = (NAN,) * 13


@jit
def track_step(cfg, hc, tau, h, tau_end, tail, anchor):
    """
    One RK4 step of the tail (ψ_free, φ, L) and the kinematics at its stages.

    The tail does not depend on the attitude, so its stages (and the kinematics there) are
    computed first: the same numbers as the reference's joint RK4 step.  Returns (status,
    value, new tail, (kinematics at the four stages and at tau_end for the new tail)).
    """
    y0, y1, y2 = tail
    f = 0.5 * h
    kin = kinematics_at(cfg, hc, tau, y0, y1, anchor)
    if kin[0] != OK:
        return kin[0], kin[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN)
    a1, b1, c1 = kin[15], kin[16], kin[17]
    k1 = attitude_kinematics(kin)
    kin = kinematics_at(cfg, hc, tau + f, y0 + f * a1, y1 + f * b1, anchor)
    if kin[0] != OK:
        return kin[0], kin[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN)
    a2, b2, c2 = kin[15], kin[16], kin[17]
    k2 = attitude_kinematics(kin)
    kin = kinematics_at(cfg, hc, tau + f, y0 + f * a2, y1 + f * b2, anchor)
    if kin[0] != OK:
        return kin[0], kin[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN)
    a3, b3, c3 = kin[15], kin[16], kin[17]
    k3 = attitude_kinematics(kin)
    kin = kinematics_at(cfg, hc, tau + h, y0 + h * a3, y1 + h * b3, anchor)
    if kin[0] != OK:
        return kin[0], kin[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN)
    a4, b4, c4 = kin[15], kin[16], kin[17]
    k4 = attitude_kinematics(kin)
    g = h / 6.0
    new = (y0 + g * (a1 + 2.0 * a2 + 2.0 * a3 + a4), y1 + g * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
           y2 + g * (c1 + 2.0 * c2 + 2.0 * c3 + c4))
    kin = kinematics_at(cfg, hc, tau_end, new[0], new[1], anchor)
    if kin[0] != OK:
        return kin[0], kin[1], tail, (NO_KIN, NO_KIN, NO_KIN, NO_KIN, NO_KIN)
    return OK, 0.0, new, (k1, k2, k3, k4, attitude_kinematics(kin))


# =========================================================================== the attitude
@jit_inline
def attitude_rates(cfg, z, k):
    """
    Return (λ', Λ'') of C(4.10), or (λ', λ4', 0, 0, 0) of the gyrohorizoncompass.

    z = (λ, Λ' or λ4), k = :func:`attitude_kinematics` at the stage.
    """
    if cfg[C_FORM] == FORM_GYROCOMPASS:
        a0, a1, a2, a3, a4 = rates_gyrocompass(z[0], z[1], z[2], z[3], z[4], k[0], k[1], k[2],
                                               k[6], k[7], k[8], cfg[C_LM], cfg[C_R], cfg[C_G])
        return (a0, a1, a2, a3, a4, 0.0, 0.0, 0.0)
    r, dr = spin(cfg, k[11], k[12])
    a4, a5, a6, a7 = accel_second_order(z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], k[0],
                                        k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8],
                                        cfg[C_A], cfg[C_LMK], cfg[C_G], r, dr)
    return (z[4], z[5], z[6], z[7], a4, a5, a6, a7)


@jit_inline
def axpy8(z, f, k):
    """Return z + f k for 8-tuples."""
    return (z[0] + f * k[0], z[1] + f * k[1], z[2] + f * k[2], z[3] + f * k[3],
            z[4] + f * k[4], z[5] + f * k[5], z[6] + f * k[6], z[7] + f * k[7])


@jit_inline
def attitude_step(cfg, z, h, kins):
    """
    Take one RK4 step of the attitude z (8-tuple) with the track's kinematics.

    Then the renormalisation and (C(4.10)) the λ' projection.  Returns (z, ||λ| - 1| before).
    """
    k1 = attitude_rates(cfg, z, kins[0])
    k2 = attitude_rates(cfg, axpy8(z, 0.5 * h, k1), kins[1])
    k3 = attitude_rates(cfg, axpy8(z, 0.5 * h, k2), kins[2])
    k4 = attitude_rates(cfg, axpy8(z, h, k3), kins[3])
    return combine_and_project(cfg, z, h, k1, k2, k3, k4, kins[4])


@jit_inline
def combine_and_project(cfg, z, h, k1, k2, k3, k4, k):
    """
    Combine the RK4 stages: z + h/6 (k1 + 2 k2 + 2 k3 + k4), λ renormalised, λ' projected.

    λ' is projected with the kinematics k at the step's end (C(4.10) only).  Returns (z, ||λ| - 1|
    before).
    """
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
    if cfg[C_FORM] == FORM_GYROCOMPASS:
        return (l0, l1, l2, l3, y[4], y[5], y[6], y[7]), abs(norm - 1.0)
    r, _ = spin(cfg, k[11], k[12])
    d0, d1, d2, d3 = project_rate(l0, l1, l2, l3, y[4], y[5], y[6], y[7], k[0], k[1], k[2], r)
    return (l0, l1, l2, l3, d0, d1, d2, d3), abs(norm - 1.0)


@jit  # not inlined: one compiled copy shared by every caller (compile time)
def joint_step(cfg, hc, tau, h, tau_end, tail, anchor, z, kin):
    """
    Run :func:`track_step` then :func:`attitude_step`, interleaved stage by stage.

    The same numbers, but the two dependency chains overlap in the CPU.

    ``kin`` is the :func:`kinematics` at (tau, tail): the previous step's end, which the
    reference recomputes.  Returns (status, value, new tail, new z, ||λ| - 1|, the
    :func:`kinematics` at tau_end).
    """
    y0, y1, y2 = tail
    f = 0.5 * h
    a1, b1, c1 = kin[15], kin[16], kin[17]
    kin2 = kinematics_at(cfg, hc, tau + f, y0 + f * a1, y1 + f * b1, anchor)
    k1 = attitude_rates(cfg, z, attitude_kinematics(kin))
    if kin2[0] != OK:
        return kin2[0], kin2[1], tail, z, 0.0, kin2
    a2, b2, c2 = kin2[15], kin2[16], kin2[17]
    kin3 = kinematics_at(cfg, hc, tau + f, y0 + f * a2, y1 + f * b2, anchor)
    k2 = attitude_rates(cfg, axpy8(z, f, k1), attitude_kinematics(kin2))
    if kin3[0] != OK:
        return kin3[0], kin3[1], tail, z, 0.0, kin3
    a3, b3, c3 = kin3[15], kin3[16], kin3[17]
    kin4 = kinematics_at(cfg, hc, tau + h, y0 + h * a3, y1 + h * b3, anchor)
    k3 = attitude_rates(cfg, axpy8(z, f, k2), attitude_kinematics(kin3))
    if kin4[0] != OK:
        return kin4[0], kin4[1], tail, z, 0.0, kin4
    a4, b4, c4 = kin4[15], kin4[16], kin4[17]
    g = h / 6.0
    new = (y0 + g * (a1 + 2.0 * a2 + 2.0 * a3 + a4), y1 + g * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
           y2 + g * (c1 + 2.0 * c2 + 2.0 * c3 + c4))
    kin5 = kinematics_at(cfg, hc, tau_end, new[0], new[1], anchor)
    k4 = attitude_rates(cfg, axpy8(z, h, k3), attitude_kinematics(kin4))
    if kin5[0] != OK:
        return kin5[0], kin5[1], tail, z, 0.0, kin5
    z, err = combine_and_project(cfg, z, h, k1, k2, k3, k4, attitude_kinematics(kin5))
    return OK, 0.0, new, z, err, kin5


@jit
def initial_state(cfg, hc, lat):
    """
    Dynamics.initial_state at the start of the first interval.

    Returns (status, value, attitude z).
    """
    ve, vn, dve, dvn, ddve, ddvn = hermite(hc, 0.0)
    kin = kinematics(cfg, ve, vn, dve, dvn, ddve, ddvn, lat, math.sin(lat), math.cos(lat),
                     1.0, 0.0)
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if kin[0] != OK:
        return kin[0], kin[1], zero
    return initial_attitude_state(cfg, attitude_kinematics(kin))


@jit
def initial_attitude_state(cfg, k):
    """
    Return the initial attitude state at the first interval's start (ψ_free = 0).

    That is λ and the projected λ' (or λ4) from the ideal motion, the initial error and the
    kinematics k (:func:`attitude_kinematics`).
    """
    p0, q0, r0, r0_d, dr0_d = k[0], k[1], k[2], k[11], k[12]
    ch, sh, chi, shi = frame_half_angles(cfg, 1.0, 0.0, k[9], k[10])
    l0, l1, l2, l3, d0, d1, d2, d3 = initial_attitude(cfg, ch, sh, chi, shi, r0, r0_d)
    if cfg[C_FORM] == FORM_GYROCOMPASS:
        u2 = 2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1)
        ay = (2.0 * (l1 * l2 - l0 * l3) * p0 + (l0 * l0 - l1 * l1 + l2 * l2 - l3 * l3) * q0
              + 2.0 * (l2 * l3 + l0 * l1) * r0)
        lam4 = cfg[C_LM] * cfg[C_R] * (u2 + ay)
        two_h = cfg[C_TWO_H]
        if two_h != 0.0 and two_h < abs(lam4):
            return ERR_ANGULAR_MOMENTUM, abs(lam4), (l0, l1, l2, l3, 0.0, 0.0, 0.0, 0.0)
        return OK, 0.0, (l0, l1, l2, l3, lam4, 0.0, 0.0, 0.0)
    r, _ = spin(cfg, r0_d, dr0_d)
    d0, d1, d2, d3 = project_rate(l0, l1, l2, l3, d0, d1, d2, d3, p0, q0, r0, r)
    return OK, 0.0, (l0, l1, l2, l3, d0, d1, d2, d3)


# =========================================================================== outputs
@jit_inline
def outputs(l0, l1, l2, l3, c, s, ci, si):
    """
    Dynamics.outputs + quaternion.tilt_angle + quaternion.swing_twist.

    (c, s), (ci, si): cosine and sine of half the azimuths of the trihedron and of the ideal
    frame.  Returns (orientation (4), error (4), tilt, error angles (3)).
    """
    o0, o1, o2, o3 = c * l0 - s * l3, c * l1 - s * l2, c * l2 + s * l1, c * l3 + s * l0
    if o0 < 0.0:
        o0, o1, o2, o3 = -o0, -o1, -o2, -o3
    e0, e1, e2, e3 = ci * o0 + si * o3, ci * o1 + si * o2, ci * o2 - si * o1, ci * o3 - si * o0
    if e0 < 0.0:
        e0, e1, e2, e3 = -e0, -e1, -e2, -e3
    tilt = 2.0 * math.atan2(math.sqrt(o1 * o1 + o2 * o2), math.sqrt(o0 * o0 + o3 * o3))
    twist_norm = math.sqrt(e0 * e0 + e3 * e3)
    if twist_norm > 0.0:
        psi_t = 2.0 * math.atan2(e3, e0)
        tc, ts = e0 / twist_norm, e3 / twist_norm
    else:
        psi_t = math.pi
        tc, ts = 0.0, 1.0
    # swing = error∘twist̄; its angle is the tilt (the ideal frame's z is up too)
    sx = e1 * tc - e2 * ts
    sy = e2 * tc + e1 * ts
    sin_half = math.sqrt(sx * sx + sy * sy)
    if sin_half > 1e-300:
        ax, ay = tilt * sx / sin_half, tilt * sy / sin_half
    else:
        ax, ay = 2.0 * sx, 2.0 * sy
    return o0, o1, o2, o3, e0, e1, e2, e3, tilt, ax, ay, wrap(psi_t)


@jit_inline
def degrees_lat_lon(lat, lon):
    """(latitude, longitude wrapped to [-180, 180)) in degrees (Simulator._state)."""
    lon_deg = math.degrees(lon)
    if -180.0 <= lon_deg < 180.0:  # the reference's modulo only rounds here (~3e-14 deg)
        return math.degrees(lat), lon_deg
    return math.degrees(lat), -((-lon_deg + 180.0) % 360.0 - 180.0)


@jit_inline
def write_outputs(out, t, z, ch, sh, chi, shi, lat, lon, norm_error, n, h):
    """Fill the output vector of one sample."""
    o = outputs(z[0], z[1], z[2], z[3], ch, sh, chi, shi)
    for j in range(12):
        out[O_ORI + j] = o[j]
    out[O_LAT], out[O_LON] = degrees_lat_lon(lat, lon)
    out[O_T], out[O_NORM], out[O_N], out[O_H] = t, norm_error, n, h


@jit
def first_kinematics(cfg, ve, vn, ae, an, lat):
    """Kinematics of the first sample (dynamics.SampleMotion: v, a, v'' = 0; ψ_free = 0)."""
    return kinematics(cfg, ve, vn, ae, an, 0.0, 0.0, lat, math.sin(lat), math.cos(lat), 1.0,
                      0.0)


@jit
def first_attitude(cfg, k):
    """(λ, half-angles (ch, sh, chi, shi)) at the first sample, k its attitude kinematics."""
    ch, sh, chi, shi = frame_half_angles(cfg, 1.0, 0.0, k[9], k[10])
    l0, l1, l2, l3, _, _, _, _ = initial_attitude(cfg, ch, sh, chi, shi, k[2], k[11])
    return (l0, l1, l2, l3, 0.0, 0.0, 0.0, 0.0), (ch, sh, chi, shi)


# =========================================================================== one sample
@jit_inline
def step_sample(cfg, mem, y, t, ve, vn, has_a, ae, an, has_pos, lat_fix, lon_fix, out, work):
    """
    Simulator.step for validated input (cfg: :func:`config_tuple`); fills ``out``.

    ``mem``/``y`` are committed only when the interval and its outputs succeed.  Returns a
    status code; the offending value is left in mem[M_ERRVAL].
    """
    if mem[M_NH] == 0.0:  # Simulator._first
        lat, lon = mem[M_LAT0], mem[M_LON0]
        if has_pos:
            lat, lon = math.radians(lat_fix), math.radians(lon_fix)
        a0e, a0n = (ae, an) if has_a else (0.0, 0.0)
        kin = first_kinematics(cfg, ve, vn, a0e, a0n, lat)
        if kin[0] != OK:  # nothing recorded: the simulator stays fresh, as in the reference
            mem[M_ERRVAL] = kin[1]
            return kin[0]
        mem[M_LAT0], mem[M_LON0] = lat, lon
        mem[M_NH], mem[M_T], mem[M_V], mem[M_V + 1] = 1.0, t, ve, vn
        mem[M_HAS_APREV] = 1.0 if has_a else 0.0
        mem[M_APREV], mem[M_APREV + 1] = a0e, a0n
        z, hal = first_attitude(cfg, attitude_kinematics(kin))
        write_outputs(out, t, z, hal[0], hal[1], hal[2], hal[3], lat, lon, 0.0, 0, 0.0)
        return OK
    t_prev, count, ae, an, hc = interval_motion(cfg, mem, work, t, ve, vn, has_a, ae, an)
    if mem[M_Y_VALID] == 0.0:
        tail = (0.0, mem[M_LAT0], mem[M_LON0])
        st, val, z = initial_state(cfg, hc, tail[1])
        if st != OK:
            mem[M_ERRVAL] = val
            return st
    else:
        tail = (y[8], y[9], y[10])
        z = (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7])
    n = substeps(t - t_prev, cfg[C_MAX_STEP])
    h = (t - t_prev) / n
    anchor = anchor_for(cfg, mem, tail[0], tail[1])
    if mem[M_Y_VALID] != 0.0 and mem[M_KIN_VALID] != 0.0 and not jerk_dependent(cfg):
        kin = kept_kinematics(mem)  # the last sample's end: v, v' and the tail are continuous
    else:
        kin = kinematics_at(cfg, hc, 0.0, tail[0], tail[1], anchor)
        if kin[0] != OK:
            mem[M_ERRVAL] = kin[1]
            return kin[0]
    norm_error = 0.0
    for i in range(n):
        ti = t_prev + i * h
        t_end = t if i == n - 1 else ti + h
        st, val, tail, z, err, kin = joint_step(cfg, hc, ti - t_prev, h, t_end - t_prev,
                                                tail, anchor, z, kin)
        if st != OK:
            mem[M_ERRVAL] = val
            return st
        if err > norm_error:
            norm_error = err
    if has_pos:  # the kinematics at t move with the pivot
        tail = (tail[0], math.radians(lat_fix), math.radians(lon_fix))
        kin = kinematics_at(cfg, hc, t - t_prev, tail[0], tail[1], anchor)
        if kin[0] != OK:
            mem[M_ERRVAL] = kin[1]
            return kin[0]
    cd, sd = kin[11], kin[12]
    # commit, only once everything succeeded
    for j in range(8):
        y[j] = z[j]
    y[8], y[9], y[10] = tail
    mem[M_Y_VALID] = 1.0
    commit_history(mem, work, count, ae, an)
    keep_caches(mem, anchor, kin)
    shf, chf = sincos_near(0.5 * tail[0], 0.5 * anchor[0], anchor[7], anchor[6])
    ch, sh, chi, shi = frame_half_angles(cfg, chf, shf, cd, sd)
    write_outputs(out, t, z, ch, sh, chi, shi, tail[1], tail[2], norm_error, n, h)
    return OK


@jit
def sample_step(cfg, mem, y, t, ve, vn, has_a, ae, an, has_pos, lat_fix, lon_fix, out, work):
    """:func:`step_sample` for one sample from Python (cfg: the configuration vector)."""
    return step_sample(config_tuple(cfg), mem, y, t, ve, vn, has_a, ae, an, has_pos, lat_fix,
                       lon_fix, out, work)


@jit
def run_samples(cfg, mem, y, t, vel, acc, has_acc, pos, has_pos, count, orientation, error,
                tilt, angles, lat, lon, norm_error):
    """
    :func:`step_sample` over samples [0, count) into the result arrays.

    vel, acc (N, 3) ENU (acc ignored unless has_acc), pos (N, 2) degrees (rows of NaN: no
    fix; ignored unless has_pos).  Each sample first gets the input checks of
    Simulator.step (:func:`sample_is_valid`).  Returns (status, index of the failing sample
    or count); status ERR_INPUT for a sample the checks reject.
    """
    cf = config_tuple(cfg)
    out = np.empty(OUT_SIZE)
    work = np.empty((WORK_ROWS, WORK_WIDTH))
    t_last = NAN
    for i in range(count):
        fix = has_pos and not math.isnan(pos[i, 0])
        if not sample_is_valid(t, vel, acc, has_acc, pos, fix, i, t_last):
            return ERR_INPUT, i
        st = step_sample(cf, mem, y, t[i], vel[i, 0], vel[i, 1], has_acc, acc[i, 0],
                         acc[i, 1], fix, pos[i, 0], pos[i, 1], out, work)
        if st != OK:
            return st, i
        t_last = t[i]
        for j in range(4):
            orientation[i, j] = out[O_ORI + j]
            error[i, j] = out[O_ERR + j]
        tilt[i] = out[O_TILT]
        for j in range(3):
            angles[i, j] = out[O_ANG + j]
        lat[i], lon[i], norm_error[i] = out[O_LAT], out[O_LON], out[O_NORM]
    return OK, count


@jit_inline
def sample_is_valid(t, vel, acc, has_acc, pos, fix, i, t_last):
    """
    Apply Simulator.step's input checks to sample i (t_last: the previous time, NaN at first).

    Finite t, v (and a), t increasing, a fix finite within the polar limit.
    """
    ok = math.isfinite(t[i]) and not t[i] <= t_last
    for j in range(3):
        ok = ok and math.isfinite(vel[i, j])
        if has_acc:
            ok = ok and math.isfinite(acc[i, j])
    if fix:
        ok = (ok and math.isfinite(pos[i, 0]) and math.isfinite(pos[i, 1])
              and abs(pos[i, 0]) <= POLAR_LIMIT_DEG)
    return ok


# =========================================================================== ensembles
# Per-sample track information for the members (info rows).
I_N, I_H, I_K, I_CH, I_SH, I_CHI, I_SHI, I_LAT, I_LON, INFO_SIZE = range(10)
jit_parallel = njit(cache=True, error_model='numpy', parallel=True, fastmath=FM)


@jit
def track_block(cfg, mem, tail, t, vel, acc, has_acc, i0, count, kin, info, init_kin):
    """
    Compute the shared base motion of an ensemble over samples i0.. (at most ``count`` of them).

    Advances the tail (ψ_free, φ, L) = tail[0:3] and the sample history in ``mem`` exactly as
    :func:`step_sample` does, and stores the kinematics of every RK4 stage in kin (steps,
    STAGES, KIN_SIZE) and per sample: info (n, h, first kin row, half-angles).  At sample 0
    init_kin receives the first sample's and the initial state's kinematics.  Stops early
    when kin is full.  Returns (status, value, samples done, kin rows used).
    """
    cf = config_tuple(cfg)
    work = np.empty((WORK_ROWS, WORK_WIDTH))
    steps = 0
    capacity = kin.shape[0]
    for s in range(count):
        i = i0 + s
        ti, ve, vn = t[i], vel[i, 0], vel[i, 1]
        ae, an = (acc[i, 0], acc[i, 1]) if has_acc else (0.0, 0.0)
        if mem[M_NH] == 0.0:
            mem[M_NH], mem[M_T], mem[M_V], mem[M_V + 1] = 1.0, ti, ve, vn
            mem[M_HAS_APREV] = 1.0 if has_acc else 0.0
            mem[M_APREV], mem[M_APREV + 1] = (ae, an) if has_acc else (0.0, 0.0)
            k = first_kinematics(cf, ve, vn, mem[M_APREV], mem[M_APREV + 1], mem[M_LAT0])
            if k[0] != OK:
                return k[0], k[1], s, steps
            k13 = attitude_kinematics(k)
            for j in range(KIN_SIZE):
                init_kin[0, 0, j] = k13[j]
            hal = frame_half_angles(cf, 1.0, 0.0, k13[9], k13[10])
            info[s, I_N], info[s, I_H], info[s, I_K] = 0.0, 0.0, steps
            info[s, I_CH], info[s, I_SH], info[s, I_CHI], info[s, I_SHI] = hal
            tail[0], tail[1], tail[2] = 0.0, mem[M_LAT0], mem[M_LON0]
            info_latlon(info, s, tail)
            continue
        t_prev = mem[M_T + int(mem[M_NH]) - 1]
        n = substeps(ti - t_prev, cf[C_MAX_STEP])
        if steps + n > capacity:
            return OK, 0.0, s, steps
        t_prev, m, ae, an, hc = interval_motion(cf, mem, work, ti, ve, vn, has_acc, ae, an)
        if mem[M_Y_VALID] == 0.0:  # the initial state's kinematics (Dynamics.initial_state)
            v0e, v0n, d0e, d0n, dd0e, dd0n = hermite(hc, 0.0)
            lat0 = mem[M_LAT0]
            k = kinematics(cf, v0e, v0n, d0e, d0n, dd0e, dd0n, lat0, math.sin(lat0),
                           math.cos(lat0), 1.0, 0.0)
            if k[0] != OK:
                return k[0], k[1], s, steps
            k13 = attitude_kinematics(k)
            for j in range(KIN_SIZE):
                init_kin[0, 1, j] = k13[j]
        cur = (tail[0], tail[1], tail[2])
        h = (ti - t_prev) / n
        anchor = make_anchor(cf, cur[0], cur[1])
        info[s, I_N], info[s, I_H], info[s, I_K] = n, h, steps
        for j in range(n):
            tj = t_prev + j * h
            t_end = ti if j == n - 1 else tj + h
            st, val, cur, kins = track_step(cf, hc, tj - t_prev, h, t_end - t_prev, cur, anchor)
            if st != OK:
                return st, val, s, steps
            for g in range(STAGES):
                for q in range(KIN_SIZE):
                    kin[steps + j, g, q] = kins[g][q]
        k_end = kins[4]
        shf, chf = sincos_near(0.5 * cur[0], 0.5 * anchor[0], anchor[7], anchor[6])
        hal = frame_half_angles(cf, chf, shf, k_end[9], k_end[10])
        info[s, I_CH], info[s, I_SH], info[s, I_CHI], info[s, I_SHI] = hal
        steps += n
        tail[0], tail[1], tail[2] = cur
        mem[M_Y_VALID] = 1.0
        commit_history(mem, work, m, ae, an)
        info_latlon(info, s, tail)
    return OK, 0.0, count, steps


@jit_inline
def info_latlon(info, s, tail):
    """Return the sample's position in degrees (latitude, wrapped longitude)."""
    info[s, I_LAT], info[s, I_LON] = degrees_lat_lon(tail[1], tail[2])


@jit_inline
def kin_rows(kin, r):
    """Return the five stage kinematics of step r as a tuple of 13-tuples."""
    return (kin_row(kin, r, 0), kin_row(kin, r, 1), kin_row(kin, r, 2), kin_row(kin, r, 3),
            kin_row(kin, r, 4))


@jit_inline
def kin_row(kin, r, g):
    """kin[r, g] as a 13-tuple."""
    return (kin[r, g, 0], kin[r, g, 1], kin[r, g, 2], kin[r, g, 3], kin[r, g, 4], kin[r, g, 5],
            kin[r, g, 6], kin[r, g, 7], kin[r, g, 8], kin[r, g, 9], kin[r, g, 10],
            kin[r, g, 11], kin[r, g, 12])


# Members advanced side by side, structure-of-arrays: chunk c's state is z[c] (8, MEMBER_CHUNK),
# the member index innermost.  The attitude step of a chunk is one loop of constant trip count
# without branches, from index 0 (so no negative-index wraparound), which LLVM vectorises;
# the chunk's state (8 x 64 x 8 B) stays in L1 while the shared kinematics stream by.
MEMBER_CHUNK = 64


@jit_parallel
def members_block(cfgs, cfg_t, z, status, fail, kin, info, init_kin, o0, count, keep, m_count,
                  ori, err, tilt, ang, best, final):
    """
    Advance every member's attitude over ``count`` samples of a track block.

    From sample o0 on (prange over the chunks of members; see :func:`advance_chunk`).

    Members are padded to whole chunks: cfgs (C * MEMBER_CHUNK, CFG_SIZE), cfg_t (C, CFG_SIZE,
    MEMBER_CHUNK) its chunked transpose, z (C, 8, MEMBER_CHUNK), best (C, 3, MEMBER_CHUNK),
    status, fail (C, MEMBER_CHUNK), final (C * MEMBER_CHUNK, 12); m_count members are real.
    All share every discrete code (trihedron, form, spin law, ideal frame).
    """
    for c in numba.prange(z.shape[0]):
        advance_chunk(c, cfgs, cfg_t[c], z[c], status[c], fail[c], kin, info, init_kin, o0,
                      count, keep, m_count, ori, err, tilt, ang, best[c], final)


@jit_inline
def config_row(cfgs, m):
    """:func:`config_tuple` of row m of a (M, CFG_SIZE) array, without making a view."""
    return (cfgs[m, 0], cfgs[m, 1], cfgs[m, 2], cfgs[m, 3], cfgs[m, 4], cfgs[m, 5],
            cfgs[m, 6], cfgs[m, 7], cfgs[m, 8], cfgs[m, 9], cfgs[m, 10], cfgs[m, 11],
            cfgs[m, 12], cfgs[m, 13], cfgs[m, 14], cfgs[m, 15], cfgs[m, 16], cfgs[m, 17],
            cfgs[m, 18], cfgs[m, 19], cfgs[m, 20])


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
def member_config(cf, form, cfg_t, k):
    """
    Return the configuration tuple of member k of a chunk.

    The shared codes of cf with ``form`` (a constant at the call, so the branches on it fold away
    and the member loop is straight-line) and k's numbers from cfg_t (CFG_SIZE, MEMBER_CHUNK).
    """
    return (cf[0], cf[1], form, cf[3], cf[4], cfg_t[5, k], cfg_t[6, k], cfg_t[7, k],
            cfg_t[8, k], cfg_t[9, k], cfg_t[10, k], cfg_t[11, k], cfg_t[12, k], cfg_t[13, k],
            cfg_t[14, k], cfg_t[15, k], cfg_t[16, k], cfg_t[17, k], cfg_t[18, k],
            cfg_t[19, k], cfg_t[20, k])


@jit
def advance_steps(cf, cfg_t, z, best, h, kins):
    """One RK4 step (:func:`attitude_step`) of a chunk's members: the vectorised loop."""
    if cf[C_FORM] == FORM_GYROCOMPASS:
        for k in range(MEMBER_CHUNK):
            y, e = attitude_step(member_config(cf, 1.0, cfg_t, k), member_state(z, k), h,
                                 kins)
            set_member_state(z, k, y)
            best[2, k] = max(best[2, k], e)
    else:
        for k in range(MEMBER_CHUNK):
            y, e = attitude_step(member_config(cf, 0.0, cfg_t, k), member_state(z, k), h,
                                 kins)
            set_member_state(z, k, y)
            best[2, k] = max(best[2, k], e)


@jit
def track_max_tilt(z, best, i):
    """
    Set best[0] := max tan²(tilt/2) and best[1] := its sample index i.

    The tilt is that of λ: the instrument z from the reference z, which is up.
    """
    for k in range(MEMBER_CHUNK):
        ratio = (z[1, k] * z[1, k] + z[2, k] * z[2, k]) / (z[0, k] * z[0, k] + z[3, k] * z[3, k])
        higher = ratio > best[0, k]
        best[0, k] = ratio if higher else best[0, k]
        best[1, k] = i if higher else best[1, k]


@jit
def advance_chunk(c, cfgs, cfg_t, z, status, fail, kin, info, init_kin, o0, count, keep,
                  m_count, ori, err, tilt, ang, best, final):
    """
    Chunk c's members over a track block: the attitude RK4 steps on the shared kinematics.

    keep: 2 = all outputs into ori/err (M, N, 4), tilt (M, N), ang (M, N, 3) at sample
    o0 + s; 1 = tilt only; 0 = none.  best (3, MEMBER_CHUNK): largest tan²(tilt/2), its
    sample index, largest ||λ| - 1|; final: the outputs at the block's last sample.  A
    failure at the initial state (ERR_ANGULAR_MOMENTUM) goes to status, its value to fail;
    the caller raises, so the member's later numbers do not matter.
    """
    m0 = c * MEMBER_CHUNK
    real = min(MEMBER_CHUNK, m_count - m0)  # members past m_count only pad the chunk
    cf = config_row(cfgs, m0)
    for s in range(count):
        i = o0 + s
        if i == 0:
            for k in range(MEMBER_CHUNK):
                y, _ = first_attitude(config_row(cfgs, m0 + k), kin_row(init_kin, 0, 0))
                set_member_state(z, k, y)
        else:
            if i == 1:
                for k in range(MEMBER_CHUNK):
                    st, val, y = initial_attitude_state(config_row(cfgs, m0 + k),
                                                        kin_row(init_kin, 0, 1))
                    status[k], fail[k] = st, val
                    set_member_state(z, k, y)
            n = int(info[s, I_N])
            h = info[s, I_H]
            r = int(info[s, I_K])
            for j in range(n):
                advance_steps(cf, cfg_t, z, best, h, kin_rows(kin, r + j))
        track_max_tilt(z, best, i)
        if keep == 2 or s == count - 1:
            for k in range(real):
                m = m0 + k
                o = outputs(z[0, k], z[1, k], z[2, k], z[3, k], info[s, I_CH], info[s, I_SH],
                            info[s, I_CHI], info[s, I_SHI])
                if s == count - 1:
                    for q in range(12):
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


# =========================================================================== Python side
def make_config(dynamics, params: dict) -> np.ndarray:
    """Return the float64 configuration vector of a reference :class:`Dynamics` and its params."""
    from gyro_platform.core.dynamics import GyrocompassDynamics, SecondOrderDynamics
    if not isinstance(dynamics, (SecondOrderDynamics, GyrocompassDynamics)):
        raise ValueError('the compiled backend integrates the second-order form (and the '
                         "gyrohorizoncompass); use backend='numpy' for form='first_order'")
    system, earth = dynamics.system, dynamics.earth
    cfg = np.zeros(CFG_SIZE)
    cfg[C_TRI] = TRIHEDRON_CODES[dynamics.trihedron]
    cfg[C_NEED_D] = 1.0 if dynamics.need_darboux else 0.0
    cfg[C_FORM] = FORM_GYROCOMPASS if isinstance(dynamics, GyrocompassDynamics) else FORM_SECOND
    cfg[C_SPIN] = SPIN_CODES[system.spin_law]
    cfg[C_IDEAL] = IDEAL_CODES[system.ideal]
    cfg[C_A], cfg[C_LMK], cfg[C_LM] = system.a, system.lm_over_k, system.lm
    cfg[C_R], cfg[C_G], cfg[C_U] = earth.radius, earth.gravity, earth.rate
    cfg[C_INV_R] = 1.0 / earth.radius
    cfg[C_SPIN_RATE], cfg[C_TWO_H] = system.spin_rate, 2.0 * system.angular_momentum
    cfg[C_MAX_STEP] = params['max_step']
    cfg[C_ERR:C_ERR + 3] = params['initial_error']
    cfg[C_ERR_RATE:C_ERR_RATE + 3] = params['initial_error_rate']
    return cfg


def new_memory(params: dict) -> np.ndarray:
    """Return a fresh ``mem`` vector: no samples yet, the initial position from ``params``."""
    mem = np.zeros(MEM_SIZE)
    mem[M_LAT0] = math.radians(params['initial_latitude'])
    mem[M_LON0] = math.radians(params['initial_longitude'])
    return mem


def status_error(status: int, value: float, cfg: np.ndarray) -> Exception:
    """Return the reference path's exception for a kernel status (same class, same message)."""
    from gyro_platform.core.earth import KinematicsError
    from gyro_platform.core.parameters import ParameterError
    if status == ERR_POLE:  # earth.absolute_motion
        return KinematicsError(
            f'latitude {math.degrees(value):.4f} deg is beyond +/-{POLAR_LIMIT_DEG} deg: the '
            'east-north-up frame is singular at the poles')
    if status == ERR_SLOW:  # trihedra.darboux_azimuth
        return KinematicsError(
            f'absolute speed {value:.3g} m/s: the Darboux trihedron needs the pivot '
            'to move (x0 is along its absolute velocity)')
    if status == ERR_ANGULAR_MOMENTUM:  # dynamics.GyrocompassDynamics.initial_state
        return ParameterError('angular_momentum', f'2H = {float(cfg[C_TWO_H])!r} kg*m^2/s is '
                              f'less than lm*v = {float(value)!r} at the first sample; allowed: '
                              'angular_momentum >= lm*v/2 (or 0 for exactly lm*v/2)')
    return RuntimeError(f'compiled kernel returned status {status}')


def warm() -> None:
    """
    Compile (or load from the cache) every kernel the node, the CLI and the tests use.

    Run once after installing (``python -c 'from gyro_platform.core.compiled import warm;
    warm()'``) so that later processes compile nothing.
    """
    from gyro_platform.core.ensemble import simulate_ensemble
    from gyro_platform.core.simulator import simulate, Simulator
    t = np.arange(4) * 0.01
    vel = np.array([[10.0, 1.0, 0.0]] * 4)
    for acc in (vel * 0.0, None):
        simulate({}, t, vel, acc, np.full((4, 2), np.nan), backend='compiled')
        simulate({}, t, vel, acc, backend='compiled')
        simulate_ensemble({}, t, vel, acc, initial_error=np.zeros((2, 3)), keep='all')
    sim = Simulator({}, backend='compiled')
    for i in range(3):
        sim.step(t[i], vel[i], None if i else vel[i], (0.0, 0.0) if i == 1 else None)
