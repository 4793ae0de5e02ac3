"""
The input gate's compiled state machine: events in, simulator samples out (:mod:`..gate`).

:func:`run_events` takes a batch of events (kind, stamp, three values) through the gate's
policy (docs and the Python face: :mod:`gyro_platform.core.gate`) and the simulator step,
on the gate's integer and float state vectors (G_* and F_* slots) and a simulator's kernel
state (:func:`.face.new_state`).  :class:`MachineState` makes and reads those vectors by name.
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.layout import (C_RADIUS, ERR_NONFINITE, LATITUDE_LIMIT_DEG, M_COUNT,
                                              M_ERRVAL, M_SEEDED, O_LAT, O_LON, OK, OUT_SIZE)
from gyro_platform.core.kernel.step import checked_step, config_tuple
from gyro_platform.jit import jit, jit_inline
import numpy as np

# event kinds; FIX values are (latitude, longitude, NavSatStatus.status); BAD_ORIENTATION: a
# velocity message (Odometry) whose orientation is unusable, values (its norm, 0, 0); BAD_FRAME:
# a velocity or acceleration in a frame the decoder does not take, values (0, 0, 0)
OTHER, VELOCITY, ACCELERATION, FIX, BAD_ORIENTATION, BAD_FRAME = 0, 1, 2, 3, 4, 5
STATUS_NO_FIX = -1            # sensor_msgs/NavSatStatus.STATUS_NO_FIX: the fix is ignored
NS_PER_S = 1_000_000_000
ACCEL_BUFFER = 64             # accelerations waiting for their velocity
# an Odometry orientation q is used when | |q| - 1 | <= this (then normalised), else the message
# is a BAD_ORIENTATION event: the rule the decoders apply (gyro_platform.wire.cdr)
QUATERNION_TOLERANCE = 1e-3

FIX_BUFFER = 16               # fixes waiting for the velocity sample of their stamp
# auto max_gap (max_gap = 0): a step longer than GAP_FACTOR nominal intervals (at least one
# sample missing), and never shorter than GAP_FLOOR_S
GAP_FACTOR, GAP_FLOOR_S = 1.5, 1.0
VERTICAL_SPEED_LIMIT = 0.5    # m/s: |v_up| above it counts as vertical motion the model drops

COUNTERS = ('accepted', 'rejected_nonfinite', 'rejected_speed', 'rejected_acceleration',
            'rejected_backwards', 'rejected_duplicate', 'rejected_fix', 'rejected_kinematics',
            'gaps', 'resets', 'unpaired', 'late_acceleration', 'unmatched_acceleration',
            'no_fix', 'rejected_stamp', 'rejected_orientation', 'fixes', 'stale_fix',
            'implausible_acceleration', 'implausible_fix', 'vertical_motion', 'rejected_frame')
(K_ACCEPTED, K_NONFINITE, K_SPEED, K_ACCELERATION, K_BACKWARDS, K_DUPLICATE, K_FIX,
 K_KINEMATICS, K_GAPS, K_RESETS, K_UNPAIRED, K_LATE, K_UNMATCHED, K_NO_FIX,
 K_STAMP, K_ORIENTATION, K_FIXES, K_STALE_FIX, K_IMPLAUSIBLE_ACCELERATION,
 K_IMPLAUSIBLE_FIX, K_VERTICAL, K_FRAME) = range(22)
STEP_WINDOW = 64     # the recent velocity steps the coarse nominal interval comes from
REJECTIONS = ('rejected_nonfinite', 'rejected_speed', 'rejected_acceleration',
              'rejected_backwards', 'rejected_duplicate', 'rejected_fix', 'rejected_kinematics',
              'rejected_stamp', 'rejected_orientation', 'rejected_frame')

# ---- why the last message was refused (or the simulation restarted): G_WHY codes
(WHY_NONE, WHY_NONFINITE_VELOCITY, WHY_NONFINITE_ACCELERATION, WHY_SPEED,
 WHY_ACCELERATION) = range(5)
WHY_BACKWARDS, WHY_DUPLICATE, WHY_FIX, WHY_KINEMATICS, WHY_LOOP, WHY_JUMP = range(5, 11)
WHY_STAMP, WHY_ORIENTATION, WHY_FRAME = 11, 12, 13
# ---- the last notice (counted, not refused): G_NOTE codes
NOTE_NONE, NOTE_STALE_FIX, NOTE_ACCELERATION, NOTE_FIX_JUMP, NOTE_FIX_SPEED = range(5)

# ---- integer state
(G_HAS_LAST, G_LAST_NS, G_PAIRING, G_PENDING, G_P_NS, G_P_RESET, G_SPARE, G_N_ACC,
 G_ORIGIN_NS, G_WHY, G_WHY_NS, G_WHY_STATUS, G_GAP_NS, G_RESET_NS, G_BRIDGE_NS,
 G_EVENTS) = range(16)
# the stamps' steps: the coarse nominal, the steps noted, the current segment (its span, its
# steps, the sum and count of its single steps), the missing samples of finished segments
(G_COARSE, G_N_NOTED, G_SPAN, G_SEG_STEPS, G_ONE_SUM, G_ONE_N, G_MISSING_DONE) = range(16, 23)
G_GIVEN_NS = 23      # the nominal step of input_rate (ns), 0: estimated
# the velocity before the last one; the fixes buffered, the held velocity's fix (and its stamp)
G_HAS_PREV, G_PREV_NS, G_N_FIX, G_P_HAS_FIX, G_P_FIX_NS = 24, 25, 26, 27, 28
# velocities rejected after the last accepted one (they arrived: not missing), the last one's
# stamp, and those of the current segment
G_REJ_OPEN, G_HAS_REJ, G_REJ_NS, G_SEG_REJ = 29, 30, 31, 32
G_NOTE, G_NOTE_NS = 33, 34                    # the last notice: its code and stamp
G_FAILED, G_FAIL_NS, G_FAIL_EVENT = 35, 36, 37    # a non-finite state stopped the gate
G_HAS_LAST_FIX, G_LAST_FIX_NS, G_HAS_STATE, G_STATE_NS = 38, 39, 40, 41
G_COUNT = 42
G_ACC_NS = G_COUNT + len(COUNTERS)
G_FIX_NS = G_ACC_NS + ACCEL_BUFFER    # the buffered fixes' stamps, in arrival order
G_STEPS = G_FIX_NS + FIX_BUFFER       # the last STEP_WINDOW steps, a ring
G_SIZE = G_STEPS + STEP_WINDOW
# ---- float state
F_MAX_SPEED, F_MAX_ACCEL, F_P_V, F_FIX, F_WHY_VALUE = 0, 1, 2, 5, 7
F_IMPLIED, F_LAST_V, F_NOTE_VALUE, F_MAX_VUP, F_LAST_FIX, F_STATE_POS = 8, 9, 12, 13, 14, 16
F_ACC = 18
F_FIXES = F_ACC + 3 * ACCEL_BUFFER    # the buffered fixes (latitude, longitude), degrees
F_SIZE = F_FIXES + 2 * FIX_BUFFER


# =========================================================================== the kernel
@jit_inline
def _refuse(gi, gf, counter, why, ns, value):
    gi[G_COUNT + counter] += 1
    gi[G_WHY], gi[G_WHY_NS], gf[F_WHY_VALUE] = why, ns, value
    gi[G_EVENTS] += 1


@jit_inline
def _notice(gi, gf, counter, note, ns, value):
    """Count a message taken but doubtful (or a fix no sample took): said, not refused."""
    gi[G_COUNT + counter] += 1
    gi[G_NOTE], gi[G_NOTE_NS], gf[F_NOTE_VALUE] = note, ns, value
    gi[G_EVENTS] += 1


@jit_inline
def _distance(radius, lat1, lon1, lat2, lon2):
    """Great-circle distance (m) between two points in degrees on the sphere (haversine)."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    sp = math.sin(0.5 * (p2 - p1))
    sl = math.sin(0.5 * math.radians(lon2 - lon1))
    h = sp * sp + math.cos(p1) * math.cos(p2) * sl * sl
    return 2.0 * radius * math.asin(math.sqrt(min(1.0, h)))


