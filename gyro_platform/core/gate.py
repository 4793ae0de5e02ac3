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

from gyro_platform.core.kernel.face import errors_on, new_rows, new_state
from gyro_platform.core.kernel.gate_machine import (  # noqa: F401  (the gate's vocabulary)
    ACCEL_BUFFER, ACCELERATION, BAD_FRAME, BAD_ORIENTATION, COUNTERS, FIX, FIX_BUFFER, GAP_FACTOR,
    GAP_FLOOR_S, MachineState, NOTE_ACCELERATION, NOTE_FIX_JUMP, NOTE_FIX_SPEED, NOTE_NONE,
    NOTE_STALE_FIX, NS_PER_S, OTHER, QUATERNION_TOLERANCE, REJECTIONS, run_events,
    STATUS_NO_FIX, STEP_WINDOW, VELOCITY, VERTICAL_SPEED_LIMIT, WHY_ACCELERATION, WHY_BACKWARDS,
    WHY_DUPLICATE, WHY_FIX, WHY_FRAME, WHY_JUMP, WHY_KINEMATICS, WHY_LOOP,
    WHY_NONE, WHY_NONFINITE_ACCELERATION, WHY_NONFINITE_VELOCITY, WHY_ORIENTATION, WHY_SPEED,
    WHY_STAMP)
from gyro_platform.core.kernel_status import kernel_message, NonFiniteStateError
from gyro_platform.core.parameters import GATE_PARAMETERS, LATITUDE_LIMIT_DEG
from gyro_platform.core.simulator import PlatformState
import numpy as np


# =========================================================================== Python side
class Released:
    """
    The states a batch of events released: ``count`` rows of views.

    ``event`` (int64) the index of the event that released each (the batch's length for the
    final flush), ``ns`` (int64) its stamp, ``rows`` the simulator's output rows (read by
    field name with ``gyro_platform.core.kernel.face.output``).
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
        state = new_state(params)
        self.params, self.system = state.params, state.system
        self.config, self.memory = state.config, state.memory
        self.limits = gate_limits(limits)
        self._machine = MachineState(self.limits)
        self._gi, self._gf = self._machine.ints, self._machine.floats
        # one event at a time (the node): no allocation per event
        self._one_kind = np.zeros(1, dtype=np.int8)
        self._one_ns = np.zeros(1, dtype=np.int64)
        self._one_vals = np.zeros((1, 3))
        self._one_event = np.zeros(3, dtype=np.int64)
        self._one_st_ns = np.zeros(3, dtype=np.int64)
        self._one_rows = new_rows(3)

    def feed(self, kind: np.ndarray, ns: np.ndarray, vals: np.ndarray,
             count: int | None = None, final: bool = False) -> Released:
        """Run events [0, count) (kind int8, ns int64, vals (n, 3)); ``final`` flushes."""
        count = len(kind) if count is None else count
        rows = 2 * count + 1
        event = np.empty(rows, dtype=np.int64)
        st_ns = np.empty(rows, dtype=np.int64)
        out = new_rows(rows)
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
        failure = self._machine.failure()
        if failure is not None:
            ns, event = failure
            raise NonFiniteStateError(
                f'the state became non-finite at the sample stamped {ns / NS_PER_S:.9f} s '
                f'(event {event} of its batch): the parameters are outside where the model '
                'holds (docs/physics.md); the simulation stopped', ns, event)

    @property
    def instrument_errors(self) -> bool:
        """Whether some instrument-error source is on (``error_sources.applied`` then counts)."""
        return errors_on(self.config)

    @property
    def events(self) -> int:
        """How many rejections, restarts and gaps so far: cheap to poll after every message."""
        return self._machine.events

    @property
    def nominal_rate_hz(self) -> float | None:
        """Return the velocity samples' nominal rate (Hz): 1 / the mean single step."""
        n, total = self._machine.single_steps()
        return n * NS_PER_S / total if n else None

    @property
    def missing_estimated(self) -> int:
        """Return the velocity samples lost before the gate, estimated from the stamps."""
        missing, span, steps, refused = self._machine.segment()
        n, total = self._machine.single_steps()
        if n > 0:
            nominal = total / n
            missing += max(0, math.floor(span / nominal + 0.5) - steps - refused)
        return missing

    @property
    def max_vertical_speed(self) -> float:
        """Return the largest |v_up| (m/s) of the velocities taken: motion the model drops."""
        return self._machine.max_vertical_speed

    @property
    def gap_threshold(self) -> float | None:
        """Return the step (s) beyond which a step is a gap now (auto: None while unknown)."""
        g = self._machine.gap_ns()
        return None if g == np.iinfo(np.int64).max else g / NS_PER_S

    @property
    def last_notice(self) -> str | None:
        """One line on the last message counted but not refused (implausible, stale fix)."""
        note, t, value = self._machine.notice()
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
        counts = dict(zip(COUNTERS, map(int, self._machine.counts())))
        counts['missing_estimated'] = self.missing_estimated
        return counts

    @property
    def rejected(self) -> int:
        """All messages rejected so far."""
        c = self._machine.counts()
        return int(sum(c[COUNTERS.index(name)] for name in REJECTIONS))

    @property
    def last_rejection(self) -> str | None:
        """One line on the last message refused (or the last restart), or None."""
        why, t, value, status = self._machine.rejection()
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
                status, value, t=t, two_h=self.system.angular_momentum * 2)
        return f'at t={t:.9f} s: {text}'
