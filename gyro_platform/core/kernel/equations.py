"""
The equations of motion in Rodrigues-Hamilton parameters, scalar-expanded.

λ is the instrument trihedron xyz relative to the reference trihedron x0y0z0 (scalar first).

* C(4.10) Λ'' + A(t) Λ' + B(t) Λ = χ Λ, with C(4.11)
  A(t) = M_ω - a r E3,
  B(t) = ½{M_ω' + E3[(lm/k)(M_w + M_g) - a r M_ω - r' E] + [(lm/k)(w3 + g) - a r²] E},
  and χ from C(4.6): the multiplier that keeps |λ| = 1.
* The constraints C(3.12) |λ| = 1 (so λ·λ' = 0) and C(3.11), the spin r about z.
* The gyrohorizoncompass C(2.1)-(2.2): p ≡ 0, q = λ4/(lm R), r = -M_x/λ4, λ4' = M_y, with the
  moments C(1.7) (M_y, -M_x) = lm (f_x, f_y), f = A (w1, w2, w3 + g) the specific force.

The instrument errors (disturbance torques, drifts) enter through
:mod:`gyro_platform.core.kernel.drift`.
"""
from __future__ import annotations

from gyro_platform.core.kernel.quaternion import rotate_to_instrument
from gyro_platform.jit import jit_inline


@jit_inline
def project_rate(l0, l1, l2, l3, d0, d1, d2, d3, p0, q0, r0, r):
    """
    λ' put back on λ·λ' = 0 and C(3.11) with spin r (λ unit).

    λ' = ½ λ∘u with u the relative rate in instrument axes; the projection drops u's scalar
    part and sets u_z = r - (A ω0)_z.  Returns λ' (4 floats).
    """
    u1 = 2.0 * (l0 * d1 - l1 * d0 - l2 * d3 + l3 * d2)
    u2 = 2.0 * (l0 * d2 + l1 * d3 - l2 * d0 - l3 * d1)
    u3 = r - rotate_to_instrument(l0, l1, l2, l3, p0, q0, r0)[2]
    return (0.5 * (-l1 * u1 - l2 * u2 - l3 * u3),
            0.5 * (l0 * u1 + l2 * u3 - l3 * u2),
            0.5 * (l0 * u2 - l1 * u3 + l3 * u1),
            0.5 * (l0 * u3 + l1 * u2 - l2 * u1))


@jit_inline
def accel_second_order(l0, l1, l2, l3, d0, d1, d2, d3, p0, q0, r0, dp0, dq0, dr0,
                       w1, w2, w3, a, lmk, g, r, dr):
    """Λ'' of C(4.10): -A Λ' - B Λ + χ Λ, with A, B of C(4.11) and χ of C(4.6)."""
    wg = w3 + g
    chi = (-(d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3)                     # C(4.6)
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
    # M_ω Λ; then (lm/k)(M_w + M_g) Λ - a r M_ω Λ - r' Λ, which E3 multiplies
    ml0 = -p0 * l1 - q0 * l2 - r0 * l3
    ml1 = p0 * l0 - r0 * l2 + q0 * l3
    ml2 = q0 * l0 + r0 * l1 - p0 * l3
    ml3 = r0 * l0 - q0 * l1 + p0 * l2
    s0 = lmk * (-w1 * l1 - w2 * l2 - wg * l3) - ar * ml0 - dr * l0
    s1 = lmk * (w1 * l0 - wg * l2 + w2 * l3) - ar * ml1 - dr * l1
    s2 = lmk * (w2 * l0 + wg * l1 - w1 * l3) - ar * ml2 - dr * l2
    s3 = lmk * (wg * l0 - w2 * l1 + w1 * l2) - ar * ml3 - dr * l3
    cb = lmk * wg - ar * r
    b0 = 0.5 * ((-dp0 * l1 - dq0 * l2 - dr0 * l3) - s3 + cb * l0)     # M_ω' Λ + E3 s + cb Λ
    b1 = 0.5 * ((dp0 * l0 - dr0 * l2 + dq0 * l3) + s2 + cb * l1)
    b2 = 0.5 * ((dq0 * l0 + dr0 * l1 - dp0 * l3) - s1 + cb * l2)
    b3 = 0.5 * ((dr0 * l0 - dq0 * l1 + dp0 * l2) + s0 + cb * l3)
    return (-ad0 - b0 + chi * l0, -ad1 - b1 + chi * l1,
            -ad2 - b2 + chi * l2, -ad3 - b3 + chi * l3)


@jit_inline
def rates_gyrocompass(l0, l1, l2, l3, lam4, p0, q0, r0, w1, w2, w3, lm, R, g, lx, ly):
    """
    (λ', λ4') of the gyrohorizoncompass C(2.1)-(2.2): p ≡ 0, q = λ4/(lm R), r = -M_x/λ4.

    M = the moments of C(1.7) plus the disturbance torque (lx, ly), N·m.
    """
    fx, fy, _ = rotate_to_instrument(l0, l1, l2, l3, w1, w2, w3 + g)
    m_x = -lm * fy + lx                                # C(1.7) + L
    q = lam4 / (lm * R)
    r = -m_x / lam4
    # C(1.6) λ' = ½(λ∘(0, 0, q, r) - (0, p0, q0, r0)∘λ)
    return (0.5 * ((-l2 * q - l3 * r) - (-p0 * l1 - q0 * l2 - r0 * l3)),
            0.5 * ((l2 * r - l3 * q) - (p0 * l0 - r0 * l2 + q0 * l3)),
            0.5 * ((l0 * q - l1 * r) - (q0 * l0 + r0 * l1 - p0 * l3)),
            0.5 * ((l0 * r + l1 * q) - (r0 * l0 - q0 * l1 + p0 * l2)),
            lm * fx + ly)
