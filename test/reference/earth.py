"""
Earth model and the pivot's absolute motion, from Earth-relative ENU velocity.

The Earth is a sphere of radius R with central gravity g and rotation rate U (docs/physics.md §1,
§3).  The pivot moves on that sphere: the up component of the input velocity is ignored.  All
vectors here are in ENU components at the pivot (REP 103: x east, y north, z up).

Symbols: φ latitude, L longitude, (v_e, v_n) Earth-relative velocity, V the absolute velocity,
W the absolute acceleration, (p0g, q0g, r0g) the absolute rate of the geographic trihedron.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from gyro_platform.core.kernel_status import KinematicsError  # noqa: F401  (one class)

# tan φ and 1/cos φ are singular at the poles; the geographic trihedron is undefined there.
POLAR_LIMIT_DEG = 89.9


@dataclass(frozen=True)
class Earth:
    """Sphere of radius ``radius`` (m), gravity ``gravity`` (m/s²), rotation ``rate`` (rad/s)."""

    radius: float
    gravity: float
    rate: float

    @property
    def schuler_frequency(self) -> float:
        """ν = √(g/R), rad/s."""
        return math.sqrt(self.gravity / self.radius)

    @property
    def schuler_period(self) -> float:
        """T_S = 2π/ν, s (5063.48 s = 84.39 min for R = 6 371 000 m, g = 9.81 m/s²)."""
        return 2.0 * math.pi / self.schuler_frequency


@dataclass
class AbsoluteMotion:
    """
    The pivot's absolute motion at one instant, ENU components.

    ``V`` = (Ve, Vn) horizontal absolute velocity (m/s; its up component is 0 on the sphere);
    ``dV``, ``ddV`` the first and second time derivatives of those *components* (m/s², m/s³);
    ``W`` = (We, Wn, Wu) the absolute acceleration (m/s²); ``r0g``, ``dr0g`` the geographic
    trihedron's absolute rate about the vertical and its derivative (rad/s, rad/s²).
    """

    Ve: float
    Vn: float
    dVe: float
    dVn: float
    ddVe: float
    ddVn: float
    We: float
    Wn: float
    Wu: float
    r0g: float
    dr0g: float


def absolute_motion(earth: Earth, lat: float, ve: float, vn: float, dve: float, dvn: float,
                    ddve: float, ddvn: float) -> AbsoluteMotion:
    """
    Absolute velocity and acceleration of the pivot (docs/physics.md §3.1, transport theorem).

    Parameters
    ----------
    earth
        The sphere: radius R and rotation rate U.
    lat
        Latitude φ, rad.
    ve, vn
        Earth-relative velocity, ENU components, m/s.
    dve, dvn
        Time derivatives of those components, m/s².
    ddve, ddvn
        Their second derivatives, m/s³ (only the Darboux trihedron needs them).

    """
    R, U = earth.radius, earth.rate
    if abs(lat) > math.radians(POLAR_LIMIT_DEG):
        raise KinematicsError(
            f'latitude {math.degrees(lat):.4f} deg is beyond +/-{POLAR_LIMIT_DEG} deg: the '
            'east-north-up frame is singular at the poles')
    s, c = math.sin(lat), math.cos(lat)
    tan = s / c
    dlat = vn / R                       # φ' = v_n/R
    ddlat = dvn / R
    Ve = ve + U * R * c                 # V = v_E + U×P, U×P = (U R cos φ, 0, 0)
    Vn = vn
    dVe = dve - U * R * s * dlat
    ddVe = ddve - U * R * (c * dlat * dlat + s * ddlat)
    r0g = U * s + ve * tan / R          # (U + L') sin φ
    dr0g = U * c * dlat + dve * tan / R + ve * dlat / (R * c * c)
    # W = d/dt(V components) + ω_geo × V, with ω_geo = (-φ', (U + L') cos φ, r0g)
    We = dVe - r0g * Vn
    Wn = dvn + r0g * Ve
    Wu = -(Ve * Ve + Vn * Vn) / R       # C(4.13) w3 = -R(p0² + q0²)
    return AbsoluteMotion(Ve, Vn, dVe, dvn, ddVe, ddvn, We, Wn, Wu, r0g, dr0g)


def position_rates(earth: Earth, lat: float, ve: float, vn: float) -> tuple[float, float]:
    """(φ', L') in rad/s for Earth-relative ENU velocity on the sphere."""
    return vn / earth.radius, ve / (earth.radius * math.cos(lat))