@jit_inline
def _check_fix(cfg, gi, gf, ns, lat, lon):
    """
    Count a fix that implies a speed above max_speed (implausible_fix).

    From the previous fix applied, and from the position of the previous state (dead-reckoned
    or fixed): a jump the base cannot have made.
    """
    radius = cfg[C_RADIUS]
    jump = speed = 0.0
    if gi[G_HAS_STATE] != 0 and ns > gi[G_STATE_NS]:
        jump = _distance(radius, gf[F_STATE_POS], gf[F_STATE_POS + 1], lat, lon) / (
            (ns - gi[G_STATE_NS]) / 1e9)
    if gi[G_HAS_LAST_FIX] != 0 and ns > gi[G_LAST_FIX_NS]:
        speed = _distance(radius, gf[F_LAST_FIX], gf[F_LAST_FIX + 1], lat, lon) / (
            (ns - gi[G_LAST_FIX_NS]) / 1e9)
    if jump > gf[F_MAX_SPEED]:
        _notice(gi, gf, K_IMPLAUSIBLE_FIX, NOTE_FIX_JUMP, ns, jump)
    elif speed > gf[F_MAX_SPEED]:
        _notice(gi, gf, K_IMPLAUSIBLE_FIX, NOTE_FIX_SPEED, ns, speed)
    gi[G_HAS_LAST_FIX], gi[G_LAST_FIX_NS] = 1, ns
    gf[F_LAST_FIX], gf[F_LAST_FIX + 1] = lat, lon


