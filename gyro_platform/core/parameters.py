"""
The one table of simulator parameters: names, types, defaults, ranges, units, descriptions.

It feeds the core's validation (:func:`validate_params`), the node's ParameterDescriptors and the
README's parameter table.  The node adds its own ROS-only rows (topics, limits, recording) in
``gyro_platform.ros.params`` with the same :class:`ParamSpec`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Sequence

SYSTEMS = (
    'schuler_pendulum', 'physical_pendulum', 'ins_platform', 'gyroframe',
    'instrument_vertical', 'gyrohorizoncompass', 'lagrange_top', 'general',
)
REFERENCE_TRIHEDRA = ('azimuth_free', 'darboux', 'geographic')
SPIN_LAWS = ('constant', 'darboux')

# Earth model defaults (docs/physics.md; earth_rate = 0 is the papers' non-rotating sphere).
EARTH_RADIUS = 6_371_000.0
GRAVITY = 9.81
EARTH_RATE = 7.292115e-5
# tan φ and 1/cos φ are singular at the poles: the one latitude limit of the parameters, the
# fixes the gate takes and the simulator's dead-reckoned track.
LATITUDE_LIMIT_DEG = 89.9


class ParameterError(ValueError):
    """
    A parameter is unknown or has a value outside what is allowed.

    ``str(err)`` is one line that names the parameter and the allowed values.
    """

    def __init__(self, name: str, message: str):
        self.name = name
        super().__init__(f"parameter '{name}': {message}")


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: its type, default, allowed range or choices, unit and meaning.

    ``kind`` is one of ``'float'``, ``'int'``, ``'bool'``, ``'str'``, ``'frame'`` (a ROS
    frame id: a non-empty string of printable characters without blanks), ``'vector3'``,
    ``'variance'`` (a covariance diagonal: a finite float >= 0, or -1 for "not provided",
    REP 145).
    ``low``/``high`` bound floats and ints (inclusive unless ``open_low``).  ``structural``
    parameters fix the model and are read-only in the node.
    """

    name: str
    kind: str
    default: Any
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    choices: Sequence[str] = field(default_factory=tuple)
    structural: bool = False

    def allowed(self) -> str:
        """Human-readable statement of what is allowed."""
        if self.choices:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        lo = '-inf' if self.low is None else f'{self.low:g}'
        hi = 'inf' if self.high is None else f'{self.high:g}'
        left = '(' if (self.open_low or self.low is None) else '['
        right = ')' if self.high is None else ']'
        if self.kind == 'vector3':
            if self.low is None and self.high is None:
                return 'a list of 3 finite numbers'
            return f'a list of 3 finite numbers, each in {left}{lo}, {hi}{right}'
        if self.kind == 'bool':
            return 'true or false'
        if self.kind == 'str':
            return 'a string'
        if self.kind == 'frame':
            return 'a non-empty frame id of printable characters without blanks'
        if self.kind == 'variance':
            return '-1 (not provided) or a finite variance >= 0'
        return f'a finite {self.kind} in {left}{lo}, {hi}{right}'

    def _within(self, num) -> bool:
        """Whether a number (int or float, before any conversion) is inside the range."""
        if self.low is not None and (num < self.low or (self.open_low and num == self.low)):
            return False
        return self.high is None or num <= self.high

    def check(self, value: Any) -> Any:
        """
        Return the value converted to its kind, or raise :class:`ParameterError`.

        Numbers are checked against the range before conversion, so an integer of any size is
        refused with the same one line (never an OverflowError).
        """
        err = ParameterError(self.name, f'got {_shown(value)}, allowed: {self.allowed()}')
        if self.kind == 'str':
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise err
            return value
        if self.kind == 'frame':
            if not (isinstance(value, str) and value and value.isprintable()
                    and not any(c.isspace() for c in value)):
                raise err
            return value
        if self.kind == 'bool':
            if not isinstance(value, bool):
                raise err
            return value
        if self.kind == 'vector3':
            try:
                items = list(value)
                if any(isinstance(v, bool) or (isinstance(v, int) and not self._within(v))
                       for v in items):
                    raise err
                vec = [float(v) for v in items]
            except (TypeError, ValueError, OverflowError):
                raise err from None
            if len(vec) != 3 or not all(math.isfinite(v) and self._within(v) for v in vec):
                raise err
            return vec
        if isinstance(value, bool):
            raise err
        if self.kind == 'variance':
            try:
                num = float(value)
            except (TypeError, ValueError, OverflowError):
                raise err from None
            if not (num == -1.0 or (0.0 <= num < math.inf)):
                raise err
            return num
        if isinstance(value, int) and not self._within(value):   # before float(): no overflow
            raise err
        try:
            num = float(value) if self.kind == 'float' else int(value)
        except (TypeError, ValueError, OverflowError):
            raise err from None
        if self.kind == 'int' and num != value:
            raise err
        if not (math.isfinite(num) and self._within(num)):
            raise err
        return num


