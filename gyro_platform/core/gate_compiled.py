"""
Compiled twin of :class:`~gyro_platform.core.pipeline.SimulationPipeline`, over event arrays.

:class:`InputGate`'s policy (``input_gate.py``) and the pipeline's simulator step
(:func:`gyro_platform.core.compiled.step_sample`, the kernel ``Simulator.step`` calls) in one
``@njit`` loop over a batch of base-motion events, with the same counters, the same released
samples and the same states (``test/test_gate_compiled.py`` feeds random streams with every
anomaly through both).  Used by the bulk replay (:mod:`gyro_platform.bag.bulk`).

Events (arrays of one batch, in receive order): ``kind`` (:data:`VELOCITY`,
:data:`ACCELERATION`, :data:`FIX`, or :data:`OTHER` for a message the gate never sees),
``ns`` (int64 stamp, ns), ``t`` (float stamp, s: ``ns / 1e9`` correctly rounded, as
``stamp_to_seconds``), ``vals`` (n, 3): the vector (m/s, m/s²) or (lat, lon, -) in degrees.

Three details keep it identical, bit for bit, to the Python pipeline:

* the simulator step is :func:`gyro_platform.core.compiled.sample_step` itself, called, not
  inlined: inlined into this loop LLVM schedules it differently and results move by 1 ulp;

* ``|v| > max_speed`` uses ``np.linalg.norm``, i.e. BLAS ``ddot`` (fused multiply-adds on
  this machine), which differs from ``sqrt(x*x + y*y + z*z)`` in the last bit about one time in
  ten.  :meth:`CompiledPipeline.feed` computes the plain norm for every event and asks
  ``np.linalg.norm`` only about the (practically never seen) ones within 1e-15 of a limit.
* The output stamp of a sample is the node's (``gyro_platform.ros.node``: a dict from float
  stamp to the latest message's stamp): a velocity message whose float stamp equals the held
  sample's (a duplicate, or one rejected for its values) replaces the held sample's stamp.
"""
from __future__ import annotations

import math

from gyro_platform.core import compiled
from gyro_platform.core.compiled import sample_step
from gyro_platform.core.earth import POLAR_LIMIT_DEG
from gyro_platform.core.input_gate import _ACCEL_BUFFER, COUNTER_KEYS, GateLimits
from numba import njit
import numpy as np

jit = njit(cache=True, error_model='numpy')
jit_inline = njit(cache=True, error_model='numpy', inline='always')

OTHER, VELOCITY, ACCELERATION, FIX = 0, 1, 2, 3
# limit flags of an event: within the limit, above it, too close to tell without numpy's norm
WITHIN, ABOVE, AMBIGUOUS = 0, 1, 2
AMBIGUITY = 1e-15               # relative band around a limit resolved by np.linalg.norm

# ---- float state
F_LAST_T, F_P_T, F_P_V, F_P_A, F_FIX, F_SIM_T, F_SIZE = 0, 1, 2, 5, 8, 10, 11
# ---- integer state, counters from I_COUNT on (COUNTER_KEYS order, then rejected_kinematics)
I_HAS_LAST, I_PAIRING, I_PENDING, I_P_HAS_A, I_P_RESET, I_P_GAP, I_P_NS = range(7)
I_HAS_FIX, I_N_ACC, I_SIM_HAS_T, I_LAST_REJ, I_COUNT = 7, 8, 9, 10, 16
COUNTER_NAMES = COUNTER_KEYS + ('rejected_kinematics',)
(K_ACCEPTED, K_NONFINITE, K_SPEED, K_ACCELERATION, K_BACKWARDS, K_DUPLICATE, K_FIX, K_GAPS,
 K_RESETS, K_UNPAIRED, K_LATE, K_KINEMATICS) = range(I_COUNT, I_COUNT + len(COUNTER_NAMES))
I_SIZE = I_COUNT + len(COUNTER_NAMES)
ACC_CAPACITY = _ACCEL_BUFFER + 1
POLAR_LIMIT = POLAR_LIMIT_DEG


