"""
The fixed-step integrator: classical 4th-order Runge-Kutta, steps aligned with the samples.

A sample interval of length Δt is split into n = ⌈Δt / max_step⌉ equal steps, so every output
lands exactly on a sample time and the base-motion interpolant is never extrapolated.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

Rhs = Callable[[float, np.ndarray], np.ndarray]


def substeps(interval: float, max_step: float) -> int:
    """Return how many equal steps a sample interval (s) takes: ⌈interval/max_step⌉, at least 1."""
    # The 1e-9 slack keeps an interval that equals max_step up to round-off at one step.
    return max(1, math.ceil(interval / max_step - 1e-9))


def rk4_step(f: Rhs, t: float, y: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of y' = f(t, y) from t to t + h (local error O(h⁵))."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * h, y + (0.5 * h) * k1)
    k3 = f(t + 0.5 * h, y + (0.5 * h) * k2)
    k4 = f(t + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
