"""Compiled twin of the reference numpy core: one sample interval per call, scalar-expanded.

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

import numpy as np
from numba import njit

from gyro_platform.core.earth import POLAR_LIMIT_DEG
from gyro_platform.core.trihedra import DARBOUX_MIN_SPEED

# ---- configuration vector (float64), built by gyro_platform.core.fast.make_config
C_TRI, C_NEED_D, C_FORM, C_SPIN, C_IDEAL, C_A, C_LMK, C_LM, C_R, C_G, C_U = range(11)
C_SPIN_RATE, C_TWO_H, C_MAX_STEP, C_ERR, C_ERR_RATE, C_INV_R = 11, 12, 13, 14, 17, 20
CFG_SIZE = 21
TRIHEDRON_CODES = {'azimuth_free': 0, 'darboux': 1, 'geographic': 2, 'fixed': 3}
SPIN_CODES = {'constant': 0, 'darboux': 1, 'gyrocompass': 2}
IDEAL_CODES = {'azimuth_free': 0, 'darboux': 1, 'fixed': 2}
FORM_SECOND, FORM_GYROCOMPASS = 0, 1

# ---- memory vector: sample history and flags of one simulator
M_NH, M_T, M_V, M_APREV, M_HAS_APREV, M_Y_VALID, M_LAT0, M_LON0 = 0, 1, 5, 13, 15, 16, 17, 18
M_ERRVAL, MEM_SIZE = 19, 20
STATE_SIZE = 11
# k1..k4, stage state, new state, times, velocities, Hermite coefficients, anchor
WORK_ROWS = 10
WORK_WIDTH = 13  # max(STATE_SIZE, KIN_SIZE)
# ---- kinematics rows: what the attitude equations need at one RK4 stage
K_P0, K_Q0, K_R0, K_DP0, K_DQ0, K_DR0, K_W1, K_W2, K_W3, K_CD, K_SD, K_R0D, K_DR0D = range(13)
KIN_SIZE = 13
STAGES = 5  # the four RK4 stages and the step's end (projection, outputs)
# ---- output vector of one sample
O_T, O_ORI, O_ERR, O_TILT, O_ANG, O_LAT, O_LON, O_NORM, O_N, O_H = 0, 1, 5, 9, 10, 13, 14, 15, 16, 17
OUT_SIZE = 18

# ---- status codes (the Python side turns them into the reference's exceptions)
OK, ERR_POLE, ERR_SLOW, ERR_ANGULAR_MOMENTUM = 0, 1, 2, 3
AFTER_COMMIT = 10

# error_model='numpy': no zero-division branch on every '/' (a 2x difference here).
jit = njit(cache=True, error_model='numpy')
# Helpers that take arrays are inlined at the numba IR level: a call boundary costs the
# reference counting of every array argument (atomic operations, ~100 ns a step here).
jit_inline = njit(cache=True, error_model='numpy', inline='always')

POLAR_LIMIT = math.radians(POLAR_LIMIT_DEG)
MIN_SPEED2 = DARBOUX_MIN_SPEED ** 2
HISTORY = 4
NAN = math.nan


# =========================================================================== base motion
@jit_inline
def hermite(c, tau):
    """(ve, vn, ve', vn', ve'', vn'') of the interval coefficients c = [c0e, c0n, ... c3n]."""
    ve = c[0] + tau * (c[2] + tau * (c[4] + tau * c[6]))
    vn = c[1] + tau * (c[3] + tau * (c[5] + tau * c[7]))
    dve = c[2] + tau * (2.0 * c[4] + 3.0 * tau * c[6])
    dvn = c[3] + tau * (2.0 * c[5] + 3.0 * tau * c[7])
    ddve = 2.0 * c[4] + 6.0 * tau * c[6]
    ddvn = 2.0 * c[5] + 6.0 * tau * c[7]
    return ve, vn, dve, dvn, ddve, ddvn


@jit_inline
def hermite_coefficients(c, h, v0e, v0n, a0e, a0n, v1e, v1n, a1e, a1n):
    """Fill c (8,) with the cubic through (v0, a0) and (v1, a1) over an interval of h s."""
    che = (v1e - v0e) / h
    chn = (v1n - v0n) / h
    c[0], c[1], c[2], c[3] = v0e, v0n, a0e, a0n
    c[4] = (3.0 * che - 2.0 * a0e - a1e) / h
    c[5] = (3.0 * chn - 2.0 * a0n - a1n) / h
    c[6] = (a0e + a1e - 2.0 * che) / (h * h)
    c[7] = (a0n + a1n - 2.0 * chn) / (h * h)


@jit_inline
def derivative_at_last(times, values, count, component):
    """Derivative at times[count-1] of the polynomial through the first ``count`` samples."""
    n = count - 1
    tn = times[n]
    acc = 0.0
    for m in range(n):
        acc += 1.0 / (tn - times[m])
    out = values[2 * n + component] * acc
    for j in range(n):
        num = 1.0
        den = 1.0
        for m in range(n + 1):
            if m != j:
                den *= times[j] - times[m]
                if m != n:
                    num *= tn - times[m]
        out = out + values[2 * j + component] * (num / den)
    return out


# =========================================================================== kinematics
@jit
def sincos_near(x, x0, s0, c0):
    """(sin x, cos x) from s0 = sin x0, c0 = cos x0: a short series when x is near x0.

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