# =========================================================================== limits
@jit
def limit_flags(kind, vals, count, max_speed, max_acceleration, flags):
    """flags[i] = WITHIN / ABOVE / AMBIGUOUS for |vals[i]| against the event's limit."""
    for i in range(count):
        k = kind[i]
        if k != VELOCITY and k != ACCELERATION:
            flags[i] = WITHIN
            continue
        limit = max_speed if k == VELOCITY else max_acceleration
        x, y, z = vals[i, 0], vals[i, 1], vals[i, 2]
        norm = math.sqrt(x * x + y * y + z * z)
        if norm > limit * (1.0 + AMBIGUITY):
            flags[i] = ABOVE
        elif norm < limit * (1.0 - AMBIGUITY):
            flags[i] = WITHIN
        else:
            flags[i] = AMBIGUOUS   # includes NaN (decided, as in the gate, by isfinite first)


# =========================================================================== the gate
@jit_inline
def reject(gi, key):
    gi[key] += 1
    gi[I_LAST_REJ] = key


@jit_inline
def all_finite(vals, i):
    return (math.isfinite(vals[i, 0]) and math.isfinite(vals[i, 1])
            and math.isfinite(vals[i, 2]))


@jit_inline
def release(cfg, mem, y, mem0, gf, gi, t, ns, ve, vn, ae, an, has_a, reset, event, out, work,
            st_event, st_ns, st_out, k):
    """
    InputGate._finish + SimulationPipeline._run for one sample; returns the new state count.

    The state (``out`` of the kernel) goes to row k of st_out when the simulator takes it.
    """
    has_pos = gi[I_HAS_FIX] != 0
    lat, lon = gf[F_FIX], gf[F_FIX + 1]
    gi[I_HAS_FIX] = 0
    gi[K_ACCEPTED] += 1
    if reset:
        for j in range(mem.shape[0]):
            mem[j] = mem0[j]
        for j in range(y.shape[0]):
            y[j] = 0.0
        gi[I_SIM_HAS_T] = 0
    # Simulator.step's own input checks (ValueError -> rejected_kinematics)
    bad = has_pos and not abs(lat) <= POLAR_LIMIT
    bad = bad or (gi[I_SIM_HAS_T] != 0 and not t > gf[F_SIM_T])
    status = 1
    if not bad:
        status = sample_step(cfg, mem, y, t, ve, vn, has_a, ae, an, has_pos, lat, lon, out,
                             work)
    if status != 0:
        gi[K_ACCEPTED] -= 1
        gi[K_KINEMATICS] += 1
        gi[I_LAST_REJ] = K_KINEMATICS
        return k
    gf[F_SIM_T] = t
    gi[I_SIM_HAS_T] = 1
    st_event[k] = event
    st_ns[k] = ns
    for j in range(out.shape[0]):
        st_out[k, j] = out[j]
    return k + 1


@jit_inline
def release_pending(cfg, mem, y, mem0, gf, gi, event, out, work, st_event, st_ns, st_out, k):
    """Mirror InputGate._release_pending, always counted unpaired (as its default)."""
    if gi[I_PENDING] == 0:
        return k
    gi[I_PENDING] = 0
    gi[K_UNPAIRED] += 1
    return release(cfg, mem, y, mem0, gf, gi, gf[F_P_T], gi[I_P_NS], gf[F_P_V], gf[F_P_V + 1],
                   gf[F_P_A], gf[F_P_A + 1], gi[I_P_HAS_A] != 0, gi[I_P_RESET] != 0, event,
                   out, work, st_event, st_ns, st_out, k)


