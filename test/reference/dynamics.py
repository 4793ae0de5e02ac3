"""
State vectors and right-hand sides of the three forms the simulator integrates.

Every state ends with the same three entries: ψ_free (azimuth of the azimuth-free trihedron from
east, rad), φ (latitude, rad) and L (longitude, rad), integrated together with the attitude.

* :class:`SecondOrderDynamics` y = [Λ, Λ', ψ_free, φ, L], C(4.10) (production form).
* :class:`FirstOrderDynamics`  y = [Λ, p, q, ψ_free, φ, L], C(1.1) + C(1.6) + C(1.7) (cross-check).
* :class:`GyrocompassDynamics` y = [Λ, λ4, ψ_free, φ, L], C(2.1)-(2.2) (p ≡ 0).

Stabilisation (docs/physics.md, "Why stabilisation is needed"): C(4.10) does not attract
|λ| = 1 (ε'' = 2χε), so after every step λ is renormalised and λ' projected back onto λ·λ' = 0
and C(3.11).

The constant instrument errors: a disturbance torque L (x, y) added to the moments of C(1.1),
and a gyro drift ε added to the platform's absolute rate (ω = ω_d + ε, C(1.6)); the first-order
form integrates ω_d = (p, q) and adds ε in the kinematics, an independent route to the
second-order form's ½ λ∘(0, L/k) term and its drift held in λ'.  (The random errors are
tested against their closed-form statistics, not against this reference.)
"""
from __future__ import annotations

import math

from gyro_platform.core.parameters import ParameterError
from gyro_platform.core.systems import SystemModel
import numpy as np
from reference import quaternion as quat
from reference.earth import absolute_motion, Earth, position_rates
from reference.equations import (
    absolute_rate, first_order_rates, gyrocompass_rates, project_rate, quaternion_rate,
    second_order_acceleration, specific_force,
)
from reference.trihedra import FIXED, Kinematics, reference_kinematics


class SampleMotion:
    """Base motion frozen at one sample: v, v' given, v'' = 0 (for the first sample's output)."""

    def __init__(self, v: np.ndarray, a: np.ndarray):
        self._value = (v, a, np.zeros(2))

    def evaluate(self, t: float):
        """(v, v', v'') of the sample, whatever t."""
        return self._value


