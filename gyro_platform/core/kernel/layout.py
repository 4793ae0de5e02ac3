"""
The kernels' data layout: the slot tables of their vectors, declared once, and named codes.

Kernels pass plain float64 vectors (fast to hand over, fine for numba and for plain Python).
Each vector is one :class:`~.slots.Table` below: :data:`CONFIG` (one simulator's configuration,
the instrument-error slots from :mod:`.error_registry`), :data:`MEMORY` (its state between
samples), :data:`STATE` (the integrated state inside the memory), :data:`OUTPUT` (one
sample's outputs), and an ensemble's :data:`INFO` (track per sample) and :data:`FINAL` (a
member's last outputs).  Every slot's index is generated from them as a module-level int
(C_*, Y_*, M_*, O_*, I_*, FIN_* plus the slot's symbol or name upper-cased: compile-time
constants for numba), as are the sizes the kernels use (CFG_SIZE, OUT_SIZE, INFO_SIZE,
FIN_SIZE).  Only the kernels use these ints; the rest of the package reads and builds the
vectors through :mod:`.face`.

Also here: the codes of trihedra, spin laws, ideal frames and forms (the configuration's
switches), and the kernels' statuses (words for them: :mod:`gyro_platform.core.kernel_status`).
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.error_registry import source_slots
from gyro_platform.core.kernel.slots import Slot, Table
from gyro_platform.core.parameters import LATITUDE_LIMIT_DEG  # noqa: F401  (re-exported)

# ---- reference trihedra (C(4.14) azimuth-free, C(2.3)-(2.4) Darboux, C(4.12) geographic),
# and the fixed laboratory frame of the Lagrange top C(5.1)
AZIMUTH_FREE, DARBOUX, GEOGRAPHIC, FIXED = 0, 1, 2, 3
TRIHEDRON_CODES = {'azimuth_free': AZIMUTH_FREE, 'darboux': DARBOUX, 'geographic': GEOGRAPHIC}
# ---- spin laws: r constant, r = r0 of the Darboux trihedron, gyrohorizoncompass (p = 0)
SPIN_CONSTANT, SPIN_DARBOUX, SPIN_GYROCOMPASS = 0, 1, 2
SPIN_CODES = {'constant': SPIN_CONSTANT, 'darboux': SPIN_DARBOUX,
              'gyrocompass': SPIN_GYROCOMPASS}
# ---- the frame the unperturbed platform follows (what the error is measured against)
IDEAL_AZIMUTH_FREE, IDEAL_DARBOUX, IDEAL_FIXED = 0, 1, 2
IDEAL_CODES = {'azimuth_free': IDEAL_AZIMUTH_FREE, 'darboux': IDEAL_DARBOUX,
               'fixed': IDEAL_FIXED}
# ---- forms: C(4.10) second order, or the gyrohorizoncompass's first-order C(2.1)-(2.2)
SECOND_ORDER, GYROCOMPASS = 0, 1

HISTORY = 4                    # velocity samples kept for the derivative estimate
KIN_FULL, ANCHOR_SIZE = 16, 8  # values of a kept kinematics tuple and of a sine/cosine anchor
NOISE_SIZE = 7                 # the noise state: 4 generator words, the bias b (3)

# ---- the configuration vector of one simulator: first its switches (codes above), which the
# members of an ensemble's group share (CFG_SWITCHES of them), then its numbers
SWITCH_SLOTS = (
    Slot('trihedron', 1, 'reference trihedron code (FIXED: a fixed base)'),
    Slot('need_darboux', 1, '1: the Darboux trihedron is needed (and defined only if v > 0)'),
    Slot('form', 1, 'SECOND_ORDER or GYROCOMPASS'),
    Slot('spin_law', 1, 'SPIN_* code'),
    Slot('ideal', 1, 'IDEAL_* code: the frame the unperturbed platform follows'),
)
CONFIG = Table('C_', (
    *SWITCH_SLOTS,
    # the body and the Earth
    Slot('a', 1, 'a = 1 - I3/I1 of C(1.1)'),
    Slot('lm_k', 1, 'lm/k, 1/(m s): pendulosity over the equatorial moment'),
    Slot('lm', 1, 'lm, kg m'),
    Slot('radius', 1, 'R, m'),
    Slot('gravity', 1, 'g, m/s^2'),
    Slot('earth_rate', 1, 'Ω, rad/s'),
    Slot('inv_radius', 1, '1/R, 1/m'),
    Slot('spin_rate', 1, 'r of the constant spin law, rad/s'),
    Slot('two_h', 1, '2H, kg m^2/s (the gyrohorizoncompass: the bound on lm v)'),
    Slot('max_step', 1, 'largest RK4 step, s'),
    # the initial conditions
    Slot('error', 3, 'initial error, rotation vector in ideal axes, rad'),
    Slot('error_rate', 3, 'initial error rate, ideal axes, rad/s'),
    Slot('lat0', 1, 'initial latitude, rad'),
    Slot('lon0', 1, 'initial longitude, rad'),
    # the instrument errors (kernel/drift.py), then their random streams' seed and member
    *source_slots(),
    Slot('seed', 1, 'noise_seed'),
    Slot('member', 1, 'the member index whose noise stream the simulator draws'),
    Slot('errors', 1, '1: some instrument-error source is on (the kernels skip them if 0)'),
))

# ---- the integrated state: the attitude (λ0..λ3, λ0'..λ3' of C(4.10); the gyrohorizoncompass
# keeps λ and λ4, three slots unused), then the track
STATE = Table('Y_', (
    Slot('attitude', 8, "λ (4) and λ' (4), or λ and λ4"),
    Slot('psi', 1, 'ψ_free, rad'),
    Slot('lat', 1, 'φ, rad'),
    Slot('lon', 1, 'L, rad'),
))

# ---- the memory vector of one simulator; a restart zeroes every slot before 'seeded' (the
# instrument errors' block after it goes on: the noise stream continues)
MEMORY = Table('M_', (
    Slot('count', 1, 'velocity samples in the history'),
    Slot('t', HISTORY, 'their times, s'),
    Slot('v', 2 * HISTORY, 'their (ve, vn), m/s'),
    Slot('accel', 2, 'the last sample (ae, an), m/s^2'),
    Slot('has_accel', 1, '1: the last sample had an acceleration'),
    Slot('started', 1, '1: the first interval is committed (the state is valid)'),
    Slot('lat0', 1, 'the first sample latitude, rad'),
    Slot('lon0', 1, 'the first sample longitude, rad'),
    Slot('errval', 1, 'the value a failed status refers to'),
    Slot('y', STATE.size, 'the integrated state (STATE)'),
    Slot('kin_valid', 1, '1: the kinematics at the last committed sample are kept'),
    Slot('kin', KIN_FULL, 'those kinematics'),
    Slot('anchor_valid', 1, '1: the sine/cosine anchor is kept'),
    Slot('anchor', ANCHOR_SIZE, 'the sine/cosine anchor'),
    Slot('work_t', HISTORY, "scratch: the new history's times"),
    Slot('work_v', 2 * HISTORY, "scratch: the new history's velocities"),
    Slot('seeded', 1, '1: the noise generator is seeded'),
    Slot('noise', NOISE_SIZE, 'the noise state: 4 generator words, the bias b (rad/s, 3)'),
    Slot('drift_angle', 3, '∫ε dt since the start, rad'),
    Slot('impulse', 2, '∫L dt since the start, N m s (x, y)'),
    Slot('error_time', 1, 'the time integrated since the start, s'),
))

# ---- the output vector of one sample
OUTPUT = Table('O_', (
    Slot('t', 1, 'sample time, s', 'T'),
    Slot('orientation', 4, 'platform relative to ENU (w, x, y, z)', 'ORI'),
    Slot('error', 4, 'platform relative to its ideal frame (w, x, y, z)', 'ERR'),
    Slot('tilt', 1, 'tilt of the instrument vertical, rad', 'TILT'),
    Slot('error_angles', 3, 'swing-twist of the error (x, y tilt, azimuth), rad', 'ANG'),
    Slot('latitude', 1, 'deg', 'LAT'),
    Slot('longitude', 1, 'deg', 'LON'),
    Slot('norm_error', 1, 'largest ||λ| - 1| before the renormalisations', 'NORM'),
    Slot('substeps', 1, 'RK4 steps of the interval', 'N'),
    Slot('step', 1, 'their length, s', 'H'),
    Slot('angular_velocity', 3, 'absolute, platform axes, rad/s', 'W'),
    Slot('specific_force', 3, 'at the pivot, platform axes, m/s^2', 'F'),
))

# ---- per-sample track information of an ensemble block (kernel/batch.py's info rows)
INFO = Table('I_', (
    Slot('n', 1, 'RK4 steps of the interval'),
    Slot('h', 1, 'their length, s'),
    Slot('k', 1, "the interval's first row of the block's stage kinematics"),
    Slot('ch', 1, "cosine of half the trihedron's azimuth at the sample"),
    Slot('sh', 1, "sine of half the trihedron's azimuth"),
    Slot('chi', 1, "cosine of half the ideal frame's azimuth"),
    Slot('shi', 1, "sine of half the ideal frame's azimuth"),
    Slot('lat', 1, 'latitude of the track, deg'),
    Slot('lon', 1, 'longitude of the track, deg'),
))

# ---- an ensemble member's outputs at a block's last sample, in the order of step.outputs()
FINAL = Table('FIN_', (
    Slot('orientation', 4, 'platform relative to ENU (w, x, y, z)'),
    Slot('error', 4, 'platform relative to its ideal frame (w, x, y, z)'),
    Slot('tilt', 1, 'rad'),
    Slot('error_angles', 3, 'rad'),
))

globals().update(CONFIG.constants(), **STATE.constants(), **MEMORY.constants(),
                 **OUTPUT.constants(), **INFO.constants())
CFG_SIZE, OUT_SIZE = CONFIG.size, OUTPUT.size
INFO_SIZE, FIN_SIZE = INFO.size, FINAL.size
CFG_SWITCHES = len(SWITCH_SLOTS)

# ---- kinematics at an RK4 stage: (p0, q0, r0, p0', q0', r0', w1, w2, w3, cos ψ_d, sin ψ_d,
# r0_d, r0_d'); STAGES = the four stages and the step's end
KIN_SIZE, STAGES = 13, 5

# ---- statuses; the offending value goes to the memory's 'errval' (core.kernel_status words it)
OK = 0
ERR_POLE = 1              # latitude (rad) beyond LATITUDE_LIMIT_DEG
ERR_SLOW = 2              # absolute speed (m/s) too low for the Darboux trihedron
ERR_ANGULAR_MOMENTUM = 3  # lm*v (kg*m^2/s) above 2H at the first interval
ERR_TIME = 4              # sample time not finite
ERR_ORDER = 5             # sample time does not increase (value: the previous time)
ERR_VELOCITY = 6          # velocity not 3 finite numbers
ERR_ACCELERATION = 7      # acceleration not 3 finite numbers
ERR_FIX = 8               # fix not finite or beyond the latitude limit (value: latitude, deg)
ERR_STEPS = 9             # the interval needs more than MAX_INTERVAL_STEPS steps
ERR_NONFINITE = 10        # the integrated state became non-finite (value: the sample time)

LATITUDE_LIMIT = math.radians(LATITUDE_LIMIT_DEG)
DARBOUX_MIN_SPEED = 1e-6       # m/s: below it the Darboux trihedron (x0 ∥ V) is undefined
MIN_SPEED2 = DARBOUX_MIN_SPEED ** 2
MAX_INTERVAL_STEPS = 10_000_000  # bounded work: about 3 s of compiled RK4
