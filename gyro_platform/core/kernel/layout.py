"""
The kernels' data layout: named slots of vectors, and named codes.

The slots of the configuration, memory and output vectors, and the codes of trihedra, spin
laws, ideal frames, forms and statuses.

Kernels pass plain float64 vectors (fast to hand over, fine for numba and for plain Python);
these names say what each slot holds.  :func:`make_config` fills a configuration from validated
parameters, :func:`new_memory` makes the memory of a fresh simulator.
"""
from __future__ import annotations

import math

from gyro_platform.core.parameters import LATITUDE_LIMIT_DEG  # noqa: F401  (re-exported)
from gyro_platform.core.systems import SystemModel
import numpy as np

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

# ---- configuration vector
(C_TRIHEDRON, C_NEED_DARBOUX, C_FORM, C_SPIN_LAW, C_IDEAL, C_A, C_LM_K, C_LM, C_RADIUS,
 C_GRAVITY, C_EARTH_RATE, C_INV_RADIUS, C_SPIN_RATE, C_TWO_H, C_MAX_STEP) = range(15)
C_ERROR, C_ERROR_RATE, C_LAT0, C_LON0 = 15, 18, 21, 22      # 3, 3, 1, 1 slots
# instrument errors (kernel/instrument_errors.py): L/k (x, y), ε (3), N, S/k, σ, T, the seed,
# the member's index, and whether any error source is on
C_TORQUE, C_DRIFT, C_ARW, C_TORQUE_NOISE, C_BIAS_SIGMA, C_BIAS_TIME = 23, 25, 28, 29, 30, 31
C_SEED, C_MEMBER, C_ERRORS = 32, 33, 34
CFG_SIZE = 35

# ---- memory vector of one simulator
M_COUNT, M_T, M_V, M_ACCEL, M_HAS_ACCEL = 0, 1, 5, 13, 15   # velocity history: 4 t, 4 (ve, vn)
M_STARTED, M_LAT0, M_LON0, M_ERRVAL = 16, 17, 18, 19
M_Y = 20                       # the integrated state, STATE_SIZE slots (Y_* offsets)
M_KIN_VALID, M_KIN = 31, 32    # kinematics at the last committed sample (KIN_FULL values)
M_ANCHOR_VALID, M_ANCHOR = 48, 49   # sine/cosine anchor (ANCHOR_SIZE values)
M_WORK_T, M_WORK_V = 57, 61    # scratch: the new history's times and velocities
# instrument errors: whether the generator is seeded, the noise state (4 words, the bias b),
# and since the start ∫ε dt (rad, 3), ∫L dt (N·m·s, x and y) and the time integrated (s)
M_SEEDED, M_NOISE, M_DRIFT_ANGLE, M_IMPULSE, M_ERROR_TIME = 69, 70, 77, 80, 82
NOISE_SIZE = 7
MEM_SIZE = 83
HISTORY = 4                    # velocity samples kept for the derivative estimate
KIN_FULL, ANCHOR_SIZE = 16, 8
# ---- the state: [λ0..λ3, λ0'..λ3', ψ_free, φ, L]; the gyrohorizoncompass keeps λ4 at Y_RATE
Y_LAMBDA, Y_RATE, Y_PSI, Y_LAT, Y_LON, STATE_SIZE = 0, 4, 8, 9, 10, 11

# ---- output vector of one sample
O_T, O_ORI, O_ERR, O_TILT, O_ANG = 0, 1, 5, 9, 10
O_LAT, O_LON, O_NORM, O_N, O_H = 13, 14, 15, 16, 17
O_W, O_F = 18, 21              # absolute angular velocity, specific force (platform axes)
OUT_SIZE = 24

# ---- kinematics at an RK4 stage: (p0, q0, r0, p0', q0', r0', w1, w2, w3, cos ψ_d, sin ψ_d,
# r0_d, r0_d'); STAGES = the four stages and the step's end
KIN_SIZE, STAGES = 13, 5

# ---- statuses; the offending value goes to mem[M_ERRVAL] (core.kernel_status words it)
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


def make_config(system: SystemModel, params: dict, member: int = 0) -> np.ndarray:
    """
    Return the configuration vector of a system and its validated parameters.

    ``member`` is the index whose noise stream the simulator draws (0 unless in an ensemble).
    """
    cfg = np.zeros(CFG_SIZE)
    cfg[C_TRIHEDRON] = FIXED if system.fixed_base else \
        TRIHEDRON_CODES[params['reference_trihedron']]
    cfg[C_NEED_DARBOUX] = 1.0 if system.needs_darboux and not system.fixed_base else 0.0
    cfg[C_FORM] = GYROCOMPASS if system.spin_law == 'gyrocompass' else SECOND_ORDER
    cfg[C_SPIN_LAW] = SPIN_CODES[system.spin_law]
    cfg[C_IDEAL] = IDEAL_CODES[system.ideal]
    cfg[C_A], cfg[C_LM_K], cfg[C_LM] = system.a, system.lm / system.k, system.lm
    cfg[C_RADIUS], cfg[C_GRAVITY] = params['earth_radius'], params['gravity']
    cfg[C_EARTH_RATE] = params['earth_rate']
    cfg[C_INV_RADIUS] = 1.0 / params['earth_radius']
    cfg[C_SPIN_RATE], cfg[C_TWO_H] = system.spin_rate, 2.0 * system.angular_momentum
    cfg[C_MAX_STEP] = params['max_step']
    cfg[C_ERROR:C_ERROR + 3] = params['initial_error']
    cfg[C_ERROR_RATE:C_ERROR_RATE + 3] = params['initial_error_rate']
    cfg[C_LAT0] = math.radians(params['initial_latitude'])
    cfg[C_LON0] = math.radians(params['initial_longitude'])
    torque = params['disturbance_torque']
    cfg[C_TORQUE], cfg[C_TORQUE + 1] = torque[0] / system.k, torque[1] / system.k
    cfg[C_DRIFT:C_DRIFT + 3] = params['drift_rate']
    cfg[C_ARW] = params['drift_noise_density']
    cfg[C_TORQUE_NOISE] = params['torque_noise_density'] / system.k
    cfg[C_BIAS_SIGMA] = params['drift_bias_sigma']
    cfg[C_BIAS_TIME] = params['drift_bias_time']
    cfg[C_SEED] = params['noise_seed']
    cfg[C_MEMBER] = member
    cfg[C_ERRORS] = 1.0 if any(cfg[C_TORQUE:C_BIAS_SIGMA + 1]) else 0.0
    return cfg


def new_memory() -> np.ndarray:
    """Return the memory of a fresh simulator: no sample yet."""
    return np.zeros(MEM_SIZE)
