"""
Base motion between samples: a cubic Hermite interpolant of the ENU velocity components.

On each sample interval [t_k-1, t_k] the Earth-relative velocity v(t) (east, north) is the cubic
that matches v and v' = a at both ends.  It is 4th-order accurate in v, like the RK4 stepper it
feeds, and it supplies v' and v'' (the jerk, which the Darboux trihedron's r0' needs).

When a sample carries no acceleration, a is estimated as the derivative at t_k of the polynomial
through the last (up to) four velocity samples: 3rd-order accurate, and causal, so the live node
and the batch ``simulate()`` compute the same numbers.  The first sample's acceleration is taken
from the first interval's chord.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np


class HermiteInterval:
    """Cubic through (t0, v0, a0) and (t1, v1, a1) for 2-vectors v, a (east, north)."""

    __slots__ = ('t0', 'h', 'c0', 'c1', 'c2', 'c3')

    def __init__(self, t0: float, t1: float, v0: np.ndarray, a0: np.ndarray, v1: np.ndarray,
                 a1: np.ndarray):
        h = t1 - t0
        self.t0, self.h = t0, h
        chord = (v1 - v0) / h
        self.c0, self.c1 = v0, a0
        self.c2 = (3.0 * chord - 2.0 * a0 - a1) / h
        self.c3 = (a0 + a1 - 2.0 * chord) / (h * h)

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v, v', v'') at time t: m/s, m/s², m/s³."""
        tau = t - self.t0
        v = self.c0 + tau * (self.c1 + tau * (self.c2 + tau * self.c3))
        dv = self.c1 + tau * (2.0 * self.c2 + 3.0 * tau * self.c3)
        ddv = 2.0 * self.c2 + 6.0 * tau * self.c3
        return v, dv, ddv


def derivative_at_last(times: Sequence[float], values: Sequence[np.ndarray]) -> np.ndarray:
    """
    Return the derivative at times[-1] of the interpolating polynomial through all (times, values).

    Lagrange form: l_j'(t_n) = Π_{m≠j,n}(t_n - t_m) / Π_{m≠j}(t_j - t_m) for j ≠ n, and
    l_n'(t_n) = Σ_{m≠n} 1/(t_n - t_m).
    """
    n = len(times) - 1
    tn = times[n]
    out = values[n] * sum(1.0 / (tn - times[m]) for m in range(n))
    for j in range(n):
        num = 1.0
        den = 1.0
        for m in range(n + 1):
            if m != j:
                den *= times[j] - times[m]
                if m != n:
                    num *= tn - times[m]
        out = out + values[j] * (num / den)
    return out
