"""
The input gate: checks, orders and pairs base-motion messages before the simulator sees them.

The live node and the offline replay both feed their messages through an :class:`InputGate`, so a
bag replayed gives exactly what the node published.  Policy (README "Bad input"):

* non-finite values, a speed above ``max_speed`` or an acceleration above ``max_acceleration``:
  the message is rejected and counted;
* a velocity stamp equal to the last one: rejected as a duplicate;
* a stamp that goes back by at most ``reset_threshold``: rejected (late or out of order);
* a stamp that goes back by more than ``reset_threshold`` (a bag that loops): accepted with
  ``reset=True``, and the simulation restarts from its initial conditions;
* a gap longer than ``max_gap``: accepted with ``gap=True``; the simulator bridges it with the
  interpolated motion and the diagnostics warn.

Pairing: an acceleration pairs with the velocity of the same stamp.  Once any acceleration has
been seen, a velocity is held until its acceleration arrives, or until a newer velocity arrives
(it is then released unpaired and the simulator differentiates the velocity).  A fix attaches to
the next velocity sample released after it.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

# Accelerations waiting for their velocity; beyond this the oldest are dropped.
_ACCEL_BUFFER = 64

COUNTER_KEYS = ('accepted', 'rejected_nonfinite', 'rejected_speed', 'rejected_acceleration',
                'rejected_backwards', 'rejected_duplicate', 'rejected_fix', 'gaps', 'resets',
                'unpaired', 'late_acceleration')


@dataclass(frozen=True)
class GateLimits:
    """
    Limits of the gate.

    ``max_speed`` m/s, ``max_acceleration`` m/s², ``max_gap`` s, ``reset_threshold`` s.
    """

    max_speed: float = 1000.0
    max_acceleration: float = 200.0
    max_gap: float = 1.0
    reset_threshold: float = 1.0


@dataclass
class Sample:
    """
    One velocity sample released to the simulator.

    ``t`` s; ``velocity`` (3,) m/s ENU; ``acceleration`` (3,) m/s² or None; ``position``
    (lat, lon) deg or None; ``reset``: restart the simulation before this sample; ``gap``: the
    interval before it is longer than ``max_gap``.
    """

    t: float
    velocity: np.ndarray
    acceleration: np.ndarray | None = None
    position: tuple[float, float] | None = None
    reset: bool = False
    gap: bool = False


class InputGate:
    """Checks and pairs base-motion messages; see the module docstring for the policy."""

    def __init__(self, limits: GateLimits = GateLimits()):
        self.limits = limits
        self.counters = dict.fromkeys(COUNTER_KEYS, 0)
        self.last_rejection: str | None = None
        self._last_t: float | None = None       # stamp of the last velocity let through
        self._pending: Sample | None = None      # velocity waiting for its acceleration
        self._accels: OrderedDict[float, np.ndarray] = OrderedDict()
        self._fix: tuple[float, float] | None = None
        self._pairing = False

    # ------------------------------------------------------------------ inputs
    def velocity(self, t: float, v: Sequence[float]) -> list[Sample]:
        """Take a velocity message (stamp s, ENU m/s); return the samples now ready, in order."""
        v = self._checked(t, v, 'velocity', 'non-finite value', 'rejected_speed',
                          self.limits.max_speed, 'speed {:.6g} m/s above max_speed {:g}')
        if v is None:
            return []
        out: list[Sample] = []
        reset = gap = False
        last = self._last_t
        if last is not None:
            if t == last:
                return self._reject('rejected_duplicate', f'velocity at t={t:.9f} s: duplicate '
                                    'stamp')
            if t < last:
                if last - t <= self.limits.reset_threshold:
                    return self._reject('rejected_backwards', f'velocity at t={t:.6f} s: stamp '
                                        f'goes back {last - t:.6g} s (late or out of order)')
                out += self._release_pending()
                reset = True
                self.counters['resets'] += 1
                self._accels.clear()
                self.last_rejection = (f'time jumped back {last - t:.6g} s (> reset_threshold '
                                       f'{self.limits.reset_threshold:g} s): simulation reset')
            elif t - last > self.limits.max_gap:
                gap = True
                self.counters['gaps'] += 1
        out += self._release_pending(unpaired=True)
        sample = Sample(t, v, reset=reset, gap=gap)
        self._last_t = t
        accel = self._accels.pop(t, None)
        if accel is not None:
            sample.acceleration = accel
            out.append(self._finish(sample))
        elif self._pairing:
            self._pending = sample
        else:
            out.append(self._finish(sample))
        return out

    def acceleration(self, t: float, a: Sequence[float]) -> list[Sample]:
        """Take an acceleration message (stamp s, m/s²); return the samples now ready."""
        a = self._checked(t, a, 'acceleration', 'non-finite', 'rejected_acceleration',
                          self.limits.max_acceleration, '{:.6g} m/s^2 above max_acceleration {:g}')
        if a is None:
            return []
        self._pairing = True
        if self._pending is not None and self._pending.t == t:
            sample, self._pending = self._pending, None
            sample.acceleration = a
            return [self._finish(sample)]
        if self._last_t is not None and t <= self._last_t:
            self.counters['late_acceleration'] += 1  # its velocity has gone on without it
            return []
        self._accels[t] = a
        while len(self._accels) > _ACCEL_BUFFER:
            self._accels.popitem(last=False)
        return []

    def fix(self, t: float, latitude: float, longitude: float) -> list[Sample]:
        """Take a position fix in degrees; it applies to the next velocity sample released."""
        if not (math.isfinite(latitude) and math.isfinite(longitude) and abs(latitude) <= 90.0):
            return self._reject('rejected_fix', f'fix at t={t!r}: latitude/longitude '
                                f'({latitude!r}, {longitude!r}) not finite degrees')
        self._fix = (float(latitude), float(longitude))
        return []

    def flush(self) -> list[Sample]:
        """Release a held velocity (end of input)."""
        return self._release_pending(unpaired=True)

    # ------------------------------------------------------------------ internals
    def _checked(self, t, value, what, nonfinite, too_big, limit, too_big_text):
        """Return the 3-vector as floats, or None after counting and logging its rejection."""
        vec = np.asarray(value, dtype=float).reshape(-1)
        if not (math.isfinite(t) and vec.shape == (3,) and np.all(np.isfinite(vec))):
            self._reject('rejected_nonfinite', f'{what} at t={t!r}: {nonfinite}')
            return None
        size = float(np.linalg.norm(vec))
        if size > limit:
            self._reject(too_big, f'{what} at t={t:.6f} s: ' + too_big_text.format(size, limit))
            return None
        return vec

    def _release_pending(self, unpaired: bool = True) -> list[Sample]:
        if self._pending is None:
            return []
        sample, self._pending = self._pending, None
        if unpaired:
            self.counters['unpaired'] += 1
        return [self._finish(sample)]

    def _finish(self, sample: Sample) -> Sample:
        if self._fix is not None:
            sample.position, self._fix = self._fix, None
        self.counters['accepted'] += 1
        return sample

    def _reject(self, key: str, message: str) -> list[Sample]:
        self.counters[key] += 1
        self.last_rejection = message
        return []
