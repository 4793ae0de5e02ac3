"""
Error budgets: each instrument error source alone, then all together, over one base motion.

:func:`error_budget` runs one compiled ensemble: a member per error source switched on in the
parameters (the others off, :func:`gyro_platform.core.error_sources.alone`) and one with
all of them.  Every member draws the same random stream (the same ``noise_seed`` and member
index), so a random source has the same realisation alone and among the others: what each
source contributes is its own, and for sources that act independently (small errors, linear
response) the root-sum-square of the parts is close to the all-sources run; where it is not,
the sources interact.  A contribution is the change a source makes to the error angles of
the platform without any error (an extra member; zero for a tuned system, whose ideal motion
is exact): its tilt part (the horizontal components' magnitude) and its azimuth part (about
z), with their maximum and RMS over the run.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from gyro_platform.core.campaign_batches import BaseMotion
from gyro_platform.core.ensemble import simulate_ensemble
from gyro_platform.core.error_sources import active_sources, alone, SOURCES, ZERO
from gyro_platform.core.parameters import ParameterError, validate_params
import numpy as np

ALL = 'all'


@dataclass
class Contribution:
    """One run of a budget: its tilt and azimuth error over time (rad) and their statistics."""

    source: str
    description: str
    tilt: np.ndarray
    azimuth: np.ndarray

    @property
    def tilt_max(self) -> float:
        """Largest tilt, rad."""
        return float(np.max(self.tilt))

    @property
    def tilt_rms(self) -> float:
        """RMS tilt over the samples, rad."""
        return float(np.sqrt(np.mean(self.tilt ** 2)))

    @property
    def azimuth_max(self) -> float:
        """Largest |azimuth error|, rad."""
        return float(np.max(np.abs(self.azimuth)))

    @property
    def azimuth_rms(self) -> float:
        """RMS azimuth error, rad."""
        return float(np.sqrt(np.mean(self.azimuth ** 2)))


@dataclass
class Budget:
    """
    The runs of :func:`error_budget`: ``parts`` (one per source), ``total`` (all on).

    ``ideal_tilt_max``: the largest tilt of the platform without errors (rad), the baseline
    the contributions are measured from.
    """

    t: np.ndarray
    parts: list
    total: Contribution
    ideal_tilt_max: float

    def root_sum_square(self, statistic: str) -> float:
        """√Σ (statistic of a part)², e.g. ``'tilt_rms'``."""
        return math.sqrt(sum(getattr(p, statistic) ** 2 for p in self.parts))

    def rss_over_time(self, which: str) -> np.ndarray:
        """√Σ part(t)² of ``'tilt'`` or ``'azimuth'``, rad."""
        return np.sqrt(sum(getattr(p, which) ** 2 for p in self.parts))


def budget_runs(params: dict) -> int:
    """Count the runs of a budget of ``params``: no error, each source alone, all together."""
    return len(active_sources(validate_params(params))) + 2


def error_budget(params: dict, motion: BaseMotion) -> Budget:
    """
    Run every error source of ``params`` alone and all together over ``motion``.

    Raises
    ------
    ParameterError
        For an invalid parameter, or when no error source is on.

    """
    p = validate_params(params)
    sources = active_sources(p)
    if not sources:
        raise ParameterError('disturbance_torque', 'an error budget needs at least one error '
                             'source on: ' + ', '.join(ZERO))
    runs = [{**p, **ZERO}] + [alone(p, s) for s in sources] + [p]
    overrides = {name: np.array([r[name] for r in runs], dtype=float) for name in ZERO}
    res = simulate_ensemble(p, motion.t, motion.velocity, motion.acceleration,
                            motion.position, overrides=overrides, keep='all',
                            member_index=np.zeros(len(runs), dtype=np.int64))
    change = res.error_angles[1:] - res.error_angles[:1]        # each run less the ideal
    contributions = [Contribution(name, SOURCES[name][1] if name in SOURCES else
                                  'all sources together',
                                  np.hypot(change[i, :, 0], change[i, :, 1]), change[i, :, 2])
                     for i, name in enumerate(sources + [ALL])]
    return Budget(res.t, contributions[:-1], contributions[-1], float(np.max(res.tilt[0])))
