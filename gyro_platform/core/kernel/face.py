"""
The kernel's face: a simulator's state built once, and the kernels' vectors read by name.

Outside :mod:`gyro_platform.core.kernel` nothing names a slot: a simulator's state (its
configuration and memory vectors, an output row) comes from :func:`new_state`, and the vectors
are read here by physical names (an output row's ``orientation``, ``tilt``, ``substeps``...,
the memory's applied-error ground truth, whether instrument errors are on).  :data:`ROW` is the
frozen table of the output fields' starts, for numba code that reads an output row (the CDR
encoders): its fields are ints, compile-time constants once bound to module-level names.
Status codes (not slots) are exported too; their words are in
:mod:`gyro_platform.core.kernel_status`.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from gyro_platform.core.kernel.error_registry import source_values
from gyro_platform.core.kernel.layout import (  # noqa: F401  (the statuses, re-exported)
    CONFIG, ERR_ACCELERATION, ERR_ANGULAR_MOMENTUM, ERR_FIX, ERR_NONFINITE, ERR_ORDER, ERR_POLE,
    ERR_SLOW, ERR_STEPS, ERR_TIME, ERR_VELOCITY, FINAL, FIXED, GYROCOMPASS, IDEAL_CODES, INFO,
    KIN_SIZE, MAX_INTERVAL_STEPS, MEMORY, NOISE_SIZE, OK, OUTPUT, SECOND_ORDER, SPIN_CODES,
    STAGES, STATE, SWITCH_SLOTS, TRIHEDRON_CODES)
from gyro_platform.core.parameters import validate_params
from gyro_platform.core.systems import build_system, SystemModel
import numpy as np

# the start of every output field by its name: ROW.orientation, ROW.tilt, ROW.step, ...
ROW = OUTPUT.starts('OutputRow')
# the configuration's switches: simulators that share them share their compiled branches
SWITCHES = tuple(slot.name for slot in SWITCH_SLOTS)
_SWITCH_INDEX = np.array([CONFIG.start[name] for name in SWITCHES])
_RESTART = MEMORY.start['seeded']     # a restart zeroes the memory before the errors' block


def make_config(system: SystemModel, params: dict, member: int = 0) -> np.ndarray:
    """
    Return the configuration vector of a system and its validated parameters.

    ``member`` is the index whose noise stream the simulator draws (0 unless in an ensemble).
    """
    errors, any_on = source_values(params, system)
    return CONFIG.pack({
        'trihedron': FIXED if system.fixed_base else
        TRIHEDRON_CODES[params['reference_trihedron']],
        'need_darboux': 1.0 if system.needs_darboux and not system.fixed_base else 0.0,
        'form': GYROCOMPASS if system.spin_law == 'gyrocompass' else SECOND_ORDER,
        'spin_law': SPIN_CODES[system.spin_law], 'ideal': IDEAL_CODES[system.ideal],
        'a': system.a, 'lm_k': system.lm / system.k, 'lm': system.lm,
        'radius': params['earth_radius'], 'gravity': params['gravity'],
        'earth_rate': params['earth_rate'], 'inv_radius': 1.0 / params['earth_radius'],
        'spin_rate': system.spin_rate, 'two_h': 2.0 * system.angular_momentum,
        'max_step': params['max_step'], 'error': params['initial_error'],
        'error_rate': params['initial_error_rate'],
        'lat0': math.radians(params['initial_latitude']),
        'lon0': math.radians(params['initial_longitude']),
        **errors, 'seed': params['noise_seed'], 'member': member,
        'errors': 1.0 if any_on else 0.0})


def new_memory() -> np.ndarray:
    """Return the memory of a fresh simulator: no sample yet."""
    return np.zeros(MEMORY.size)


def new_rows(count: int | None = None) -> np.ndarray:
    """Return a zeroed output row, or ``count`` of them."""
    return np.zeros(OUTPUT.size if count is None else (count, OUTPUT.size))


@dataclass
class KernelState:
    """
    What a simulator's kernels run on.

    Its parameters (validated), the system they make, the configuration and memory vectors,
    and an output row to fill.
    """

    params: dict
    system: SystemModel
    config: np.ndarray
    memory: np.ndarray
    row: np.ndarray


def new_state(params: dict | None, member: int = 0, validated: bool = False) -> KernelState:
    """
    Return the state of a fresh simulator of ``params`` (``member``: its noise stream).

    ``validated``: ``params`` were validated already (an ensemble's members).

    Raises
    ------
    ParameterError
        For an unknown parameter or an invalid value.

    """
    params = params if validated else validate_params(params)
    system = build_system(params)
    return KernelState(params, system, make_config(system, params, member), new_memory(),
                       new_rows())


# ---- the memory
def restart(memory: np.ndarray) -> None:
    """Forget the motion; the instrument errors' random streams go on."""
    memory[:_RESTART] = 0.0


def started(memory: np.ndarray) -> bool:
    """Whether the first interval is committed (the integrated state is valid)."""
    return bool(memory[MEMORY.start['started']] != 0.0)


def failed_value(memory: np.ndarray) -> float:
    """Return the value the last failed status refers to (kernel_status words it)."""
    return float(memory[MEMORY.start['errval']])


def integrated_state(memory: np.ndarray, gyrocompass: bool) -> np.ndarray:
    """
    Return a copy of the integrated state.

    [λ (4), λ' (4), ψ_free, φ, L] of C(4.10), or [λ (4), λ4, ψ_free, φ, L] of the
    gyrohorizoncompass; ψ_free, φ, L in rad.
    """
    y = memory[MEMORY.index('y')]
    if gyrocompass:
        return np.concatenate([y[:5], y[STATE.start['psi']:]])
    return y.copy()


def memory_field(memory: np.ndarray, name: str):
    """Return field ``name`` of a memory vector (a float, or a view of a wider field)."""
    return memory[MEMORY.index(name)]


def drift_bias(memory: np.ndarray) -> np.ndarray:
    """Return the current Gauss-Markov bias b (rad/s, 3): a view into the memory."""
    return memory[MEMORY.index('noise')][4:]  # after the generator's 4 words (kernel/drift.py)


# ---- the configuration
def errors_on(config: np.ndarray) -> bool:
    """Whether some instrument-error source is on."""
    return bool(config[CONFIG.start['errors']] != 0.0)


def switches(configs: np.ndarray) -> np.ndarray:
    """Return the values of the :data:`SWITCHES` of a configuration (or of (M, ...) of them)."""
    return configs[..., _SWITCH_INDEX]


def config_value(config: np.ndarray, name: str):
    """Return field ``name`` of a configuration (a float, or a view of a wider field)."""
    return config[CONFIG.index(name)]


# ---- output rows
def output(rows: np.ndarray, name: str) -> np.ndarray:
    """Return field ``name`` of an output row, or (N,) / (N, width) of (N, ...) rows: a view."""
    return rows[..., OUTPUT.index(name)]


_ROW_FIELDS = tuple((s.name, OUTPUT.start[s.name], OUTPUT.width[s.name]) for s in OUTPUT.slots)


def row_fields(row: np.ndarray) -> dict:
    """Return every field of one output row by name: floats, and copied arrays for vectors."""
    values = row.tolist()       # one conversion, then plain slicing: the streaming step's cost
    return {name: values[at] if width == 1 else np.array(values[at:at + width])
            for name, at, width in _ROW_FIELDS}


def field_indices(*names: str) -> np.ndarray:
    """Return the indices of the output fields ``names`` in a row, in that order."""
    return np.concatenate([np.arange(OUTPUT.start[n], OUTPUT.start[n] + OUTPUT.width[n])
                           for n in names])


# ---- an ensemble's buffers (kernel/batch.py)
def new_stage_kinematics(steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Return zeroed kinematics at the RK4 stages of ``steps`` steps, and the initial ones."""
    return np.zeros((steps, STAGES, KIN_SIZE)), np.zeros((2, KIN_SIZE))


def ensemble_buffers(chunks: int, chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """Return zeroed attitudes (chunks, 8, chunk) and noise states of chunks of members."""
    return (np.zeros((chunks, STATE.width['attitude'], chunk)),
            np.zeros((chunks, NOISE_SIZE, chunk)))


def new_info(count: int) -> np.ndarray:
    """Return zeroed track information of ``count`` samples of a block."""
    return np.zeros((count, INFO.size))


def info_field(info: np.ndarray, name: str) -> np.ndarray:
    """Return field ``name`` of a block's track information rows: a view."""
    return info[..., INFO.index(name)]


def new_finals(count: int) -> np.ndarray:
    """Return zeroed final outputs (orientation, error, tilt, error angles) of members."""
    return np.zeros((count, FINAL.size))


def final_field(final: np.ndarray, name: str) -> np.ndarray:
    """Return field ``name`` of members' final outputs: a view."""
    return final[..., FINAL.index(name)]
