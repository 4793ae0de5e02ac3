"""
Hamilton quaternion algebra, scalar first: λ = (λ0, λ1, λ2, λ3).

Conventions are those of docs/physics.md §2.2: i1∘i2 = i3, λ is the *active* rotation
carrying one triad into another, and components transform as v_xyz = λ̄∘v∘λ = A v.  The
matrices M, N (C(1.5)), E3, M_ω, M_w, M_g (C(4.1)) are the left/right multiplication matrices
used by C(4.10).

The core never uses ROS's (x, y, z, w) order; ``gyro_platform.wire.cdr`` converts.
"""
from __future__ import annotations

import numpy as np

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a∘b of two quaternions (scalar first)."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    ])


def conjugate(q: np.ndarray) -> np.ndarray:
    """λ̄ = (λ0, -λ1, -λ2, -λ3)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def pure(v: np.ndarray) -> np.ndarray:
    """Return the hyper-complex image v1 i1 + v2 i2 + v3 i3 of a 3-vector."""
    return np.array([0.0, v[0], v[1], v[2]])


def left_matrix(q: np.ndarray) -> np.ndarray:
    """C(1.5) M: q∘μ = M μ."""
    q0, q1, q2, q3 = q
    return np.array([[q0, -q1, -q2, -q3],
                     [q1, q0, -q3, q2],
                     [q2, q3, q0, -q1],
                     [q3, -q2, q1, q0]])


def right_matrix(q: np.ndarray) -> np.ndarray:
    """C(1.5) N: μ∘q = N μ."""
    q0, q1, q2, q3 = q
    return np.array([[q0, -q1, -q2, -q3],
                     [q1, q0, q3, -q2],
                     [q2, -q3, q0, q1],
                     [q3, q2, -q1, q0]])


# C(4.1) E3: right multiplication by i3 (E3 Λ ↔ λ∘i3); skew, commutes with left matrices.
E3 = right_matrix(np.array([0.0, 0.0, 0.0, 1.0]))


def omega_matrix(v: np.ndarray) -> np.ndarray:
    """C(4.1) M_ω (or M_w) for the 3-vector v: left multiplication by its pure quaternion."""
    return left_matrix(pure(v))


def gravity_matrix(g: float) -> np.ndarray:
    """C(4.1) M_g: left multiplication by +g i3 = -g_+."""
    return left_matrix(np.array([0.0, 0.0, 0.0, g]))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Active rotation of a 3-vector: q∘v∘q̄ (components of the rotated vector, same axes)."""
    return multiply(multiply(q, pure(v)), conjugate(q))[1:]


def to_matrix(q: np.ndarray) -> np.ndarray:
    """R(q): the active rotation matrix, v' = R v.  C(1.3)'s A = R(λ)ᵀ."""
    w, x, y, z = q
    return np.array([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ])


def direction_cosines(q: np.ndarray) -> np.ndarray:
    """C(1.3) A = ||a_kj||: v_xyz = A v_x0y0z0 (passive transform)."""
    return to_matrix(q).T


def from_rotation_vector(phi: np.ndarray) -> np.ndarray:
    """exp(φ/2): rotation by |φ| about φ/|φ| (φ in rad)."""
    phi = np.asarray(phi, dtype=float)
    angle = float(np.sqrt(phi @ phi))
    if angle < 1e-8:  # series keeps full precision for tiny angles
        half = 0.5 - angle * angle / 48.0
        return np.array([1.0 - angle * angle / 8.0, *(half * phi)])
    return np.array([np.cos(angle / 2), *(np.sin(angle / 2) / angle * phi)])


def about_z(angle: float) -> np.ndarray:
    """Rotation by ``angle`` (rad, counter-clockwise) about the third axis."""
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def swing_twist(q: np.ndarray) -> tuple[float, float, float]:
    """
    Split q = swing∘twist, twist about z by ψ and swing about a horizontal axis by θ.

    Returns ``(θx, θy, ψ)``: the swing's rotation vector (θ·n_x, θ·n_y), whose length is the
    exact tilt angle θ of the z axis, and the twist angle ψ in (-π, π].  Both in rad.
    """
    w, x, y, z = q
    if w < 0.0:  # q and -q are the same rotation: pick the one with w ≥ 0
        w, x, y, z = -w, -x, -y, -z
    twist_norm = np.hypot(w, z)
    psi = 2.0 * np.arctan2(z, w) if twist_norm > 0.0 else np.pi
    c, s = (w / twist_norm, z / twist_norm) if twist_norm > 0.0 else (0.0, 1.0)
    # swing = q∘twist̄: (w c + z s, x c - y s, y c + x s, 0)
    sw = w * c + z * s
    sx = x * c - y * s
    sy = y * c + x * s
    sin_half = np.hypot(sx, sy)
    theta = 2.0 * np.arctan2(sin_half, sw)
    if sin_half > 1e-300:
        return theta * sx / sin_half, theta * sy / sin_half, _wrap(psi)
    return 2.0 * sx, 2.0 * sy, _wrap(psi)


def tilt_angle(q: np.ndarray) -> float:
    """Angle (rad) between the rotated z axis and z: sin(θ/2) = √(q1² + q2²), C(1.3)."""
    return float(2.0 * np.arctan2(np.hypot(q[1], q[2]), np.hypot(q[0], q[3])))


def _wrap(angle: float) -> float:
    """Wrap to (-π, π]."""
    return float(-((-angle + np.pi) % (2 * np.pi) - np.pi))


def canonical(q: np.ndarray) -> np.ndarray:
    """Return q with a non-negative scalar part (q and -q are the same rotation)."""
    return -q if q[0] < 0.0 else q
