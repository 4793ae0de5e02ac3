"""
Gate plus simulator: what the live node and the offline replay both run, message by message.

Feeding the same messages in the same order gives the same states, whichever front end it is.
"""
from __future__ import annotations

from typing import Sequence

from gyro_platform.core.earth import KinematicsError
from gyro_platform.core.input_gate import GateLimits, InputGate, Sample
from gyro_platform.core.simulator import PlatformState, Simulator


class SimulationPipeline:
    """
    An :class:`InputGate` feeding a :class:`Simulator`.

    Every method returns the :class:`PlatformState` of each sample that became ready, in order.
    A sample the simulator cannot take (the trihedron undefined, e.g. the Darboux trihedron at
    rest) is counted in ``counters['rejected_kinematics']`` and leaves the state untouched.
    """

    def __init__(self, params: dict, limits: GateLimits = GateLimits(), *,
                 simulator: Simulator | None = None):
        self.simulator = simulator if simulator is not None else Simulator(params)
        self.gate = InputGate(limits)
        self.gate.counters['rejected_kinematics'] = 0
        self.last_state: PlatformState | None = None

    @property
    def counters(self) -> dict:
        """Return the gate's counters plus ``rejected_kinematics``."""
        return self.gate.counters

    def velocity(self, t: float, v: Sequence[float]) -> list[PlatformState]:
        """Take a velocity message (stamp s, ENU m/s)."""
        return self._run(self.gate.velocity(t, v))

    def acceleration(self, t: float, a: Sequence[float]) -> list[PlatformState]:
        """Take an acceleration message (stamp s, ENU m/s²)."""
        return self._run(self.gate.acceleration(t, a))

    def fix(self, t: float, latitude: float, longitude: float) -> list[PlatformState]:
        """Take a position fix in degrees."""
        return self._run(self.gate.fix(t, latitude, longitude))

    def flush(self) -> list[PlatformState]:
        """Release what the gate holds (end of input)."""
        return self._run(self.gate.flush())

    def _run(self, samples: list[Sample]) -> list[PlatformState]:
        out = []
        for s in samples:
            if s.reset:
                self.simulator.reset()
            try:
                state = self.simulator.step(s.t, s.velocity, s.acceleration, s.position)
            except (KinematicsError, ValueError) as exc:
                self.gate.counters['accepted'] -= 1
                self.gate.counters['rejected_kinematics'] += 1
                self.gate.last_rejection = f'sample at t={s.t:.6f} s: {exc}'
                continue
            self.last_state = state
            out.append(state)
        return out
