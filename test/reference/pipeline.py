"""
The reference gate + simulator: the reference gate feeding the streaming ``Simulator``.

Stamps become simulator times as the production gate makes them: seconds since the first
sample after each (re)start.
"""
from __future__ import annotations

from gyro_platform.core.errors import KinematicsError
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

    @property
    def counters(self) -> dict:
        """Return the gate's counters with ``accepted`` and ``rejected_kinematics``."""
        return {'accepted': self.accepted, 'rejected_kinematics': self.rejected_kinematics,
                **self.gate.counters, 'missing_estimated': self.gate.missing_estimated}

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
            try:
                state = self.simulator.step((s.ns - self._origin) / 1e9, s.velocity,
                                            s.acceleration, s.position)
            except (KinematicsError, ValueError, ParameterError):
                self.rejected_kinematics += 1
                continue
            self.accepted += 1
            out.append((s.ns, state))
        return out