@jit
def run_events(cfg_vec, mem, y, mem0, limits, gf, gi, acc_t, acc_v, kind, ns, t, vals, flags,
               count, final, st_event, st_ns, st_out):
    """
    Events [0, count) through the gate and the simulator; ``final``: flush at the end.

    limits = (max_speed, max_acceleration, max_gap, reset_threshold).  State k released
    while handling event i gets st_event[k] = i (count for the final flush), st_ns[k] its
    stamp (ns) and st_out[k] the kernel's output vector (``compiled.O_*``).  The st_*
    arrays need 2 * count + 1 rows.  Returns the number of states.
    """
    cfg = cfg_vec
    out = np.empty(compiled.OUT_SIZE)
    work = np.empty((compiled.WORK_ROWS, compiled.WORK_WIDTH))
    max_gap, reset_threshold = limits[2], limits[3]
    k = 0
    for i in range(count):
        kd = kind[i]
        ti = t[i]
        if kd == VELOCITY:
            if gi[I_PENDING] != 0 and ti == gf[F_P_T]:
                gi[I_P_NS] = ns[i]         # the node's stamp dict: the latest message wins
            if not (math.isfinite(ti) and all_finite(vals, i)):
                reject(gi, K_NONFINITE)
                continue
            if flags[i] == ABOVE:
                reject(gi, K_SPEED)
                continue
            reset = False
            gap = False
            if gi[I_HAS_LAST] != 0:
                last = gf[F_LAST_T]
                if ti == last:
                    reject(gi, K_DUPLICATE)
                    continue
                if ti < last:
                    if last - ti <= reset_threshold:
                        reject(gi, K_BACKWARDS)
                        continue
                    k = release_pending(cfg, mem, y, mem0, gf, gi, i, out, work, st_event,
                                        st_ns, st_out, k)
                    reset = True
                    gi[K_RESETS] += 1
                    gi[I_N_ACC] = 0
                    gi[I_LAST_REJ] = K_RESETS
                elif ti - last > max_gap:
                    gap = True
                    gi[K_GAPS] += 1
            k = release_pending(cfg, mem, y, mem0, gf, gi, i, out, work, st_event, st_ns,
                                st_out, k)
            gf[F_LAST_T] = ti
            gi[I_HAS_LAST] = 1
            found = -1
            for j in range(gi[I_N_ACC]):
                if acc_t[j] == ti:
                    found = j
                    break
            if found >= 0:
                ae, an = acc_v[found, 0], acc_v[found, 1]
                n_acc = gi[I_N_ACC]
                for j in range(found, n_acc - 1):   # OrderedDict.pop: keep the order
                    acc_t[j] = acc_t[j + 1]
                    acc_v[j, 0], acc_v[j, 1], acc_v[j, 2] = (acc_v[j + 1, 0], acc_v[j + 1, 1],
                                                             acc_v[j + 1, 2])
                gi[I_N_ACC] = n_acc - 1
                k = release(cfg, mem, y, mem0, gf, gi, ti, ns[i], vals[i, 0], vals[i, 1], ae,
                            an, True, reset, i, out, work, st_event, st_ns, st_out, k)
            elif gi[I_PAIRING] != 0:
                gi[I_PENDING] = 1
                gf[F_P_T] = ti
                gi[I_P_NS] = ns[i]
                gf[F_P_V], gf[F_P_V + 1], gf[F_P_V + 2] = vals[i, 0], vals[i, 1], vals[i, 2]
                gi[I_P_HAS_A] = 0
                gi[I_P_RESET] = 1 if reset else 0
                gi[I_P_GAP] = 1 if gap else 0
            else:
                k = release(cfg, mem, y, mem0, gf, gi, ti, ns[i], vals[i, 0], vals[i, 1], 0.0,
                            0.0, False, reset, i, out, work, st_event, st_ns, st_out, k)
        elif kd == ACCELERATION:
            if not (math.isfinite(ti) and all_finite(vals, i)):
                reject(gi, K_NONFINITE)
                continue
            if flags[i] == ABOVE:
                reject(gi, K_ACCELERATION)
                continue
            gi[I_PAIRING] = 1
            if gi[I_PENDING] != 0 and gf[F_P_T] == ti:
                gi[I_PENDING] = 0
                k = release(cfg, mem, y, mem0, gf, gi, ti, gi[I_P_NS], gf[F_P_V],
                            gf[F_P_V + 1], vals[i, 0], vals[i, 1], True,
                            gi[I_P_RESET] != 0, i, out, work, st_event, st_ns, st_out, k)
                continue
            if gi[I_HAS_LAST] != 0 and ti <= gf[F_LAST_T]:
                gi[K_LATE] += 1
                continue
            n_acc = gi[I_N_ACC]
            slot = n_acc
            for j in range(n_acc):
                if acc_t[j] == ti:   # OrderedDict assignment: new value, same place
                    slot = j
                    break
            acc_t[slot] = ti
            acc_v[slot, 0], acc_v[slot, 1], acc_v[slot, 2] = vals[i, 0], vals[i, 1], vals[i, 2]
            if slot == n_acc:
                n_acc += 1
                if n_acc > ACC_CAPACITY - 1:   # drop the oldest
                    for j in range(n_acc - 1):
                        acc_t[j] = acc_t[j + 1]
                        acc_v[j, 0], acc_v[j, 1], acc_v[j, 2] = (acc_v[j + 1, 0],
                                                                 acc_v[j + 1, 1],
                                                                 acc_v[j + 1, 2])
                    n_acc -= 1
                gi[I_N_ACC] = n_acc
        elif kd == FIX:
            lat, lon = vals[i, 0], vals[i, 1]
            if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90.0):
                reject(gi, K_FIX)
                continue
            gi[I_HAS_FIX] = 1
            gf[F_FIX], gf[F_FIX + 1] = lat, lon
    if final:
        k = release_pending(cfg, mem, y, mem0, gf, gi, count, out, work, st_event, st_ns,
                            st_out, k)
    return k


