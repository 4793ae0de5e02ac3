"""
The input gate: checks, orders and pairs base-motion messages, and feeds the simulator.

The live node (one event at a time) and the replay (a chunk of events at a time) both run
this one gate, so a replayed bag gives exactly what the node published.  Stamps are int64
nanoseconds from the message to the output; the simulator integrates in seconds since the
first sample after each (re)start, so epoch-sized stamps lose no precision.  Policy (the
limits are the GATE_PARAMETERS of :mod:`gyro_platform.core.parameters`):

* a stamp before 1970 (negative): rejected (``rejected_stamp``), since no bag's uint64 log
  time can hold it;
* non-finite values, a speed above ``max_speed`` or an acceleration above ``max_acceleration``:
  the message is rejected and counted;
* a velocity stamp equal to the last one: rejected as a duplicate;
* a stamp that goes back by at most ``reset_threshold``: rejected (late or out of order);
* a stamp that goes back by more than ``reset_threshold`` (a bag that loops), or forward by
  more than ``max_bridge``: the simulation restarts from its initial conditions at it
  (``resets``), so no stamp costs more than ``max_bridge / max_step`` RK4 steps;
* a step forward longer than ``max_gap``: bridged by the interpolated motion and counted;
  ``max_gap`` 0 (the default) is auto: GAP_FACTOR (1.5) nominal intervals of the input
  (``input_rate``'s, else the estimate below), at least GAP_FLOOR_S (1 s), no gap while no
  nominal is known yet (the first steps); :attr:`Gate.gap_threshold` says the value in use;
* plausibility, counted and said (:attr:`Gate.last_notice`) but taken: successive velocities
  implying more than ``max_implied_acceleration`` (``implausible_acceleration``: a glitch, a
  quantised speed), a fix implying more than ``max_speed`` from the previous state's position or
  from the previous fix (``implausible_fix``), |v_up| above VERTICAL_SPEED_LIMIT
  (``vertical_motion``; the model drops v_up, :attr:`Gate.max_vertical_speed` is the largest);
  they are not refused because one glitch refused would make its neighbour the implausible one;
* a sample the simulator cannot take (a pole, the Darboux trihedron at rest): counted as
  ``rejected_kinematics``, the state untouched;
* a fix with status NO_FIX is ignored (``no_fix``); one not finite or beyond the latitude
  limit is rejected (``rejected_fix``); a good one sets the position of the sample of its stamp,
  wherever it arrives: the first velocity sample at or after its stamp, if that is at most the
  gap threshold after it.  It waits (FIX_BUFFER fixes) for that sample; one that arrives after
  its sample went on (unless pairing still holds that sample), finds none within the gap
  threshold, is followed by a later fix for the same sample, or is pushed out of a full buffer
  or by a restart applies to nothing and is ``stale_fix`` (said by :attr:`Gate.last_notice`);
* a state that became non-finite (the model broke down; inputs are finite) stops the gate:
  :class:`~gyro_platform.core.kernel_status.NonFiniteStateError` naming the sample's stamp,
  raised by
  this and every later call, never a NaN output;
* a velocity that came as an Odometry whose pose orientation is not finite or not a unit
  quaternion (event kind BAD_ORIENTATION, decoded so by :mod:`gyro_platform.wire.cdr`; its
  value the quaternion's norm) is rejected (``rejected_orientation``) after the stamp check,
  like a non-finite velocity: nothing else changes;
* a velocity or acceleration whose header names a frame its numbers cannot be in (event kind
  BAD_FRAME, decoded so by :mod:`gyro_platform.wire.cdr`): rejected (``rejected_frame``) after
  the stamp check, nothing else changes.

Pairing: an acceleration pairs with the velocity of the same stamp.  Once any acceleration has
been seen, a velocity is held until its acceleration arrives, or released unpaired (counted)
when a newer velocity arrives; an acceleration that arrives after its velocity went on is
``late_acceleration``, one whose velocity never came within the last ACCEL_BUFFER
accelerations is ``unmatched_acceleration``.

Samples lost before the gate (a best-effort queue that overflowed, a recorder that dropped) leave
steps of several nominal intervals between the velocity stamps.  ``missing_estimated`` is the
stream's span in nominal intervals, less the steps taken and the samples refused:
round(span / nominal) - steps - refused, per segment of one rate (a restart, or a rate slower by
more than 20 %, starts a new segment; the slower rate must show as a tight cluster, steps within
5 %, because a queue that overflows while the node falls behind lets through steps of many
intervals, 10, 11, 13 ms of a 1 ms stream, that cluster loosely).  A velocity refused for its
values (non-finite, speed, orientation) arrived, so it is no loss: it counts once a later
accepted step covers it, if its stamp is after the last accepted one and not the previous
refused one's, and is taken back when the next accepted sample has its stamp (sent again good).
The nominal interval is the mean of the single steps, those within ±50 % of a coarse nominal:
the smallest cluster (three or more steps within 20 %) among the last STEP_WINDOW steps,
recomputed every 16 steps.  A coarse nominal faster by more than 20 % than the last replaces
it in the same segment (the last one was a multiple of the true interval, seen while only every
other sample arrived).  It is exact for stamps of a fixed rate while a few single steps arrive in
every STEP_WINDOW, and it counts the samples missing at the end of a burst once a later sample
comes.  A lasting change to a slower rate counts as losses until fewer than three steps of the old
rate remain among the last STEP_WINDOW.
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel.layout import (C_RADIUS, ERR_NONFINITE, LATITUDE_LIMIT_DEG, M_COUNT,
                                              M_ERRVAL, M_SEEDED, make_config, new_memory, O_LAT,
                                              O_LON, OK, OUT_SIZE)
from gyro_platform.core.kernel.step import checked_step, config_tuple
from gyro_platform.core.kernel_status import kernel_message, NonFiniteStateError
from gyro_platform.core.parameters import GATE_PARAMETERS, validate_params
from gyro_platform.core.simulator import PlatformState
from gyro_platform.core.systems import build_system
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


# =========================================================================== Python side
class Released:
    """
    The states a batch of events released: ``count`` rows of views.

    ``event`` (int64) the index of the event that released each (the batch's length for the
    final flush), ``ns`` (int64) its stamp, ``rows`` (count, OUT_SIZE) the simulator's
    output vectors (``gyro_platform.core.kernel.layout.O_*``).
    """

    __slots__ = ('count', 'event', 'ns', 'rows')

    def __init__(self, count, event, ns, rows):
        self.count, self.event, self.ns, self.rows = count, event, ns, rows

    def states(self) -> list[PlatformState]:
        """Return the released states as PlatformStates, with their stamps (``stamp_ns``)."""
        return [PlatformState.from_row(self.rows[k], t=int(self.ns[k]) / NS_PER_S,
                                       stamp_ns=int(self.ns[k])) for k in range(self.count)]


def gate_limits(values: dict | None = None) -> dict:
    """Return the gate's limits of parameter values (GATE_PARAMETERS; defaults filled in)."""
    values = values or {}
    return {spec.name: spec.check(values.get(spec.name, spec.default))
            for spec in GATE_PARAMETERS}