@jit
def half_angle(c, s):
    """(cos θ/2, sin θ/2) for θ = atan2(s, c) in (-π, π], from its cosine and sine."""
    if c >= 0.0:
        ch = math.sqrt(0.5 * (1.0 + c))
        return ch, s / (2.0 * ch)
    sh = math.copysign(math.sqrt(0.5 * (1.0 - c)), s)
    return s / (2.0 * sh), sh


@jit
def frame_half_angles(cfg, chf, shf, cd, sd):
    """Half-angle cosines and sines of the trihedron's and the ideal frame's azimuths.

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


@jit
def failed_kinematics(status, value):
    """The :func:`kinematics` tuple of a failure: the status, its value, NaNs."""
    return (status, value, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN,
            NAN, NAN, NAN)


@jit
def kinematics(cfg, ve, vn, dve, dvn, ddve, ddvn, lat, s, c, cpf, spf):
    """Reference kinematics and tail rates at one instant (earth.absolute_motion + trihedra).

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


@jit
def spin(cfg, r0_d, dr0_d):
    """(r, r') of the spin law (rad/s, rad/s²)."""
    if cfg[C_SPIN] == 1.0:
        return r0_d, dr0_d
    return cfg[C_SPIN_RATE], 0.0


# =========================================================================== equations
@jit
def rate_z_in_instrument(l0, l1, l2, l3, x, y, z):
    """(A v)_z: the third instrument component of a vector v given in reference axes."""
    return (2.0 * (l1 * l3 + l0 * l2) * x + 2.0 * (l2 * l3 - l0 * l1) * y
            + (l0 * l0 - l1 * l1 - l2 * l2 + l3 * l3) * z)


@jit
def project_rate(l0, l1, l2, l3, d0, d1, d2, d3, p0, q0, r0, r):
    """λ' put back on λ·λ' = 0 and C(3.11) with spin r; λ unit.  Returns λ' (4 floats)."""
    u1 = 2.0 * (l0 * d1 - l1 * d0 - l2 * d3 + l3 * d2)
    u2 = 2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1)
    u3 = r - rate_z_in_instrument(l0, l1, l2, l3, p0, q0, r0)
    return (0.5 * (-l1 * u1 - l2 * u2 - l3 * u3),
            0.5 * (l0 * u1 + l2 * u3 - l3 * u2),
            0.5 * (l0 * u2 - l1 * u3 + l3 * u1),
            0.5 * (l0 * u3 + l1 * u2 - l2 * u1))


@jit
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


@jit
def rates_gyrocompass(l0, l1, l2, l3, lam4, p0, q0, r0, w1, w2, w3, lm, R, g):
    """(λ', λ4') of the gyrohorizoncompass C(2.1)-(2.2): p ≡ 0, q = λ4/(lm R), r = -M_x/λ4."""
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


