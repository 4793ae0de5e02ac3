"""
Equations of motion in Rodrigues-Hamilton parameters (reference numpy implementation).

Production form, C(4.10)-(4.11):  Λ'' + A(t) Λ' + B(t) Λ = χ Λ, with χ from C(4.6).
Cross-check, first-order form:   C(1.1) p' - a r q = M_x/k, q' + a r p = M_y/k, with the
kinematics C(1.6) and the moments C(1.7).
Gyrohorizoncompass, C(2.1)-(2.2): p ≡ 0, q = λ4/(lm R), r = -M_x/λ4, λ4' = M_y.

λ is the instrument trihedron xyz relative to the reference trihedron x0y0z0 (scalar first).
The production form of these functions is ``gyro_platform.core.kernel``.
"""
from __future__ import annotations

import numpy as np
from reference import quaternion as quat
from reference.trihedra import Kinematics

_EYE4 = np.eye(4)


def chi(lam: np.ndarray, dlam: np.ndarray, kin: Kinematics, lm_k: float, g: float) -> float:
    """C(4.6) χ, the multiplier that keeps |λ| = 1 in C(4.10) (rad²/s²)."""
    l0, l1, l2, l3 = lam
    d0, d1, d2, d3 = dlam
    return (-(d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3)
            - kin.p0 * (l0 * d1 - l1 * d0 + l2 * d3 - l3 * d2)
            - kin.q0 * (l0 * d2 - l2 * d0 - l1 * d3 + l3 * d1)
            - kin.r0 * (l0 * d3 - l3 * d0 + l1 * d2 - l2 * d1)
            - lm_k * (kin.w1 * (l0 * l2 + l1 * l3) + kin.w2 * (l2 * l3 - l0 * l1)
                      - (kin.w3 + g) * (l1 * l1 + l2 * l2)))


def second_order_acceleration(lam: np.ndarray, dlam: np.ndarray, kin: Kinematics, a: float,
                              lm_k: float, g: float, r: float, dr: float) -> np.ndarray:
    """
    Λ'' from C(4.10): Λ'' = -A Λ' - B Λ + χ Λ.

    A(t) = M_ω - a r E3,
    B(t) = ½{M_ω' + E3[(lm/k)(M_w + M_g) - a r M_ω - r' E] + [(lm/k)(w3 + g) - a r²] E}.
    """
    m_omega = quat.omega_matrix((kin.p0, kin.q0, kin.r0))
    dm_omega = quat.omega_matrix((kin.dp0, kin.dq0, kin.dr0))
    m_w = quat.omega_matrix((kin.w1, kin.w2, kin.w3))
    m_g = quat.gravity_matrix(g)
    ar = a * r
    coef_a = m_omega - ar * quat.E3
    coef_b = 0.5 * (dm_omega
                    + quat.E3 @ (lm_k * (m_w + m_g) - ar * m_omega - dr * _EYE4)
                    + (lm_k * (kin.w3 + g) - ar * r) * _EYE4)
    return -coef_a @ dlam - coef_b @ lam + chi(lam, dlam, kin, lm_k, g) * lam


def specific_force(lam: np.ndarray, kin: Kinematics, g: float) -> np.ndarray:
    """Return f = A (w1, w2, w3 + g): specific force w - g in instrument axes (m/s²), C(1.7)."""
    return quat.direction_cosines(lam) @ np.array([kin.w1, kin.w2, kin.w3 + g])


def moments(lam: np.ndarray, kin: Kinematics, lm: float, g: float) -> tuple[float, float]:
    """C(1.7) (M_x, M_y) in N·m: (M_y, -M_x) = lm (f_x, f_y)."""
    f = specific_force(lam, kin, g)
    return -lm * f[1], lm * f[0]


def reference_rate_in_instrument(lam: np.ndarray, kin: Kinematics) -> np.ndarray:
    """Return A ω0: the reference trihedron's absolute rate in instrument axes (rad/s)."""
    return quat.direction_cosines(lam) @ np.array([kin.p0, kin.q0, kin.r0])


def quaternion_rate(lam: np.ndarray, omega: np.ndarray, kin: Kinematics) -> np.ndarray:
    """C(1.6) λ' = ½(λ∘ω_xyz - ω0+∘λ), ω_xyz the absolute rate (p, q, r) in instrument axes."""
    return 0.5 * (quat.multiply(lam, quat.pure(omega))
                  - quat.multiply(quat.pure((kin.p0, kin.q0, kin.r0)), lam))


def absolute_rate(lam: np.ndarray, dlam: np.ndarray, kin: Kinematics) -> np.ndarray:
    """Inverse of C(1.6): (p, q, r) = vector part of 2 λ̄∘λ' + A ω0 (Z(1.4))."""
    u = 2.0 * quat.multiply(quat.conjugate(lam), dlam)[1:]
    return u + reference_rate_in_instrument(lam, kin)


def project_rate(lam: np.ndarray, dlam: np.ndarray, kin: Kinematics, r: float) -> np.ndarray:
    """
    Put λ' back on the constraints: λ·λ' = 0 (C(3.12)') and C(3.11) with the given r.

    λ' = ½ λ∘u with u the relative rate in instrument axes; the projection drops u's scalar part
    and sets u_z = r - (A ω0)_z.  λ must already be unit.
    """
    u = 2.0 * quat.multiply(quat.conjugate(lam), dlam)
    u[0] = 0.0
    u[3] = r - reference_rate_in_instrument(lam, kin)[2]
    return 0.5 * quat.multiply(lam, u)


def first_order_rates(lam: np.ndarray, p: float, q: float, kin: Kinematics, a: float, k: float,
                      lm: float, g: float, r: float) -> tuple[np.ndarray, float, float]:
    """(λ', p', q') of the first-order form C(1.1) + C(1.6) + C(1.7), r given."""
    m_x, m_y = moments(lam, kin, lm, g)
    dlam = quaternion_rate(lam, np.array([p, q, r]), kin)
    return dlam, a * r * q + m_x / k, -a * r * p + m_y / k


def gyrocompass_rates(lam: np.ndarray, lam4: float, kin: Kinematics, lm: float, R: float,
                      g: float, torque=(0.0, 0.0)) -> tuple[np.ndarray, float, float, float]:
    """
    (λ', λ4', q, r) of the spatial gyrohorizoncompass, C(2.1)-(2.2) with C(1.6), C(1.7).

    λ4 = 2H cos ε (kg·m²/s); p ≡ 0, q = λ4/(lm R), r = -M_x/λ4, λ4' = M_y.  In the Darboux
    trihedron this is C(2.5)-(2.7).  ``torque``: the disturbance torque (L_x, L_y) added to M.
    """
    m_x, m_y = moments(lam, kin, lm, g)
    m_x, m_y = m_x + torque[0], m_y + torque[1]
    q = lam4 / (lm * R)
    r = -m_x / lam4
    return quaternion_rate(lam, np.array([0.0, q, r]), kin), m_y, q, r
