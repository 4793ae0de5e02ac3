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

Defaults: ``equatorial_inertia`` and ``polar_inertia`` 0 mean the system's default, so that
every system but the Lagrange top runs with ``simulate({'system': name}, ...)`` alone:

* I1 (``equatorial_inertia``) 0 is the Schuler tuning I1 = lm R for schuler_pendulum,
  physical_pendulum and general (k = lm R); the gyroframe, ins_platform, instrument_vertical
  and gyrohorizoncompass have k = lm R by construction.
* I3 (``polar_inertia``) 0 is I3 = I1, a body with equal principal moments (a = 0), for
  schuler_pendulum, physical_pendulum, gyroframe (I1 = lm R there) and lagrange_top.
* The Lagrange top has no Schuler tuning to default to: it needs ``equatorial_inertia`` > 0,
  and says so (``config/lagrange_top.yaml`` has a 0.1 kg m^2 top).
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


def _inertia(p: dict, name: str, default: float) -> float:
    """``p[name]``, or ``default`` when it is 0 (the table's "0 means the system default")."""
    return p[name] or default


def _num(value) -> str:
    """Return a number as in a params file (``9.99``, never ``np.float64(9.99)``)."""
    return repr(float(value))


def _triangle(i1: float, i3: float) -> None:
    # Symmetric body, I1 = I2: the triangle inequality I3 <= I1 + I2 is I3 <= 2 I1.
    if i3 > 2.0 * i1:
        raise ParameterError(
            'polar_inertia', f'violates the triangle inequality of inertia: I3 = {_num(i3)} > '
            f'2*I1 = {_num(2.0 * i1)} (allowed: polar_inertia <= 2*I1; 0 means I3 = I1)')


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
        i1 = p['equatorial_inertia']
        if i1 <= 0.0:
            raise ParameterError(
                'equatorial_inertia', 'lagrange_top needs equatorial_inertia > 0 (I1 about an '
                'equatorial axis through the pivot, kg*m^2; a top has no Schuler tuning to '
                'default to): add e.g. equatorial_inertia: 0.1, polar_inertia: 0.05, '
                'pendulosity: -0.5, spin_rate: 100.0, max_step: 0.001 as in '
                'config/lagrange_top.yaml')
        i3 = _inertia(p, 'polar_inertia', i1)
        _triangle(i1, i3)
        return SystemModel(system, (i1 - i3) / i1, i1, lm, 'constant', p['spin_rate'],
                           'fixed', fixed_base=True)
    if lm <= 0.0:
        raise ParameterError('pendulosity', f'{system} needs pendulosity > 0 (centre of mass '
                             f'below the pivot; negative only for lagrange_top), got {_num(lm)}')
    if system == 'schuler_pendulum':
        i1 = lm * R
        given = p['equatorial_inertia']
        if given and abs(given - i1) > 1e-12 * i1:
            raise ParameterError('equatorial_inertia', f'got {_num(given)}; allowed: 0 or '
                                 f'pendulosity*earth_radius = {_num(i1)}, which schuler_pendulum '
                                 'fixes (use physical_pendulum for an untuned pendulum)')
        i3 = _inertia(p, 'polar_inertia', i1)
        _triangle(i1, i3)
        return SystemModel(system, (i1 - i3) / i1, i1, lm, 'constant', p['spin_rate'],
                           'azimuth_free')
    if system == 'physical_pendulum':
        i1 = _inertia(p, 'equatorial_inertia', lm * R)
        i3 = _inertia(p, 'polar_inertia', i1)
        _triangle(i1, i3)
        return SystemModel(system, (i1 - i3) / i1, i1, lm, 'constant', p['spin_rate'],
                           'azimuth_free')
    if system == 'ins_platform':
        # C(6.3)-(6.4): r = 0, lm/k = 1/R; a does not enter.
        return SystemModel(system, 0.0, lm * R, lm, 'constant', 0.0, 'azimuth_free')
    if system == 'gyroframe':
        i3 = _inertia(p, 'polar_inertia', lm * R)
        return SystemModel(system, 1.0 - i3 / (lm * R), lm * R, lm, 'constant', p['spin_rate'],
                           'azimuth_free')
    if system == 'instrument_vertical':
        return SystemModel(system, 1.0, lm * R, lm, 'darboux', 0.0, 'darboux')
    if system == 'gyrohorizoncompass':
        return SystemModel(system, 1.0, lm * R, lm, 'gyrocompass', 0.0, 'darboux',
                           angular_momentum=p['angular_momentum'])
    # general
    k = _inertia(p, 'equatorial_inertia', lm * R)
    law = p['spin_law']
    return SystemModel(system, p['gyroscopic_coefficient'], k, lm, law,
                       p['spin_rate'] if law == 'constant' else 0.0,
                       'darboux' if law == 'darboux' else 'azimuth_free')


def schuler_period(params: dict) -> float:
    """T_S = 2π √(R/g), s: 5063.48 s (84.39 min) for R = 6 371 000 m, g = 9.81 m/s²."""
    return 2.0 * math.pi * math.sqrt(params['earth_radius'] / params['gravity'])