@jit_inline
def kinematics_at(cfg, c, tau, y, anchor):
    """:func:`kinematics` for the tail of y at tau s into the interval (Hermite coefficients
    c); anchor = (ψ0, sin ψ0, cos ψ0, φ0, sin φ0, cos φ0) at the interval's start."""
    ve, vn, dve, dvn, ddve, ddvn = hermite(c, tau)
    s, co = sincos_near(y[9], anchor[3], anchor[4], anchor[5])
    if cfg[C_TRI] == 0.0:
        spf, cpf = sincos_near(y[8], anchor[0], anchor[1], anchor[2])
    else:
        spf, cpf = 0.0, 1.0
    return kinematics(cfg, ve, vn, dve, dvn, ddve, ddvn, y[9], s, co, cpf, spf)


@jit_inline
def make_anchor(cfg, y, anchor):
    """anchor = (ψ0, sin ψ0, cos ψ0, φ0, sin φ0, cos φ0, cos ψ0/2, sin ψ0/2) of y's tail."""
    chf, shf = 1.0, 0.0
    if cfg[C_TRI] == 0.0 or (cfg[C_IDEAL] == 0.0 and cfg[C_TRI] != 3.0):
        chf, shf = math.cos(0.5 * y[8]), math.sin(0.5 * y[8])
    anchor[0], anchor[1], anchor[2] = y[8], 2.0 * shf * chf, (chf - shf) * (chf + shf)
    anchor[3], anchor[4], anchor[5] = y[9], math.sin(y[9]), math.cos(y[9])
    anchor[6], anchor[7] = chf, shf


# =========================================================================== quaternions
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


@jit
def wrap(angle):
    """Wrap to (-π, π]."""
    return -((-angle + math.pi) % (2 * math.pi) - math.pi)


@jit_inline
def write_outputs(l0, l1, l2, l3, c, s, ci, si, lat, lon, out):
    """Orientation, error, tilt, error angles and position (quaternion.swing_twist etc.).

    (c, s) and (ci, si): cosine and sine of half the azimuths of the trihedron and of the
    ideal frame.
    """
    o0, o1, o2, o3 = c * l0 - s * l3, c * l1 - s * l2, c * l2 + s * l1, c * l3 + s * l0
    if o0 < 0.0:
        o0, o1, o2, o3 = -o0, -o1, -o2, -o3
    e0, e1, e2, e3 = ci * o0 + si * o3, ci * o1 + si * o2, ci * o2 - si * o1, ci * o3 - si * o0
    if e0 < 0.0:
        e0, e1, e2, e3 = -e0, -e1, -e2, -e3
    out[O_ORI], out[O_ORI + 1], out[O_ORI + 2], out[O_ORI + 3] = o0, o1, o2, o3
    out[O_ERR], out[O_ERR + 1], out[O_ERR + 2], out[O_ERR + 3] = e0, e1, e2, e3
    out[O_TILT] = 2.0 * math.atan2(math.sqrt(o1 * o1 + o2 * o2), math.sqrt(o0 * o0 + o3 * o3))
    # swing-twist of the error (e0 >= 0 already)
    twist_norm = math.sqrt(e0 * e0 + e3 * e3)
    if twist_norm > 0.0:
        psi_t = 2.0 * math.atan2(e3, e0)
        tc, ts = e0 / twist_norm, e3 / twist_norm
    else:
        psi_t = math.pi
        tc, ts = 0.0, 1.0
    # swing = e∘twist̄; its angle is the tilt (the ideal frame's z is up too)
    sx = e1 * tc - e2 * ts
    sy = e2 * tc + e1 * ts
    sin_half = math.sqrt(sx * sx + sy * sy)
    theta = out[O_TILT]
    if sin_half > 1e-300:
        out[O_ANG], out[O_ANG + 1] = theta * sx / sin_half, theta * sy / sin_half
    else:
        out[O_ANG], out[O_ANG + 1] = 2.0 * sx, 2.0 * sy
    out[O_ANG + 2] = wrap(psi_t)
    out[O_LAT] = math.degrees(lat)
    lon_deg = math.degrees(lon)
    out[O_LON] = -((-lon_deg + 180.0) % 360.0 - 180.0)