@jit_inline
def _release(cfg, mem, gi, gf, ns, ve, vn, vu, has_a, ae, an, au, reset, has_pos, lat, lon,
             event, out, st_event, st_ns, st_out, k):
    """Give one sample to the simulator; its state goes to row k.  Returns the state count."""
    if reset:                   # the instrument errors' block stays: the noise stream goes on
        for j in range(M_SEEDED):
            mem[j] = 0.0
    if mem[M_COUNT] == 0.0:  # the first sample after a (re)start: the time origin
        gi[G_ORIGIN_NS] = ns
        gi[G_HAS_STATE] = gi[G_HAS_LAST_FIX] = 0
    if has_pos:
        _check_fix(cfg, gi, gf, ns, lat, lon)
    t = (ns - gi[G_ORIGIN_NS]) / 1e9
    st = checked_step(cfg, mem, t, ve, vn, vu, has_a, ae, an, au, has_pos, lat, lon, out)
    if st == ERR_NONFINITE:     # the model broke down: stop, never publish NaN
        gi[G_FAILED], gi[G_FAIL_NS], gi[G_FAIL_EVENT] = 1, ns, event
        return k
    if st != OK:
        _refuse(gi, gf, K_KINEMATICS, WHY_KINEMATICS, ns, mem[M_ERRVAL])
        gi[G_WHY_STATUS] = st
        return k
    gi[G_COUNT + K_ACCEPTED] += 1
    gi[G_HAS_STATE], gi[G_STATE_NS] = 1, ns
    gf[F_STATE_POS], gf[F_STATE_POS + 1] = out[O_LAT], out[O_LON]
    st_event[k], st_ns[k] = event, ns
    for j in range(OUT_SIZE):
        st_out[k, j] = out[j]
    return k + 1


@jit_inline
def _release_pending(cfg, mem, gi, gf, has_a, ae, an, au, event, out, st_event, st_ns,
                     st_out, k):
    """
    Release the held velocity, paired with (ae, an, au) or unpaired (counted).

    ``has_a`` must not be a constant at the call: numba would compile another copy of the
    simulator step for each literal True and False.
    """
    if gi[G_PENDING] == 0:
        return k
    gi[G_PENDING] = 0
    if not has_a:
        gi[G_COUNT + K_UNPAIRED] += 1
    return _release(cfg, mem, gi, gf, gi[G_P_NS], gf[F_P_V], gf[F_P_V + 1], gf[F_P_V + 2],
                    has_a, ae, an, au, gi[G_P_RESET] != 0, gi[G_P_HAS_FIX] != 0, gf[F_FIX],
                    gf[F_FIX + 1], event, out, st_event, st_ns, st_out, k)


