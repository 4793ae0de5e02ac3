"""
Reference-trihedron kinematics: p0, q0, r0, their rates, and w1..w3.

Every trihedron here has z0 along the geocentric vertical, upward, so it is the ENU frame turned
about the vertical by an azimuth ψ (x0 at ψ counter-clockwise from east).  Then
(docs/physics.md §3.2)

* C(4.12) p0 = -v2/R, q0 = v1/R, with (v1, v2) the absolute velocity V in x0, y0;
* C(4.13) q0' = w1/R - p0 r0, p0' = -w2/R + q0 r0, w3 = -R(p0² + q0²);
* r0 = r0g + ψ', r0' = r0g' + ψ'', with r0g the geographic rate about the vertical.

The trihedra differ only in ψ:

* ``geographic`` (east-north-up): ψ = 0.
* ``azimuth_free`` C(4.14): r0 ≡ 0, so ψ' = -r0g; ψ is integrated from 0 at the first sample.
* ``darboux`` C(2.3)-(2.4): x0 along V, ψ = atan2(Vn, Ve); needs |V| > 0 and the jerk (for r0').
* ``fixed``: the laboratory frame of the Lagrange top C(5.1), ω0 = w = 0.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from reference.earth import AbsoluteMotion, Earth, KinematicsError

# Below this absolute speed (m/s) the Darboux trihedron (x0 ∥ V) is undefined.
DARBOUX_MIN_SPEED = 1e-6


@dataclass
class Kinematics:
    """
    Reference-trihedron kinematics at one instant.

    ``p0, q0, r0`` absolute rate of x0y0z0 in its own axes (rad/s) and ``dp0, dq0, dr0`` their
    derivatives (rad/s²); ``w1, w2, w3`` the pivot's absolute acceleration in x0y0z0 (m/s²);
    ``psi`` the azimuth of x0 from east (rad); ``dpsi_free`` the rate of the azimuth-free
    trihedron's azimuth (rad/s); ``psi_darboux``, ``r0_darboux``, ``dr0_darboux`` the Darboux
    azimuth and rates (NaN when not requested).
    """

    p0: float
    q0: float
    r0: float
    dp0: float
    dq0: float
    dr0: float
    w1: float
    w2: float
    w3: float
    psi: float
    dpsi_free: float
    psi_darboux: float
    r0_darboux: float
    dr0_darboux: float


FIXED = Kinematics(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def darboux_azimuth(m: AbsoluteMotion) -> tuple[float, float, float]:
    """(ψ, ψ', ψ'') of the Darboux trihedron: x0 along the absolute velocity V."""
    speed2 = m.Ve * m.Ve + m.Vn * m.Vn
    if speed2 < DARBOUX_MIN_SPEED ** 2:
        raise KinematicsError(
            f'absolute speed {math.sqrt(speed2):.3g} m/s: the Darboux trihedron needs the pivot '
            'to move (x0 is along its absolute velocity)')
    psi = math.atan2(m.Vn, m.Ve)
    dpsi = (m.Ve * m.dVn - m.Vn * m.dVe) / speed2
    ddpsi = (m.Ve * m.ddVn - m.Vn * m.ddVe) / speed2 \
        - 2.0 * dpsi * (m.Ve * m.dVe + m.Vn * m.dVn) / speed2
    return psi, dpsi, ddpsi


def reference_kinematics(trihedron: str, earth: Earth, motion: AbsoluteMotion, psi_free: float,
                         need_darboux: bool) -> Kinematics:
    """
    Kinematics of ``trihedron`` for the pivot's absolute motion.

    ``psi_free`` is the current azimuth (rad) of the azimuth-free trihedron (a state variable);
    ``need_darboux`` asks for the Darboux azimuth and rates (spin law or ideal frame).
    """
    if trihedron == 'fixed':
        return FIXED
    m = motion
    if need_darboux or trihedron == 'darboux':
        psi_d, dpsi_d, ddpsi_d = darboux_azimuth(m)
        r0_d, dr0_d = m.r0g + dpsi_d, m.dr0g + ddpsi_d
    else:
        psi_d = r0_d = dr0_d = math.nan
    if trihedron == 'geographic':
        psi, r0, dr0 = 0.0, m.r0g, m.dr0g
    elif trihedron == 'azimuth_free':
        psi, r0, dr0 = psi_free, 0.0, 0.0
    else:
        psi, r0, dr0 = psi_d, r0_d, dr0_d
    c, s = math.cos(psi), math.sin(psi)
    R = earth.radius
    v1 = m.Ve * c + m.Vn * s
    v2 = -m.Ve * s + m.Vn * c
    w1 = m.We * c + m.Wn * s
    w2 = -m.We * s + m.Wn * c
    p0, q0 = -v2 / R, v1 / R                        # C(4.12)
    dq0 = w1 / R - p0 * r0                          # C(4.13)
    dp0 = -w2 / R + q0 * r0
    return Kinematics(p0, q0, r0, dp0, dq0, dr0, w1, w2, m.Wu, psi, -m.r0g, psi_d, r0_d, dr0_d)
