"""
Scalar Hamilton quaternion algebra for the kernels, scalar first: λ = (λ0, λ1, λ2, λ3).

i1∘i2 = i3, λ is the active rotation carrying one triad into another, and components
transform as v_xyz = λ̄∘v∘λ = A v with A = R(λ)ᵀ, the direction cosines C(1.3).  Quaternions
are tuples of four floats; ROS's (x, y, z, w) order is only in ``gyro_platform.wire.cdr``.
"""
from __future__ import annotations

import math

from gyro_platform.jit import jit, jit_inline


@jit
def multiply(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product a∘b."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@jit
def from_rotation_vector(x, y, z):
    """exp(φ/2) of the rotation vector φ = (x, y, z), rad (a series for tiny angles)."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-8:
        half = 0.5 - angle * angle / 48.0
        return 1.0 - angle * angle / 8.0, half * x, half * y, half * z
    f = math.sin(angle / 2) / angle
    return math.cos(angle / 2), f * x, f * y, f * z


@jit_inline
def rotate_to_instrument(l0, l1, l2, l3, x, y, z):
    """Return A v: in instrument axes a vector v given in reference axes, C(1.3)."""
    return ((l0 * l0 + l1 * l1 - l2 * l2 - l3 * l3) * x + 2.0 * (l1 * l2 + l0 * l3) * y
            + 2.0 * (l1 * l3 - l0 * l2) * z,
            2.0 * (l1 * l2 - l0 * l3) * x + (l0 * l0 - l1 * l1 + l2 * l2 - l3 * l3) * y
            + 2.0 * (l2 * l3 + l0 * l1) * z,
            2.0 * (l1 * l3 + l0 * l2) * x + 2.0 * (l2 * l3 - l0 * l1) * y
            + (l0 * l0 - l1 * l1 - l2 * l2 + l3 * l3) * z)


@jit_inline
def wrap(angle):
    """Wrap an angle to (-π, π]."""
    if -math.pi < angle <= math.pi:
        return angle
    return -((-angle + math.pi) % (2 * math.pi) - math.pi)


@jit_inline
def swing_twist(e0, e1, e2, e3, tilt):
    """
    Split e = swing∘twist: the twist about z by ψ, the swing about a horizontal axis.

    ``tilt`` is the swing's angle (the angle between the rotated and the original z, computed
    by the caller).  Returns the swing's rotation vector (θ n_x, θ n_y) and ψ in (-π, π].
    """
    twist_norm = math.sqrt(e0 * e0 + e3 * e3)
    if twist_norm > 0.0:
        psi = 2.0 * math.atan2(e3, e0)
        tc, ts = e0 / twist_norm, e3 / twist_norm
    else:
        psi = math.pi
        tc, ts = 0.0, 1.0
    sx = e1 * tc - e2 * ts         # swing = e∘twist̄
    sy = e2 * tc + e1 * ts
    sin_half = math.sqrt(sx * sx + sy * sy)
    if sin_half > 1e-300:
        return tilt * sx / sin_half, tilt * sy / sin_half, wrap(psi)
    return 2.0 * sx, 2.0 * sy, wrap(psi)
