"""
Instrument errors in the kernels: disturbance torques and gyro drifts, constant and random.

The platform's absolute angular velocity (instrument axes) is split as ω = ω_d + ε: ω_d obeys
the dynamics C(1.1) with the moments M of C(1.7) plus the disturbance torque L,

    (1.1)  p_d' - a r q_d = (M_x + L_x)/k,   q_d' + a r p_d = (M_y + L_y)/k,

and ε is the drift of the gyros that stabilise the platform (ins_platform only), which turns
the platform without being sensed:  λ' = ½(λ∘(ω_d + ε) - ω0∘λ)  (C(1.6)).  Each is a constant
plus random parts, independent per axis (docs/physics.md, "Instrument errors"):

* L = L_c + L_w: L_w white, spectral density S (N·m·√s), on x and y;
* ε = ε_c + b + n: b a first-order Gauss-Markov bias (σ rad/s, correlation time T s), n white
  with density N (rad/√s, the angle random walk).

In the second-order form a constant L adds ½ λ∘(0, L_x/k, L_y/k, 0) to Λ'' of C(4.10) (χ and
C(3.11) are unchanged, the term being orthogonal to λ with no i3 part), and a drift that is
constant over a step does not enter Λ'' at all: it sits in λ', put there at the start and
kept by the projection onto C(3.11) with r + ε_z.  The random parts act at the end of every
RK4 step of length h, exactly for their statistics whatever h:

* n: the platform turns by Δθ ~ N(0, N² h) per axis: λ ← λ∘exp(Δθ/2), ω kept;
* b: b ← b e^(-h/T) + σ √(1 - e^(-2h/T)) ξ (exact discretisation), and ω changes by the
  change of b;
* L_w: ω_d changes by ΔW/k, ΔW ~ N(0, S² h) per axis;

then λ' = ½ λ∘(0, ω - A ω0), with ω_z = r + ε_z.  The gyrohorizoncompass (p ≡ 0, C(2.1)-(2.2))
takes the torques only: λ4' = M_y + L_y and r = -(M_x + L_x)/λ4; a white torque changes λ4 by
ΔW_y and turns the sphere about z by -ΔW_x/λ4.

Random numbers: xoshiro128** (32-bit words, held exactly in float64 memory slots), seeded from
``noise_seed`` and the member's index, so a member's noise does not depend on how an ensemble
is split; normal deviates by Box-Muller.  Every step draws the same eight deviates (three for
n, three for b, two for L_w) whichever sources are on, so each source's realisation is the
same alone and with the others (the error budget relies on it).
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.layout import (C_ARW, C_BIAS_SIGMA, C_BIAS_TIME, C_DRIFT, C_LM,
                                              C_LM_K, C_MEMBER, C_SEED, C_TORQUE, C_TORQUE_NOISE)
from gyro_platform.core.kernel.quaternion import (from_rotation_vector, multiply,
                                                  rotate_to_instrument)
from gyro_platform.jit import jit_inline

MASK = 0xFFFFFFFF
TWO_PI = 2.0 * math.pi


# =========================================================================== random numbers
@jit_inline
def _rotl(x, k):
    return ((x << k) | (x >> (32 - k))) & MASK


@jit_inline
def _next(s0, s1, s2, s3):
    """Step xoshiro128**: return one 32-bit output and the next state."""
    out = (_rotl((s1 * 5) & MASK, 7) * 9) & MASK
    t = (s1 << 9) & MASK
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 11)
    return out, s0, s1, s2, s3


@jit_inline
def _mix(x):
    """Hash 32 bits to 32 bits with full avalanche (lowbias32's constants)."""
    x = ((x ^ (x >> 16)) * 0x7FEB352D) & MASK
    x = ((x ^ (x >> 15)) * 0x846CA68B) & MASK
    return x ^ (x >> 16)


@jit_inline
def seed_words(seed, member):
    """Return the generator state of member ``member`` of a run seeded ``seed`` (ints >= 0)."""
    h = _mix((seed & MASK) ^ 0x9E3779B9)
    h = _mix(h ^ _mix((member & MASK) ^ 0x85EBCA6B))
    h = _mix(h ^ ((seed >> 32) & MASK))
    s0, s1, s2, s3 = _mix(h ^ 0x1B873593), _mix(h ^ 0xCC9E2D51), _mix(h ^ 0x68E31DA4), \
        _mix(h ^ 0xB5297A4D)
    if s0 == 0 and s1 == 0 and s2 == 0 and s3 == 0:
        s0 = 1
    for _ in range(8):                    # leave the hashed words behind
        _, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    return s0, s1, s2, s3


@jit_inline
def _uniform(s0, s1, s2, s3):
    """Draw a uniform deviate in (0, 1) of 53 bits; return it and the next state."""
    a, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    b, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    return ((a >> 5) * 67108864.0 + (b >> 6) + 0.5) / 9007199254740992.0, s0, s1, s2, s3


@jit_inline
def normal_pair(s0, s1, s2, s3):
    """Draw two independent standard normal deviates (Box-Muller); and the next state."""
    u1, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
    u2, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
    rho = math.sqrt(-2.0 * math.log(u1))
    return rho * math.cos(TWO_PI * u2), rho * math.sin(TWO_PI * u2), s0, s1, s2, s3


# =========================================================================== the noise state
@jit_inline
def start_noise(cfg):
    """
    Seed member C_MEMBER's generator; draw the bias b(0) from its stationary law N(0, σ²).

    Returns the noise state (s0, s1, s2, s3, b_x, b_y, b_z), all floats (the words exactly).
    """
    s0, s1, s2, s3 = seed_words(int(cfg[C_SEED]), int(cfg[C_MEMBER]))
    return draw_bias(cfg, s0, s1, s2, s3)


@jit_inline
def draw_bias(cfg, s0, s1, s2, s3):
    """Draw b(0) ~ N(0, σ²) per axis from the generator state; return the noise state."""
    sigma = cfg[C_BIAS_SIGMA]
    x, y, s0, s1, s2, s3 = normal_pair(s0, s1, s2, s3)
    z, _, s0, s1, s2, s3 = normal_pair(s0, s1, s2, s3)
    return float(s0), float(s1), float(s2), float(s3), sigma * x, sigma * y, sigma * z


@jit_inline
def drift_z(cfg, ns):
    """Return ε_z = ε_c,z + b_z: what the spin law's r is increased by (rad/s)."""
    return cfg[C_DRIFT + 2] + ns[6]


@jit_inline
def add_drift(l0, l1, l2, l3, d0, d1, d2, d3, ex, ey, ez):
    """Return λ' + ½ λ∘(0, ε): the platform turning at ε more (instrument axes)."""
    m = multiply(l0, l1, l2, l3, 0.0, ex, ey, ez)
    return d0 + 0.5 * m[0], d1 + 0.5 * m[1], d2 + 0.5 * m[2], d3 + 0.5 * m[3]


@jit_inline
def torque_acceleration(cfg, l0, l1, l2, l3):
    """Return ½ λ∘(0, L_x/k, L_y/k, 0): the constant torque's part of Λ'' (C(4.10))."""
    return multiply(l0, l1, l2, l3, 0.0, 0.5 * cfg[C_TORQUE], 0.5 * cfg[C_TORQUE + 1], 0.0)


@jit_inline
def inertia(cfg):
    """Return k of C(1.1), kg·m² (lm / (lm/k))."""
    return cfg[C_LM] / cfg[C_LM_K]


@jit_inline
def perturb(cfg, z, ns, h, r, p0, q0, r0, gyrocompass):
    """
    Apply the random errors of one RK4 step of length h at its end.

    z = (λ, λ') (or (λ, λ4, ...) for the gyrohorizoncompass), ns the noise state, r the spin
    law's rate and (p0, q0, r0) the reference trihedron's rate at the step's end.  Returns
    (z, ns, the drift angle ∫ε dt over the step (3), the torque impulse ∫L dt (2)).
    """
    s0, s1, s2, s3 = int(ns[0]), int(ns[1]), int(ns[2]), int(ns[3])
    n1, n2, s0, s1, s2, s3 = normal_pair(s0, s1, s2, s3)
    n3, n4, s0, s1, s2, s3 = normal_pair(s0, s1, s2, s3)
    n5, n6, s0, s1, s2, s3 = normal_pair(s0, s1, s2, s3)
    n7, n8, s0, s1, s2, s3 = normal_pair(s0, s1, s2, s3)
    root_h = math.sqrt(h)
    k = inertia(cfg)
    wx, wy = cfg[C_TORQUE_NOISE] * root_h * n7, cfg[C_TORQUE_NOISE] * root_h * n8  # ΔW/k
    impulse = (cfg[C_TORQUE] * k * h + wx * k, cfg[C_TORQUE + 1] * k * h + wy * k)
    l0, l1, l2, l3 = z[0], z[1], z[2], z[3]
    if gyrocompass:
        lam4 = z[4] + wy * k
        e = from_rotation_vector(0.0, 0.0, -wx * k / z[4])
        l0, l1, l2, l3 = multiply(l0, l1, l2, l3, e[0], e[1], e[2], e[3])
        return ((l0, l1, l2, l3, lam4, z[5], z[6], z[7]),
                (float(s0), float(s1), float(s2), float(s3), ns[4], ns[5], ns[6]),
                (0.0, 0.0, 0.0), impulse)
    d0, d1, d2, d3 = z[4], z[5], z[6], z[7]
    # ω = u + A ω0 before the kicks, u = vector part of 2 λ̄∘λ'
    ax, ay, _ = rotate_to_instrument(l0, l1, l2, l3, p0, q0, r0)
    wxo = 2.0 * (l0 * d1 - l1 * d0 - l2 * d3 + l3 * d2) + ax
    wyo = 2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1) + ay
    decay = math.exp(-h / cfg[C_BIAS_TIME]) if cfg[C_BIAS_TIME] > 0.0 else 0.0
    spread = cfg[C_BIAS_SIGMA] * math.sqrt(1.0 - decay * decay)
    bx, by, bz = (ns[4] * decay + spread * n4, ns[5] * decay + spread * n5,
                  ns[6] * decay + spread * n6)
    arw = cfg[C_ARW] * root_h
    tx, ty, tz = arw * n1, arw * n2, arw * n3                        # Δθ of the white drift
    angle = ((cfg[C_DRIFT] + ns[4]) * h + tx, (cfg[C_DRIFT + 1] + ns[5]) * h + ty,
             (cfg[C_DRIFT + 2] + ns[6]) * h + tz)
    e = from_rotation_vector(tx, ty, tz)
    l0, l1, l2, l3 = multiply(l0, l1, l2, l3, e[0], e[1], e[2], e[3])
    norm = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2 + l3 * l3)
    l0, l1, l2, l3 = l0 / norm, l1 / norm, l2 / norm, l3 / norm
    ox, oy = wxo + (bx - ns[4]) + wx, wyo + (by - ns[5]) + wy
    oz = r + cfg[C_DRIFT + 2] + bz
    ax, ay, az = rotate_to_instrument(l0, l1, l2, l3, p0, q0, r0)
    m = multiply(l0, l1, l2, l3, 0.0, ox - ax, oy - ay, oz - az)
    return ((l0, l1, l2, l3, 0.5 * m[0], 0.5 * m[1], 0.5 * m[2], 0.5 * m[3]),
            (float(s0), float(s1), float(s2), float(s3), bx, by, bz), angle, impulse)