class Dynamics:
    """What the three forms share: kinematics, the spin law, the ideal frame, outputs."""

    size = 0

    def __init__(self, system: SystemModel, earth: Earth, trihedron: str,
                 torque=(0.0, 0.0, 0.0), drift=(0.0, 0.0, 0.0)):
        self.system = system
        self.earth = earth
        self.trihedron = 'fixed' if system.fixed_base else trihedron
        self.need_darboux = system.needs_darboux and not system.fixed_base
        self.g = earth.gravity
        self.torque = np.array(torque[:2], dtype=float)      # L_x, L_y, N·m
        self.drift = np.array(drift, dtype=float)            # ε, rad/s

    def kinematics(self, t: float, y: np.ndarray, motion) -> tuple[Kinematics, np.ndarray]:
        """Return reference kinematics at time t for state y, and the Earth-relative (v_e, v_n)."""
        v, dv, ddv = motion.evaluate(t)
        if self.trihedron == 'fixed':
            return FIXED, v
        m = absolute_motion(self.earth, y[-2], v[0], v[1], dv[0], dv[1], ddv[0], ddv[1])
        return reference_kinematics(self.trihedron, self.earth, m, y[-3], self.need_darboux), v

    def tail_rates(self, y: np.ndarray, kin: Kinematics, v: np.ndarray) -> tuple:
        """(ψ_free', φ', L')."""
        if self.trihedron == 'fixed':
            return 0.0, 0.0, 0.0
        dlat, dlon = position_rates(self.earth, y[-2], v[0], v[1])
        return kin.dpsi_free, dlat, dlon

    def spin(self, kin: Kinematics) -> tuple[float, float]:
        """(r, r') from the system's law (rad/s, rad/s²)."""
        if self.system.spin_law == 'darboux':
            return kin.r0_darboux, kin.dr0_darboux
        return self.system.spin_rate, 0.0

    def ideal_azimuth(self, y: np.ndarray, kin: Kinematics) -> float:
        """Azimuth from east (rad) of the ideal platform frame, which has z up."""
        ideal = self.system.ideal
        if ideal == 'darboux':
            return kin.psi_darboux
        if ideal == 'azimuth_free' and self.trihedron != 'fixed':
            return y[-3]
        return 0.0

    def ideal_relative_rate(self, kin: Kinematics) -> float:
        """Rate (rad/s) of the ideal frame about the vertical relative to the reference."""
        r0_ideal = kin.r0_darboux if self.system.ideal == 'darboux' else 0.0
        return r0_ideal - kin.r0

    def initial_attitude(self, y: np.ndarray, kin: Kinematics, error: np.ndarray,
                         error_rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        λ and the unprojected λ' from the ideal motion and the initial error.

        λ = μ∘ε with μ the ideal frame relative to the reference and ε = exp(φ/2) the initial
        error; λ' = ½ μ∘(u_ideal + δ)∘ε with δ the error rate in ideal axes.
        """
        mu = quat.about_z(self.ideal_azimuth(y, kin) - kin.psi)
        eps = quat.from_rotation_vector(error)
        lam = quat.multiply(mu, eps)
        u = np.array([0.0, error_rate[0], error_rate[1],
                      error_rate[2] + self.ideal_relative_rate(kin)])
        dlam = 0.5 * quat.multiply(quat.multiply(mu, u), eps)
        return lam, dlam

    def outputs(self, y: np.ndarray, kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
        """(orientation, error): platform rel. ENU = about_z(ψ)∘λ; error = ideal̄∘orientation."""
        orientation = quat.canonical(quat.multiply(quat.about_z(kin.psi), y[:4]))
        ideal = quat.about_z(self.ideal_azimuth(y, kin))
        return orientation, quat.canonical(quat.multiply(quat.conjugate(ideal), orientation))

    @staticmethod
    def _tail(lat: float, lon: float) -> np.ndarray:
        return np.array([0.0, lat, lon])

    def _normalise(self, y: np.ndarray) -> float:
        norm = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3])
        y[:4] /= norm
        return abs(norm - 1.0)


class SecondOrderDynamics(Dynamics):
    """C(4.10) Λ'' + A Λ' + B Λ = χ Λ with χ from C(4.6); y = [Λ, Λ', ψ_free, φ, L]."""

    size = 11

    def initial_state(self, t: float, lat: float, lon: float, motion, error, error_rate,
                      check: bool = True):
        """State at the first sample: λ, λ' from the ideal motion and the initial error."""
        y = np.concatenate([np.zeros(8), self._tail(lat, lon)])
        kin, _ = self.kinematics(t, y, motion)
        lam, dlam = self.initial_attitude(y, kin, error, error_rate)
        dlam = dlam + 0.5 * quat.multiply(lam, quat.pure(self.drift))
        y[:4] = lam
        y[4:8] = project_rate(lam, dlam, kin, self.spin(kin)[0] + self.drift[2])
        return y

    def rhs(self, t: float, y: np.ndarray, motion) -> np.ndarray:
        """Return y' for C(4.10), plus ½ λ∘(0, L/k) of the disturbance torque."""
        kin, v = self.kinematics(t, y, motion)
        r, dr = self.spin(kin)
        s = self.system
        ddlam = second_order_acceleration(y[:4], y[4:8], kin, s.a, s.lm_over_k, self.g, r, dr)
        ddlam = ddlam + 0.5 * quat.multiply(y[:4], quat.pure((*(self.torque / s.k), 0.0)))
        return np.concatenate([y[4:8], ddlam, self.tail_rates(y, kin, v)])

    def project(self, t: float, y: np.ndarray, motion) -> float:
        """Renormalise λ, project λ' (in place); returns ||λ| - 1| before."""
        err = self._normalise(y)
        kin, _ = self.kinematics(t, y, motion)
        y[4:8] = project_rate(y[:4], y[4:8], kin, self.spin(kin)[0] + self.drift[2])
        return err

    def sensed(self, y: np.ndarray, kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
        """(ω, f): absolute angular velocity and specific force, platform axes."""
        return absolute_rate(y[:4], y[4:8], kin), specific_force(y[:4], kin, self.g)


class FirstOrderDynamics(Dynamics):
    """C(1.1) + C(1.6) + C(1.7) with r from the spin law; y = [Λ, p, q, ψ_free, φ, L]."""

    size = 9

    def initial_state(self, t: float, lat: float, lon: float, motion, error, error_rate,
                      check: bool = True):
        """State at the first sample, the same motion as SecondOrderDynamics starts on."""
        y = np.concatenate([np.zeros(6), self._tail(lat, lon)])
        kin, _ = self.kinematics(t, y, motion)
        lam, dlam = self.initial_attitude(y, kin, error, error_rate)
        dlam = project_rate(lam, dlam, kin, self.spin(kin)[0])
        y[:4] = lam
        y[4:6] = absolute_rate(lam, dlam, kin)[:2]     # ω_d: the drift comes on top
        return y

    def rhs(self, t: float, y: np.ndarray, motion) -> np.ndarray:
        """Return y' for the first-order form: ω = (p, q, r) + ε, p' and q' with L."""
        kin, v = self.kinematics(t, y, motion)
        s = self.system
        e = self.drift
        _, dp, dq = first_order_rates(y[:4], y[4], y[5], kin, s.a, s.k, s.lm, self.g,
                                      self.spin(kin)[0])
        dlam = quaternion_rate(y[:4], np.array([y[4] + e[0], y[5] + e[1],
                                                self.spin(kin)[0] + e[2]]), kin)
        dp, dq = dp + self.torque[0] / s.k, dq + self.torque[1] / s.k
        return np.concatenate([dlam, (dp, dq), self.tail_rates(y, kin, v)])

    def sensed(self, y: np.ndarray, kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
        """(ω, f): absolute angular velocity and specific force, platform axes."""
        omega = np.array([y[4], y[5], self.spin(kin)[0]]) + self.drift
        return omega, specific_force(y[:4], kin, self.g)

    def project(self, t: float, y: np.ndarray, motion) -> float:
        """Renormalise λ (in place)."""
        return self._normalise(y)


class GyrocompassDynamics(Dynamics):
    """Spatial gyrohorizoncompass C(2.1)-(2.2); y = [Λ, λ4, ψ_free, φ, L]."""

    size = 8

    def initial_state(self, t: float, lat: float, lon: float, motion, error, error_rate,
                      check: bool = True):
        """
        λ from the ideal (Darboux) frame and the error; λ4 = lm R q, q the rate about y.

        ``check``: 2H >= lm v is required at the first interval, not at the first sample.

        Unperturbed: λ4 = lm v (Z(5.10)).  p ≡ 0 and r follows from the state, so only the
        y part of ``initial_error_rate`` acts.
        """
        y = np.concatenate([np.zeros(5), self._tail(lat, lon)])
        kin, _ = self.kinematics(t, y, motion)
        lam, dlam = self.initial_attitude(y, kin, error, error_rate)
        q = absolute_rate(lam, dlam, kin)[1]
        lam4 = self.system.lm * self.earth.radius * q
        two_h = 2.0 * self.system.angular_momentum
        if check and two_h and two_h < abs(lam4):
            raise ParameterError('angular_momentum', f'2H = {two_h!r} kg*m^2/s is less than '
                                 f'lm*v = {abs(lam4)!r} at the first sample; allowed: '
                                 'angular_momentum >= lm*v/2 (or 0 for exactly lm*v/2)')
        y[:4] = lam
        y[4] = lam4
        return y

    def rhs(self, t: float, y: np.ndarray, motion) -> np.ndarray:
        """Return y' for the gyrohorizoncompass."""
        kin, v = self.kinematics(t, y, motion)
        dlam, dlam4, _, _ = gyrocompass_rates(y[:4], y[4], kin, self.system.lm,
                                              self.earth.radius, self.g, self.torque)
        return np.concatenate([dlam, (dlam4,), self.tail_rates(y, kin, v)])

    def sensed(self, y: np.ndarray, kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
        """(ω, f): (0, q, r) of C(2.2) and the specific force, platform axes."""
        _, _, q, r = gyrocompass_rates(y[:4], y[4], kin, self.system.lm, self.earth.radius,
                                       self.g, self.torque)
        return np.array([0.0, q, r]), specific_force(y[:4], kin, self.g)

    def project(self, t: float, y: np.ndarray, motion) -> float:
        """Renormalise λ (in place)."""
        return self._normalise(y)


def make_dynamics(system: SystemModel, earth: Earth, trihedron: str, form: str,
                  torque=(0.0, 0.0, 0.0), drift=(0.0, 0.0, 0.0)) -> Dynamics:
    """Return the dynamics object for a system; ``form`` is 'second_order' or 'first_order'."""
    if system.spin_law == 'gyrocompass':
        return GyrocompassDynamics(system, earth, trihedron, torque, drift)
    if form == 'first_order':
        return FirstOrderDynamics(system, earth, trihedron, torque, drift)
    return SecondOrderDynamics(system, earth, trihedron, torque, drift)