# =========================================================================== Python side
class CompiledPipeline:
    """
    The state of one compiled gate + simulator; :meth:`feed` runs a batch of events.

    Parameters
    ----------
    simulator
        A :class:`~gyro_platform.core.simulator.Simulator` with the compiled backend (fresh);
        its kernel state (``_cfg``, ``_mem``, ``_y``) is advanced in place.
    limits
        The gate's :class:`GateLimits`.

    """

    def __init__(self, simulator, limits: GateLimits = GateLimits()):
        if simulator.backend != 'compiled':
            raise ValueError('CompiledPipeline needs a Simulator with the compiled backend')
        self.simulator = simulator
        self.limits = limits
        self._limits = np.array([limits.max_speed, limits.max_acceleration, limits.max_gap,
                                 limits.reset_threshold], dtype=float)
        self._mem0 = compiled.new_memory(simulator.params)
        self._gf = np.zeros(F_SIZE)
        self._gi = np.zeros(I_SIZE, dtype=np.int64)
        self._acc_t = np.zeros(ACC_CAPACITY)
        self._acc_v = np.zeros((ACC_CAPACITY, 3))

    @property
    def counters(self) -> dict:
        """Return the gate's counters plus ``rejected_kinematics`` (as ``SimulationPipeline``)."""
        return {name: int(self._gi[I_COUNT + j]) for j, name in enumerate(COUNTER_NAMES)}

    def flags(self, kind: np.ndarray, vals: np.ndarray, count: int) -> np.ndarray:
        """Limit flags of the events, decided exactly as the gate's ``np.linalg.norm``."""
        flags = np.empty(count, dtype=np.int8)
        limit_flags(kind, vals, count, self.limits.max_speed, self.limits.max_acceleration,
                    flags)
        for i in np.flatnonzero(flags == AMBIGUOUS):
            limit = self.limits.max_speed if kind[i] == VELOCITY else self.limits.max_acceleration
            flags[i] = ABOVE if float(np.linalg.norm(vals[i])) > limit else WITHIN
        return flags

    def feed(self, kind: np.ndarray, ns: np.ndarray, t: np.ndarray, vals: np.ndarray,
             count: int | None = None, final: bool = False):
        """
        Run events [0, count); returns (state count, st_event, st_ns, st_out) views.

        ``st_out`` rows are the kernel's output vectors: ``compiled.O_T``, ``O_ORI`` (w, x,
        y, z), ``O_ERR``, ``O_TILT``, ``O_ANG`` (3), ``O_LAT``, ``O_LON`` (deg), ``O_NORM``,
        ``O_N``, ``O_H``.
        """
        count = len(kind) if count is None else count
        flags = self.flags(kind, vals, count)
        rows = 2 * count + 1
        st_event = np.empty(rows, dtype=np.int64)
        st_ns = np.empty(rows, dtype=np.int64)
        st_out = np.empty((rows, compiled.OUT_SIZE))
        sim = self.simulator
        n = run_events(sim._cfg, sim._mem, sim._y, self._mem0, self._limits, self._gf,
                       self._gi, self._acc_t, self._acc_v, kind, ns, t, vals, flags, count,
                       final, st_event, st_ns, st_out)
        return n, st_event[:n], st_ns[:n], st_out[:n]


def warm() -> None:
    """Compile (or load from the cache) the kernels of this module."""
    from gyro_platform.core.simulator import Simulator
    pipe = CompiledPipeline(Simulator({}, backend='compiled'))
    kind = np.array([VELOCITY, ACCELERATION, FIX, OTHER, VELOCITY], dtype=np.int8)
    ns = np.arange(5, dtype=np.int64) * 10_000_000
    vals = np.array([[10.0, 1.0, 0.0]] * 5)
    pipe.feed(kind, ns, ns / 1e9, vals, final=True)