def _shown(value: Any) -> str:
    """Show the value in an error line: a huge integer shortened (one short line)."""
    text = repr(value)
    return text if len(text) <= 60 else f'{text[:24]}...{text[-12:]} ({len(text)} characters)'


_P = ParamSpec
CORE_PARAMETERS: tuple[ParamSpec, ...] = (
    _P('system', 'str', 'schuler_pendulum', '-',
       'Gyropendulum system (docs/physics.md, "The systems").', choices=SYSTEMS,
       structural=True),
    _P('reference_trihedron', 'str', 'azimuth_free', '-',
       'Trihedron x0y0z0 the equations are integrated in: azimuth_free C(4.14), darboux '
       'C(2.3)-(2.4) or geographic east-north-up C(4.12)-(4.13). Changes no physical output.',
       choices=REFERENCE_TRIHEDRA, structural=True),
    _P('earth_radius', 'float', EARTH_RADIUS, 'm',
       'Radius R of the sphere the pivot moves on.', low=1.0, high=1e9, structural=True),
    _P('gravity', 'float', GRAVITY, 'm/s^2',
       'Gravitational acceleration g at the sphere, towards its centre.',
       low=0.0, high=1e4, open_low=True, structural=True),
    _P('earth_rate', 'float', EARTH_RATE, 'rad/s',
       "Earth's rotation rate U about the polar axis; 0 is the papers' non-rotating sphere.",
       low=-1e-2, high=1e-2, structural=True),
    _P('initial_latitude', 'float', 0.0, 'deg',
       'Geodetic (= geocentric, on the sphere) latitude of the pivot at the first sample.',
       low=-LATITUDE_LIMIT_DEG, high=LATITUDE_LIMIT_DEG, structural=True),
    _P('initial_longitude', 'float', 0.0, 'deg',
       'Longitude of the pivot at the first sample.', low=-180.0, high=360.0, structural=True),
    _P('initial_error', 'vector3', (0.0, 0.0, 0.0), 'rad',
       'Rotation vector from the ideal platform frame to the actual one, in ideal axes, at the '
       'first sample.', low=-math.pi, high=math.pi, structural=True),
    _P('initial_error_rate', 'vector3', (0.0, 0.0, 0.0), 'rad/s',
       'Angular velocity of the actual frame relative to the ideal one at the first sample, in '
       'ideal axes. Its z part is replaced by what the spin law fixes (docs/reference.md).',
       low=-1e5, high=1e5, structural=True),
    _P('max_step', 'float', 0.01, 's',
       'Largest integration step; a sample interval longer than this is split evenly.',
       low=1e-6, high=100.0, structural=True),
    _P('pendulosity', 'float', 1.0, 'kg*m',
       'l*m: distance l from the pivot down to the centre of mass times the mass m. Negative '
       '(centre of mass above the pivot) only for lagrange_top.', low=-1e6, high=1e6,
       structural=True),
    _P('equatorial_inertia', 'float', 0.0, 'kg*m^2',
       'I1 = I2: moment of inertia about an equatorial axis through the pivot (k of C(1.1) for '
       'physical_pendulum, lagrange_top, general). 0 means the system default (I1 = lm*R for '
       'the Schuler-tuned systems).', low=0.0, high=1e15, structural=True),
    _P('polar_inertia', 'float', 0.0, 'kg*m^2',
       'I3: moment of inertia about the symmetry axis z (total, rotors included, for '
       'gyroframe).', low=0.0, high=1e15, structural=True),
    _P('spin_rate', 'float', 0.0, 'rad/s',
       'r: absolute rate of the instrument trihedron about z at the first sample, for the '
       'systems whose r is constant.', low=-1e5, high=1e5, structural=True),
    _P('angular_momentum', 'float', 0.0, 'kg*m^2/s',
       'H: angular momentum of each of the two rotors of the gyrohorizoncompass; needs '
       '2H >= lm*v at the first sample. 0 means 2H = lm*v (rotor axes parallel).',
       low=0.0, high=1e12, structural=True),
    _P('gyroscopic_coefficient', 'float', 0.0, '-',
       'a of C(1.1), for the general system only.', low=-1e6, high=1e6, structural=True),
    _P('spin_law', 'str', 'constant', '-',
       "Law for r, for the general system only: 'constant' (r = spin_rate) or 'darboux' "
       '(r = r0 of the Darboux trihedron, as for the instrument vertical).',
       choices=SPIN_LAWS, structural=True),
)

