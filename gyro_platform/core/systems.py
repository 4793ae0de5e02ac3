"""
The gyropendulum systems as constants of C(1.1): a, k, lm and the law for r.

C(1.1)  p' - a r q = M_x/k,   q' + a r p = M_y/k,   with C(1.7) for M_x, M_y.

| system | a | k | r | ideal (unperturbed) motion |
|---|---|---|---|---|
| schuler_pendulum | (I1-I3)/I1 | I1 = lm R | const | azimuth-free trihedron (λ = 1) |
| physical_pendulum | (I1-I3)/I1 | I1 | const | azimuth-free (exact only if I1 = lm R, r = 0) |
| ins_platform | - (r = 0) | lm R | 0 | azimuth-free, C(6.3)-(6.4) |
| gyroframe | 1 - I3/(lm R) | lm R | const | azimuth-free (exact only if r = 0), C(7.1) |
| instrument_vertical | 1 | lm R | r0 (Darboux) | Darboux trihedron, C(7.2)-(7.3) |
| gyrohorizoncompass | 1 | lm R | -M_x/λ4 (p ≡ 0) | Darboux, λ4 = lm v, C(2.5)-(2.7) |
| lagrange_top | (I1-I3)/I1 | I1 | const | fixed laboratory frame, C(5.1)-(5.2) |
| general | a | k = I1 | const or r0 (Darboux) | azimuth-free, or Darboux for r = r0 |

The ideal motion is what the error quaternion is measured against (docs/physics.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import math

from gyro_platform.core.parameters import ParameterError


@dataclass(frozen=True)
class SystemModel:
    """
    Constants of one system.

    ``a`` gyroscopic coefficient (-), ``k`` moment of inertia of C(1.1) (kg·m²), ``lm`` the
    pendulosity l·m (kg·m); ``spin_law`` is ``'constant'`` (r = ``spin_rate``, rad/s),
    ``'darboux'`` (r = r0 of the Darboux trihedron) or ``'gyrocompass'`` (p ≡ 0, r from C(2.2));
    ``ideal`` is the trihedron the unperturbed platform follows: ``'azimuth_free'``,
    ``'darboux'`` or ``'fixed'``; ``fixed_base`` ignores the base motion (Lagrange top);
    ``angular_momentum`` H per rotor (kg·m²/s, gyrohorizoncompass; 0 = 2H equal to lm·v).
    """

    name: str
    a: float
    k: float
    lm: float
    spin_law: str
    spin_rate: float
    ideal: str
    fixed_base: bool = False
    angular_momentum: float = 0.0

    @property
    def lm_over_k(self) -> float:
        """lm/k, 1/m: the Schuler tuning is lm/k = 1/R."""
        return self.lm / self.k

    @property
    def needs_darboux(self) -> bool:
        """Whether the Darboux trihedron (and hence a moving pivot) is needed."""
        return self.spin_law in ('darboux', 'gyrocompass') or self.ideal == 'darboux'


def _positive(p: dict, name: str, system: str) -> float:
    value = p[name]
    if value <= 0.0:
        raise ParameterError(name, f'{system} needs {name} > 0, got {value!r}')
    return value


def _triangle(i1: float, i3: float) -> None:
    # Symmetric body, I1 = I2: the triangle inequality I3 <= I1 + I2 is I3 <= 2 I1.
    if i3 > 2.0 * i1:
        raise ParameterError(
            'polar_inertia', f'violates the triangle inequality of inertia: I3 = {i3!r} > '
            f'2*I1 = {2.0 * i1!r} (allowed: 0 < polar_inertia <= 2*equatorial_inertia)')


DRIFTS = ('drift_rate', 'drift_noise_density', 'drift_bias_sigma')


def build_system(p: dict) -> SystemModel:
    """
    Make the :class:`SystemModel` for validated parameters ``p`` (see ``validate_params``).

    Raises
    ------
    ParameterError
        When the parameters do not describe a physical body of that system, or give it an
        instrument error it cannot have (a gyro drift on a system without gyros that hold
        it, a disturbance torque about the prescribed spin axis z).

    """
    model = _model(p)
    if p['disturbance_torque'][2] != 0.0:
        raise ParameterError('disturbance_torque', f"got z = {p['disturbance_torque'][2]!r}; "
                             'allowed: 0, since the spin about z is prescribed (a spin motor '
                             'holds r), so a moment about z has no effect')
    if model.name != 'ins_platform':
        for name in DRIFTS:
            if any(p[name]) if name == 'drift_rate' else p[name]:
                raise ParameterError(name, f'got {p[name]!r}; allowed: 0 for {model.name}: '
                                     'gyro drift turns a gyro-stabilised platform '
                                     '(ins_platform); on this system put the moment that '
                                     'makes a gyro drift into disturbance_torque')
    return model


def _model(p: dict) -> SystemModel:
    system = p['system']
    lm = p['pendulosity']
    R = p['earth_radius']
    if system == 'lagrange_top':
        # The centre of mass may be above the pivot (lm < 0): an upright top.
        i1 = _positive(p, 'equatorial_inertia', system)
        i3 = _positive(p, 'polar_inertia', system)
        _triangle(i1, i3)
        return SystemModel(system, (i1 - i3) / i1, i1, lm, 'constant', p['spin_rate'],
                           'fixed', fixed_base=True)
    if lm <= 0.0:
        raise ParameterError('pendulosity', f'{system} needs pendulosity > 0 (centre of mass '
                             f'below the pivot; negative only for lagrange_top), got {lm!r}')
    if system == 'schuler_pendulum':
        i1 = lm * R
        given = p['equatorial_inertia']
        if given and abs(given - i1) > 1e-12 * i1:
            raise ParameterError('equatorial_inertia', f'got {given!r}; allowed: 0 or '
                                 f'pendulosity*earth_radius = {i1!r}, which schuler_pendulum '
                                 'fixes (use physical_pendulum for an untuned pendulum)')
        i3 = p['polar_inertia'] or i1
        _triangle(i1, i3)
        return SystemModel(system, (i1 - i3) / i1, i1, lm, 'constant', p['spin_rate'],
                           'azimuth_free')
    if system == 'physical_pendulum':
        i1 = _positive(p, 'equatorial_inertia', system)
        i3 = _positive(p, 'polar_inertia', system)
        _triangle(i1, i3)
        return SystemModel(system, (i1 - i3) / i1, i1, lm, 'constant', p['spin_rate'],
                           'azimuth_free')
    if system == 'ins_platform':
        # C(6.3)-(6.4): r = 0, lm/k = 1/R; a does not enter.
        return SystemModel(system, 0.0, lm * R, lm, 'constant', 0.0, 'azimuth_free')
    if system == 'gyroframe':
        i3 = _positive(p, 'polar_inertia', system)
        return SystemModel(system, 1.0 - i3 / (lm * R), lm * R, lm, 'constant', p['spin_rate'],
                           'azimuth_free')
    if system == 'instrument_vertical':
        return SystemModel(system, 1.0, lm * R, lm, 'darboux', 0.0, 'darboux')
    if system == 'gyrohorizoncompass':
        return SystemModel(system, 1.0, lm * R, lm, 'gyrocompass', 0.0, 'darboux',
                           angular_momentum=p['angular_momentum'])
    # general
    k = _positive(p, 'equatorial_inertia', system)
    law = p['spin_law']
    return SystemModel(system, p['gyroscopic_coefficient'], k, lm, law,
                       p['spin_rate'] if law == 'constant' else 0.0,
                       'darboux' if law == 'darboux' else 'azimuth_free')


def schuler_period(params: dict) -> float:
    """T_S = 2π √(R/g), s: 5063.48 s (84.39 min) for R = 6 371 000 m, g = 9.81 m/s²."""
    return 2.0 * math.pi * math.sqrt(params['earth_radius'] / params['gravity'])