@jit_inline
def _drop_acceleration(gi, gf, j):
    """Remove buffered acceleration j; the others keep their arrival order."""
    n_acc = gi[G_N_ACC]
    for i in range(j, n_acc - 1):
        gi[G_ACC_NS + i] = gi[G_ACC_NS + i + 1]
        for q in range(3):
            gf[F_ACC + 3 * i + q] = gf[F_ACC + 3 * i + 3 + q]
    gi[G_N_ACC] = n_acc - 1


@jit_inline
def _drop_fix(gi, gf, j):
    """Remove buffered fix j; the others keep their arrival order."""
    n_fix = gi[G_N_FIX]
    for i in range(j, n_fix - 1):
        gi[G_FIX_NS + i] = gi[G_FIX_NS + i + 1]
        gf[F_FIXES + 2 * i], gf[F_FIXES + 2 * i + 1] = (gf[F_FIXES + 2 * i + 2],
                                                        gf[F_FIXES + 2 * i + 3])
    gi[G_N_FIX] = n_fix - 1


@jit_inline
def _gap_ns(gi):
    """
    Return the step (ns) beyond which a step is a gap: max_gap, or auto (max_gap = 0).

    Auto: GAP_FACTOR nominal intervals (input_rate's, else the estimate: the mean single step,
    else the coarse nominal), at least GAP_FLOOR_S; none while no nominal is known yet.
    """
    if gi[G_GAP_NS] > 0:
        return gi[G_GAP_NS]
    if gi[G_GIVEN_NS] > 0:
        nominal = float(gi[G_GIVEN_NS])
    elif gi[G_ONE_N] > 0:
        nominal = gi[G_ONE_SUM] / gi[G_ONE_N]
    elif gi[G_COARSE] > 0:
        nominal = float(gi[G_COARSE])
    else:
        return np.int64(9223372036854775807)
    return max(np.int64(GAP_FLOOR_S * NS_PER_S), np.int64(math.floor(GAP_FACTOR * nominal)))


@jit_inline
def _take_fix(gi, gf, s):
    """
    Take the fix of the velocity sample at stamp s: the buffered one latest at or before s.

    It applies if s is at most the gap threshold after it; every other fix stamped <= s is
    stale (counted).  Returns (has_pos, latitude, longitude, the fix's stamp).
    """
    window = _gap_ns(gi)
    best = -1
    for j in range(gi[G_N_FIX]):
        f = gi[G_FIX_NS + j]
        if f <= s and (best < 0 or f >= gi[G_FIX_NS + best]):
            best = j
    if best < 0:
        return False, 0.0, 0.0, s
    lat, lon, at = gf[F_FIXES + 2 * best], gf[F_FIXES + 2 * best + 1], gi[G_FIX_NS + best]
    has_pos = s - at <= window
    j = 0
    while j < gi[G_N_FIX]:
        f = gi[G_FIX_NS + j]
        if f <= s:
            if not (has_pos and j == best):
                _notice(gi, gf, K_STALE_FIX, NOTE_STALE_FIX, f, (s - f) / 1e9)
            _drop_fix(gi, gf, j)
            if j < best:
                best -= 1
            elif j == best:
                best = -1
        else:
            j += 1
    return has_pos, lat, lon, at