# Instrument errors (docs/physics.md, "Instrument errors"): constant and random drifts and
# disturbance torques; all zero is the ideal instrument.
ERROR_PARAMETERS: tuple[ParamSpec, ...] = (
    _P('disturbance_torque', 'vector3', (0.0, 0.0, 0.0), 'N*m',
       'Constant moment L added to M in C(1.1), platform axes (friction, unbalance). Its z '
       'part must be 0: the spin about z is prescribed. On ins_platform it is an accelerometer '
       'bias of L/lm (m/s^2).', low=-1e6, high=1e6, structural=True),
    _P('drift_rate', 'vector3', (0.0, 0.0, 0.0), 'rad/s',
       "Constant gyro drift: a rate added to the platform's absolute angular velocity that its "
       'gyros do not sense, platform axes. ins_platform only.', low=-1e-2, high=1e-2,
       structural=True),
    _P('drift_noise_density', 'float', 0.0, 'rad/sqrt(s)',
       'White gyro drift per axis: its spectral density N, the angle random walk (1 deg/sqrt(h) '
       '= 2.909e-4 rad/sqrt(s)). ins_platform only.', low=0.0, high=1e-2, structural=True),
    _P('drift_bias_sigma', 'float', 0.0, 'rad/s',
       'First-order Gauss-Markov gyro bias per axis: its stationary standard deviation '
       '(starts drawn from it). ins_platform only.', low=0.0, high=1e-2, structural=True),
    _P('drift_bias_time', 'float', 3600.0, 's',
       'Correlation time T of the Gauss-Markov bias: autocorrelation sigma^2 exp(-|tau|/T).',
       low=0.0, high=1e9, open_low=True, structural=True),
    _P('torque_noise_density', 'float', 0.0, 'N*m*sqrt(s)',
       'White disturbance torque per axis (x, y): its spectral density S.', low=0.0,
       high=1e6, structural=True),
    _P('noise_seed', 'int', 0, '-',
       'Seed of the random errors: the same seed and input give the same output bit for bit '
       '(simulate(), the node, the replay); ensemble members draw streams of their own.',
       low=0, high=2**53, structural=True),
)
CORE_PARAMETERS = CORE_PARAMETERS + ERROR_PARAMETERS
CORE_BY_NAME = {spec.name: spec for spec in CORE_PARAMETERS}

# The input gate's limits (gyro_platform.core.gate): the node's and the replay's alike.
GATE_PARAMETERS: tuple[ParamSpec, ...] = (
    _P('max_speed', 'float', 1000.0, 'm/s',
       'A velocity sample faster than this is rejected (counted as rejected_speed).',
       low=0.0, high=1e6, open_low=True, structural=True),
    _P('max_acceleration', 'float', 200.0, 'm/s^2',
       'An acceleration sample larger than this is rejected (rejected_acceleration).',
       low=0.0, high=1e7, open_low=True, structural=True),
    _P('max_gap', 'float', 0.0, 's',
       'A step between accepted velocity samples longer than this is a gap: bridged by the '
       'interpolated motion, counted and warned about. 0 = auto: 1.5 nominal intervals of the '
       'input (input_rate, else estimated from the stamps), at least 1 s. A fix applies to the '
       'first sample at or after its stamp if that is within this of it.', low=0.0, high=1e9,
       structural=True),
    _P('max_bridge', 'float', 600.0, 's',
       'A step forward longer than this is not integrated: the simulation restarts from its '
       'initial conditions at the new sample (counted as a reset), so any stamp costs bounded '
       'work.', low=0.0, high=1e6, open_low=True, structural=True),
    _P('reset_threshold', 'float', 1.0, 's',
       'A stamp that goes back by more than this (a looping bag) restarts the simulation with '
       'a warning; smaller backward steps are rejected.', low=0.0, high=1e9, open_low=True,
       structural=True),
    _P('input_rate', 'float', 0.0, 'Hz',
       "The velocity stream's nominal rate, for missing_estimated: 0 = estimate it from the "
       'stamps (exact while a few consecutive samples arrive in every 64); > 0 = this rate, '
       'exact for any pattern of loss.', low=0.0, high=1e6, structural=True),
    _P('max_implied_acceleration', 'float', 50.0, 'm/s^2',
       'Successive velocity samples that imply a larger acceleration (a glitch, a quantised '
       'speed) are counted as implausible_acceleration and warned about, still taken.',
       low=0.0, high=1e7, open_low=True, structural=True),
)


def validate_params(params: dict | None) -> dict:
    """
    Check a parameter dict against :data:`CORE_PARAMETERS` and fill in defaults.

    Raises
    ------
    ParameterError
        For an unknown name, a wrong type, NaN/Inf, or a value outside its range.  Cross-checks
        between parameters (inertia triangle inequality, sign of pendulosity) are made by
        :func:`gyro_platform.core.systems.build_system`.

    """
    params = dict(params or {})
    out = {}
    for name in params:
        if name not in CORE_BY_NAME:
            raise ParameterError(name, 'unknown parameter; known: ' + ', '.join(CORE_BY_NAME))
    for spec in CORE_PARAMETERS:
        out[spec.name] = spec.check(params.get(spec.name, spec.default))
    return out