# =========================================================================== one sample
@jit
def initial_attitude(cfg, ch, sh, chi, shi, r0, r0_d):
    """λ and the unprojected λ' from the ideal motion and the initial error (8 floats).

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
def initial_state(cfg, c, y, lat, lon):
    """Fill y at the start of the first interval (tau = 0).  Returns (status, value)."""
    for i in range(STATE_SIZE):
        y[i] = 0.0
    y[9], y[10] = lat, lon
    ve, vn, dve, dvn, ddve, ddvn = hermite(c, 0.0)
    kin = kinematics(cfg, ve, vn, dve, dvn, ddve, ddvn, lat, math.sin(lat), math.cos(lat),
                     1.0, 0.0)
    if kin[0] != OK:
        return kin[0], kin[1]
    p0, q0, r0, r0_d, dr0_d = kin[2], kin[3], kin[4], kin[13], kin[14]
    ch, sh, chi, shi = frame_half_angles(cfg, 1.0, 0.0, kin[11], kin[12])
    l0, l1, l2, l3, d0, d1, d2, d3 = initial_attitude(cfg, ch, sh, chi, shi, r0, r0_d)
    y[0], y[1], y[2], y[3] = l0, l1, l2, l3
    if cfg[C_FORM] == FORM_GYROCOMPASS:
        u2 = 2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1)
        ay = (2.0 * (l1 * l2 - l0 * l3) * p0 + (l0 * l0 - l1 * l1 + l2 * l2 - l3 * l3) * q0
              + 2.0 * (l2 * l3 + l0 * l1) * r0)
        lam4 = cfg[C_LM] * cfg[C_R] * (u2 + ay)
        two_h = cfg[C_TWO_H]
        if two_h != 0.0 and two_h < abs(lam4):
            return ERR_ANGULAR_MOMENTUM, abs(lam4)
        y[4] = lam4
    else:
        r, _ = spin(cfg, r0_d, dr0_d)
        y[4], y[5], y[6], y[7] = project_rate(l0, l1, l2, l3, d0, d1, d2, d3, p0, q0, r0, r)
    return OK, 0.0


@jit_inline
def store_kinematics(kin, row):
    """Copy the fields of a :func:`kinematics` tuple that the attitude needs into row."""
    row[K_P0], row[K_Q0], row[K_R0] = kin[2], kin[3], kin[4]
    row[K_DP0], row[K_DQ0], row[K_DR0] = kin[5], kin[6], kin[7]
    row[K_W1], row[K_W2], row[K_W3] = kin[8], kin[9], kin[10]
    row[K_CD], row[K_SD], row[K_R0D], row[K_DR0D] = kin[11], kin[12], kin[13], kin[14]


@jit_inline
def track_step(cfg, c, tau, h, tau_end, tail, anchor, rows):
    """One RK4 step of the tail (ψ_free, φ, L) = y[8:11], in place, and the kinematics.

    The tail does not depend on the attitude, so its stages (and the kinematics there) are
    computed first, the same numbers as in the reference's joint RK4 step.  ``rows``
    (STAGES, KIN_SIZE) receives the kinematics at the four stages and at tau_end (the step's
    end) for the new tail.  Returns the failing kinematics' (status, value), or (OK, 0).
    """
    y0, y1, y2 = tail[8], tail[9], tail[10]
    ks = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    taus = (tau, tau + 0.5 * h, tau + 0.5 * h, tau + h)
    s0, s1, s2 = y0, y1, y2
    for stage in range(4):
        tail[8], tail[9], tail[10] = s0, s1, s2
        kin = kinematics_at(cfg, c, taus[stage], tail, anchor)
        if kin[0] != OK:
            tail[8], tail[9], tail[10] = y0, y1, y2
            return kin[0], kin[1]
        store_kinematics(kin, rows[stage])
        k = (kin[15], kin[16], kin[17])
        ks = tuple_set(ks, stage, k)
        f = h if stage == 2 else 0.5 * h
        s0, s1, s2 = y0 + f * k[0], y1 + f * k[1], y2 + f * k[2]
    k1, k2, k3, k4 = ks
    tail[8] = y0 + (h / 6.0) * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    tail[9] = y1 + (h / 6.0) * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    tail[10] = y2 + (h / 6.0) * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
    kin = kinematics_at(cfg, c, tau_end, tail, anchor)
    if kin[0] != OK:
        tail[8], tail[9], tail[10] = y0, y1, y2
        return kin[0], kin[1]
    store_kinematics(kin, rows[4])
    return OK, 0.0


@jit_inline
def tuple_set(ks, i, k):
    """ks with entry i replaced by k (4-tuple of 3-tuples)."""
    if i == 0:
        return (k, ks[1], ks[2], ks[3])
    if i == 1:
        return (ks[0], k, ks[2], ks[3])
    if i == 2:
        return (ks[0], ks[1], k, ks[3])
    return (ks[0], ks[1], ks[2], k)


@jit
def attitude_rates(cfg, l0, l1, l2, l3, d0, d1, d2, d3, row):
    """(λ', Λ'') of C(4.10), or (λ', λ4', 0, 0, 0) of the gyrohorizoncompass, at one stage."""
    if cfg[C_FORM] == FORM_GYROCOMPASS:
        a0, a1, a2, a3, a4 = rates_gyrocompass(
            l0, l1, l2, l3, d0, row[K_P0], row[K_Q0], row[K_R0], row[K_W1], row[K_W2],
            row[K_W3], cfg[C_LM], cfg[C_R], cfg[C_G])
        return a0, a1, a2, a3, a4, 0.0, 0.0, 0.0
    r, dr = spin(cfg, row[K_R0D], row[K_DR0D])
    a4, a5, a6, a7 = accel_second_order(
        l0, l1, l2, l3, d0, d1, d2, d3, row[K_P0], row[K_Q0], row[K_R0], row[K_DP0],
        row[K_DQ0], row[K_DR0], row[K_W1], row[K_W2], row[K_W3], cfg[C_A], cfg[C_LMK],
        cfg[C_G], r, dr)
    return d0, d1, d2, d3, a4, a5, a6, a7


@jit_inline
def attitude_step(cfg, y, h, rows):
    """One RK4 step of the attitude y[0:8] in place with the track's kinematics rows, then
    renormalisation and (C(4.10)) the λ' projection.  Returns ||λ| - 1| before."""
    z = (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7])
    k1 = attitude_rates(cfg, z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], rows[0])
    f = 0.5 * h
    k2 = attitude_rates(cfg, z[0] + f * k1[0], z[1] + f * k1[1], z[2] + f * k1[2],
                        z[3] + f * k1[3], z[4] + f * k1[4], z[5] + f * k1[5],
                        z[6] + f * k1[6], z[7] + f * k1[7], rows[1])
    k3 = attitude_rates(cfg, z[0] + f * k2[0], z[1] + f * k2[1], z[2] + f * k2[2],
                        z[3] + f * k2[3], z[4] + f * k2[4], z[5] + f * k2[5],
                        z[6] + f * k2[6], z[7] + f * k2[7], rows[2])
    k4 = attitude_rates(cfg, z[0] + h * k3[0], z[1] + h * k3[1], z[2] + h * k3[2],
                        z[3] + h * k3[3], z[4] + h * k3[4], z[5] + h * k3[5],
                        z[6] + h * k3[6], z[7] + h * k3[7], rows[3])
    g = h / 6.0
    for j in range(8):
        y[j] = z[j] + g * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    norm = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3])
    inv = 1.0 / norm
    y[0] *= inv
    y[1] *= inv
    y[2] *= inv
    y[3] *= inv
    if cfg[C_FORM] != FORM_GYROCOMPASS:
        row = rows[4]
        r, _ = spin(cfg, row[K_R0D], row[K_DR0D])
        y[4], y[5], y[6], y[7] = project_rate(y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7],
                                              row[K_P0], row[K_Q0], row[K_R0], r)
    return abs(norm - 1.0)