class Gate:
    """
    The gate and its simulator.

    Parameters
    ----------
    params
        Simulator parameters (``gyro_platform.core.parameters.CORE_PARAMETERS``).
    limits
        The gate's limits by name (``max_speed``, ``max_acceleration``, ``max_gap``,
        ``max_bridge``, ``reset_threshold``, ``input_rate``, ``max_implied_acceleration``);
        missing ones take their defaults.

    Raises
    ------
    NonFiniteStateError
        From :meth:`feed`, :meth:`push` and :meth:`flush` once a state became non-finite.

    """

    def __init__(self, params: dict | None = None, limits: dict | None = None):
        self.params = validate_params(params)
        self.system = build_system(self.params)
        self.config = make_config(self.system, self.params)
        self.memory = new_memory()
        self.limits = gate_limits(limits)
        self._gi = np.zeros(G_SIZE, dtype=np.int64)
        self._gf = np.zeros(F_SIZE)
        lim = self.limits
        self._gf[F_MAX_SPEED], self._gf[F_MAX_ACCEL] = lim['max_speed'], lim['max_acceleration']
        self._gf[F_IMPLIED] = lim['max_implied_acceleration']
        for slot, name in ((G_GAP_NS, 'max_gap'), (G_RESET_NS, 'reset_threshold'),
                           (G_BRIDGE_NS, 'max_bridge')):
            self._gi[slot] = round(lim[name] * NS_PER_S)
        if lim['input_rate'] > 0:
            self._gi[G_GIVEN_NS] = max(1, round(NS_PER_S / lim['input_rate']))
        # one event at a time (the node): no allocation per event
        self._one_kind = np.zeros(1, dtype=np.int8)
        self._one_ns = np.zeros(1, dtype=np.int64)
        self._one_vals = np.zeros((1, 3))
        self._one_event = np.zeros(3, dtype=np.int64)
        self._one_st_ns = np.zeros(3, dtype=np.int64)
        self._one_rows = np.zeros((3, OUT_SIZE))

    def feed(self, kind: np.ndarray, ns: np.ndarray, vals: np.ndarray,
             count: int | None = None, final: bool = False) -> Released:
        """Run events [0, count) (kind int8, ns int64, vals (n, 3)); ``final`` flushes."""
        count = len(kind) if count is None else count
        rows = 2 * count + 1
        event = np.empty(rows, dtype=np.int64)
        st_ns = np.empty(rows, dtype=np.int64)
        out = np.empty((rows, OUT_SIZE))
        self._check_failed()
        n = run_events(self.config, self.memory, self._gi, self._gf, kind, ns, vals, count,
                       final, event, st_ns, out)
        self._check_failed()
        return Released(n, event[:n], st_ns[:n], out[:n])

    def push(self, kind: int, ns: int, x: float, y: float, z: float) -> Released:
        """Run one event; the result's arrays are reused by the next call."""
        self._one_kind[0], self._one_ns[0] = kind, ns
        v = self._one_vals
        v[0, 0], v[0, 1], v[0, 2] = x, y, z
        self._check_failed()
        n = run_events(self.config, self.memory, self._gi, self._gf, self._one_kind,
                       self._one_ns, v, 1, False, self._one_event, self._one_st_ns,
                       self._one_rows)
        self._check_failed()
        return Released(n, self._one_event, self._one_st_ns, self._one_rows)

    def flush(self) -> Released:
        """Release the held velocity (end of input)."""
        self._check_failed()
        n = run_events(self.config, self.memory, self._gi, self._gf, self._one_kind,
                       self._one_ns, self._one_vals, 0, True, self._one_event,
                       self._one_st_ns, self._one_rows)
        self._check_failed()
        return Released(n, self._one_event, self._one_st_ns, self._one_rows)

    def _check_failed(self) -> None:
        """
        Raise NonFiniteStateError once the state became non-finite (and on every later call).

        The gate stops at that sample; the error names its stamp and the index of the event
        (in the batch) that released it.
        """
        gi = self._gi
        if gi[G_FAILED]:
            ns, event = int(gi[G_FAIL_NS]), int(gi[G_FAIL_EVENT])
            raise NonFiniteStateError(
                f'the state became non-finite at the sample stamped {ns / NS_PER_S:.9f} s '
                f'(event {event} of its batch): the parameters are outside where the model '
                'holds (docs/physics.md); the simulation stopped', ns, event)

    @property
    def events(self) -> int:
        """How many rejections, restarts and gaps so far: cheap to poll after every message."""
        return int(self._gi[G_EVENTS])

    @property
    def nominal_rate_hz(self) -> float | None:
        """Return the velocity samples' nominal rate (Hz): 1 / the mean single step."""
        n = int(self._gi[G_ONE_N])
        return n * NS_PER_S / int(self._gi[G_ONE_SUM]) if n else None

    @property
    def missing_estimated(self) -> int:
        """Return the velocity samples lost before the gate, estimated from the stamps."""
        gi = self._gi
        missing = int(gi[G_MISSING_DONE])
        if gi[G_ONE_N] > 0:
            nominal = int(gi[G_ONE_SUM]) / int(gi[G_ONE_N])
            missing += max(0, math.floor(int(gi[G_SPAN]) / nominal + 0.5) - int(gi[G_SEG_STEPS])
                           - int(gi[G_SEG_REJ]))
        return missing

    @property
    def max_vertical_speed(self) -> float:
        """Return the largest |v_up| (m/s) of the velocities taken: motion the model drops."""
        return float(self._gf[F_MAX_VUP])

    @property
    def gap_threshold(self) -> float | None:
        """Return the step (s) beyond which a step is a gap now (auto: None while unknown)."""
        g = int(_gap_ns(self._gi))
        return None if g == np.iinfo(np.int64).max else g / NS_PER_S

    def _said(self, code: int, stamp: int, value: int) -> tuple[int, float, float]:
        """Return (code, time in s, value) of the last rejection or notice, by their slots."""
        return (int(self._gi[code]), int(self._gi[stamp]) / NS_PER_S,
                float(self._gf[value]))

    @property
    def last_notice(self) -> str | None:
        """One line on the last message counted but not refused (implausible, stale fix)."""
        note, t, value = self._said(G_NOTE, G_NOTE_NS, F_NOTE_VALUE)
        if note == NOTE_NONE:
            return None
        lim = self.limits
        text = {
            NOTE_STALE_FIX: 'fix applied to no sample: the first velocity at or after its stamp '
                            'had gone on when it came, came later than the gap threshold after '
                            'it, or a newer fix took it (or a restart)',
            NOTE_ACCELERATION: f'velocity implies {value:.6g} m/s^2 from the previous one, above '
                               f"max_implied_acceleration {lim['max_implied_acceleration']:g} "
                               '(a glitch or a quantised speed); taken',
            NOTE_FIX_JUMP: f'fix implies {value:.6g} m/s from the previous position, above '
                           f"max_speed {lim['max_speed']:g}; taken",
            NOTE_FIX_SPEED: f'fix implies {value:.6g} m/s from the previous fix, above '
                            f"max_speed {lim['max_speed']:g}; taken",
        }[note]
        return f'at t={t:.9f} s: {text}'

    @property
    def counters(self) -> dict[str, int]:
        """Every counter of the gate (COUNTERS order), then ``missing_estimated``."""
        counts = {name: int(self._gi[G_COUNT + j]) for j, name in enumerate(COUNTERS)}
        counts['missing_estimated'] = self.missing_estimated
        return counts

    @property
    def rejected(self) -> int:
        """All messages rejected so far."""
        c = self._gi[G_COUNT:G_COUNT + len(COUNTERS)]
        return int(sum(c[COUNTERS.index(name)] for name in REJECTIONS))

    @property
    def last_rejection(self) -> str | None:
        """One line on the last message refused (or the last restart), or None."""
        why, t, value = self._said(G_WHY, G_WHY_NS, F_WHY_VALUE)
        if why == WHY_NONE:
            return None
        lim = self.limits
        text = {
            WHY_NONFINITE_VELOCITY: 'velocity: non-finite value',
            WHY_NONFINITE_ACCELERATION: 'acceleration: non-finite value',
            WHY_SPEED: f"velocity: speed {value:.6g} m/s above max_speed {lim['max_speed']:g}",
            WHY_ACCELERATION: f'acceleration: {value:.6g} m/s^2 above max_acceleration '
                              f"{lim['max_acceleration']:g}",
            WHY_BACKWARDS: f'velocity: stamp goes back {value:.6g} s (late or out of order)',
            WHY_DUPLICATE: 'velocity: duplicate stamp',
            WHY_STAMP: f'stamp {value:.9g} s is before 1970 (negative): no bag can hold it',
            WHY_ORIENTATION: f'odometry: pose orientation has norm {value:.9g}, not a unit '
                             f'quaternion within {QUATERNION_TOLERANCE:g} (or not finite)',
            WHY_FRAME: 'velocity or acceleration: header.frame_id is not the frame the node '
                       'takes (frame_id, or odom_frame_id for an Odometry) nor empty',
            WHY_FIX: f'fix: latitude {value!r} is not finite degrees within '
                     f'+/-{LATITUDE_LIMIT_DEG} (or the longitude is not finite)',
            WHY_LOOP: f'time jumped back {value:.6g} s (> reset_threshold '
                      f"{lim['reset_threshold']:g} s): simulation restarted",
            WHY_JUMP: f"time jumped forward {value:.6g} s (> max_bridge {lim['max_bridge']:g} "
                      's): simulation restarted',
        }.get(why)
        if why == WHY_KINEMATICS:
            text = 'the simulator cannot take the sample: ' + kernel_message(
                int(self._gi[G_WHY_STATUS]), value, t=t, two_h=self.system.angular_momentum * 2)
        return f'at t={t:.9f} s: {text}'
