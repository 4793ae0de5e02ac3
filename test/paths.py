"""
Base-motion paths for the physics tests, built independently of the simulator's kinematics.

A path is given as the pivot's unit position vector n1(t) in Earth-fixed axes (ECEF: x through
latitude 0 / longitude 0, z the polar axis).  From it we compute, by 8th-order central
differences of the analytic n1(t), the Earth-relative ENU velocity and the time derivative of its
ENU components (the simulator's inputs), and the inertial derivatives for the oracles.
"""
from __future__ import annotations

import numpy as np

# 8th-order central-difference weights for the first and second derivatives (offsets -4..4).
_D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
_D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
_OFFSETS = np.arange(-4, 5)


def derivatives(fn, t: float, h: float):
    """(f, f', f'') of a smooth vector function at t by 8th-order central differences."""
    values = np.array([fn(t + k * h) for k in _OFFSETS])
    return values[4], _D1 @ values / h, _D2 @ values / (h * h)


def enu_basis(n1: np.ndarray) -> np.ndarray:
    """Rows: east, north, up unit vectors (ECEF components) at the point n1 of the unit sphere."""
    lat = np.arcsin(np.clip(n1[2], -1, 1))
    lon = np.arctan2(n1[1], n1[0])
    sl, cl, sp, cp = np.sin(lon), np.cos(lon), np.sin(lat), np.cos(lat)
    return np.array([[-sl, cl, 0.0], [-sp * cl, -sp * sl, cp], [cp * cl, cp * sl, sp]])


def lat_lon_deg(n1: np.ndarray) -> tuple[float, float]:
    """(latitude, longitude) in degrees of a unit vector in ECEF."""
    return float(np.degrees(np.arcsin(n1[2]))), float(np.degrees(np.arctan2(n1[1], n1[0])))


def enu_inputs(path, times: np.ndarray, radius: float, h: float = 1.0):
    """
    Return simulator inputs for the Earth-fixed path n1(t) on a sphere of ``radius`` (m).

    Returns ``(velocity_enu, acceleration_enu)``, both (N, 3): v_E = R n1' in ENU components,
    and the time derivatives of those components, d/dt(v·e) = R n1''·e + v·(ω_en × e) with the
    ENU frame's Earth-relative rate ω_en = n1 × n1' + (L' sin φ) n1.
    """
    vel = np.zeros((len(times), 3))
    acc = np.zeros((len(times), 3))
    for i, t in enumerate(times):
        n1, dn1, ddn1 = derivatives(path, t, h)
        basis = enu_basis(n1)
        v = radius * dn1
        lat = np.arcsin(n1[2])
        v_east = v @ basis[0]
        omega_en = np.cross(n1, dn1) + (v_east * np.tan(lat) / radius) * n1
        vel[i] = basis @ v
        acc[i] = radius * (basis @ ddn1) + np.array([v @ np.cross(omega_en, e) for e in basis])
        vel[i, 2] = 0.0
        acc[i, 2] = 0.0
    return vel, acc


def rotation_vector_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the smallest rotation vector taking unit vector a to unit vector b."""
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    angle = np.arctan2(s, a @ b)
    return axis / s * angle if s > 0 else np.zeros(3)


def smooth_manoeuvre(duration: float, rate: float, seed: int, speed: float = 150.0,
                     turn: float = 0.01):
    """
    Random smooth ENU velocity (sums of sines) with exact derivatives.

    Returns ``(t, velocity, acceleration)``; speeds around ``speed`` m/s, heading rates up to
    about ``turn`` rad/s.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    freqs = rng.uniform(2e-4, 5e-3, size=(2, 3))
    amps = rng.uniform(0.2, 1.0, size=(2, 3))
    phases = rng.uniform(0, 2 * np.pi, size=(2, 3))
    u = speed * (1 + 0.3 * np.sum(amps[0] / 3 * np.sin(np.outer(t, freqs[0]) + phases[0]), 1))
    du = speed * 0.3 * np.sum(amps[0] / 3 * freqs[0] * np.cos(np.outer(t, freqs[0]) + phases[0]),
                              1)
    k = turn / np.sum(amps[1] * freqs[1])  # heading ψ = Σ k a sin(ωt + φ)
    psi = np.sum(k * amps[1] * np.sin(np.outer(t, freqs[1]) + phases[1]), 1) + rng.uniform(0, 6)
    dpsi = np.sum(k * amps[1] * freqs[1] * np.cos(np.outer(t, freqs[1]) + phases[1]), 1)
    vel = np.stack([u * np.cos(psi), u * np.sin(psi), np.zeros_like(t)], 1)
    acc = np.stack([du * np.cos(psi) - u * dpsi * np.sin(psi),
                    du * np.sin(psi) + u * dpsi * np.cos(psi), np.zeros_like(t)], 1)
    return t, vel, acc


def inertial_motion(path, t: float, earth_rate: float, h: float):
    """(n1, n1', n1'') in inertial terms at t, ECEF components at that instant (unit sphere)."""
    n1, dn1, ddn1 = derivatives(path, t, h)
    u = np.array([0.0, 0.0, earth_rate])
    return n1, dn1 + np.cross(u, n1), ddn1 + 2 * np.cross(u, dn1) + np.cross(u, np.cross(u, n1))


def darboux_rate(path, t: float, earth_rate: float, h: float) -> float:
    """r0 of the Darboux trihedron, n1·(V×W)/v² (physics.md §3.2), from the inertial motion."""
    n1, dn1, ddn1 = inertial_motion(path, t, earth_rate, h)
    return float(n1 @ np.cross(dn1, ddn1) / (dn1 @ dn1))