@jit_inline
def rk4_interval(cfg, c, y, t_prev, t, n, rows, anchor):
    """n RK4 steps over [t_prev, t] of y in place; rows (STAGES, KIN_SIZE) scratch, left
    with the kinematics at t.  Returns (status, value, largest ||λ| - 1|)."""
    h = (t - t_prev) / n
    norm_error = 0.0
    for i in range(n):
        ti = t_prev + i * h
        t_end = t if i == n - 1 else ti + h
        st, val = track_step(cfg, c, ti - t_prev, h, t_end - t_prev, y, anchor, rows)
        if st != OK:
            return st, val, norm_error
        err = attitude_step(cfg, y, h, rows)
        if err > norm_error:
            norm_error = err
    return OK, 0.0, norm_error


@jit
def substeps(interval, max_step):
    """⌈interval/max_step⌉ (1e-9 slack), at least 1 (integrate.substeps)."""
    return max(1, math.ceil(interval / max_step - 1e-9))


@jit_inline
def first_sample(cfg, mem, t, ve, vn, has_a, ae, an, has_pos, lat_fix, lon_fix, out):
    """Simulator._first: the state at the first sample, from the ideal motion and the error."""
    if has_pos:
        mem[M_LAT0], mem[M_LON0] = math.radians(lat_fix), math.radians(lon_fix)
    # The reference records the sample before it computes (a failure here keeps it).
    mem[M_NH] = 1.0
    mem[M_T], mem[M_V], mem[M_V + 1] = t, ve, vn
    mem[M_HAS_APREV] = 1.0 if has_a else 0.0
    mem[M_APREV], mem[M_APREV + 1] = (ae, an) if has_a else (0.0, 0.0)
    lat, lon = mem[M_LAT0], mem[M_LON0]
    kin = kinematics(cfg, ve, vn, mem[M_APREV], mem[M_APREV + 1], 0.0, 0.0, lat, math.sin(lat),
                     math.cos(lat), 1.0, 0.0)
    if kin[0] != OK:
        mem[M_ERRVAL] = kin[1]
        return kin[0]
    ch, sh, chi, shi = frame_half_angles(cfg, 1.0, 0.0, kin[11], kin[12])
    l0, l1, l2, l3, _, _, _, _ = initial_attitude(cfg, ch, sh, chi, shi, kin[4], kin[13])
    write_outputs(l0, l1, l2, l3, ch, sh, chi, shi, lat, lon, out)
    out[O_T], out[O_NORM], out[O_N], out[O_H] = t, 0.0, 0.0, 0.0
    return OK