@jit_inline
def _coarse_nominal(gi, count):
    """
    Find the smallest cluster of steps (three or more within 20 %) among the last ``count``.

    (its middle value, whether it is tight: within 5 %); (the median, False) when there is no
    cluster.
    """
    window = np.empty(STEP_WINDOW, dtype=np.int64)
    for i in range(count):          # insertion sort
        v = gi[G_STEPS + i]
        j = i
        while j > 0 and window[j - 1] > v:
            window[j] = window[j - 1]
            j -= 1
        window[j] = v
    for i in range(count):
        j = i
        while j + 1 < count and 5 * window[j + 1] <= 6 * window[i]:
            j += 1
        if j - i >= 2:
            return window[(i + j) // 2], 20 * window[j] <= 21 * window[i]
    return window[count // 2], False


@jit_inline
def _fold_segment(gi):
    """Close the current segment of steps: its missing samples join those already counted."""
    if gi[G_ONE_N] > 0:
        nominal = gi[G_ONE_SUM] / gi[G_ONE_N]
        gi[G_MISSING_DONE] += max(0, int(math.floor(gi[G_SPAN] / nominal + 0.5))
                                  - gi[G_SEG_STEPS] - gi[G_SEG_REJ])
    gi[G_SPAN] = gi[G_SEG_STEPS] = gi[G_ONE_SUM] = gi[G_ONE_N] = gi[G_SEG_REJ] = 0


@jit_inline
def _rejected_velocity(gi, s):
    """Note a velocity refused for its values: it arrived, its stamp is no hole (missing)."""
    if gi[G_HAS_LAST] != 0 and s > gi[G_LAST_NS] and (gi[G_HAS_REJ] == 0
                                                      or s != gi[G_REJ_NS]):
        gi[G_REJ_OPEN] += 1
        gi[G_HAS_REJ], gi[G_REJ_NS] = 1, s


@jit_inline
def _note_step(gi, d, s):
    """Add a velocity step of d ns (to stamp s) to the span of the stream and its nominal."""
    if gi[G_HAS_REJ] != 0 and gi[G_REJ_NS] == s:    # refused, then sent again good
        gi[G_REJ_OPEN] -= 1
    gi[G_SEG_REJ] += gi[G_REJ_OPEN]
    gi[G_REJ_OPEN] = gi[G_HAS_REJ] = 0
    n = gi[G_N_NOTED]
    gi[G_STEPS + n % STEP_WINDOW] = d
    gi[G_N_NOTED] = n = n + 1
    gi[G_SPAN] += d
    gi[G_SEG_STEPS] += 1
    if gi[G_GIVEN_NS] > 0:          # input_rate: the nominal step is known
        gi[G_ONE_SUM] += gi[G_GIVEN_NS]
        gi[G_ONE_N] += 1
        return
    c = gi[G_COARSE]
    if c > 0 and c <= 2 * d <= 3 * c:
        gi[G_ONE_SUM] += d
        gi[G_ONE_N] += 1
    if n == 4 or n == 8 or n % 16 == 0:
        new, tight = _coarse_nominal(gi, min(n, STEP_WINDOW))
        if c > 0 and 5 * new > 6 * c:     # slower by > 20 %
            if not tight:       # spread steps: what an overflowing queue lets through
                return
            _fold_segment(gi)   # a new rate, a new segment
            c = 0
        elif c > 0 and 5 * new < 4 * c:   # faster by > 20 %: the old one was a multiple
            c = 0
        gi[G_COARSE] = new
        if c == 0:                  # a new coarse nominal: its single steps in the window
            gi[G_ONE_SUM] = gi[G_ONE_N] = 0
            for i in range(min(n, STEP_WINDOW, gi[G_SEG_STEPS])):
                v = gi[G_STEPS + (n - 1 - i) % STEP_WINDOW]
                if new <= 2 * v <= 3 * new:
                    gi[G_ONE_SUM] += v
                    gi[G_ONE_N] += 1


@jit_inline
def _restart(gi, gf, why, ns, seconds):
    _fold_segment(gi)
    gi[G_REJ_OPEN] = gi[G_HAS_REJ] = 0
    gi[G_COUNT + K_RESETS] += 1
    gi[G_N_ACC] = 0
    while gi[G_N_FIX] > 0:         # fixes of the old time line: no sample will take them
        f = gi[G_FIX_NS]
        _notice(gi, gf, K_STALE_FIX, NOTE_STALE_FIX, f, 0.0)
        _drop_fix(gi, gf, 0)
    gi[G_WHY], gi[G_WHY_NS], gf[F_WHY_VALUE] = why, ns, seconds
    gi[G_EVENTS] += 1


@jit
def run_events(cfg_vec, mem, gi, gf, kind, ns, vals, count, final, st_event, st_ns, st_out):
    """
    Events [0, count) through the gate and the simulator; ``final``: flush at the end.

    State k released while handling event i gets st_event[k] = i (count for the final
    flush), st_ns[k] its stamp (ns) and st_out[k] the simulator's output vector.  The st_*
    arrays need 2 * count + 1 rows.  Returns the number of states.  A state that became
    non-finite stops the gate (G_FAILED; nothing more is taken).
    """
    cfg = config_tuple(cfg_vec)
    out = np.empty(OUT_SIZE)
    k = count * 0           # not the constant 0: see _release_pending
    for i in range(count):
        if gi[G_FAILED] != 0:
            return k
        kd = kind[i]
        s = ns[i]
        x, y, z = vals[i, 0], vals[i, 1], vals[i, 2]
        if s < 0 and (kd == VELOCITY or kd == ACCELERATION or kd == FIX
                      or kd == BAD_ORIENTATION or kd == BAD_FRAME):
            _refuse(gi, gf, K_STAMP, WHY_STAMP, s, s / 1e9)    # before 1970: no bag holds it
            continue
        if kd == BAD_ORIENTATION:
            _rejected_velocity(gi, s)
            _refuse(gi, gf, K_ORIENTATION, WHY_ORIENTATION, s, x)
            continue
        if kd == BAD_FRAME:
            _refuse(gi, gf, K_FRAME, WHY_FRAME, s, 0.0)
            continue
        if kd == VELOCITY:
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
                _rejected_velocity(gi, s)
                _refuse(gi, gf, K_NONFINITE, WHY_NONFINITE_VELOCITY, s, 0.0)
                continue
            speed = math.sqrt(x * x + y * y + z * z)
            if speed > gf[F_MAX_SPEED]:
                _rejected_velocity(gi, s)
                _refuse(gi, gf, K_SPEED, WHY_SPEED, s, speed)
                continue
            reset = False
            if gi[G_HAS_LAST] != 0:
                d = s - gi[G_LAST_NS]
                if d == 0:
                    _refuse(gi, gf, K_DUPLICATE, WHY_DUPLICATE, s, 0.0)
                    continue
                if d < 0 and -d <= gi[G_RESET_NS]:
                    _refuse(gi, gf, K_BACKWARDS, WHY_BACKWARDS, s, -d / 1e9)
                    continue
                if d < 0 or d > gi[G_BRIDGE_NS]:
                    k = _release_pending(cfg, mem, gi, gf, kd == ACCELERATION, x, y, z, i, out,
                                         st_event, st_ns, st_out, k)
                    _restart(gi, gf, WHY_LOOP if d < 0 else WHY_JUMP, s, abs(d) / 1e9)
                    reset = True
                else:
                    if d > _gap_ns(gi):
                        gi[G_COUNT + K_GAPS] += 1
                        gi[G_EVENTS] += 1
                    dv = math.sqrt((x - gf[F_LAST_V]) ** 2 + (y - gf[F_LAST_V + 1]) ** 2
                                   + (z - gf[F_LAST_V + 2]) ** 2) / (d / 1e9)
                    if dv > gf[F_IMPLIED]:      # a glitch, or a quantised speed
                        _notice(gi, gf, K_IMPLAUSIBLE_ACCELERATION, NOTE_ACCELERATION, s, dv)
                    _note_step(gi, d, s)
            if abs(z) > VERTICAL_SPEED_LIMIT:
                gi[G_COUNT + K_VERTICAL] += 1
            gf[F_MAX_VUP] = max(gf[F_MAX_VUP], abs(z))
            k = _release_pending(cfg, mem, gi, gf, kd == ACCELERATION, x, y, z, i, out,
                                 st_event, st_ns, st_out, k)     # unpaired: kd is VELOCITY
            if gi[G_FAILED] != 0:
                return k
            gi[G_HAS_PREV], gi[G_PREV_NS] = (0 if reset else gi[G_HAS_LAST]), gi[G_LAST_NS]
            gi[G_LAST_NS], gi[G_HAS_LAST] = s, 1
            gf[F_LAST_V], gf[F_LAST_V + 1], gf[F_LAST_V + 2] = x, y, z
            has_pos, lat, lon, fix_ns = _take_fix(gi, gf, s)
            found = -1
            for j in range(gi[G_N_ACC]):
                if gi[G_ACC_NS + j] == s:
                    found = j
                    break
            ae = an = au = 0.0
            if found >= 0:
                a = F_ACC + 3 * found
                ae, an, au = gf[a], gf[a + 1], gf[a + 2]
                _drop_acceleration(gi, gf, found)
            if found < 0 and gi[G_PAIRING] != 0:
                gi[G_PENDING], gi[G_P_NS], gi[G_P_RESET] = 1, s, 1 if reset else 0
                gf[F_P_V], gf[F_P_V + 1], gf[F_P_V + 2] = x, y, z
                gi[G_P_HAS_FIX], gi[G_P_FIX_NS] = (1 if has_pos else 0), fix_ns
                gf[F_FIX], gf[F_FIX + 1] = lat, lon
            else:
                k = _release(cfg, mem, gi, gf, s, x, y, z, found >= 0, ae, an, au, reset,
                             has_pos, lat, lon, i, out, st_event, st_ns, st_out, k)
        elif kd == ACCELERATION:
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
                _refuse(gi, gf, K_NONFINITE, WHY_NONFINITE_ACCELERATION, s, 0.0)
                continue
            size = math.sqrt(x * x + y * y + z * z)
            if size > gf[F_MAX_ACCEL]:
                _refuse(gi, gf, K_ACCELERATION, WHY_ACCELERATION, s, size)
                continue
            gi[G_PAIRING] = 1
            if gi[G_PENDING] != 0 and gi[G_P_NS] == s:
                k = _release_pending(cfg, mem, gi, gf, kd == ACCELERATION, x, y, z, i, out,
                                     st_event, st_ns, st_out, k)     # paired: kd is it
                continue
            if gi[G_HAS_LAST] != 0 and s <= gi[G_LAST_NS]:
                gi[G_COUNT + K_LATE] += 1   # its velocity has gone on without it
                continue
            n_acc = gi[G_N_ACC]
            slot = n_acc
            for j in range(n_acc):
                if gi[G_ACC_NS + j] == s:   # the same stamp again: the newer value
                    slot = j
                    break
            if slot == ACCEL_BUFFER:        # full: drop the oldest
                gi[G_COUNT + K_UNMATCHED] += 1
                _drop_acceleration(gi, gf, 0)
                slot = n_acc - 1
            gi[G_N_ACC] = max(gi[G_N_ACC], slot + 1)
            gi[G_ACC_NS + slot] = s
            gf[F_ACC + 3 * slot], gf[F_ACC + 3 * slot + 1], gf[F_ACC + 3 * slot + 2] = x, y, z
        elif kd == FIX:
            if z == STATUS_NO_FIX:
                gi[G_COUNT + K_NO_FIX] += 1
                continue
            if not (math.isfinite(y) and abs(x) <= LATITUDE_LIMIT_DEG):
                _refuse(gi, gf, K_FIX, WHY_FIX, s, x)
                continue
            gi[G_COUNT + K_FIXES] += 1          # taken: it waits for its sample, or is stale
            if gi[G_HAS_LAST] != 0 and s <= gi[G_LAST_NS]:
                # its sample has gone on, unless it is the held one (the first at or after s)
                if (gi[G_PENDING] != 0 and (gi[G_HAS_PREV] == 0 or s > gi[G_PREV_NS])
                        and gi[G_P_NS] - s <= _gap_ns(gi)):
                    if gi[G_P_HAS_FIX] != 0 and gi[G_P_FIX_NS] > s:
                        _notice(gi, gf, K_STALE_FIX, NOTE_STALE_FIX, s, 0.0)  # a later one
                    else:               # the later fix (of the same stamp: the newer) wins
                        if gi[G_P_HAS_FIX] != 0 and gi[G_P_FIX_NS] < s:
                            _notice(gi, gf, K_STALE_FIX, NOTE_STALE_FIX, gi[G_P_FIX_NS], 0.0)
                        gi[G_P_HAS_FIX], gi[G_P_FIX_NS] = 1, s
                        gf[F_FIX], gf[F_FIX + 1] = x, y
                else:
                    _notice(gi, gf, K_STALE_FIX, NOTE_STALE_FIX, s,
                            (gi[G_LAST_NS] - s) / 1e9)
                continue
            n_fix = gi[G_N_FIX]
            slot = n_fix
            for j in range(n_fix):
                if gi[G_FIX_NS + j] == s:   # the same stamp again: the newer value
                    slot = j
                    break
            if slot == n_fix and n_fix == FIX_BUFFER:     # full: the oldest is stale
                _notice(gi, gf, K_STALE_FIX, NOTE_STALE_FIX, gi[G_FIX_NS], 0.0)
                _drop_fix(gi, gf, 0)
                slot = n_fix - 1
            gi[G_N_FIX] = max(gi[G_N_FIX], slot + 1)
            gi[G_FIX_NS + slot] = s
            gf[F_FIXES + 2 * slot], gf[F_FIXES + 2 * slot + 1] = x, y
    if final and gi[G_FAILED] == 0:
        k = _release_pending(cfg, mem, gi, gf, count < 0, 0.0, 0.0, 0.0, count, out, st_event,
                             st_ns, st_out, k)     # unpaired (count < 0 is False)
    return k


# =========================================================================== read by name
class MachineState:
    """
    The gate's integer and float state vectors, made from its limits and read by name.

    ``limits``: the gate's limits by name (``gyro_platform.core.gate.gate_limits``).
    """

    def __init__(self, limits: dict):
        self.ints = np.zeros(G_SIZE, dtype=np.int64)
        self.floats = np.zeros(F_SIZE)
        self.floats[F_MAX_SPEED] = limits['max_speed']
        self.floats[F_MAX_ACCEL] = limits['max_acceleration']
        self.floats[F_IMPLIED] = limits['max_implied_acceleration']
        for slot, name in ((G_GAP_NS, 'max_gap'), (G_RESET_NS, 'reset_threshold'),
                           (G_BRIDGE_NS, 'max_bridge')):
            self.ints[slot] = round(limits[name] * NS_PER_S)
        if limits['input_rate'] > 0:
            self.ints[G_GIVEN_NS] = max(1, round(NS_PER_S / limits['input_rate']))

    def failure(self) -> tuple[int, int] | None:
        """Return (stamp ns, event index) of the sample whose state became non-finite, or None."""
        gi = self.ints
        return (int(gi[G_FAIL_NS]), int(gi[G_FAIL_EVENT])) if gi[G_FAILED] else None

    @property
    def events(self) -> int:
        """How many rejections, restarts and gaps so far."""
        return int(self.ints[G_EVENTS])

    def single_steps(self) -> tuple[int, int]:
        """Return (count, sum in ns) of the single steps of the current segment."""
        return int(self.ints[G_ONE_N]), int(self.ints[G_ONE_SUM])

    def segment(self) -> tuple[int, int, int, int]:
        """Return (missing of finished segments, span ns, steps, refused) of the stamps' steps."""
        gi = self.ints
        return int(gi[G_MISSING_DONE]), int(gi[G_SPAN]), int(gi[G_SEG_STEPS]), int(gi[G_SEG_REJ])

    @property
    def max_vertical_speed(self) -> float:
        """Return the largest |v_up| (m/s) of the velocities taken."""
        return float(self.floats[F_MAX_VUP])

    def gap_ns(self) -> int:
        """Return the step (ns) beyond which a step is a gap now (int64 max while unknown)."""
        return int(_gap_ns(self.ints))

    def rejection(self) -> tuple[int, float, float, int]:
        """Return (WHY_* code, time s, value, kernel status) of the last refusal or restart."""
        gi = self.ints
        return (int(gi[G_WHY]), int(gi[G_WHY_NS]) / NS_PER_S, float(self.floats[F_WHY_VALUE]),
                int(gi[G_WHY_STATUS]))

    def notice(self) -> tuple[int, float, float]:
        """Return (NOTE_* code, time s, value) of the last notice."""
        gi = self.ints
        return int(gi[G_NOTE]), int(gi[G_NOTE_NS]) / NS_PER_S, float(self.floats[F_NOTE_VALUE])

    def counts(self) -> np.ndarray:
        """Return the counters (COUNTERS order): a view."""
        return self.ints[G_COUNT:G_COUNT + len(COUNTERS)]
