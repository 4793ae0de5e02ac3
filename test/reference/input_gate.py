"""
The reference input gate: the gate's policy in plain Python, a test oracle.

The production gate is the kernel of ``gyro_platform.core.gate`` (event arrays, compiled);
this is an independent implementation of the same rules (dicts and lists), one message at a
time, with stamps as int nanoseconds:

* a negative stamp (before 1970): rejected (``rejected_stamp``);
* non-finite values, a speed above ``max_speed`` or an acceleration above ``max_acceleration``:
  rejected and counted;
* a velocity stamp equal to the last one: rejected as a duplicate;
* a stamp back by at most ``reset_threshold``: rejected (late or out of order);
* back by more than ``reset_threshold``, or forward by more than ``max_bridge``: accepted with
  ``reset=True`` (the simulation restarts);
* a step forward longer than ``max_gap`` (0: auto, 1.5 nominal intervals, at least 1 s, none
  while no nominal is known): accepted with ``gap=True``;
* successive velocities implying more than ``max_implied_acceleration``: counted, taken;
  |v_up| > 0.5 m/s: counted as vertical motion, taken;
* a fix with status NO_FIX (-1): ignored (counted); not finite or beyond the latitude limit:
  rejected;
* a velocity message whose orientation is unusable (an Odometry the decoder refused): after the
  stamp check, rejected (``rejected_orientation``), nothing else changes; one in a frame the
  decoder does not take likewise (``rejected_frame``).

Pairing: an acceleration pairs with the velocity of the same stamp.  Once any acceleration has
been seen, a velocity is held until its acceleration arrives, or until a newer velocity
arrives (released unpaired).  A fix applies to the first velocity sample at or after its stamp,
if that sample is within the gap threshold of it and has not gone on (the held one has not);
every other fix is ``stale_fix`` (the latest one <= a sample's stamp wins).  A velocity refused
for its values with a new stamp arrived: it is no hole in the stamps (``missing_estimated``).
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
import math
from typing import Sequence

from gyro_platform.core.parameters import LATITUDE_LIMIT_DEG

ACCEL_BUFFER = 64
COUNTER_KEYS = ('rejected_nonfinite', 'rejected_speed', 'rejected_acceleration',
                'rejected_backwards', 'rejected_duplicate', 'rejected_fix', 'gaps', 'resets',
                'unpaired', 'late_acceleration', 'unmatched_acceleration', 'no_fix',
                'rejected_stamp', 'rejected_orientation', 'fixes', 'stale_fix',
                'implausible_acceleration', 'vertical_motion', 'rejected_frame')
STEP_WINDOW = 64     # the recent velocity steps the coarse nominal comes from
FIX_BUFFER = 16      # fixes waiting for their sample
GAP_FACTOR, GAP_FLOOR_NS = 1.5, 1_000_000_000
VERTICAL_SPEED_LIMIT = 0.5
INF = 2**63 - 1


@dataclass(frozen=True)
class GateLimits:
    """Limits of the gate: ``max_speed`` m/s, ``max_acceleration`` m/s², the rest in s."""

    max_speed: float = 1000.0
    max_acceleration: float = 200.0
    max_gap: float = 0.0
    reset_threshold: float = 1.0
    max_bridge: float = 600.0
    input_rate: float = 0.0
    max_implied_acceleration: float = 50.0


@dataclass
class Sample:
    """One velocity sample released: stamp (ns), vectors, the fix, restart and gap flags."""

    ns: int
    velocity: tuple
    acceleration: tuple | None = None
    position: tuple[float, float] | None = None
    reset: bool = False
    gap: bool = False
    fix_ns: int | None = None


def _norm(v) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


class InputGate:
    """Checks and pairs base-motion messages; see the module docstring for the policy."""

    def __init__(self, limits: GateLimits = GateLimits()):
        self.limits = limits
        self.counters = dict.fromkeys(COUNTER_KEYS, 0)
        self._last: int | None = None            # stamp of the last velocity let through
        self._pending: Sample | None = None      # velocity waiting for its acceleration
        self._accels: OrderedDict[int, tuple] = OrderedDict()
        self._pairing = False
        self._steps: list[int] = []              # every velocity step noted (ns)
        self._coarse = 0                         # the coarse nominal step (ns), 0: none yet
        self._segment: list[int] = []            # the steps of the current segment
        self._singles: list[int] = []            # its single steps (within ±50 % of coarse)
        self._missing_done = 0                   # missing samples of finished segments
        self._fixes: OrderedDict[int, tuple] = OrderedDict()   # fixes waiting, by stamp
        self._prev: int | None = None            # the velocity before the last one
        self._last_v = (0.0, 0.0, 0.0)
        self._rej_open = 0                       # refused velocities after the last one
        self._rej_ns: int | None = None
        self._seg_rej = 0
        self.max_vertical_speed = 0.0

    def gap_ns(self) -> int:
        """Return the step (ns) beyond which a step is a gap (max_gap, or auto)."""
        if self.limits.max_gap > 0:
            return round(self.limits.max_gap * 1e9)
        if self.limits.input_rate > 0:
            nominal = float(max(1, round(1e9 / self.limits.input_rate)))
        elif self._singles:
            nominal = sum(self._singles) / len(self._singles)
        elif self._coarse:
            nominal = float(self._coarse)
        else:
            return INF
        return max(GAP_FLOOR_NS, math.floor(GAP_FACTOR * nominal))

    def _refused_velocity(self, ns: int) -> None:
        if self._last is not None and ns > self._last and ns != self._rej_ns:
            self._rej_open += 1
            self._rej_ns = ns

    def _stale(self) -> None:
        self.counters['stale_fix'] += 1

    def _take_fix(self, ns: int):
        """Take the fix of the sample at ns: (position, its stamp) or (None, None)."""
        old = [f for f in self._fixes if f <= ns]
        if not old:
            return None, None
        best = max(old)
        window = self.gap_ns()
        position = self._fixes[best] if ns - best <= window else None
        for f in old:
            if position is None or f != best:
                self._stale()
            del self._fixes[f]
        return position, best if position is not None else None

    def velocity(self, ns: int, v: Sequence[float]) -> list[Sample]:
        """Take a velocity message; return the samples now ready, in order."""
        if ns < 0:
            return self._reject('rejected_stamp')
        v = tuple(float(x) for x in v)
        if not all(math.isfinite(x) for x in v):
            self._refused_velocity(ns)
            return self._reject('rejected_nonfinite')
        if _norm(v) > self.limits.max_speed:
            self._refused_velocity(ns)
            return self._reject('rejected_speed')
        out: list[Sample] = []
        reset = gap = False
        if self._last is not None:
            step = ns - self._last
            if step == 0:
                return self._reject('rejected_duplicate')
            if step < 0 and -step <= round(self.limits.reset_threshold * 1e9):
                return self._reject('rejected_backwards')
            if step < 0 or step > round(self.limits.max_bridge * 1e9):
                out += self._release_pending()
                reset = True
                self.counters['resets'] += 1
                self._fold()
                self._rej_open, self._rej_ns = 0, None
                self._accels.clear()
                for _ in self._fixes:
                    self._stale()
                self._fixes.clear()
            else:
                if step > self.gap_ns():
                    gap = True
                    self.counters['gaps'] += 1
                implied = math.sqrt((v[0] - self._last_v[0]) ** 2 + (v[1] - self._last_v[1]) ** 2
                                    + (v[2] - self._last_v[2]) ** 2) / (step / 1e9)
                if implied > self.limits.max_implied_acceleration:
                    self.counters['implausible_acceleration'] += 1
                self._count_missing(step, ns)
        if abs(v[2]) > VERTICAL_SPEED_LIMIT:
            self.counters['vertical_motion'] += 1
        self.max_vertical_speed = max(self.max_vertical_speed, abs(v[2]))
        out += self._release_pending()
        self._prev = None if reset else self._last
        self._last, self._last_v = ns, v
        position, fix_ns = self._take_fix(ns)
        sample = Sample(ns, v, reset=reset, gap=gap, position=position, fix_ns=fix_ns)
        accel = self._accels.pop(ns, None)
        if accel is not None:
            sample.acceleration = accel
            out.append(sample)
        elif self._pairing:
            self._pending = sample
        else:
            out.append(sample)
        return out

    @staticmethod
    def _cluster(steps: list[int]) -> tuple[int, bool]:
        """Return (the middle of the smallest cluster of 3+ steps within 20 %, within 5 %?)."""
        w = sorted(steps)
        for i in range(len(w)):
            j = i
            while j + 1 < len(w) and 5 * w[j + 1] <= 6 * w[i]:
                j += 1
            if j - i >= 2:
                return w[(i + j) // 2], 20 * w[j] <= 21 * w[i]
        return w[len(w) // 2], False

    def _segment_missing(self) -> int:
        if not self._singles:
            return 0
        nominal = sum(self._singles) / len(self._singles)
        return max(0, math.floor(sum(self._segment) / nominal + 0.5) - len(self._segment)
                   - self._seg_rej)

    def _fold(self) -> None:
        self._missing_done += self._segment_missing()
        self._segment, self._singles, self._seg_rej = [], [], 0

    def _count_missing(self, step: int, ns: int) -> None:
        """Note a step: the span in nominal intervals, less the steps (see the gate docstring)."""
        if self._rej_ns == ns:                      # refused, then sent again good
            self._rej_open -= 1
        self._seg_rej += self._rej_open
        self._rej_open, self._rej_ns = 0, None
        self._steps.append(step)
        self._segment.append(step)
        if self.limits.input_rate > 0:              # the nominal step is given
            self._singles.append(max(1, round(1e9 / self.limits.input_rate)))
            return
        c = self._coarse
        if c and c <= 2 * step <= 3 * c:
            self._singles.append(step)
        n = len(self._steps)
        if n in (4, 8) or n % 16 == 0:
            new, tight = self._cluster(self._steps[-STEP_WINDOW:])
            if c and 5 * new > 6 * c:          # slower: a new segment, if a tight cluster
                if not tight:
                    return
                self._fold()
                c = 0
            elif c and 5 * new < 4 * c:        # faster: the same segment, a finer nominal
                c = 0
            self._coarse = new
            if not c:
                k = min(STEP_WINDOW, len(self._segment))
                recent = self._steps[len(self._steps) - k:]
                self._singles = [v for v in recent if new <= 2 * v <= 3 * new]

    @property
    def missing_estimated(self) -> int:
        return self._missing_done + self._segment_missing()

    def acceleration(self, ns: int, a: Sequence[float]) -> list[Sample]:
        """Take an acceleration message; return the samples now ready."""
        if ns < 0:
            return self._reject('rejected_stamp')
        a = tuple(float(x) for x in a)
        if not all(math.isfinite(x) for x in a):
            return self._reject('rejected_nonfinite')
        if _norm(a) > self.limits.max_acceleration:
            return self._reject('rejected_acceleration')
        self._pairing = True
        if self._pending is not None and self._pending.ns == ns:
            sample, self._pending = self._pending, None
            sample.acceleration = a
            return [sample]
        if self._last is not None and ns <= self._last:
            self.counters['late_acceleration'] += 1
            return []
        self._accels[ns] = a
        while len(self._accels) > ACCEL_BUFFER:
            self._accels.popitem(last=False)
            self.counters['unmatched_acceleration'] += 1
        return []

    def bad_orientation(self, ns: int) -> list[Sample]:
        """Take a velocity message whose pose orientation is not a unit quaternion."""
        if ns < 0:
            return self._reject('rejected_stamp')
        self._refused_velocity(ns)
        return self._reject('rejected_orientation')

    def bad_frame(self, ns: int) -> list[Sample]:
        """Take a velocity or acceleration whose frame_id the decoder did not take."""
        if ns < 0:
            return self._reject('rejected_stamp')
        return self._reject('rejected_frame')

    def fix(self, ns: int, latitude: float, longitude: float, status: int) -> list[Sample]:
        """Take a position fix in degrees; it applies to the first sample at or after its stamp."""
        if ns < 0:
            return self._reject('rejected_stamp')
        if status == -1:
            self.counters['no_fix'] += 1
            return []
        if not (math.isfinite(longitude) and abs(latitude) <= LATITUDE_LIMIT_DEG):
            return self._reject('rejected_fix')
        self.counters['fixes'] += 1
        position = (float(latitude), float(longitude))
        if self._last is not None and ns <= self._last:
            p = self._pending
            if p is not None and (self._prev is None or ns > self._prev) \
                    and p.ns - ns <= self.gap_ns():
                if p.position is not None and p.fix_ns > ns:
                    self._stale()                   # the held sample has a later fix
                else:
                    if p.position is not None and p.fix_ns < ns:
                        self._stale()
                    p.position, p.fix_ns = position, ns
            else:
                self._stale()                       # its sample has gone on
            return []
        if ns not in self._fixes and len(self._fixes) == FIX_BUFFER:
            self._fixes.popitem(last=False)
            self._stale()
        self._fixes[ns] = position
        return []

    def flush(self) -> list[Sample]:
        """Release a held velocity (end of input)."""
        return self._release_pending()

    def _release_pending(self) -> list[Sample]:
        if self._pending is None:
            return []
        sample, self._pending = self._pending, None
        self.counters['unpaired'] += 1
        return [sample]

    def _reject(self, key: str) -> list[Sample]:
        self.counters[key] += 1
        return []
