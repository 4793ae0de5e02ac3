"""
The reference gate + simulator: the reference gate feeding the streaming ``Simulator``.

Stamps become simulator times as the production gate makes them: seconds since the first
sample after each (re)start.  A fix that implies a speed above max_speed from the previous
state's position or from the previous fix (since the (re)start) is ``implausible_fix``.
"""
from __future__ import annotations

import math

from gyro_platform.core.kernel_status import KinematicsError, NonFiniteStateError
from gyro_platform.core.parameters import ParameterError
from gyro_platform.core.simulator import PlatformState, Simulator
from reference.input_gate import GateLimits, InputGate, Sample


class SimulationPipeline:
    """An :class:`InputGate` feeding a :class:`Simulator`; each call returns the new states."""

    def __init__(self, params: dict, limits: GateLimits = GateLimits()):
        self.simulator = Simulator(params)
        self.gate = InputGate(limits)
        self.accepted = 0
        self.rejected_kinematics = 0
        self._origin: int | None = None
        self.implausible_fix = 0
        self._radius = self.simulator.params['earth_radius']
        self._max_speed = limits.max_speed
        self._last_fix = None          # (ns, lat, lon) of the last fix applied
        self._last_state = None        # (ns, lat, lon) of the last state

    @property
    def counters(self) -> dict:
        """Return the gate's counters with ``accepted`` and ``rejected_kinematics``."""
        return {'accepted': self.accepted, 'rejected_kinematics': self.rejected_kinematics,
                **self.gate.counters, 'implausible_fix': self.implausible_fix,
                'missing_estimated': self.gate.missing_estimated}

    def _distance(self, lat1, lon1, lat2, lon2) -> float:
        p1, p2 = math.radians(lat1), math.radians(lat2)
        sp = math.sin(0.5 * (p2 - p1))
        sl = math.sin(0.5 * math.radians(lon2 - lon1))
        h = sp * sp + math.cos(p1) * math.cos(p2) * sl * sl
        return 2.0 * self._radius * math.asin(math.sqrt(min(1.0, h)))

    def _check_fix(self, ns, lat, lon) -> None:
        speeds = []
        for ref in (self._last_state, self._last_fix):
            if ref is not None and ns > ref[0]:
                speeds.append(self._distance(ref[1], ref[2], lat, lon) / ((ns - ref[0]) / 1e9))
        if any(v > self._max_speed for v in speeds):
            self.implausible_fix += 1
        self._last_fix = (ns, lat, lon)

    def velocity(self, ns, v):
        return self._run(self.gate.velocity(ns, v))

    def acceleration(self, ns, a):
        return self._run(self.gate.acceleration(ns, a))

    def bad_orientation(self, ns):
        return self._run(self.gate.bad_orientation(ns))

    def bad_frame(self, ns):
        return self._run(self.gate.bad_frame(ns))

    def fix(self, ns, latitude, longitude, status):
        return self._run(self.gate.fix(ns, latitude, longitude, status))

    def flush(self):
        return self._run(self.gate.flush())

    def _run(self, samples: list[Sample]) -> list[tuple[int, PlatformState]]:
        out = []
        for s in samples:
            if s.reset:
                self.simulator.reset()
            if self.simulator.sample_count == 0:
                self._origin = s.ns
                self._last_fix = self._last_state = None
            if s.position is not None:
                self._check_fix(s.ns, *s.position)
            try:
                state = self.simulator.step((s.ns - self._origin) / 1e9, s.velocity,
                                            s.acceleration, s.position)
            except NonFiniteStateError:
                raise
            except (KinematicsError, ValueError, ParameterError):
                self.rejected_kinematics += 1
                continue
            self.accepted += 1
            self._last_state = (s.ns, state.latitude, state.longitude)
            out.append((s.ns, state))
        return out