@jit
def sample_step(cfg, mem, y, t, ve, vn, has_a, ae, an, has_pos, lat_fix, lon_fix, out, work):
    """Simulator.step for validated input: advance to sample time t, fill ``out``.

    ``mem``/``y`` are committed only when the interval succeeds.  Returns a status code; the
    offending value is left in mem[M_ERRVAL]; a failure after the commit (in the outputs)
    returns the status + AFTER_COMMIT.  ``work``: (WORK_ROWS, 11) scratch.
    """
    nh = int(mem[M_NH])
    if nh == 0:
        return first_sample(cfg, mem, t, ve, vn, has_a, ae, an, has_pos, lat_fix, lon_fix, out)
    hist_t = mem[M_T:M_T + HISTORY]
    hist_v = mem[M_V:M_V + 2 * HISTORY]
    t_prev = hist_t[nh - 1]
    v_prev_e, v_prev_n = hist_v[2 * nh - 2], hist_v[2 * nh - 1]
    # times/velocities = the last HISTORY samples including this one
    times, vels = work[6], work[7]
    start = 1 if nh == HISTORY else 0
    m = 0
    for i in range(start, nh):
        times[m] = hist_t[i]
        vels[2 * m], vels[2 * m + 1] = hist_v[2 * i], hist_v[2 * i + 1]
        m += 1
    times[m] = t
    vels[2 * m], vels[2 * m + 1] = ve, vn
    m += 1
    if not has_a:
        ae = derivative_at_last(times, vels, m, 0)
        an = derivative_at_last(times, vels, m, 1)
    if mem[M_HAS_APREV] != 0.0:
        a_prev_e, a_prev_n = mem[M_APREV], mem[M_APREV + 1]
    else:  # first interval without a given acceleration: the chord
        a_prev_e, a_prev_n = (ve - v_prev_e) / (t - t_prev), (vn - v_prev_n) / (t - t_prev)
    c = work[8]
    hermite_coefficients(c, t - t_prev, v_prev_e, v_prev_n, a_prev_e, a_prev_n, ve, vn, ae, an)
    ynew = work[5]
    if mem[M_Y_VALID] == 0.0:
        st, val = initial_state(cfg, c, ynew, mem[M_LAT0], mem[M_LON0])
        if st != OK:
            mem[M_ERRVAL] = val
            return st
    else:
        for j in range(STATE_SIZE):
            ynew[j] = y[j]
    n = substeps(t - t_prev, cfg[C_MAX_STEP])
    anchor = work[9]
    make_anchor(cfg, ynew, anchor)
    rows = work[0:STAGES]
    st, val, norm_error = rk4_interval(cfg, c, ynew, t_prev, t, n, rows, anchor)
    if st != OK:
        mem[M_ERRVAL] = val
        return st
    if has_pos:
        ynew[9], ynew[10] = math.radians(lat_fix), math.radians(lon_fix)
    # commit
    for j in range(STATE_SIZE):
        y[j] = ynew[j]
    mem[M_Y_VALID] = 1.0
    for i in range(m):
        hist_t[i] = times[i]
        hist_v[2 * i], hist_v[2 * i + 1] = vels[2 * i], vels[2 * i + 1]
    mem[M_NH] = m
    mem[M_APREV], mem[M_APREV + 1], mem[M_HAS_APREV] = ae, an, 1.0
    # outputs at t
    h = (t - t_prev) / n
    cd, sd = rows[4, K_CD], rows[4, K_SD]  # the kinematics at t, unless a fix moved the pivot
    if has_pos:
        kin = kinematics_at(cfg, c, t - t_prev, y, anchor)
        if kin[0] != OK:
            mem[M_ERRVAL] = kin[1]
            return kin[0] + AFTER_COMMIT
        cd, sd = kin[11], kin[12]
    shf, chf = sincos_near(0.5 * y[8], 0.5 * anchor[0], anchor[7], anchor[6])
    ch, sh, chi, shi = frame_half_angles(cfg, chf, shf, cd, sd)
    write_outputs(y[0], y[1], y[2], y[3], ch, sh, chi, shi, y[9], y[10], out)
    out[O_T], out[O_NORM], out[O_N], out[O_H] = t, norm_error, n, h
    return OK


