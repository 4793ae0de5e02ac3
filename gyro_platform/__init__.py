"""gyro_platform: simulator of inertial gyro platforms in Rodrigues-Hamilton parameters.

The physics core (``gyro_platform.core``) is plain numpy; ROS lives in ``gyro_platform.ros``,
bags in ``gyro_platform.bag``.
"""
from gyro_platform.core.parameters import CORE_PARAMETERS, ParameterError  # noqa: F401

from gyro_platform.core.simulator import (  # noqa: F401
    PlatformState, SimulationResult, Simulator, simulate,
)
from gyro_platform.core.ensemble import EnsembleResult, simulate_ensemble  # noqa: F401

__version__ = '0.1.0'