@jit
def run_samples(cfg, mem, y, t, vel, acc, has_acc, pos, has_pos, count, out_rows):
    """sample_step over samples [0, count) into out_rows (count, OUT_SIZE).

    Returns (status, index of the failing sample or count).
    """
    out = np.empty(OUT_SIZE)
    work = np.empty((WORK_ROWS, WORK_WIDTH))
    for i in range(count):
        fix = has_pos and not math.isnan(pos[i, 0])
        st = sample_step(cfg, mem, y, t[i], vel[i, 0], vel[i, 1], has_acc, acc[i, 0],
                         acc[i, 1], fix, pos[i, 0], pos[i, 1], out, work)
        if st != OK:
            return st, i
        for j in range(OUT_SIZE):
            out_rows[i, j] = out[j]
    return OK, count


# =========================================================================== Python side
def make_config(dynamics, params: dict) -> np.ndarray:
    """The float64 configuration vector of a reference :class:`Dynamics` and its parameters."""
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
    """A fresh ``mem`` vector: no samples yet, the initial position from ``params``."""
    mem = np.zeros(MEM_SIZE)
    mem[M_LAT0] = math.radians(params['initial_latitude'])
    mem[M_LON0] = math.radians(params['initial_longitude'])
    return mem


def status_error(status: int, value: float, cfg: np.ndarray) -> Exception:
    """The reference path's exception for a kernel status (same class, same message)."""
    from gyro_platform.core.earth import KinematicsError
    from gyro_platform.core.parameters import ParameterError
    status %= AFTER_COMMIT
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
